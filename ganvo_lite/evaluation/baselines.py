"""Baselines: what a model must beat (constant depth, zero motion, straight constant speed)."""
from __future__ import annotations

import numpy as np

from .arrays import as_depth_list
from .trajectory import ATE_SNIPPET_LENGTH

__all__ = ["constant_depth_baseline", "constant_velocity_baseline", "constant_velocity_snippets"]


def constant_depth_baseline(gt_depths, value: float = 1.0) -> list[np.ndarray]:
    """A constant depth map per image (same size as each ground truth).

    With median scaling every constant becomes the image's ground-truth median, so this is the
    "constant median depth" baseline of :func:`evaluate_depth`.
    """
    if not value > 0:
        raise ValueError(f"value must be > 0, got {value}")
    return [np.full(g.shape, float(value)) for g in as_depth_list(gt_depths, "gt_depths")]


def constant_velocity_baseline(num_frames: int, step: float = 1.0) -> np.ndarray:
    """``(num_frames, 4, 4)`` poses of a camera driving straight ahead (+z) at ``step`` metres per frame."""
    if num_frames < 1:
        raise ValueError(f"num_frames must be >= 1, got {num_frames}")
    P = np.tile(np.eye(4), (int(num_frames), 1, 1))
    P[:, 2, 3] = step * np.arange(num_frames)
    return P


def constant_velocity_snippets(num_snippets: int, snippet_length: int = ATE_SNIPPET_LENGTH) -> np.ndarray:
    """``(S, N, 3)`` snippet positions for straight constant-speed motion (the ATE is scale-free, so 1 m/frame)."""
    return np.broadcast_to(constant_velocity_baseline(snippet_length)[:, :3, 3],
                           (int(num_snippets), int(snippet_length), 3)).copy()
