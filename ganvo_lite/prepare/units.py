"""The machinery every preparer shares: options, the run summary, one source sequence ("unit") turned into
one output folder, the train/val lists and the manifest.

A preparer (:mod:`~ganvo_lite.prepare.kitti_raw`, :mod:`~ganvo_lite.prepare.kitti_odometry`,
:mod:`~ganvo_lite.prepare.cityscapes`) only finds its sequences and
describes each as a :class:`Unit`; :class:`PrepareRun` does the rest::

    run = PrepareRun.start("kitti-odometry", root, out, options, ODOMETRY_LAYOUT)
    records = run.prepare_units(units, progress)     # resize, drop static frames, write (resumable)
    return run.finish(records, train_folders, val_folders)
"""
from __future__ import annotations

import json
import os
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Sequence

import cv2
import numpy as np
from tqdm.auto import tqdm  # a notebook bar in Jupyter (not text lines on stderr), the text bar elsewhere

from ..data.cityscapes import hood_rows_kept
from ..data.dataset import resize_with_intrinsics
from ..data.odometry import write_poses
from ..data.prepared import DONE_NAME, PREPARED_FORMAT, FORMAT_VERSION, MANIFEST_NAME, read_json
from ..errors import DataFormatError
from ..fileio import atomic_write, read_png, write_png

__all__ = ["PrepareOptions", "PrepareSummary", "Unit", "PrepareRun", "write_cam", "write_list", "write_frame",
           "choose_val", "centres", "progress_bar"]


# ----------------------------------------------------------------------------------------------------
# options, results
# ----------------------------------------------------------------------------------------------------
@dataclass
class PrepareOptions:
    """What every prepared folder depends on (a change redoes finished folders on resume)."""

    height: int = 128                 # network input height (paper: 128)
    width: int = 416                  # network input width (paper: 416)
    snippet_length: int = 3           # frames per snippet the lists are made for (paper: 3; 5 for the ATE)
    min_speed: float = 1.0            # m/s; slower frames are static (KITTI records ~0.0-0.1 m/s standing still)
    min_image_change: float = 0.003   # mean |grey change| in 0..1 to the last kept frame, when no speed exists
    remove_static: bool = True        # False keeps every frame (e.g. to inspect a drive)
    crop_hood: bool = True            # Cityscapes: drop the bottom HOOD_FRACTION (the car's bonnet)
    workers: int = 1                  # folders prepared in parallel threads (the output does not depend on it)

    def key(self) -> dict:
        """The fields a finished folder must match to be reused."""
        return {"height": self.height, "width": self.width, "min_speed": self.min_speed,
                "min_image_change": self.min_image_change, "remove_static": self.remove_static,
                "crop_hood": self.crop_hood, "format_version": FORMAT_VERSION}


@dataclass
class PrepareSummary:
    """What a preparation run did (also stored in ``prepared.json``)."""

    dataset: str
    out: Path
    written: list[str] = field(default_factory=list)        # folders (re)made in this run
    skipped: list[str] = field(default_factory=list)        # folders finished by an earlier run
    excluded: dict[str, str] = field(default_factory=dict)  # source sequence -> why it is not prepared
    frames_written: int = 0
    static_removed: int = 0                                 # over written and skipped folders
    train_snippets: int = 0
    val_snippets: int = 0
    dropped_list_entries: int = 0                           # split-file centres static or without neighbours
    gt_written: int = 0                                     # Eigen test ground-truth maps written / reused
    gt_skipped: int = 0
    seconds: float = 0.0

    def to_dict(self) -> dict:
        d = dict(self.__dict__)
        d["out"] = str(self.out)
        return d

    def format(self) -> str:
        lines = [f"prepared {self.dataset} into {self.out} in {self.seconds:.1f} s",
                 f"  folders written: {len(self.written)}, skipped (already done): {len(self.skipped)}",
                 f"  frames written: {self.frames_written}, static frames removed: {self.static_removed}",
                 f"  snippet centres: train {self.train_snippets}, val {self.val_snippets}"
                 + (f" ({self.dropped_list_entries} split entries static or without neighbours, left out)"
                    if self.dropped_list_entries else "")]
        if self.gt_written or self.gt_skipped:
            lines.append(f"  Eigen test ground truth: {self.gt_written} written, {self.gt_skipped} already there")
        for name in self.skipped:
            lines.append(f"  skipped {name}")
        for name, why in sorted(self.excluded.items()):
            lines.append(f"  excluded {name}: {why}")
        return "\n".join(lines)


@dataclass
class Unit:
    """One source sequence to turn into one output folder."""

    folder: str                                   # output folder name
    name: str                                     # sequence name as the readers spell it
    source: Path                                  # the sequence's folder (for messages)
    frames: list[str]                             # frame ids in temporal order
    image_paths: list[Path]
    K: Callable[[], np.ndarray]                   # (3,3) at the original size
    poses: Callable[[], np.ndarray] | None = None     # (N,4,4) camera-2-to-world
    speeds: Callable[[], np.ndarray] | None = None    # (N,) m/s
    crop_hood: bool = False
    static_names: set = field(default_factory=set)    # frame ids listed as static
    name_sep: str = " "                               # item name = name + name_sep + frame (SnippetDataset's)
    # KITTI odometry: which camera's images (0/1 grey, 2/3 colour); part of the resume key, so switching
    # between the grey and the colour layout redoes the folder. Grey frames are replicated to 3 channels.
    camera: int | None = None
    grey: bool = False


# ----------------------------------------------------------------------------------------------------
# small writers of the prepared format (the readers are in ganvo_lite.data.prepared)
# ----------------------------------------------------------------------------------------------------
def write_json(path: Path, obj) -> None:
    with atomic_write(path, "w") as f:
        json.dump(obj, f, indent=1)
        f.write("\n")


def write_cam(path: Path, K: np.ndarray) -> None:
    """``cam.txt``: the 3x3 intrinsics, one row per line."""
    with atomic_write(path, "w") as f:
        f.write("".join(" ".join("%.9g" % v for v in row) + "\n" for row in np.asarray(K, dtype=np.float64)))


def write_list(path: Path, entries: Iterable[tuple[str, str]]) -> None:
    """``train.txt`` / ``val.txt``: one ``<folder> <frame id>`` line per entry."""
    lines = [f"{a} {b}" for a, b in entries]
    with atomic_write(path, "w") as f:
        f.write("\n".join(lines) + ("\n" if lines else ""))


def write_frame(path: Path, img: np.ndarray) -> None:
    """One prepared frame (a seam: the tests replace it to simulate an interruption)."""
    write_png(path, img)


def centres(frames: Sequence[str], snippet_length: int, wanted: Iterable[str] | None = None
            ) -> tuple[list[str], int]:
    """Frames with ``snippet_length // 2`` kept neighbours each side; with ``wanted``, only those (in
    their order). Returns (centres, how many wanted frames could not be centres)."""
    half = snippet_length // 2
    pos = {f: i for i, f in enumerate(frames)}
    if wanted is None:
        return list(frames[half:len(frames) - half]), 0
    out, dropped = [], 0
    for f in wanted:
        p = pos.get(f)
        if p is None or p < half or p + half >= len(frames):
            dropped += 1
        else:
            out.append(f)
    return out, dropped


def choose_val(names: Sequence[str], fraction: float, seed: int) -> tuple[list[str], list[str]]:
    """(train, val) of whole sequences: ``round(fraction * n)`` (>= 1 when 2+ and fraction > 0) by a
    seeded shuffle; the same rule as :func:`ganvo_lite.data.splits.build_split` for raw drives."""
    if not 0.0 <= fraction < 1.0:
        raise ValueError(f"val_fraction must be in [0, 1), got {fraction}")
    names = sorted(names)
    n_val = int(round(fraction * len(names)))
    if fraction > 0 and n_val == 0 and len(names) >= 2:
        n_val = 1
    order = np.random.default_rng(seed).permutation(len(names))
    val = sorted(names[i] for i in order[:n_val])
    return sorted(set(names) - set(val)), val


# ----------------------------------------------------------------------------------------------------
# one folder
# ----------------------------------------------------------------------------------------------------
def progress_bar(iterable, progress: bool, **kwargs):
    """A tqdm bar on stderr; ``progress=False`` silences it (``TQDM_DISABLE=1`` in the environment too)."""
    return tqdm(iterable, **kwargs) if progress else tqdm(iterable, disable=True)


def _grey(img: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0


def _clear_folder(folder: Path) -> None:
    """Remove what an interrupted run of ours may have left (only our own file kinds)."""
    if not folder.is_dir():
        return
    for p in folder.iterdir():
        if p.is_file() and (p.suffix in (".png", ".tmp") or p.name in ("cam.txt", "poses.txt", DONE_NAME)):
            p.unlink()


def _prepare_unit(unit: Unit, out: Path, opt: PrepareOptions, progress: bool) -> tuple[dict, bool]:
    """Make (or reuse) ``out/<unit.folder>``. Returns (its done-record, whether it was skipped)."""
    folder = out / unit.folder
    marker = folder / DONE_NAME
    if marker.is_file():
        try:
            record = read_json(marker)
        except DataFormatError:
            record = {}
        if (record.get("options") == opt.key() and record.get("name") == unit.name
                and record.get("camera") == unit.camera):
            return record, True
    _clear_folder(folder)
    folder.mkdir(parents=True, exist_ok=True)

    n = len(unit.frames)
    speeds = None
    if opt.remove_static and unit.speeds is not None:
        speeds = np.asarray(unit.speeds(), dtype=np.float64)
        if speeds.shape != (n,):
            raise DataFormatError(unit.source, f"{len(speeds)} speeds for {n} frames")
    size = (opt.height, opt.width)
    K0 = np.asarray(unit.K(), dtype=np.float64)
    K_out = None
    first_shape = None
    kept: list[int] = []
    last_grey = None

    bar = progress_bar(range(n), progress, desc=unit.folder, unit="frame", leave=False)
    for i in bar:
        path = unit.image_paths[i]
        img = read_png(path)
        if unit.grey and img.ndim == 2:  # a grey camera: the same channel three times (the nets read RGB)
            img = np.repeat(img[:, :, None], 3, axis=2)
        elif unit.grey:
            raise DataFormatError(path, f"expected a grey (1-channel) image of camera {unit.camera}, found shape "
                                        f"{img.shape}")
        if img.ndim != 3:
            raise DataFormatError(path, f"expected a colour image, found shape {img.shape}")
        if first_shape is None:
            first_shape = img.shape[:2]
        elif img.shape[:2] != first_shape:
            raise DataFormatError(path, f"frame is {img.shape[1]}x{img.shape[0]} (WxH) but the first frame of "
                                        f"{unit.source} is {first_shape[1]}x{first_shape[0]}")
        if unit.crop_hood:
            img = img[:hood_rows_kept(img.shape[0])]  # bottom crop: K unchanged (origin stays top-left)
        small, K_out = resize_with_intrinsics(img, K0, size)
        if opt.remove_static:
            if unit.frames[i] in unit.static_names:
                continue
            if speeds is not None:
                if speeds[i] < opt.min_speed:
                    continue
            else:
                grey = _grey(small)
                if last_grey is not None and float(np.mean(np.abs(grey - last_grey))) < opt.min_image_change:
                    continue
                last_grey = grey
        write_frame(folder / f"{unit.frames[i]}.png", small)
        kept.append(i)
    bar.close()

    write_cam(folder / "cam.txt", K_out)
    has_poses = unit.poses is not None and bool(kept)  # read_poses refuses an empty file
    if has_poses:
        poses = np.asarray(unit.poses(), dtype=np.float64)
        if poses.shape != (n, 4, 4):
            raise DataFormatError(unit.source, f"poses have shape {poses.shape}, expected ({n}, 4, 4)")
        write_poses(folder / "poses.txt", poses[kept])
    record = {
        "name": unit.name, "name_sep": unit.name_sep, "source": str(unit.source), "frames": [unit.frames[i] for i in kept],
        "frames_in": n, "static_removed": n - len(kept), "has_poses": has_poses,
        "static_method": ("none" if not opt.remove_static else "speed" if speeds is not None else "image"),
        "original_size": list(first_shape), "options": opt.key(), "camera": unit.camera,
    }
    write_json(marker, record)  # last: the folder is complete
    return record, False


# ----------------------------------------------------------------------------------------------------
# one run: the preamble, the folders, the lists and the manifest, shared by the three preparers
# ----------------------------------------------------------------------------------------------------
_LABELS = {"kitti-raw": "KITTI raw", "kitti-odometry": "KITTI odometry", "cityscapes": "Cityscapes"}


@dataclass
class PrepareRun:
    """One call of a preparer: where it reads and writes, its options, and the summary it fills in."""

    dataset: str                  # "kitti-raw", "kitti-odometry" or "cityscapes"
    root: Path
    out: Path
    opt: PrepareOptions
    summary: PrepareSummary
    expected: str                 # the input layout, for the error when nothing is found
    t0: float

    @classmethod
    def start(cls, dataset: str, root: str | os.PathLike, out: str | os.PathLike,
              options: PrepareOptions | None, expected: str) -> "PrepareRun":
        """The shared preamble; :class:`DataFormatError` naming ``root`` when it is not a folder."""
        t0 = time.perf_counter()
        root, out = Path(root), Path(out)
        if not root.is_dir():
            raise DataFormatError(root, f"{_LABELS[dataset]} root folder not found (expected {expected})")
        return cls(dataset, root, out, options or PrepareOptions(), PrepareSummary(dataset, out), expected, t0)

    def no_input(self, what: str = "") -> DataFormatError:
        """The error for a root without input frames (issue: an empty root must not 'succeed')."""
        return DataFormatError(self.root, f"no input frames found{what}: expected {self.expected}")

    def prepare_units(self, units: list[Unit], progress: bool) -> dict[str, dict]:
        """Prepare every unit (in ``opt.workers`` threads: PNG decoding/encoding and resizing run in OpenCV
        without the GIL). The first error stops the run; folders finished by then keep their markers.
        No unit at all is an error (nothing to prepare), naming the root and the expected layout."""
        if not units:
            if self.summary.excluded:  # input exists, but all of it is test data (kept out of training)
                names = ", ".join(sorted(self.summary.excluded))
                raise DataFormatError(self.root, f"nothing left to prepare: every sequence found is excluded "
                                                 f"as test data ({names})")
            raise self.no_input()
        opt, summary, records = self.opt, self.summary, {}

        def account(unit, record, skipped):
            records[unit.folder] = record
            (summary.skipped if skipped else summary.written).append(unit.folder)
            if not skipped:
                summary.frames_written += len(record["frames"])
            summary.static_removed += record["static_removed"]

        if opt.workers <= 1:
            for unit in progress_bar(units, progress, desc=f"prepare {self.dataset}", unit="seq"):
                account(unit, *_prepare_unit(unit, self.out, opt, progress))
        else:
            pool = ThreadPoolExecutor(max_workers=opt.workers)
            try:
                futures = {pool.submit(_prepare_unit, u, self.out, opt, False): u for u in units}
                for fut in progress_bar(as_completed(futures), progress, total=len(futures),
                                        desc=f"prepare {self.dataset}", unit="seq"):
                    account(futures[fut], *fut.result())
            finally:
                pool.shutdown(wait=True, cancel_futures=True)
        summary.written.sort()
        summary.skipped.sort()
        return records

    def finish(self, records: dict[str, dict], train: dict[str, list[str] | None],
               val: dict[str, list[str] | None], extra: dict | None = None) -> PrepareSummary:
        """Write train.txt / val.txt (centres) and the manifest (last). ``train``/``val``: folder -> wanted
        frames or None (= every valid centre). Returns the summary, its ``seconds`` set."""
        summary, opt = self.summary, self.opt
        lists = {}
        for list_name, wanted in (("train", train), ("val", val)):
            entries = []
            for folder, frames in wanted.items():
                kept_centres, dropped = centres(records[folder]["frames"], opt.snippet_length, frames)
                summary.dropped_list_entries += dropped
                entries += [(folder, f) for f in kept_centres]
            write_list(self.out / f"{list_name}.txt", entries)
            lists[list_name] = entries
        summary.train_snippets, summary.val_snippets = len(lists["train"]), len(lists["val"])
        manifest = {
            "format": PREPARED_FORMAT, "version": FORMAT_VERSION, "dataset": summary.dataset,
            "size": [opt.height, opt.width], "snippet_length": opt.snippet_length, "options": opt.key(),
            "source_root": str(self.root), "train_folders": sorted(train), "val_folders": sorted(val),
            "folders": {k: {"name": r["name"], "frames": len(r["frames"]), "static_removed": r["static_removed"],
                            "has_poses": r["has_poses"]} for k, r in sorted(records.items())},
            "excluded": summary.excluded, "written_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            **(extra or {}),
        }
        write_json(self.out / MANIFEST_NAME, manifest)
        summary.seconds = time.perf_counter() - self.t0
        return summary
