"""Trajectory files: KITTI (12 numbers a line, or 13 with a leading frame index) and TUM
(``t tx ty tz qx qy qz qw``), and the quaternion conversions the TUM format needs."""
from __future__ import annotations

import math
import os

import numpy as np

from ..data.calib import read_text
from ..data.odometry import read_poses, write_poses
from ..errors import DataFormatError
from ..fileio import atomic_write
from .arrays import as_array, as_poses

__all__ = ["matrix_to_quaternion", "quaternion_to_matrix", "write_kitti_trajectory", "read_kitti_trajectory",
           "read_kitti_trajectory_indexed", "kitti_columns",
           "write_tum_trajectory", "read_tum_trajectory"]


def matrix_to_quaternion(R) -> np.ndarray:
    """``(..., 3, 3)`` rotation matrices -> ``(..., 4)`` unit quaternions ``(qx, qy, qz, qw)``, ``qw >= 0``.

    Uses the largest of the four "trace" terms for the square root (numerically safe for any angle).
    """
    R = as_array(R, "R")
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"R must be (..., 3, 3), got {R.shape}")
    m = R.reshape(-1, 3, 3)
    q = np.empty((len(m), 4))
    for i, r in enumerate(m):
        tr = np.trace(r)
        cand = [tr, r[0, 0], r[1, 1], r[2, 2]]
        k = int(np.argmax(cand))
        if k == 0:
            w = 0.5 * math.sqrt(max(1.0 + tr, 0.0))
            q[i] = [(r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w), (r[1, 0] - r[0, 1]) / (4 * w), w]
        else:
            a = k - 1                       # x, y or z carries the largest component
            b, c = (a + 1) % 3, (a + 2) % 3
            s = 0.5 * math.sqrt(max(1.0 + r[a, a] - r[b, b] - r[c, c], 0.0))
            v = np.empty(3)
            v[a] = s
            v[b] = (r[b, a] + r[a, b]) / (4 * s)
            v[c] = (r[c, a] + r[a, c]) / (4 * s)
            q[i] = [*v, (r[c, b] - r[b, c]) / (4 * s)]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 3] < 0] *= -1
    return q.reshape(R.shape[:-2] + (4,))


def quaternion_to_matrix(q) -> np.ndarray:
    """``(..., 4)`` quaternions ``(qx, qy, qz, qw)`` (normalised here) -> ``(..., 3, 3)`` rotations."""
    q = as_array(q, "q")
    if q.shape[-1] != 4:
        raise ValueError(f"q must be (..., 4) (qx, qy, qz, qw), got {q.shape}")
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n == 0):
        raise ValueError("q contains a zero quaternion")
    x, y, z, w = np.moveaxis(q / n, -1, 0)
    R = np.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
        2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
        2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
    ], axis=-1)
    return R.reshape(q.shape[:-1] + (3, 3))


def write_kitti_trajectory(path: str | os.PathLike, poses) -> None:
    """Write ``(M, 4, 4)`` poses as KITTI odometry lines: the 3x4 ``[R|t]`` row-major, 12 numbers a line."""
    write_poses(path, as_poses(poses, "poses"))


def read_kitti_trajectory(path: str | os.PathLike) -> np.ndarray:
    """Read a KITTI trajectory file (12 numbers a line, or 13 with a frame index) -> ``(M, 4, 4)``.

    See :func:`read_kitti_trajectory_indexed` for the frame indices of a 13-column file.
    """
    return read_kitti_trajectory_indexed(path)[1]


def kitti_columns(path: str | os.PathLike) -> int:
    """Numbers on the first non-empty line of a KITTI trajectory file (12, or 13 with a frame index)."""
    for line in read_text(path).splitlines():
        if line.strip():
            return len(line.split())
    raise DataFormatError(path, "no poses (empty file)")


def read_kitti_trajectory_indexed(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read a KITTI trajectory file -> ``(frame indices (M,) int, poses (M, 4, 4))``.

    Two layouts (kitti-odom-eval writes both): 12 numbers a line (the 3x4 ``[R|t]`` row-major, one
    line per frame, frame i on line i -- odometry ``poses/<NN>.txt``, read by
    :func:`ganvo_lite.data.odometry.read_poses`), or 13 numbers a line: a frame index followed by
    the 12, so a file may hold a subset of the frames. All lines must have the same layout; the
    indices must be whole numbers >= 0 and increasing.

    Raises:
        DataFormatError naming the file and line (wrong column count, non-numeric, NaN/inf, bad index).
    """
    text = read_text(path)
    rows = [(n, line.split()) for n, line in enumerate(text.splitlines(), 1) if line.strip()]
    if not rows:
        raise DataFormatError(path, "no poses (empty file)")
    if len(rows[0][1]) == 12:
        poses = read_poses(path)
        return np.arange(len(poses)), poses
    if len(rows[0][1]) != 13:
        raise DataFormatError(path, f"line {rows[0][0]} has {len(rows[0][1])} columns, expected 12 (3x4 [R|t]) "
                                    "or 13 (frame index + 12)")
    idx, poses = [], []
    for n, tokens in rows:
        if len(tokens) != 13:
            raise DataFormatError(path, f"line {n} has {len(tokens)} columns, expected 13 like line {rows[0][0]} "
                                        "(frame index + 12)")
        try:
            vals = np.array([float(t) for t in tokens])
        except ValueError:
            raise DataFormatError(path, f"line {n} has a non-numeric value") from None
        if not np.all(np.isfinite(vals)):
            raise DataFormatError(path, f"line {n} contains NaN or inf")
        if vals[0] < 0 or vals[0] != round(vals[0]):
            raise DataFormatError(path, f"line {n}: frame index {tokens[0]} is not a whole number >= 0")
        if idx and vals[0] <= idx[-1]:
            raise DataFormatError(path, f"line {n}: frame index {int(vals[0])} does not increase "
                                        f"(previous {idx[-1]})")
        idx.append(int(vals[0]))
        T = np.eye(4)
        T[:3] = vals[1:].reshape(3, 4)
        poses.append(T)
    return np.array(idx, dtype=np.int64), np.stack(poses)


def write_tum_trajectory(path: str | os.PathLike, poses, timestamps=None) -> None:
    """Write poses in the TUM RGB-D format ``t tx ty tz qx qy qz qw`` (one line per pose).

    ``timestamps``: ``(M,)`` seconds (default: the frame index). evo / the TUM tools read this format.
    """
    P = as_poses(poses, "poses")
    ts = np.arange(len(P), dtype=np.float64) if timestamps is None else as_array(timestamps, "timestamps").ravel()
    if len(ts) != len(P):
        raise ValueError(f"timestamps has {len(ts)} entries but poses has {len(P)}")
    q = matrix_to_quaternion(P[:, :3, :3])
    with atomic_write(path, "w") as f:
        f.write("# timestamp tx ty tz qx qy qz qw\n")
        for t, T, qi in zip(ts, P, q):
            f.write(" ".join(f"{v:.9e}" for v in (t, *T[:3, 3], *qi)) + "\n")


def read_tum_trajectory(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read a TUM trajectory -> ``(timestamps (M,), poses (M, 4, 4))``; ``#`` lines are comments."""
    rows = []
    lines = read_text(path).splitlines()
    for n, line in enumerate(lines, 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        try:
            vals = [float(v) for v in line.replace(",", " ").split()]
        except ValueError:
            raise DataFormatError(path, f"line {n} is not numeric") from None
        if len(vals) != 8:
            raise DataFormatError(path, f"line {n} has {len(vals)} numbers (expected 8: t tx ty tz qx qy qz qw)")
        if not np.all(np.isfinite(vals)):
            raise DataFormatError(path, f"line {n} contains NaN or inf")
        rows.append(vals)
    if not rows:
        raise DataFormatError(path, "no poses")
    a = np.array(rows)
    P = np.tile(np.eye(4), (len(a), 1, 1))
    P[:, :3, :3] = quaternion_to_matrix(a[:, 4:8])
    P[:, :3, 3] = a[:, 1:4]
    return a[:, 0], P
