"""Readers for the Cityscapes video frames and camera files.

Layout under a Cityscapes root:

- ``leftImg8bit_sequence/<split>/<city>/<city>_<seq>_<frame>_leftImg8bit.png`` (2048x1024, 30-frame snippets
  of consecutive frame numbers),
- ``camera/<split>/<city>/<city>_<seq>_<frame>_camera.json`` with ``"intrinsic": {"fx", "fy", "u0", "v0"}``
  (released for one frame per snippet; all frames of a snippet share the camera).

The bottom :data:`HOOD_FRACTION` of each image shows the ego car's hood; :func:`crop_hood` removes those
rows. Cropping keeps the top-left pixel as origin, so fx, fy, u0 (cx), v0 (cy) are unchanged.
"""
from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DataFormatError

__all__ = [
    "HOOD_FRACTION", "CityscapesFrame", "parse_frame_name", "list_frames", "list_sequences",
    "camera_json_path", "find_camera_json", "read_camera_json", "hood_rows_kept", "crop_hood",
]

#: Share of the image height, at the bottom, covered by the ego car's hood (cropped away).
HOOD_FRACTION = 0.25

_NAME_RE = re.compile(r"^([a-z_]+)_(\d+)_(\d+)_leftImg8bit\.png$")


@dataclass(frozen=True, order=True)
class CityscapesFrame:
    """One sequence frame: ``city``, ``seq`` and ``frame`` as the 6-digit strings of its file name."""

    city: str
    seq: str
    frame: str
    path: Path

    @property
    def name(self) -> str:
        return f"{self.city}_{self.seq}_{self.frame}"


def parse_frame_name(name: str) -> tuple[str, str, str]:
    """``"aachen_000000_000019_leftImg8bit.png"`` -> ``("aachen", "000000", "000019")``; ValueError otherwise."""
    m = _NAME_RE.match(Path(name).name)
    if not m:
        raise ValueError(f"not a Cityscapes frame name '<city>_<seq>_<frame>_leftImg8bit.png': {name!r}")
    return m.group(1), m.group(2), m.group(3)


def list_frames(root: str | os.PathLike, split: str, city: str | None = None) -> list[CityscapesFrame]:
    """Every ``leftImg8bit_sequence`` frame of ``split`` (optionally one city), sorted by city, seq, frame."""
    root = Path(root)
    if not root.is_dir():
        raise DataFormatError(root, "Cityscapes root folder not found")
    base = root / "leftImg8bit_sequence" / split
    if not base.is_dir():
        raise DataFormatError(base, "folder not found")
    cities = [base / city] if city else sorted(p for p in base.iterdir() if p.is_dir())
    frames = []
    for cdir in cities:
        if not cdir.is_dir():
            raise DataFormatError(cdir, "city folder not found")
        for p in cdir.glob("*_leftImg8bit.png"):
            try:
                c, s, f = parse_frame_name(p.name)
            except ValueError as exc:
                raise DataFormatError(p, str(exc)) from None
            frames.append(CityscapesFrame(c, s, f, p))
    return sorted(frames)


def list_sequences(root: str | os.PathLike, split: str, city: str | None = None) -> list[list[CityscapesFrame]]:
    """Frames grouped into runs of consecutive frame numbers of one ``(city, seq)`` (the 30-frame snippets)."""
    runs: list[list[CityscapesFrame]] = []
    for fr in list_frames(root, split, city):
        last = runs[-1][-1] if runs else None
        if last and (last.city, last.seq) == (fr.city, fr.seq) and int(fr.frame) == int(last.frame) + 1:
            runs[-1].append(fr)
        else:
            runs.append([fr])
    return runs


def camera_json_path(root: str | os.PathLike, split: str, frame: CityscapesFrame) -> Path:
    """``<root>/camera/<split>/<city>/<city>_<seq>_<frame>_camera.json``."""
    return Path(root) / "camera" / split / frame.city / f"{frame.name}_camera.json"


def find_camera_json(root: str | os.PathLike, split: str, frame: CityscapesFrame) -> Path:
    """The frame's camera file, else one of the same ``(city, seq)``, else one of the same city."""
    exact = camera_json_path(root, split, frame)
    if exact.is_file():
        return exact
    cdir = exact.parent
    for pattern in (f"{frame.city}_{frame.seq}_*_camera.json", f"{frame.city}_*_camera.json"):
        found = sorted(cdir.glob(pattern))
        if found:
            return found[0]
    raise DataFormatError(exact, "camera file not found (nor any for this sequence or city)")


def read_camera_json(path: str | os.PathLike) -> np.ndarray:
    """Read a Cityscapes ``*_camera.json`` -> ``(3,3)`` K = ``[[fx,0,u0],[0,fy,v0],[0,0,1]]``."""
    path = Path(path)
    if not path.is_file():
        raise DataFormatError(path, "file not found")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DataFormatError(path, f"not valid JSON ({exc})") from None
    intr = data.get("intrinsic") if isinstance(data, dict) else None
    if not isinstance(intr, dict):
        raise DataFormatError(path, "missing 'intrinsic' object")
    vals = {}
    for key in ("fx", "fy", "u0", "v0"):
        if key not in intr:
            raise DataFormatError(path, f"missing key 'intrinsic.{key}'")
        v = intr[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            raise DataFormatError(path, f"'intrinsic.{key}' is not a finite number: {v!r}")
        vals[key] = float(v)
    return np.array([[vals["fx"], 0.0, vals["u0"]], [0.0, vals["fy"], vals["v0"]], [0.0, 0.0, 1.0]])


def hood_rows_kept(height: int) -> int:
    """Rows kept after the hood crop: ``round(height * (1 - HOOD_FRACTION))`` (768 of 1024)."""
    return int(round(height * (1.0 - HOOD_FRACTION)))


def crop_hood(img: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Remove the bottom :data:`HOOD_FRACTION` rows of ``img (H,W[,C])``; ``K (3,3)`` is returned unchanged
    (a copy), because cropping at the bottom keeps the top-left origin of the pixel coordinates."""
    keep = hood_rows_kept(img.shape[0])
    return img[:keep], np.array(K, dtype=np.float64, copy=True)
