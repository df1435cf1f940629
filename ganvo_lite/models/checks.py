"""The one shape check of the networks' and losses' image-like inputs.

Every public function that takes a ``(B, C, H, W)`` tensor calls :func:`check_bchw` so that a wrong
input fails at the call with the argument's name and the shape seen, not deep inside a convolution.
"""
from __future__ import annotations

import torch

__all__ = ["check_bchw"]


def check_bchw(x, name: str, channels: int | None = None) -> None:
    """Raise ``ValueError`` unless ``x`` is a 4-D tensor ``(B, C, H, W)``, with ``C == channels`` if given.

    >>> check_bchw(torch.zeros(2, 3, 4, 5), "img", channels=3)
    >>> check_bchw(torch.zeros(3, 4, 5), "img")
    Traceback (most recent call last):
    ...
    ValueError: img must be a (B, C, H, W) tensor, got (3, 4, 5)
    """
    want = "(B, C, H, W)" if channels is None else f"(B, {channels}, H, W)"
    if not isinstance(x, torch.Tensor):
        raise ValueError(f"{name} must be a {want} tensor, got {type(x).__name__}")
    if x.dim() != 4 or (channels is not None and x.shape[1] != channels):
        raise ValueError(f"{name} must be a {want} tensor, got {tuple(x.shape)}")
