"""Readers and writers for the KITTI odometry layout.

``<root>/sequences/<NN>/image_2/<6 digits>.png`` (left colour camera; ``image_0`` the left grey camera,
``image_1`` / ``image_3`` the right grey / colour ones), ``<root>/sequences/<NN>/calib.txt``
(``P0:`` .. ``P3:`` rectified projection matrices and ``Tr:`` velodyne-to-camera-0, 12 numbers each),
``<root>/sequences/<NN>/times.txt`` (seconds, one per frame) and ``<root>/poses/<NN>.txt`` (ground truth
for 00-10: one line per frame, 12 numbers = row-major 3x4 ``[R | t]`` of camera 0 in the frame of camera 0
at the first image, i.e. camera-0-to-world with world = first camera 0).
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import DataFormatError
from ..fileio import atomic_write
from .calib import format_numbers, parse_calib, parse_numbers, read_text, require_key
from .sequence import FrameSequence, read_rgb

__all__ = [
    "read_odometry_calib", "write_odometry_calib", "odometry_projections", "read_poses", "write_poses",
    "read_times", "write_times", "OdometrySequence", "CAMERAS", "GREY_CAMERAS",
]

#: KITTI odometry cameras: 0 / 1 left / right grey (``image_0``, ``image_1``), 2 / 3 left / right colour.
CAMERAS = (0, 1, 2, 3)
#: The single-channel cameras; their frames are returned replicated to 3 channels.
GREY_CAMERAS = (0, 1)


def read_odometry_calib(path: str | os.PathLike, *, require_tr: bool = True) -> dict[str, np.ndarray]:
    """Read a sequence's ``calib.txt`` -> ``{"P0".."P3": (3,4), "Tr": (4,4)}``.

    ``require_tr=False`` accepts a file without the ``Tr:`` line (velodyne-to-camera-0, needed only for
    LiDAR; some copies of the grey download lack it) and then leaves ``"Tr"`` out of the result.
    Raises :class:`DataFormatError` naming the file for a missing key, a wrong count or non-numeric values.
    """
    numeric, textual = parse_calib(path)
    out = {f"P{i}": require_key(path, numeric, textual, f"P{i}", 12, (3, 4)) for i in range(4)}
    if require_tr or "Tr" in numeric or "Tr" in textual:
        Tr = np.eye(4)
        Tr[:3] = require_key(path, numeric, textual, "Tr", 12, (3, 4))
        out["Tr"] = Tr
    return out


def odometry_projections(K: np.ndarray, baseline_1: float = -0.54, baseline_2: float = 0.06) -> np.ndarray:
    """``(4,3,4)`` KITTI-like ``P0..P3 = K [I | (b_i, 0, 0)]`` with b = 0, ``baseline_1``, ``baseline_2``, sum.

    Sign as in KITTI: a point at x in camera 0 is at ``x + b_i`` in camera i (camera 2 sits 6 cm left).
    """
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3):
        raise ValueError(f"K must be (3,3), got {K.shape}")
    offsets = (0.0, baseline_1, baseline_2, baseline_1 + baseline_2)
    return np.stack([K @ np.hstack([np.eye(3), [[b], [0.0], [0.0]]]) for b in offsets])


def write_odometry_calib(path: str | os.PathLike, P: np.ndarray, Tr: np.ndarray) -> None:
    """Write ``calib.txt``.

    Args:
        P: ``(4,3,4)`` for P0..P3, or one ``(3,4)`` written for all four (see :func:`odometry_projections`).
        Tr: ``(4,4)`` or ``(3,4)`` velodyne-to-camera-0.
    """
    P = np.asarray(P, dtype=np.float64)
    if P.shape == (3, 4):
        P = np.stack([P] * 4)
    if P.shape != (4, 3, 4):
        raise ValueError(f"P must be (3,4) or (4,3,4), got {P.shape}")
    Tr = np.asarray(Tr, dtype=np.float64)
    if Tr.shape not in ((4, 4), (3, 4)):
        raise ValueError(f"Tr must be (4,4) or (3,4), got {Tr.shape}")
    lines = [f"P{i}: " + format_numbers(P[i]) for i in range(4)]
    lines.append("Tr: " + format_numbers(Tr[:3]))
    with atomic_write(path, "w") as f:
        f.write("\n".join(lines) + "\n")


def read_poses(path: str | os.PathLike) -> np.ndarray:
    """Read a ``poses/<NN>.txt`` -> ``(N,4,4)`` camera-to-world poses.

    Each non-empty line must hold 12 finite numbers (3x4 row-major); otherwise
    :class:`DataFormatError` names the file and the line.
    """
    path = Path(path)
    poses = []
    for line_no, line in enumerate(read_text(path).splitlines(), start=1):
        tokens = line.split()
        if not tokens:
            continue
        if len(tokens) != 12:
            raise DataFormatError(path, f"line {line_no} has {len(tokens)} columns, expected 12 (3x4 [R|t])")
        T = np.eye(4)
        T[:3] = parse_numbers(path, line_no, tokens).reshape(3, 4)
        poses.append(T)
    if not poses:
        raise DataFormatError(path, "no poses (empty file)")
    return np.stack(poses)


def write_poses(path: str | os.PathLike, poses: np.ndarray) -> None:
    """Write ``(N,4,4)`` or ``(N,3,4)`` poses as KITTI pose lines (12 numbers, row-major 3x4)."""
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] not in ((4, 4), (3, 4)):
        raise ValueError(f"poses must be (N,4,4) or (N,3,4), got {poses.shape}")
    with atomic_write(path, "w") as f:
        for T in poses:
            f.write(format_numbers(T[:3]) + "\n")


def read_times(path: str | os.PathLike) -> np.ndarray:
    """Read ``times.txt`` -> ``(N,) float64`` seconds."""
    path = Path(path)
    out = []
    for line_no, line in enumerate(read_text(path).splitlines(), start=1):
        if not line.strip():
            continue
        try:
            out.append(float(line))
        except ValueError:
            raise DataFormatError(path, f"line {line_no} is not a number: {line.strip()[:40]!r}") from None
    if not out:
        raise DataFormatError(path, "no times (empty file)")
    return np.array(out)


def write_times(path: str | os.PathLike, times: Sequence[float]) -> None:
    """Write ``times.txt``: one time in seconds per line (KITTI style ``%e``, 10 significant digits)."""
    with atomic_write(path, "w") as f:
        f.write("".join("%.9e\n" % float(t) for t in times))


class OdometrySequence(FrameSequence):
    """One KITTI odometry sequence, the images of one camera (default camera 2, the left colour one).

    Args:
        root: the odometry root (holding ``sequences/`` and ``poses/``).
        seq: sequence id (``9``, ``"09"``).
        camera: 0 or 1 (grey, ``image_0`` / ``image_1``: the cameras of the official grey download) or
            2 or 3 (colour, ``image_2`` / ``image_3``). :meth:`K` is the left 3x3 of ``P<camera>``;
            :meth:`image` returns grey frames replicated to 3 channels.

    Attributes:
        frames: sorted frame ids (6-digit strings) of ``image_<camera>/*.png``.
        name: the two-digit sequence id, e.g. ``"09"``.
        image_size: ``(H, W)`` of the first frame.
        grey: True for cameras 0 and 1.
    """

    def __init__(self, root: str | os.PathLike, seq: int | str, camera: int = 2):
        self.root = Path(root)
        if not self.root.is_dir():
            raise DataFormatError(self.root, "KITTI odometry root folder not found")
        if camera not in CAMERAS:
            raise ValueError(f"camera must be one of {CAMERAS}, got {camera!r}")
        self.camera = int(camera)
        self.grey = self.camera in GREY_CAMERAS
        self.projection_key = f"P{self.camera}"
        self.name = f"{int(seq):02d}"
        self.path = self.root / "sequences" / self.name
        self._find_frames(self.path / f"image_{self.camera}")

    def _read_calib(self) -> dict:
        # the images, K and poses need only P0..P3; Tr (LiDAR) is read when the file has it
        return read_odometry_calib(self.path / "calib.txt", require_tr=False)

    def image(self, i: int | str) -> np.ndarray:
        """Frame ``i`` as ``(H, W, 3) uint8`` RGB; a grey camera's single channel is copied into all three.

        Raises :class:`DataFormatError` naming the file when the channel count does not fit the camera.
        """
        return read_rgb(self.image_path(i), grey=self.grey)

    def T_cam0_to_cam(self, camera: int | None = None) -> np.ndarray:
        """``(4,4)`` pure translation ``K^-1 p4`` of ``P<camera> = [K | p4]`` (rectified cameras share
        their rotation); ``camera`` defaults to the sequence's own; the identity for camera 0 on KITTI."""
        camera = self.camera if camera is None else camera
        if camera not in CAMERAS:
            raise ValueError(f"camera must be one of {CAMERAS}, got {camera!r}")
        P = self.calib()[f"P{camera}"]
        T = np.eye(4)
        T[:3, 3] = np.linalg.solve(P[:, :3], P[:, 3])
        return T

    def T_cam0_to_cam2(self) -> np.ndarray:
        """``(4,4)`` :meth:`T_cam0_to_cam` for camera 2 (the colour camera the course trains on)."""
        return self.T_cam0_to_cam(2)

    @property
    def poses_path(self) -> Path:
        return self.root / "poses" / f"{self.name}.txt"

    def has_poses(self) -> bool:
        return self.poses_path.is_file()

    def poses(self, camera: int = 0) -> np.ndarray:
        """Ground-truth ``(N,4,4)`` camera-to-world poses from ``poses/<NN>.txt``.

        ``camera=0`` (default) returns the file as is (camera 0, the KITTI benchmark's frame); another
        camera ``c`` (e.g. 2, the colour camera, or ``self.camera``) re-expresses them for that camera:
        ``B @ T_w_cam0 @ inv(B)`` with ``B = T_cam0_to_cam(c)`` (world = camera c at the first frame).
        """
        poses = read_poses(self.poses_path)
        if len(poses) != len(self.frames):
            raise DataFormatError(self.poses_path, f"has {len(poses)} poses but the sequence has {len(self.frames)} frames")
        if camera == 0:
            return poses
        B = self.T_cam0_to_cam(camera)
        return B @ poses @ np.linalg.inv(B)

    def times(self) -> np.ndarray:
        """``(N,)`` seconds from ``times.txt``."""
        times = read_times(self.path / "times.txt")
        if len(times) != len(self.frames):
            raise DataFormatError(self.path / "times.txt", f"has {len(times)} lines but the sequence has {len(self.frames)} frames")
        return times
