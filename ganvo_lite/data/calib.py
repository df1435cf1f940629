"""Text parsing shared by the KITTI raw (:mod:`.kitti`) and KITTI odometry (:mod:`.odometry`) readers.

Both datasets store calibration as lines ``key: numbers`` (``calib_cam_to_cam.txt``,
``calib_velo_to_cam.txt``, ``calib_imu_to_velo.txt``, odometry ``calib.txt``); this module reads such
files, checks the number of values per key, and formats numbers for the writers, so that every
calibration file is parsed by one piece of code and every error names the file and the line.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import DataFormatError

__all__ = ["NUM_FMT", "read_text", "parse_numbers", "parse_calib", "read_calib_file", "require_key", "format_numbers"]

#: Enough digits that written calibrations and poses read back to ~1e-12 relative.
NUM_FMT = "%.12e"


def read_text(path: str | os.PathLike) -> str:
    """The whole text of ``path``; :class:`DataFormatError` naming it when it is missing or unreadable."""
    path = Path(path)
    if not path.is_file():
        raise DataFormatError(path, "file not found")
    try:
        return path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise DataFormatError(path, f"cannot be read as text ({exc})") from None


def parse_numbers(path: str | os.PathLike, line_no: int, tokens: list[str]) -> np.ndarray:
    """``(len(tokens),) float64`` of one line of a numeric text file (poses, trajectories), or
    :class:`DataFormatError` naming the file and line when a token is not a number or not finite."""
    try:
        values = np.array([float(t) for t in tokens], dtype=np.float64)
    except ValueError:
        raise DataFormatError(path, f"line {line_no} has a non-numeric value") from None
    if not np.all(np.isfinite(values)):
        raise DataFormatError(path, f"line {line_no} contains NaN or inf")
    return values


def parse_calib(path: str | os.PathLike) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Parse ``key: values`` lines into (numeric entries, textual entries such as ``calib_time``).

    Returns ``({key: 1-D float64 array}, {key: text})``. A value that is entirely non-numeric (a date)
    is textual; a value mixing numbers and other tokens, a line without ``key:`` or a repeated key
    raises :class:`DataFormatError` naming the line.
    """
    path = Path(path)
    numeric: dict[str, np.ndarray] = {}
    textual: dict[str, str] = {}
    for line_no, line in enumerate(read_text(path).splitlines(), start=1):
        if not line.strip():
            continue
        key, sep, value = line.partition(":")
        key = key.strip()
        if not sep or not key or " " in key:
            raise DataFormatError(path, f"line {line_no} is not of the form 'key: numbers': {line.strip()[:60]!r}")
        if key in numeric or key in textual:
            raise DataFormatError(path, f"line {line_no}: key '{key}' appears twice")
        tokens = value.split()
        values = []
        for tok in tokens:
            try:
                values.append(float(tok))
            except ValueError:
                values.append(None)
        if tokens and all(v is None for v in values):
            textual[key] = value.strip()
        elif any(v is None for v in values):
            bad = tokens[values.index(None)]
            raise DataFormatError(path, f"line {line_no} '{key}:': value {bad!r} is not a number")
        else:
            numeric[key] = np.array(values, dtype=np.float64)
    return numeric, textual


def read_calib_file(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a KITTI ``key: numbers`` calibration file into ``{key: 1-D float64 array}``.

    Keys whose value is not numeric at all (``calib_time: 09-Jan-2012 13:57:47``) are skipped;
    a value mixing numbers and text raises :class:`DataFormatError` naming the file and line.
    """
    return parse_calib(path)[0]


def require_key(path, numeric: dict, textual: dict, key: str, count: int, shape=None) -> np.ndarray:
    """``numeric[key]`` with exactly ``count`` finite numbers (reshaped to ``shape``), else
    :class:`DataFormatError` naming ``path`` and the key. ``numeric, textual``: from :func:`parse_calib`."""
    path = Path(path)
    if key not in numeric:
        if key in textual:
            raise DataFormatError(path, f"key '{key}' is not numeric: {textual[key][:40]!r}")
        raise DataFormatError(path, f"missing key '{key}'")
    values = numeric[key]
    if values.size != count:
        raise DataFormatError(path, f"key '{key}' has {values.size} numbers, expected {count}")
    if not np.all(np.isfinite(values)):
        raise DataFormatError(path, f"key '{key}' contains NaN or inf")
    return values.reshape(shape) if shape is not None else values


def format_numbers(values) -> str:
    """``values`` (any shape) flattened row-major and written with :data:`NUM_FMT`, space-separated."""
    return " ".join(NUM_FMT % v for v in np.asarray(values, dtype=np.float64).ravel())
