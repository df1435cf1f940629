"""Split files (which frames are train / val / test) and a rule-based split builder.

Two line styles are read (and written):

- Eigen style (monodepth / this package): ``2011_09_26/2011_09_26_drive_0002_sync 0000000069 l``
  (drive folder, 10-digit frame id, ``l`` = image_02 or ``r`` = image_03; the side may be omitted).
- SfMLearner style, either an image path ``2011_09_26/2011_09_26_drive_0002_sync/image_02/data/0000000069.png``
  (its ``test_files_eigen.txt``) or a prepared-folder line ``2011_09_26_drive_0002_sync_02 0000000069``
  (its ``train.txt`` / ``val.txt``).

Every reader returns :class:`SplitEntry` records with a normalised drive name ``<date>/<date>_drive_<NNNN>_sync``.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from ..errors import DataFormatError
from ..fileio import atomic_write

__all__ = [
    "SplitEntry", "ODOMETRY_TO_RAW", "normalise_drive", "parse_split_line", "read_split", "write_split",
    "check_split", "list_drives", "entries_for_drives", "build_split", "drives_of",
]

#: KITTI odometry sequences 00-10 and the raw drives they were cut from (odometry devkit readme).
#: 09 and 10 are the pose-benchmark test sequences: keep these drives out of training.
ODOMETRY_TO_RAW = {
    "00": "2011_10_03/2011_10_03_drive_0027_sync", "01": "2011_10_03/2011_10_03_drive_0042_sync",
    "02": "2011_10_03/2011_10_03_drive_0034_sync", "03": "2011_09_26/2011_09_26_drive_0067_sync",
    "04": "2011_09_30/2011_09_30_drive_0016_sync", "05": "2011_09_30/2011_09_30_drive_0018_sync",
    "06": "2011_09_30/2011_09_30_drive_0020_sync", "07": "2011_09_30/2011_09_30_drive_0027_sync",
    "08": "2011_09_30/2011_09_30_drive_0028_sync", "09": "2011_09_30/2011_09_30_drive_0033_sync",
    "10": "2011_09_30/2011_09_30_drive_0034_sync",
}

_DRIVE_RE = re.compile(r"^(?:(\d{4}_\d{2}_\d{2})/)?((\d{4}_\d{2}_\d{2})_drive_(\d{4})_sync)(?:_(0[23]))?$")
_PATH_RE = re.compile(r"^(?:(\d{4}_\d{2}_\d{2})/)?((\d{4}_\d{2}_\d{2})_drive_\d{4}_sync)/image_(0[23])/data/(\d+)\.png$")
_SIDE_OF_CAMERA = {"02": "l", "03": "r"}
_CAMERA_OF_SIDE = {"l": "image_02", "r": "image_03"}


@dataclass(frozen=True, order=True)
class SplitEntry:
    """One frame of a split: ``drive`` = ``<date>/<date>_drive_<NNNN>_sync``, 10-digit ``frame``, ``side`` l/r."""

    drive: str
    frame: str
    side: str = "l"

    @property
    def date(self) -> str:
        return self.drive.split("/")[0]

    @property
    def folder(self) -> str:
        return self.drive.split("/")[1]

    def image_path(self, root: str | os.PathLike) -> Path:
        """``<root>/<date>/<drive>/image_0X/data/<frame>.png``."""
        return Path(root) / self.drive / _CAMERA_OF_SIDE[self.side] / "data" / f"{self.frame}.png"

    def line(self, style: str = "eigen") -> str:
        if style == "eigen":
            return f"{self.drive} {self.frame} {self.side}"
        if style == "sfmlearner":
            return f"{self.drive}/{_CAMERA_OF_SIDE[self.side]}/data/{self.frame}.png"
        raise ValueError(f"style must be 'eigen' or 'sfmlearner', got {style!r}")


def normalise_drive(name: str) -> str:
    """``2011_09_26_drive_0002_sync``, ``2011_09_26/2011_09_26_drive_0002_sync`` or the SfMLearner folder
    ``2011_09_26_drive_0002_sync_02`` -> ``2011_09_26/2011_09_26_drive_0002_sync``. ValueError otherwise."""
    m = _DRIVE_RE.match(str(name).strip().strip("/"))
    if not m or (m.group(1) and m.group(1) != m.group(3)):
        raise ValueError(f"not a KITTI raw drive name: {name!r}")
    return f"{m.group(3)}/{m.group(2)}"


def parse_split_line(line: str) -> SplitEntry:
    """Parse one split line of either style (see the module docstring); ValueError if it is neither."""
    tokens = line.split()
    if len(tokens) == 1:
        m = _PATH_RE.match(tokens[0])
        if not m or (m.group(1) and m.group(1) != m.group(3)):
            raise ValueError("expected '<date>/<drive>/image_0X/data/<frame>.png'")
        return SplitEntry(f"{m.group(3)}/{m.group(2)}", f"{int(m.group(5)):010d}", _SIDE_OF_CAMERA[m.group(4)])
    if len(tokens) in (2, 3):
        m = _DRIVE_RE.match(tokens[0].strip("/"))
        if not m:
            raise ValueError(f"{tokens[0]!r} is not a KITTI raw drive")
        if not tokens[1].isdigit():
            raise ValueError(f"frame {tokens[1]!r} is not a number")
        side = tokens[2] if len(tokens) == 3 else _SIDE_OF_CAMERA.get(m.group(5), "l")
        if side not in ("l", "r"):
            raise ValueError(f"side {side!r} is not 'l' or 'r'")
        return SplitEntry(normalise_drive(tokens[0]), f"{int(tokens[1]):010d}", side)
    raise ValueError(f"has {len(tokens)} fields, expected 'drive frame [l|r]' or one image path")


def read_split(path: str | os.PathLike, root: str | os.PathLike | None = None) -> list[SplitEntry]:
    """Read a split file (either style, blank lines ignored) -> entries in file order.

    With ``root`` (the KITTI raw root), every entry's image must exist; a line naming a missing frame
    raises :class:`DataFormatError` naming the split file, the line and the missing image.
    """
    path = Path(path)
    if not path.is_file():
        raise DataFormatError(path, "split file not found")
    if root is not None and not Path(root).is_dir():
        raise DataFormatError(root, "KITTI raw root folder not found")
    entries = []
    for line_no, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        try:
            entry = parse_split_line(line)
        except ValueError as exc:
            raise DataFormatError(path, f"line {line_no} {line.strip()[:80]!r}: {exc}") from None
        if root is not None and not entry.image_path(root).is_file():
            raise DataFormatError(path, f"line {line_no} {line.strip()[:80]!r}: frame not found, "
                                        f"no file {entry.image_path(root)}")
        entries.append(entry)
    if not entries:
        raise DataFormatError(path, "no entries")
    return entries


def check_split(entries: Sequence[SplitEntry], root: str | os.PathLike, split_path: str | os.PathLike = "<split>") -> None:
    """Raise :class:`DataFormatError` (naming ``split_path`` and the line) for the first entry whose image is missing."""
    root = Path(root)
    if not root.is_dir():
        raise DataFormatError(root, "KITTI raw root folder not found")
    for i, e in enumerate(entries, start=1):
        img = e.image_path(root)
        if not img.is_file():
            raise DataFormatError(split_path, f"entry {i} ({e.line()}): frame not found, no file {img}")


def write_split(path: str | os.PathLike, entries: Iterable[SplitEntry], style: str = "eigen") -> None:
    """Write entries one per line in ``style`` ``"eigen"`` or ``"sfmlearner"`` (image paths)."""
    lines = [e.line(style) for e in entries]
    with atomic_write(path, "w") as f:
        f.write("\n".join(lines) + ("\n" if lines else ""))


def list_drives(root: str | os.PathLike) -> list[str]:
    """All drives ``<date>/<date>_drive_<NNNN>_sync`` under a KITTI raw root that have ``image_02/data``."""
    root = Path(root)
    if not root.is_dir():
        raise DataFormatError(root, "KITTI raw root folder not found")
    return sorted(f"{p.parent.name}/{p.name}" for p in root.glob("*/*_drive_*_sync") if (p / "image_02" / "data").is_dir())


def entries_for_drives(root: str | os.PathLike, drives: Iterable[str], side: str = "l") -> list[SplitEntry]:
    """Every frame of the given drives (sorted) as split entries."""
    out = []
    for d in drives:
        d = normalise_drive(d)
        data = Path(root) / d / _CAMERA_OF_SIDE[side] / "data"
        if not data.is_dir():
            raise DataFormatError(data, "image folder not found")
        out += [SplitEntry(d, p.stem, side) for p in sorted(data.glob("*.png"))]
    return out


def drives_of(entries: Iterable[SplitEntry]) -> list[str]:
    """Distinct drives of some entries, in first-seen order."""
    return list(dict.fromkeys(e.drive for e in entries))


def build_split(drives: Iterable[str], test_drives: Iterable[str], val_fraction: float = 0.1,
                seed: int = 0) -> dict[str, list[str]]:
    """Split drives into ``{"train", "val", "test"}`` lists of normalised drive names.

    Rules: every drive in ``test_drives`` goes to test (and never to train/val, even if listed twice or
    spelled differently); of the remaining drives, ``round(val_fraction * n)`` (at least one when
    ``val_fraction > 0`` and two or more remain) chosen by a seeded shuffle go to val, the rest to train.
    Whole drives are split, so neighbouring frames never straddle train and test. Lists are sorted.
    """
    if not 0.0 <= val_fraction < 1.0:
        raise ValueError(f"val_fraction must be in [0, 1), got {val_fraction}")
    all_drives = sorted({normalise_drive(d) for d in drives})
    test = sorted({normalise_drive(d) for d in test_drives})
    rest = [d for d in all_drives if d not in set(test)]
    n_val = int(round(val_fraction * len(rest)))
    if val_fraction > 0 and n_val == 0 and len(rest) >= 2:
        n_val = 1
    order = np.random.default_rng(seed).permutation(len(rest))
    val = sorted(rest[i] for i in order[:n_val])
    train = sorted(rest[i] for i in order[n_val:])
    return {"train": train, "val": val, "test": test}
