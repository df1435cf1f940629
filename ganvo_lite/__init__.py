"""ganvo_lite: an educational re-implementation of GANVO (Almalioglu et al., ICRA 2019).

Submodules are imported on demand (``from ganvo_lite import geometry``) so that importing the package
stays cheap and one broken optional piece never hides the others.
"""
from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__", "set_seed"]


def set_seed(seed: int) -> None:
    """Seed python's ``random``, numpy and torch (CPU and every CUDA device) with ``seed``."""
    # imported here so that ``import ganvo_lite`` (and ``python -m ganvo_lite --help``) stays light
    import random

    import numpy as np
    import torch

    if not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)
