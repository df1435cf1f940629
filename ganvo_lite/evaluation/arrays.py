"""Array handling shared by the evaluation modules: numpy conversion with named errors, the rigid inverse."""
from __future__ import annotations

import numpy as np
import torch

from ..geometry import invert_pose

__all__ = ["as_array", "as_depth_list", "as_poses", "invert", "rotation_angle"]


def as_array(x, name: str, dtype=np.float64) -> np.ndarray:
    """numpy copy of an array-like or torch tensor (detached, on the CPU) as ``dtype``."""
    if isinstance(x, torch.Tensor):
        x = x.detach().cpu().numpy()
    try:
        return np.asarray(x, dtype=dtype)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name} must be numeric array-like, got {type(x).__name__}: {e}") from None


def as_depth_list(images, name: str) -> list[np.ndarray]:
    """A list of (H, W) depth maps from a list/tuple or an (N, H, W) / (N, 1, H, W) array."""
    if isinstance(images, (list, tuple)):
        out = [as_array(im, f"{name}[{i}]") for i, im in enumerate(images)]
    else:
        arr = as_array(images, name)
        if arr.ndim == 4 and arr.shape[1] == 1:
            arr = arr[:, 0]
        if arr.ndim != 3:
            raise ValueError(f"{name} must be a list of (H, W) maps or an (N, H, W) array, got shape {arr.shape}")
        out = list(arr)
    for i, im in enumerate(out):
        if im.ndim == 3 and im.shape[0] == 1:
            out[i] = im = im[0]
        if im.ndim != 2:
            raise ValueError(f"{name}[{i}] must be an (H, W) depth map, got shape {im.shape}")
    return out


def as_poses(poses, name: str) -> np.ndarray:
    """(N, 4, 4) float64 from (N, 4, 4) or (N, 3, 4) poses."""
    T = as_array(poses, name)
    if T.ndim != 3 or T.shape[1:] not in ((4, 4), (3, 4)):
        raise ValueError(f"{name} must be (N, 4, 4) or (N, 3, 4) poses, got shape {T.shape}")
    if T.shape[1] == 3:
        T = np.concatenate([T, np.broadcast_to([[[0.0, 0.0, 0.0, 1.0]]], (len(T), 1, 4))], axis=1)
    if not np.all(np.isfinite(T)):
        bad = int(np.flatnonzero(~np.isfinite(T).reshape(len(T), -1).all(1))[0])
        raise ValueError(f"{name}[{bad}] contains NaN or inf")
    return T


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of rigid transforms ``(..., 4, 4)`` float64: :func:`ganvo_lite.geometry.invert_pose`.

    One definition of ``[R|t]^-1 = [R^T | -R^T t]`` for the whole project: the torch function
    runs on a zero-copy float64 view of the numpy array, so the evaluation keeps double precision.
    """
    T = np.ascontiguousarray(T, dtype=np.float64)
    return invert_pose(torch.from_numpy(T)).numpy()


def rotation_angle(R: np.ndarray) -> np.ndarray:
    """Angle (rad) of rotation matrices (..., 3, 3): ``acos(clip((trace - 1) / 2))`` as in the devkit."""
    return np.arccos(np.clip(0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0), -1.0, 1.0))
