"""Readers and writers for the KITTI raw data layout.

A raw drive lives at ``<root>/<date>/<date>_drive_<NNNN>_sync/`` with

- ``image_02/data/<10 digits>.png``  left colour camera (the only camera this course uses),
- ``image_02/timestamps.txt``, ``oxts/timestamps.txt``  one ``YYYY-MM-DD HH:MM:SS.nnnnnnnnn`` per frame,
- ``velodyne_points/data/<10 digits>.bin``  float32 ``x, y, z, reflectance`` per LiDAR point,
- ``oxts/data/<10 digits>.txt``  30 numbers (GPS/IMU, see :data:`OXTS_FIELDS`),
- ``proj_depth/groundtruth/image_02/<10 digits>.png``  annotated depth, uint16, metres * 256, 0 = none,

and the calibration of the day in ``<root>/<date>/calib_cam_to_cam.txt``, ``calib_velo_to_cam.txt`` and
``calib_imu_to_velo.txt`` (lines ``key: numbers``).

Frames used below (all 4x4 matrices map points *from* the first-named frame *into* the second):

- IMU/OXTS: x forward, y left, z up.   Velodyne: x forward, y left, z up.
- camera 0 (unrectified): the left grey camera; ``T_velo_to_cam0`` comes from ``calib_velo_to_cam.txt``.
- rectified camera 2: x right, y down, z forward; ``T_cam0_to_cam2 = [I | K^-1 p4] @ R_rect_00`` where
  ``P_rect_02 = K [I | t]`` (``p4`` is its 4th column, so ``t = K^-1 p4``: the baseline, ~6 cm in x).

The ``key: numbers`` parsing is :mod:`.calib`'s (shared with :mod:`.odometry`); the KITTI odometry
readers (``read_odometry_calib``, ``read_poses``, ...) live in :mod:`.odometry` and are re-exported here
because the course's API lists them under ``data.kitti`` too.
"""
from __future__ import annotations

import datetime as _dt
import math
import os
import re
from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import DataFormatError
from ..fileio import atomic_write, read_png, write_png
from .calib import format_numbers, parse_calib, read_calib_file, read_text, require_key
from .odometry import (read_odometry_calib, read_poses, read_times, write_odometry_calib, write_poses,
                       write_times)
from .rotation import log_so3, rpy_to_matrix, rt_to_matrix, rz
from .sequence import FrameSequence

__all__ = [
    "EARTH_RADIUS", "OXTS_FIELDS",
    "read_calib_file", "read_calib_cam_to_cam", "read_calib_velo_to_cam", "read_calib_imu_to_velo",
    "transform_cam0_to_cam2", "transform_velo_to_cam2", "transform_imu_to_cam2",
    "read_velodyne", "velodyne_to_depth", "read_depth_png", "write_depth_png",
    "read_oxts_file", "read_oxts", "oxts_to_poses", "poses_to_oxts", "latlon_to_mercator",
    "mercator_to_latlon", "read_timestamps",
    "write_calib_cam_to_cam", "write_calib_velo_to_cam", "write_calib_imu_to_velo", "write_velodyne",
    "write_oxts", "write_timestamps", "RawDrive", "drive_folder_name",
    # KITTI odometry readers/writers (defined in .odometry, also importable from here)
    "read_odometry_calib", "write_odometry_calib", "read_poses", "write_poses", "read_times", "write_times",
]

#: Earth radius of the KITTI devkit's Mercator projection (metres, WGS84 equatorial radius).
EARTH_RADIUS = 6378137.0

#: The 30 values of one OXTS line, in file order (KITTI raw devkit ``dataformat.txt``).
OXTS_FIELDS = (
    "lat", "lon", "alt", "roll", "pitch", "yaw", "vn", "ve", "vf", "vl", "vu",
    "ax", "ay", "az", "af", "al", "au", "wx", "wy", "wz", "wf", "wl", "wu",
    "pos_accuracy", "vel_accuracy", "navstat", "numsats", "posmode", "velmode", "orimode",
)
_OXTS_INT_FIELDS = 5  # the last five (navstat .. orimode) are integers in the files

def read_calib_cam_to_cam(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read ``calib_cam_to_cam.txt``.

    Returns every numeric key (1-D arrays) plus, reshaped and checked: ``P_rect_02 (3,4)``,
    ``R_rect_00 (3,3)``, ``K_02 (3,3)`` and ``S_rect_02 (2,)`` = (W, H) of the rectified image.
    Raises :class:`DataFormatError` for a missing key, a wrong number count or non-numeric values.
    """
    numeric, textual = parse_calib(path)
    out = dict(numeric)
    out["P_rect_02"] = require_key(path, numeric, textual, "P_rect_02", 12, (3, 4))
    out["R_rect_00"] = require_key(path, numeric, textual, "R_rect_00", 9, (3, 3))
    out["K_02"] = require_key(path, numeric, textual, "K_02", 9, (3, 3))
    out["S_rect_02"] = require_key(path, numeric, textual, "S_rect_02", 2)
    return out


def _read_rt_file(path) -> np.ndarray:
    numeric, textual = parse_calib(path)
    R = require_key(path, numeric, textual, "R", 9, (3, 3))
    t = require_key(path, numeric, textual, "T", 3)
    return rt_to_matrix(R, t)


def read_calib_velo_to_cam(path: str | os.PathLike) -> np.ndarray:
    """Read ``calib_velo_to_cam.txt`` (``R:`` 9 numbers, ``T:`` 3) -> ``(4,4) T_velo_to_cam0``."""
    return _read_rt_file(path)


def read_calib_imu_to_velo(path: str | os.PathLike) -> np.ndarray:
    """Read ``calib_imu_to_velo.txt`` (``R:`` 9 numbers, ``T:`` 3) -> ``(4,4) T_imu_to_velo``."""
    return _read_rt_file(path)


def transform_cam0_to_cam2(cam_to_cam: dict) -> np.ndarray:
    """``(4,4)`` map from unrectified camera-0 coordinates into rectified camera-2 coordinates.

    ``R_rect_00`` rectifies camera 0; camera 2 then sits at a pure translation ``t = K^-1 p4`` from it,
    where ``P_rect_02 = [K | p4]``. (pykitti keeps only ``p4[0]/fx``; on real KITTI the two differ by
    ~2 mm, on files written by :func:`write_calib_cam_to_cam` they are identical.)
    """
    P = np.asarray(cam_to_cam["P_rect_02"], dtype=np.float64).reshape(3, 4)
    R_rect = np.eye(4)
    R_rect[:3, :3] = np.asarray(cam_to_cam["R_rect_00"], dtype=np.float64).reshape(3, 3)
    T = np.eye(4)
    T[:3, 3] = np.linalg.solve(P[:, :3], P[:, 3])
    return T @ R_rect


def transform_velo_to_cam2(calib_dir: str | os.PathLike) -> np.ndarray:
    """``(4,4) T_velo_to_cam2 = T_cam0_to_cam2 @ T_velo_to_cam0`` from the files in ``calib_dir``."""
    calib_dir = Path(calib_dir)
    cam = read_calib_cam_to_cam(calib_dir / "calib_cam_to_cam.txt")
    return transform_cam0_to_cam2(cam) @ read_calib_velo_to_cam(calib_dir / "calib_velo_to_cam.txt")


def transform_imu_to_cam2(calib_dir: str | os.PathLike) -> np.ndarray:
    """``(4,4) T_imu_to_cam2 = T_cam0_to_cam2 @ T_velo_to_cam0 @ T_imu_to_velo`` (files in ``calib_dir``)."""
    calib_dir = Path(calib_dir)
    return transform_velo_to_cam2(calib_dir) @ read_calib_imu_to_velo(calib_dir / "calib_imu_to_velo.txt")


# ----------------------------------------------------------------------------------------------------
# LiDAR and depth
# ----------------------------------------------------------------------------------------------------
def read_velodyne(path: str | os.PathLike) -> np.ndarray:
    """Read a ``velodyne_points/data/*.bin`` scan -> ``(N,4) float32`` x, y, z (metres), reflectance."""
    path = Path(path)
    if not path.is_file():
        raise DataFormatError(path, "file not found")
    data = np.fromfile(path, dtype=np.float32)
    if data.size % 4:
        raise DataFormatError(path, f"holds {data.size} float32 values, not a multiple of 4 (x, y, z, reflectance)")
    return data.reshape(-1, 4)


def velodyne_to_depth(points: np.ndarray, calib_dir: str | os.PathLike, image_shape: tuple[int, int],
                      *, cam_to_cam: dict | None = None, T_velo_to_cam0: np.ndarray | None = None) -> np.ndarray:
    """Project a LiDAR scan into image 2 as sparse depth, the Eigen-protocol ground truth.

    Args:
        points: ``(N,3)`` or ``(N,4)`` velodyne points (reflectance ignored).
        calib_dir: folder with ``calib_cam_to_cam.txt`` and ``calib_velo_to_cam.txt`` (the date folder);
            ``cam_to_cam`` / ``T_velo_to_cam0`` may be passed instead to skip reading them.
        image_shape: ``(H, W)`` of image 2 (a longer shape such as ``(H, W, 3)`` uses its first two).

    Returns:
        ``(H, W) float32`` depth in metres, 0 where no point lands.

    Follows the public ``generate_depth_map`` (SfMLearner / monodepth) exactly so numbers compare:

    - ``P = P_rect_02 @ R_rect_00 (4x4) @ T_velo_to_cam0``; ``[u*z, v*z, z] = P @ [x, y, z, 1]``;
      depth is that third coordinate, i.e. z in rectified camera 2 (plus ``P_rect_02[2,3]``, which is
      0 in our files and 2.7 mm on real KITTI);
    - points behind the LiDAR (``x_velo < 0``) are dropped; we also drop any remaining point with
      depth <= 0, which the reference would zero out anyway;
    - column = ``round(u) - 1``, row = ``round(v) - 1`` (numpy round-half-to-even; the ``- 1`` is a
      legacy of MATLAB's 1-based indexing, kept for comparability), points outside the image dropped;
    - several points on one pixel: the nearest wins.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] not in (3, 4):
        raise ValueError(f"points must be (N,3) or (N,4), got {pts.shape}")
    H, W = (int(s) for s in tuple(image_shape)[:2])
    calib_dir = Path(calib_dir)
    if cam_to_cam is None:
        cam_to_cam = read_calib_cam_to_cam(calib_dir / "calib_cam_to_cam.txt")
    if T_velo_to_cam0 is None:
        T_velo_to_cam0 = read_calib_velo_to_cam(calib_dir / "calib_velo_to_cam.txt")
    R_rect = np.eye(4)
    R_rect[:3, :3] = np.asarray(cam_to_cam["R_rect_00"]).reshape(3, 3)
    P = np.asarray(cam_to_cam["P_rect_02"]).reshape(3, 4) @ R_rect @ T_velo_to_cam0  # (3,4)

    pts = pts[pts[:, 0] >= 0]
    hom = np.concatenate([pts[:, :3], np.ones((len(pts), 1))], axis=1)
    proj = hom @ P.T  # (M,3)
    z = proj[:, 2]
    front = z > 0
    proj, z = proj[front], z[front]
    col = np.round(proj[:, 0] / z) - 1
    row = np.round(proj[:, 1] / z) - 1
    inside = (col >= 0) & (row >= 0) & (col < W) & (row < H)
    col, row, z = col[inside].astype(np.int64), row[inside].astype(np.int64), z[inside]

    depth = np.full((H, W), np.inf)
    np.minimum.at(depth, (row, col), z)  # nearest point wins on shared pixels
    depth[np.isinf(depth)] = 0.0
    return depth.astype(np.float32)


def read_depth_png(path: str | os.PathLike) -> np.ndarray:
    """Read a KITTI depth PNG (uint16, metres * 256) -> ``(H, W) float32`` metres, 0 = no measurement."""
    img = read_png(path, expect_dtype=np.uint16)
    if img.ndim != 2:
        raise DataFormatError(path, f"depth PNG must be single-channel, found {img.shape[2]} channels")
    return img.astype(np.float32) / 256.0


def write_depth_png(path: str | os.PathLike, depth: np.ndarray) -> None:
    """Write ``(H, W)`` metres as a KITTI depth PNG: ``round(depth * 256)`` as uint16.

    Non-finite or non-positive depth becomes 0 (no measurement); depth above 255.996 m is clipped.
    """
    depth = np.asarray(depth, dtype=np.float64)
    if depth.ndim != 2:
        raise ValueError(f"depth must be (H, W), got {depth.shape}")
    valid = np.isfinite(depth) & (depth > 0)
    value = np.zeros(depth.shape, dtype=np.uint16)
    value[valid] = np.clip(np.round(depth[valid] * 256.0), 1, 65535).astype(np.uint16)
    write_png(path, value)


# ----------------------------------------------------------------------------------------------------
# OXTS (GPS/IMU) and camera poses
# ----------------------------------------------------------------------------------------------------
def latlon_to_mercator(lat, lon, scale: float):
    """Devkit Mercator: ``x = s*R*lon*pi/180``, ``y = s*R*ln(tan(pi*(90+lat)/360))``, R = 6378137 m."""
    lat = np.asarray(lat, dtype=np.float64)
    lon = np.asarray(lon, dtype=np.float64)
    x = scale * EARTH_RADIUS * np.deg2rad(lon)
    y = scale * EARTH_RADIUS * np.log(np.tan(np.pi * (90.0 + lat) / 360.0))
    return x, y


def mercator_to_latlon(x, y, scale: float):
    """Exact inverse of :func:`latlon_to_mercator` -> ``(lat, lon)`` in degrees."""
    lon = np.rad2deg(np.asarray(x, dtype=np.float64) / (scale * EARTH_RADIUS))
    lat = 360.0 / np.pi * np.arctan(np.exp(np.asarray(y, dtype=np.float64) / (scale * EARTH_RADIUS))) - 90.0
    return lat, lon


def _check_T(name: str, T) -> np.ndarray:
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise ValueError(f"{name} must be (4,4), got {T.shape}")
    return T


def read_oxts_file(path: str | os.PathLike) -> np.ndarray:
    """Read one ``oxts/data/*.txt`` file -> ``(30,) float64`` in :data:`OXTS_FIELDS` order."""
    path = Path(path)
    tokens = read_text(path).split()
    if len(tokens) != 30:
        raise DataFormatError(path, f"has {len(tokens)} numbers, expected 30 OXTS values")
    try:
        values = np.array([float(t) for t in tokens])
    except ValueError:
        bad = next(t for t in tokens if not _is_float(t))
        raise DataFormatError(path, f"value {bad!r} is not a number") from None
    if not np.all(np.isfinite(values[:6])):
        raise DataFormatError(path, "lat/lon/alt/roll/pitch/yaw contain NaN or inf")
    return values


def _is_float(tok: str) -> bool:
    try:
        float(tok)
        return True
    except ValueError:
        return False


def read_oxts(oxts_dir: str | os.PathLike, frames: Sequence[str] | None = None) -> np.ndarray:
    """Read ``<oxts_dir>/data/<frame>.txt`` for every frame (default: all, sorted) -> ``(N,30)``."""
    data_dir = Path(oxts_dir) / "data"
    if frames is None:
        if not data_dir.is_dir():
            raise DataFormatError(data_dir, "folder not found")
        frames = sorted(p.stem for p in data_dir.glob("*.txt"))
    if len(frames) == 0:
        raise DataFormatError(data_dir, "no OXTS files")
    return np.stack([read_oxts_file(data_dir / f"{f}.txt") for f in frames])


def _oxts_imu_poses(oxts: np.ndarray) -> np.ndarray:
    """Devkit ``convertOxtsToPose``: IMU-to-world poses ``(N,4,4)`` relative to the first frame."""
    scale = math.cos(math.radians(oxts[0, 0]))
    x, y = latlon_to_mercator(oxts[:, 0], oxts[:, 1], scale)
    poses = np.zeros((len(oxts), 4, 4))
    for i, row in enumerate(oxts):
        R = rpy_to_matrix(roll=row[3], pitch=row[4], yaw=row[5])
        poses[i] = rt_to_matrix(R, (x[i], y[i], row[2]))
    return np.linalg.inv(poses[0]) @ poses


def oxts_to_poses(oxts: np.ndarray, T_imu_to_cam2: np.ndarray) -> np.ndarray:
    """Turn OXTS records into camera-2 poses as the KITTI raw devkit does.

    Args:
        oxts: ``(N,30)`` records (:data:`OXTS_FIELDS`).
        T_imu_to_cam2: ``(4,4)``, see :func:`transform_imu_to_cam2`.

    Returns:
        ``(N,4,4) T_w_cam2`` camera-to-world, world = camera 2 at the first frame (so ``[0]`` = I).

    Each IMU pose is ``[Rz(yaw) Ry(pitch) Rx(roll) | (x, y, alt)]`` with (x, y) the Mercator position
    (scale = cos(lat of the first frame)); ``T_w_cam2 = T_w_imu @ inv(T_imu_to_cam2)`` re-expressed
    relative to frame 0, i.e. ``T_imu_to_cam2 @ inv(T_imu_0) @ T_imu_i @ inv(T_imu_to_cam2)``.
    """
    oxts = np.asarray(oxts, dtype=np.float64)
    if oxts.ndim != 2 or oxts.shape[1] != 30 or len(oxts) == 0:
        raise ValueError(f"oxts must be (N,30) with N >= 1, got {oxts.shape}")
    A = _check_T("T_imu_to_cam2", T_imu_to_cam2)
    return A @ _oxts_imu_poses(oxts) @ np.linalg.inv(A)


def poses_to_oxts(T_w_cam2: np.ndarray, T_imu_to_cam2: np.ndarray, lat0: float, lon0: float, alt0: float,
                  *, times: Sequence[float] | None = None, yaw0: float = 0.0) -> np.ndarray:
    """Exact inverse of :func:`oxts_to_poses`, for writing synthetic drives.

    Args:
        T_w_cam2: ``(N,4,4)`` camera-2-to-world poses in any world frame.
        T_imu_to_cam2: ``(4,4)`` the calibration chain the files will hold.
        lat0, lon0, alt0: GPS position (degrees, degrees, metres) of the IMU at the first frame.
        times: ``(N,)`` seconds, used for the velocity/acceleration/angular-rate fields (default 10 Hz).
        yaw0: heading of the IMU at the first frame (radians, 0 = x forward points east); the first
            frame's IMU is level (roll = pitch = 0 there), later roll/pitch follow the camera motion.

    Returns:
        ``(N,30)`` OXTS records with ``oxts_to_poses(result, T_imu_to_cam2)`` equal to
        ``inv(T_w_cam2[0]) @ T_w_cam2`` (to ~1e-9 m once written with :func:`write_oxts`).
        Velocities ``vn, ve`` are world north/east; ``vf, vl, vu`` and ``af, al, au``, ``wf, wl, wu`` in the
        level, heading-aligned frame; ``ax, ay, az`` and ``wx, wy, wz`` in the IMU body frame; all from
        finite differences (no gravity in the accelerations). Accuracies and status fields are
        plausible constants (0.05 m, 0.02 m/s, navstat 4, 10 satellites, modes 4/4/6).
    """
    T = np.asarray(T_w_cam2, dtype=np.float64)
    if T.ndim != 3 or T.shape[1:] != (4, 4) or len(T) == 0:
        raise ValueError(f"T_w_cam2 must be (N,4,4) with N >= 1, got {T.shape}")
    A = _check_T("T_imu_to_cam2", T_imu_to_cam2)
    n = len(T)
    t_s = np.arange(n) * 0.1 if times is None else np.asarray(times, dtype=np.float64)
    if t_s.shape != (n,):
        raise ValueError(f"times must be ({n},), got {t_s.shape}")

    cam_rel = np.linalg.inv(T[0]) @ T  # camera poses relative to the first frame
    imu_rel = np.linalg.inv(A) @ cam_rel @ A  # IMU poses relative to the first IMU pose
    scale = math.cos(math.radians(lat0))
    x0, y0 = latlon_to_mercator(lat0, lon0, scale)
    M0 = rt_to_matrix(rz(yaw0), (float(x0), float(y0), alt0))
    M = M0 @ imu_rel  # absolute IMU poses in the Mercator/altitude frame (x east, y north, z up)

    R = M[:, :3, :3]
    pos = M[:, :3, 3]
    lat, lon = mercator_to_latlon(pos[:, 0], pos[:, 1], scale)
    # R = Rz(yaw) Ry(pitch) Rx(roll): R[2,0] = -sin(pitch), R[2,1]/R[2,2] = tan(roll), R[1,0]/R[0,0] = tan(yaw)
    pitch = -np.arcsin(np.clip(R[:, 2, 0], -1.0, 1.0))
    roll = np.arctan2(R[:, 2, 1], R[:, 2, 2])
    yaw = np.arctan2(R[:, 1, 0], R[:, 0, 0])

    def grad(v):  # finite differences along time (one-sided at the ends), works for N == 1
        return np.gradient(v, t_s, axis=0) if n > 1 else np.zeros_like(v)

    vel = grad(pos)  # world (east, north, up) m/s
    acc = grad(vel)
    omega_body = np.zeros((n, 3))
    for i in range(n):
        j, k = (i, i + 1) if i + 1 < n else (i - 1, i)
        if n > 1:
            omega_body[i] = log_so3(R[j].T @ R[k]) / (t_s[k] - t_s[j])
    out = np.zeros((n, 30))
    out[:, 0], out[:, 1], out[:, 2] = lat, lon, pos[:, 2]
    out[:, 3], out[:, 4], out[:, 5] = roll, pitch, yaw
    out[:, 6], out[:, 7] = vel[:, 1], vel[:, 0]
    for i in range(n):
        Rh = rz(yaw[i])  # level frame aligned with the heading
        out[i, 8:11] = Rh.T @ vel[i]
        out[i, 11:14] = R[i].T @ acc[i]
        out[i, 14:17] = Rh.T @ acc[i]
        out[i, 17:20] = omega_body[i]
        out[i, 20:23] = Rh.T @ R[i] @ omega_body[i]
    out[:, 23:30] = (0.05, 0.02, 4, 10, 4, 4, 6)
    return out


def write_oxts(oxts_dir: str | os.PathLike, oxts: np.ndarray, timestamps: Sequence, *,
               frames: Sequence[str] | None = None, date: str = "2011-09-26") -> None:
    """Write ``<oxts_dir>/data/<10 digits>.txt`` (one 30-value line each) and ``<oxts_dir>/timestamps.txt``.

    ``timestamps``: see :func:`write_timestamps` (floats = seconds after midnight of ``date``).
    Floats are written with ``repr`` precision so positions read back exactly.
    """
    oxts = np.asarray(oxts, dtype=np.float64)
    if oxts.ndim != 2 or oxts.shape[1] != 30:
        raise ValueError(f"oxts must be (N,30), got {oxts.shape}")
    if len(timestamps) != len(oxts):
        raise ValueError(f"timestamps has {len(timestamps)} entries, oxts has {len(oxts)} rows")
    frames = [f"{i:010d}" for i in range(len(oxts))] if frames is None else list(frames)
    oxts_dir = Path(oxts_dir)
    for frame, row in zip(frames, oxts):
        floats = " ".join(repr(float(v)) for v in row[:-_OXTS_INT_FIELDS])
        ints = " ".join(str(int(round(v))) for v in row[-_OXTS_INT_FIELDS:])
        with atomic_write(oxts_dir / "data" / f"{frame}.txt", "w") as f:
            f.write(f"{floats} {ints}\n")
    write_timestamps(oxts_dir / "timestamps.txt", timestamps, date=date)


def write_timestamps(path: str | os.PathLike, times: Sequence, *, date: str = "2011-09-26") -> None:
    """Write a KITTI raw ``timestamps.txt``: one ``YYYY-MM-DD HH:MM:SS.nnnnnnnnn`` line per frame.

    ``times``: strings (written as given) or floats = seconds after midnight of ``date``.
    """
    lines = []
    for t in times:
        if isinstance(t, str):
            lines.append(t.strip())
            continue
        ns = int(round(float(t) * 1e9))
        sec, frac = divmod(ns, 10**9)
        stamp = _dt.datetime.fromisoformat(date) + _dt.timedelta(seconds=sec)
        lines.append(f"{stamp:%Y-%m-%d %H:%M:%S}.{frac:09d}")
    with atomic_write(path, "w") as f:
        f.write("\n".join(lines) + "\n")


_STAMP_RE = re.compile(r"^(\d{4}-\d{2}-\d{2}) (\d{2}):(\d{2}):(\d{2})(?:\.(\d{1,9}))?$")


def read_timestamps(path: str | os.PathLike) -> np.ndarray:
    """Read a KITTI raw ``timestamps.txt`` -> ``(N,) float64`` seconds after midnight of the first date."""
    path = Path(path)
    out = []
    day0 = None
    for line_no, line in enumerate(read_text(path).splitlines(), start=1):
        if not line.strip():
            continue
        m = _STAMP_RE.match(line.strip())
        if not m:
            raise DataFormatError(path, f"line {line_no} is not 'YYYY-MM-DD HH:MM:SS.nnnnnnnnn': {line.strip()[:40]!r}")
        day = _dt.date.fromisoformat(m.group(1))
        day0 = day0 or day
        frac = (m.group(5) or "0").ljust(9, "0")
        out.append((day - day0).days * 86400 + int(m.group(2)) * 3600 + int(m.group(3)) * 60
                   + int(m.group(4)) + int(frac) * 1e-9)
    if not out:
        raise DataFormatError(path, "no timestamps")
    return np.array(out)


# ----------------------------------------------------------------------------------------------------
# calibration writers (for the synthetic renderer and test fixtures)
# ----------------------------------------------------------------------------------------------------
def write_calib_cam_to_cam(path: str | os.PathLike, K: np.ndarray, image_size: tuple[int, int],
                           baseline_02: float = 0.06, *, R_rect_00: np.ndarray | None = None,
                           baseline_01: float = -0.54) -> None:
    """Write a ``calib_cam_to_cam.txt`` for four ideal rectified cameras sharing ``K``.

    Args:
        K: ``(3,3)`` intrinsics of every camera (rectified and unrectified alike, no distortion).
        image_size: ``(W, H)`` -> ``S_xx`` and ``S_rect_xx``.
        baseline_02: x-offset (metres) of camera 2 in camera-0 coordinates, KITTI sign: points seen by
            camera 0 at x are at ``x + baseline_02`` in camera 2 (camera 2 sits 6 cm left of camera 0),
            so ``P_rect_02 = K [I | (baseline_02, 0, 0)]``. Camera 1 uses ``baseline_01``, camera 3 the sum.
        R_rect_00: ``(3,3)`` rectifying rotation of camera 0 (default identity).
    """
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3):
        raise ValueError(f"K must be (3,3), got {K.shape}")
    W, H = (int(v) for v in image_size)
    R_rect = np.eye(3) if R_rect_00 is None else np.asarray(R_rect_00, dtype=np.float64)
    if R_rect.shape != (3, 3):
        raise ValueError(f"R_rect_00 must be (3,3), got {R_rect.shape}")
    offsets = {"00": 0.0, "01": baseline_01, "02": baseline_02, "03": baseline_02 + baseline_01}
    lines = ["calib_time: 01-Jan-2000 00:00:00", f"corner_dist: {format_numbers([0.0995])}"]
    for cam, tx in offsets.items():
        P = K @ np.hstack([np.eye(3), [[tx], [0.0], [0.0]]])
        lines += [
            f"S_{cam}: {format_numbers([W, H])}", f"K_{cam}: {format_numbers(K)}", f"D_{cam}: {format_numbers(np.zeros(5))}",
            f"R_{cam}: {format_numbers(np.eye(3))}", f"T_{cam}: {format_numbers([tx, 0.0, 0.0])}", f"S_rect_{cam}: {format_numbers([W, H])}",
            f"R_rect_{cam}: {format_numbers(R_rect if cam == '00' else np.eye(3))}", f"P_rect_{cam}: {format_numbers(P)}",
        ]
    with atomic_write(path, "w") as f:
        f.write("\n".join(lines) + "\n")


def _write_rt(path, T, extra: list[str]) -> None:
    T = _check_T("T", T)
    lines = ["calib_time: 01-Jan-2000 00:00:00", f"R: {format_numbers(T[:3, :3])}", f"T: {format_numbers(T[:3, 3])}"] + extra
    with atomic_write(path, "w") as f:
        f.write("\n".join(lines) + "\n")


def write_calib_velo_to_cam(path: str | os.PathLike, T: np.ndarray) -> None:
    """Write ``calib_velo_to_cam.txt`` from ``(4,4) T_velo_to_cam0`` (``R``, ``T``, ``delta_f``, ``delta_c``)."""
    _write_rt(path, T, [f"delta_f: {format_numbers([0.0, 0.0])}", f"delta_c: {format_numbers([0.0, 0.0])}"])


def write_calib_imu_to_velo(path: str | os.PathLike, T: np.ndarray) -> None:
    """Write ``calib_imu_to_velo.txt`` from ``(4,4) T_imu_to_velo``."""
    _write_rt(path, T, [])


def write_velodyne(path: str | os.PathLike, points: np.ndarray) -> None:
    """Write ``(N,4)`` points (x, y, z, reflectance) as a float32 ``.bin`` scan."""
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] != 4:
        raise ValueError(f"points must be (N,4), got {pts.shape}")
    with atomic_write(path, "wb") as f:
        f.write(np.ascontiguousarray(pts, dtype=np.float32).tobytes())


# ----------------------------------------------------------------------------------------------------
# one drive
# ----------------------------------------------------------------------------------------------------
def drive_folder_name(date: str, drive: int | str) -> str:
    """``("2011_09_26", 1)`` or ``"0001"`` or ``"2011_09_26_drive_0001_sync"`` -> ``2011_09_26_drive_0001_sync``."""
    drive = str(drive)
    if drive.endswith("_sync"):
        return drive
    return f"{date}_drive_{int(drive):04d}_sync"


class RawDrive(FrameSequence):
    """One KITTI raw drive ``<root>/<date>/<date>_drive_<NNNN>_sync`` (camera 2 only).

    Attributes:
        frames: sorted frame ids (10-digit strings) of ``image_02/data/*.png``.
        image_size: ``(H, W)`` of the first frame (numpy order; ``S_rect_02`` in the file is (W, H)).
        name: ``<date>/<date>_drive_<NNNN>_sync`` (the first token of an Eigen split line).

    ``image_path``, ``image_size``, ``calib()`` (the date's parsed ``calib_cam_to_cam.txt``, cached) and
    ``K()`` (the left 3x3 of ``P_rect_02``) come from :class:`~.sequence.FrameSequence`.
    """

    projection_key = "P_rect_02"

    def __init__(self, root: str | os.PathLike, date: str, drive: int | str):
        self.root = Path(root)
        if not self.root.is_dir():
            raise DataFormatError(self.root, "KITTI raw root folder not found")
        self.date = date
        self.folder = drive_folder_name(date, drive)
        self.calib_dir = self.root / date
        self.path = self.calib_dir / self.folder
        self.name = f"{date}/{self.folder}"
        self._find_frames(self.path / "image_02" / "data")

    def _read_calib(self) -> dict:
        return read_calib_cam_to_cam(self.calib_dir / "calib_cam_to_cam.txt")

    def T_imu_to_cam2(self) -> np.ndarray:
        return transform_imu_to_cam2(self.calib_dir)

    def oxts(self) -> np.ndarray:
        """``(N,30)`` OXTS records of all frames."""
        return read_oxts(self.path / "oxts", self.frames)

    def poses(self) -> np.ndarray:
        """``(N,4,4)`` camera-2-to-world poses from OXTS (world = camera 2 at the first frame)."""
        return oxts_to_poses(self.oxts(), self.T_imu_to_cam2())

    def speeds(self) -> np.ndarray:
        """``(N,)`` speed in m/s per frame, ``|(vf, vl, vu)|`` of the OXTS records."""
        return np.linalg.norm(self.oxts()[:, 8:11], axis=1)

    def timestamps(self) -> np.ndarray:
        """``(N,)`` seconds of ``image_02/timestamps.txt``."""
        return read_timestamps(self.path / "image_02" / "timestamps.txt")

    def depth_path(self, i: int | str) -> Path:
        return self.path / "proj_depth" / "groundtruth" / "image_02" / f"{self.frame_id(i)}.png"

    def velodyne_path(self, i: int | str) -> Path:
        return self.path / "velodyne_points" / "data" / f"{self.frame_id(i)}.bin"

    def has_depth(self, i: int | str) -> bool:
        return self.depth_path(i).is_file() or self.velodyne_path(i).is_file()

    def depth(self, i: int | str) -> np.ndarray:
        """``(H, W) float32`` ground-truth depth of frame ``i``: the annotated PNG if present, else the
        projected velodyne scan (:func:`velodyne_to_depth`)."""
        png = self.depth_path(i)
        if png.is_file():
            return read_depth_png(png)
        velo = self.velodyne_path(i)
        if not velo.is_file():
            raise DataFormatError(velo, "no ground-truth depth: neither this scan nor the annotated PNG exists")
        return velodyne_to_depth(read_velodyne(velo), self.calib_dir, self.image_size, cam_to_cam=self.calib())
