"""What a KITTI raw drive and a KITTI odometry sequence have in common: a folder of numbered PNG frames
of one camera with one calibration file (:class:`~.kitti.RawDrive`, :class:`~.odometry.OdometrySequence`).
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import DataFormatError
from ..fileio import read_png

__all__ = ["FrameSequence", "read_rgb"]


def read_rgb(path: str | os.PathLike, grey: bool = False) -> np.ndarray:
    """Read a frame as ``(H, W, 3) uint8`` RGB.

    ``grey=True`` (KITTI odometry cameras 0 and 1): the PNG must be single-channel, and its channel is
    copied into all three (what a network trained on colour frames reads). DataFormatError naming the
    file when the channel count does not fit.
    """
    img = read_png(path)
    if grey:
        if img.ndim != 2:
            raise DataFormatError(path, f"expected a single-channel (grey) image, found shape {img.shape}")
        return np.repeat(img[:, :, None], 3, axis=2)
    if img.ndim != 3:
        raise DataFormatError(path, f"expected a colour image, found shape {img.shape}")
    return img


class FrameSequence:
    """Shared accessors of a sequence of frames ``<image_dir>/<frame id>.png``.

    A subclass calls :meth:`_find_frames` in its ``__init__`` and defines :meth:`_read_calib` (the
    parsed calibration, a dict) and :attr:`projection_key` (the calibration key of the camera's 3x4
    rectified projection ``P = K [I | t]``).

    Attributes:
        name: how the dataset names the sequence (``<date>/<drive folder>`` or ``"09"``).
        frames: sorted frame ids (file stems) of the PNGs in ``image_dir``.
        image_dir: the folder of the frames.
    """

    name: str
    frames: list[str]
    image_dir: Path
    projection_key: str

    def _find_frames(self, image_dir: Path) -> None:
        """Set :attr:`image_dir` and :attr:`frames`; DataFormatError naming the folder when it has none."""
        if not image_dir.is_dir():
            raise DataFormatError(image_dir, "image folder not found")
        frames = sorted(p.stem for p in image_dir.glob("*.png"))
        if not frames:
            raise DataFormatError(image_dir, "no PNG frames")
        self.image_dir, self.frames = image_dir, frames
        self._calib = None
        self._image_size = None

    def _read_calib(self) -> dict:
        raise NotImplementedError

    def __len__(self) -> int:
        return len(self.frames)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, {len(self)} frames)"

    def frame_id(self, i: int | str) -> str:
        """The frame id of ``i`` (an index into :attr:`frames`, or already a frame id)."""
        return i if isinstance(i, str) else self.frames[i]

    def image_path(self, i: int | str) -> Path:
        """Path of frame ``i`` (index into :attr:`frames` or a frame id)."""
        return self.image_dir / f"{self.frame_id(i)}.png"

    @property
    def image_size(self) -> tuple[int, int]:
        """``(H, W)`` of the first frame (numpy order)."""
        if self._image_size is None:
            self._image_size = tuple(read_png(self.image_path(0)).shape[:2])
        return self._image_size

    def calib(self) -> dict:
        """The parsed calibration file (read once, then cached)."""
        if self._calib is None:
            self._calib = self._read_calib()
        return self._calib

    def K(self) -> np.ndarray:
        """``(3,3)`` intrinsics of the sequence's camera: the left 3x3 of its rectified projection."""
        return self.calib()[self.projection_key][:, :3].copy()
