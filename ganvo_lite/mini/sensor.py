"""The sensors of the miniature drives: a LiDAR-like scan from the rendered depth, and the harder variant's
camera response (auto-exposure gains, lens vignetting, shot and read noise), each from its own seed stream.
"""
from __future__ import annotations

import numpy as np

from .spec import DriveSpec

__all__ = ["lidar_scan", "effects_rng", "exposure_gains", "vignetting", "add_sensor_noise"]


# 32 rings 0.53 deg apart inside camera 2's vertical field of view (~2 image rows apart at 128 rows, so
# they show as rings, as KITTI's do at full resolution), 0.4 deg azimuth steps across its width
_LIDAR_ELEVATIONS_DEG = np.linspace(2.0, -14.5, 32)
_LIDAR_AZIMUTHS_DEG = np.arange(-40.0, 40.0 + 1e-9, 0.4)
_LIDAR_RANGE = 120.0


def lidar_scan(depth: np.ndarray, luma: np.ndarray, K: np.ndarray, T_velo_to_cam2: np.ndarray) -> np.ndarray:
    """A sparse LiDAR-like scan ``(M, 4) float32`` (x, y, z in the velodyne frame, reflectance).

    32 rings (+2 to -14.5 deg) x 0.4-degree azimuth steps inside camera 2's field of view. Each LiDAR direction is mapped to
    the nearest camera-2 pixel centre and the point is that pixel's rendered surface point (exact: the
    depth at pixel centres is exact), so projecting the scan back with ``P_rect_02`` lands on pixel
    centres. (The Eigen ``velodyne_to_depth`` then shifts by one pixel, its MATLAB legacy.) Sky and
    points beyond 120 m give no return. Reflectance: the rendered luminance, a stand-in.
    """
    H, W = depth.shape
    R, t = T_velo_to_cam2[:3, :3], T_velo_to_cam2[:3, 3]
    e, a = np.meshgrid(np.deg2rad(_LIDAR_ELEVATIONS_DEG), np.deg2rad(_LIDAR_AZIMUTHS_DEG), indexing="ij")
    dirs_v = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1).reshape(-1, 3)
    dirs_c = dirs_v @ R.T
    ahead = dirs_c[:, 2] > 0.05
    dirs_c = dirs_c[ahead]
    col = np.round(K[0, 0] * dirs_c[:, 0] / dirs_c[:, 2] + K[0, 2]).astype(np.int64)
    row = np.round(K[1, 1] * dirs_c[:, 1] / dirs_c[:, 2] + K[1, 2]).astype(np.int64)
    inside = (col >= 0) & (col < W) & (row >= 0) & (row < H)
    col, row = col[inside], row[inside]
    _, first = np.unique(row * W + col, return_index=True)  # one return per pixel, kept in scan order
    keep = np.sort(first)
    col, row = col[keep], row[keep]
    z = depth[row, col].astype(np.float64)
    ok = np.isfinite(z) & (z <= _LIDAR_RANGE)
    col, row, z = col[ok], row[ok], z[ok]
    p_cam = np.stack([(col - K[0, 2]) / K[0, 0] * z, (row - K[1, 2]) / K[1, 1] * z, z], axis=1)
    p_velo = (p_cam - t) @ R  # inverse of p_cam = R p_velo + t
    return np.concatenate([p_velo, luma[row, col, None]], axis=1).astype(np.float32)


def effects_rng(seed: int, spec: "DriveSpec", stream: int, frame: int | None = None) -> np.random.Generator:
    """Random numbers of the harder variant's effects, independent of the layout's stream."""
    words = [int(seed), int(spec.date.replace("_", "")), int(spec.drive), 0x6A5D, int(stream)]
    return np.random.default_rng(np.random.SeedSequence(words + ([] if frame is None else [int(frame)])))


def exposure_gains(rng: np.random.Generator, n: int) -> np.ndarray:
    """Per-frame gains ``(n,)`` of an auto-exposure, in the log domain: frame-to-frame flicker (std
    0.025), two slow sinusoids (periods 25-90 frames) and a step every ~40 frames that decays over ~6
    frames (a shadow, the sun behind a building); clipped to 0.7-1.4."""
    t = np.arange(n, dtype=np.float64)
    g = 0.025 * rng.standard_normal(n)
    for _ in range(2):
        g += rng.uniform(0.05, 0.1) * np.sin(2 * np.pi * t / rng.uniform(25, 90) + rng.uniform(0, 2 * np.pi))
    for start in np.nonzero(rng.random(n) < 1 / 40)[0]:
        g += rng.choice([-1.0, 1.0]) * rng.uniform(0.08, 0.2) * np.where(t >= start, np.exp(-(t - start) / 6.0), 0)
    return np.clip(np.exp(g), 0.7, 1.4)


def vignetting(K: np.ndarray, H: int, W: int, strength: float = 0.38) -> np.ndarray:
    """Lens fall-off ``(H, W)``: ``1 - strength * r^2 * (0.7 + 0.3 r^2)`` with ``r`` the distance from the
    principal point over the distance to the farthest corner (1 at the centre, ``1 - strength`` there)."""
    xn = (np.arange(W) - K[0, 2])
    yn = (np.arange(H) - K[1, 2])
    r2 = (xn[None, :] ** 2 + yn[:, None] ** 2)
    r2 = r2 / r2.max()
    return (1.0 - strength * r2 * (0.7 + 0.3 * r2)).astype(np.float32)


def add_sensor_noise(rng: np.random.Generator, rgb: np.ndarray, read: float = 1.5 / 255,
                     shot: float = 2.1e-4) -> np.ndarray:
    """``rgb (H, W, 3)`` float in [0, 1] plus Gaussian noise of variance ``read^2 + shot * value``
    (read and shot noise; std ~2.5/255 at 0.5), independent per pixel and channel."""
    sigma = np.sqrt(read ** 2 + shot * np.clip(rgb, 0.0, None))
    return rgb + sigma * rng.standard_normal(rgb.shape).astype(np.float32)
