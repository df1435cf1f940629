"""Prepare KITTI raw, KITTI odometry and Cityscapes for training: resize once, drop static frames, write lists.

``python -m ganvo_lite prepare kitti-raw|kitti-odometry|cityscapes --root IN --out OUT`` (see
:mod:`ganvo_lite.commands.prepare`) calls :func:`prepare_kitti_raw`, :func:`prepare_kitti_odometry` or
:func:`prepare_cityscapes`. Decoding a 1242x375 PNG and resizing it costs more than a training step's data
needs, so the frames are resized to the network size once, here, and training reads the small PNGs
(:class:`PreparedSnippetDataset`).

Prepared layout (format ``ganvo_lite.prepared`` version 1) under ``OUT``::

    OUT/prepared.json                 manifest: dataset, size (H, W), snippet length, options, folders per list,
                                      excluded drives and why, counts; written last (the run is complete)
    OUT/train.txt, OUT/val.txt        snippet centres, one per line: "<folder> <frame id>"
    OUT/<folder>/<frame id>.png       the kept frames, RGB uint8 at H x W (default 128 x 416), original ids
    OUT/<folder>/cam.txt              3 lines of 3 numbers: K of camera 2 at H x W (after crop and resize)
    OUT/<folder>/poses.txt            (when the source has poses) one line per kept frame, 12 numbers =
                                      row-major 3x4 [R|t] camera-2-to-world (KITTI odometry poses format)
    OUT/<folder>/.done.json           per-folder marker, written last and atomically: the kept frame ids
                                      in order, how many static frames were dropped, the options used
    OUT/eigen_test/test_files.txt     (kitti-raw with --test-split) the test frames, Eigen style, in order
    OUT/eigen_test/depth/<drive>_<frame>.npz   their velodyne ground truth at the original image size,
                                      key "depth": (H0, W0) float32 metres, 0 = no LiDAR point
                                      (:func:`ganvo_lite.data.kitti.velodyne_to_depth`, the published protocol)

Folders: KITTI raw ``<date>_drive_<NNNN>_sync_02`` (SfMLearner's name: drive + camera), KITTI odometry
``<NN>``, Cityscapes ``<city>_<seq>_<first frame>`` (one 30-frame run). A snippet of N frames centred on
``frame`` is that frame and its N//2 kept neighbours on each side in ``.done.json``'s order; with static
frames removed, neighbours are the nearest *moving* frames, as in SfMLearner's preparation.

Processing per folder: read (:func:`ganvo_lite.fileio.read_png`) -> every frame must have the size of the
first -> Cityscapes: crop the bottom :data:`ganvo_lite.data.cityscapes.HOOD_FRACTION` (the hood; K unchanged)
-> resize to H x W with :func:`ganvo_lite.data.dataset.resize_with_intrinsics` (fx, cx * W/W0; fy, cy * H/H0)
-> static test -> write. Static frames: with a speed (KITTI raw: OXTS; odometry 00-10: ground-truth poses
over ``times.txt``) a frame slower than ``min_speed`` m/s is static; without one (Cityscapes, odometry
11-21, raw drives lacking OXTS) a frame whose mean absolute grey change to the last kept frame is below
``min_image_change`` (0..1 scale) is static; a static-frames file (SfMLearner's ``static_frames.txt``)
adds frames by name.

Resuming: a folder with a ``.done.json`` made with the same options is skipped; a folder without one
(interrupted) is cleared of its frames and redone; the lists and the manifest are rewritten at the end of
every run. Excluded from train/val: the drives of the ``--test-split`` file, or without one the 28 Eigen
test drives (:data:`EIGEN_TEST_DRIVES`, what real KITTI's ``eigen/test_files.txt`` names); by default
also the raw drives of odometry 09/10 (:data:`POSE_TEST_DRIVES`), so one prepared set serves both
benchmarks.
"""
from __future__ import annotations

import json
import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Sequence

import cv2
import numpy as np
from tqdm import tqdm

from .data.dataset import Snippet, SnippetDataset, read_static_frames, resize_with_intrinsics, speeds_from_poses
from .errors import DataFormatError
from .fileio import atomic_write, read_png, write_png

__all__ = [
    "FORMAT", "FORMAT_VERSION", "MANIFEST_NAME", "DONE_NAME", "EIGEN_TEST_DRIVES", "POSE_TEST_DRIVES",
    "PrepareOptions", "PrepareSummary", "prepare_kitti_raw", "prepare_kitti_odometry", "prepare_cityscapes",
    "export_eigen_gt", "load_eigen_gt", "read_manifest", "is_prepared", "read_cam", "read_list",
    "raw_folder_name", "PreparedSnippetDataset",
]

FORMAT = "ganvo_lite.prepared"
FORMAT_VERSION = 1
MANIFEST_NAME = "prepared.json"
DONE_NAME = ".done.json"

#: The 28 raw drives of the Eigen test split (697 frames; monodepth2's ``splits/eigen/test_files.txt``,
#: SfMLearner's ``test_files_eigen.txt``). No frame of these drives may be trained on for Table II.
EIGEN_TEST_DRIVES = tuple(f"{d[:10]}/{d}_sync" for d in (
    "2011_09_26_drive_0002", "2011_09_26_drive_0009", "2011_09_26_drive_0013", "2011_09_26_drive_0020",
    "2011_09_26_drive_0023", "2011_09_26_drive_0027", "2011_09_26_drive_0029", "2011_09_26_drive_0036",
    "2011_09_26_drive_0046", "2011_09_26_drive_0048", "2011_09_26_drive_0052", "2011_09_26_drive_0056",
    "2011_09_26_drive_0059", "2011_09_26_drive_0064", "2011_09_26_drive_0084", "2011_09_26_drive_0086",
    "2011_09_26_drive_0093", "2011_09_26_drive_0096", "2011_09_26_drive_0101", "2011_09_26_drive_0106",
    "2011_09_26_drive_0117", "2011_09_28_drive_0002", "2011_09_29_drive_0071", "2011_09_30_drive_0016",
    "2011_09_30_drive_0018", "2011_09_30_drive_0027", "2011_10_03_drive_0027", "2011_10_03_drive_0047",
))

#: The pose benchmark's test sequences (paper Table I) and the raw drives they were cut from (KITTI
#: odometry devkit readme): sequence 09 = 2011_09_30_drive_0033 frames 0-1590 (1591 frames), sequence
#: 10 = 2011_09_30_drive_0034 frames 0-1200 (1201 frames). Training on these raw drives would train on the
#: test trajectories, so kitti-raw preparation leaves them out unless asked to keep them.
POSE_TEST_DRIVES = {
    "09": "2011_09_30/2011_09_30_drive_0033_sync",
    "10": "2011_09_30/2011_09_30_drive_0034_sync",
}

#: odometry sequences kept out of kitti-odometry training lists by default (the pose benchmark's test set)
ODOMETRY_TEST_SEQUENCES = ("09", "10")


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
class _Unit:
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


# ----------------------------------------------------------------------------------------------------
# small readers/writers of the prepared format
# ----------------------------------------------------------------------------------------------------
def raw_folder_name(drive: str) -> str:
    """``2011_09_26/2011_09_26_drive_0001_sync`` -> ``2011_09_26_drive_0001_sync_02`` (drive + camera 2)."""
    from .data.splits import normalise_drive

    return normalise_drive(drive).split("/")[1] + "_02"


def _write_json(path: Path, obj) -> None:
    with atomic_write(path, "w") as f:
        json.dump(obj, f, indent=1)
        f.write("\n")


def _read_json(path: Path) -> dict:
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise DataFormatError(path, "file not found") from None
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DataFormatError(path, f"not a readable JSON file ({exc})") from None


def write_cam(path: Path, K: np.ndarray) -> None:
    """``cam.txt``: the 3x3 intrinsics, one row per line."""
    with atomic_write(path, "w") as f:
        f.write("".join(" ".join("%.9g" % v for v in row) + "\n" for row in np.asarray(K, dtype=np.float64)))


def read_cam(path: str | os.PathLike) -> np.ndarray:
    """Read a prepared ``cam.txt`` -> ``(3,3)`` float64 K; DataFormatError naming the file if malformed."""
    path = Path(path)
    if not path.is_file():
        raise DataFormatError(path, "file not found")
    try:
        K = np.array([[float(v) for v in ln.split()] for ln in path.read_text().splitlines() if ln.strip()])
    except ValueError as exc:
        raise DataFormatError(path, f"not numbers ({exc})") from None
    if K.shape != (3, 3) or not np.all(np.isfinite(K)):
        raise DataFormatError(path, f"expected 3 lines of 3 finite numbers, found shape {K.shape}")
    return K


def read_list(path: str | os.PathLike) -> list[tuple[str, str]]:
    """Read ``train.txt`` / ``val.txt`` -> ``[(folder, frame id), ...]`` in file order."""
    path = Path(path)
    if not path.is_file():
        raise DataFormatError(path, "list file not found")
    out = []
    for line_no, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        tokens = line.split()
        if len(tokens) != 2:
            raise DataFormatError(path, f"line {line_no} {line.strip()[:60]!r}: expected '<folder> <frame id>'")
        out.append((tokens[0], tokens[1]))
    return out


def _write_list(path: Path, entries: Iterable[tuple[str, str]]) -> None:
    lines = [f"{a} {b}" for a, b in entries]
    with atomic_write(path, "w") as f:
        f.write("\n".join(lines) + ("\n" if lines else ""))


def read_manifest(root: str | os.PathLike) -> dict:
    """``prepared.json`` of a prepared folder (DataFormatError if absent: preparation never finished)."""
    path = Path(root) / MANIFEST_NAME
    if not path.is_file():
        raise DataFormatError(path, "no manifest: not a prepared folder, or its preparation never finished "
                                    "(run `python -m ganvo_lite prepare ...` again to resume)")
    manifest = _read_json(path)
    if manifest.get("format") != FORMAT:
        raise DataFormatError(path, f"format is {manifest.get('format')!r}, expected {FORMAT!r}")
    if manifest.get("version") != FORMAT_VERSION:
        raise DataFormatError(path, f"format version {manifest.get('version')!r}, this code reads {FORMAT_VERSION}")
    return manifest


def is_prepared(root: str | os.PathLike) -> bool:
    """True when ``root`` holds a finished preparation (its ``prepared.json``)."""
    return (Path(root) / MANIFEST_NAME).is_file()


def _centres(frames: Sequence[str], snippet_length: int, wanted: Iterable[str] | None = None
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


# ----------------------------------------------------------------------------------------------------
# one folder
# ----------------------------------------------------------------------------------------------------
def _bar(iterable, progress: bool, **kwargs):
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


def _write_frame(path: Path, img: np.ndarray) -> None:
    """One prepared frame (a seam for tests that simulate an interruption)."""
    write_png(path, img)


def _prepare_unit(unit: _Unit, out: Path, opt: PrepareOptions, progress: bool) -> tuple[dict, bool]:
    """Make (or reuse) ``out/<unit.folder>``. Returns (its done-record, whether it was skipped)."""
    folder = out / unit.folder
    marker = folder / DONE_NAME
    if marker.is_file():
        try:
            record = _read_json(marker)
        except DataFormatError:
            record = {}
        if record.get("options") == opt.key() and record.get("name") == unit.name:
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
    from .data.cityscapes import hood_rows_kept

    bar = _bar(range(n), progress, desc=unit.folder, unit="frame", leave=False)
    for i in bar:
        path = unit.image_paths[i]
        img = read_png(path)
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
        _write_frame(folder / f"{unit.frames[i]}.png", small)
        kept.append(i)
    bar.close()

    write_cam(folder / "cam.txt", K_out)
    has_poses = unit.poses is not None and bool(kept)  # read_poses refuses an empty file
    if has_poses:
        from .data.odometry import write_poses

        poses = np.asarray(unit.poses(), dtype=np.float64)
        if poses.shape != (n, 4, 4):
            raise DataFormatError(unit.source, f"poses have shape {poses.shape}, expected ({n}, 4, 4)")
        write_poses(folder / "poses.txt", poses[kept])
    record = {
        "name": unit.name, "name_sep": unit.name_sep, "source": str(unit.source), "frames": [unit.frames[i] for i in kept],
        "frames_in": n, "static_removed": n - len(kept), "has_poses": has_poses,
        "static_method": ("none" if not opt.remove_static else "speed" if speeds is not None else "image"),
        "original_size": list(first_shape), "options": opt.key(),
    }
    _write_json(marker, record)  # last: the folder is complete
    return record, False


def _run_units(dataset: str, units: list[_Unit], out: Path, opt: PrepareOptions, progress: bool,
               summary: PrepareSummary) -> dict[str, dict]:
    """Prepare every unit (in ``opt.workers`` threads: PNG decoding/encoding and resizing run in OpenCV
    without the GIL). The first error stops the run; folders finished by then keep their markers."""
    records = {}

    def account(unit, record, skipped):
        records[unit.folder] = record
        (summary.skipped if skipped else summary.written).append(unit.folder)
        if not skipped:
            summary.frames_written += len(record["frames"])
        summary.static_removed += record["static_removed"]

    if opt.workers <= 1:
        for unit in _bar(units, progress, desc=f"prepare {dataset}", unit="seq"):
            account(unit, *_prepare_unit(unit, out, opt, progress))
    else:
        from concurrent.futures import ThreadPoolExecutor, as_completed

        pool = ThreadPoolExecutor(max_workers=opt.workers)
        try:
            futures = {pool.submit(_prepare_unit, u, out, opt, False): u for u in units}
            for fut in _bar(as_completed(futures), progress, total=len(futures), desc=f"prepare {dataset}",
                            unit="seq"):
                account(futures[fut], *fut.result())
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    summary.written.sort()
    summary.skipped.sort()
    return records


def _finish(summary: PrepareSummary, out: Path, opt: PrepareOptions, records: dict[str, dict],
            train: dict[str, list[str] | None], val: dict[str, list[str] | None], source_root: Path,
            extra: dict) -> PrepareSummary:
    """Write train.txt / val.txt (centres) and the manifest. ``train``/``val``: folder -> wanted frames or
    None (= every valid centre)."""
    lists = {}
    for list_name, wanted in (("train", train), ("val", val)):
        entries = []
        for folder, frames in wanted.items():
            centres, dropped = _centres(records[folder]["frames"], opt.snippet_length, frames)
            summary.dropped_list_entries += dropped
            entries += [(folder, f) for f in centres]
        _write_list(out / f"{list_name}.txt", entries)
        lists[list_name] = entries
    summary.train_snippets, summary.val_snippets = len(lists["train"]), len(lists["val"])
    manifest = {
        "format": FORMAT, "version": FORMAT_VERSION, "dataset": summary.dataset,
        "size": [opt.height, opt.width], "snippet_length": opt.snippet_length, "options": opt.key(),
        "source_root": str(source_root), "train_folders": sorted(train), "val_folders": sorted(val),
        "folders": {k: {"name": r["name"], "frames": len(r["frames"]), "static_removed": r["static_removed"],
                        "has_poses": r["has_poses"]} for k, r in sorted(records.items())},
        "excluded": summary.excluded, "written_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        **extra,
    }
    _write_json(out / MANIFEST_NAME, manifest)
    return summary


def _choose_val(names: Sequence[str], fraction: float, seed: int) -> tuple[list[str], list[str]]:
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
# KITTI raw
# ----------------------------------------------------------------------------------------------------
def _raw_unit(root: Path, drive: str, static: set) -> _Unit:
    from .data.kitti import RawDrive

    date, folder = drive.split("/")
    d = RawDrive(root, date, folder)
    has_oxts = (d.path / "oxts" / "data").is_dir()
    d.calib()  # fail early, naming calib_cam_to_cam.txt, before any frame is written
    return _Unit(
        folder=raw_folder_name(drive), name=d.name, source=d.path, frames=list(d.frames),
        image_paths=[d.image_path(i) for i in range(len(d))], K=d.K,
        poses=d.poses if has_oxts else None, speeds=d.speeds if has_oxts else None,
        static_names={f for (s, f) in static if s == d.name})


def _read_raw_split(path, root: Path) -> list:
    """Entries of a split file whose camera-2 frames all exist (a line naming a missing one raises
    :class:`DataFormatError` naming the split file and the line). ``r`` lines count as their camera-2 frame."""
    from .data.splits import SplitEntry, check_split, read_split

    entries = [SplitEntry(e.drive, e.frame, "l") for e in read_split(path)]
    check_split(entries, root, path)
    return entries


def _frames_by_drive(entries) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for e in entries:
        frames = out.setdefault(e.drive, [])
        if e.frame not in frames:  # eigen_zhou lists a frame once per side (l, r); camera 2 only here
            frames.append(e.frame)
    return out


def prepare_kitti_raw(root: str | os.PathLike, out: str | os.PathLike, split: str | os.PathLike = "eigen", *,
                      val_split: str | os.PathLike | None = None, test_split: str | os.PathLike | None = None,
                      val_fraction: float = 0.1, seed: int = 0, static_frames=None,
                      keep_pose_test_drives: bool = False, export_gt: bool = True,
                      options: PrepareOptions | None = None, progress: bool = True) -> PrepareSummary:
    """Prepare KITTI raw drives (camera 2) for training.

    Args:
        root: KITTI raw root (``<root>/<date>/<date>_drive_<NNNN>_sync/image_02/data``, calibration per date).
        out: output folder (created; see the module docstring for its layout).
        split: ``"eigen"`` = every drive under ``root`` except the excluded ones, split into train/val by
            whole drives; or a split file (Eigen or SfMLearner style, e.g. monodepth2's
            ``splits/eigen_zhou/train_files.txt``) whose frames become the training centres.
        val_split: a split file of validation frames (e.g. ``eigen_zhou/val_files.txt``); default: with
            ``split="eigen"`` a seeded ``val_fraction`` of the drives, with a split file none.
        test_split: the Eigen test file (``eigen/test_files.txt``); its drives are excluded (instead of the
            built-in :data:`EIGEN_TEST_DRIVES`) and, with ``export_gt``, its frames' velodyne depth is written
            to ``out/eigen_test``.
        static_frames: optional SfMLearner-style static-frames file (see :func:`read_static_frames`).
        keep_pose_test_drives: train on the raw drives of odometry 09/10 (invalidates Table I numbers).

    Lines of a split file that name test drives are dropped (counted in ``excluded``); a line naming a
    frame that does not exist raises :class:`DataFormatError` naming the split file and the line.
    """
    from .data.splits import build_split, list_drives, read_split

    t0 = time.perf_counter()
    root, out = Path(root), Path(out)
    opt = options or PrepareOptions()
    summary = PrepareSummary("kitti-raw", out)
    if not root.is_dir():
        raise DataFormatError(root, "KITTI raw root folder not found")
    # The test split one evaluates on decides which drives never reach train/val; without one, the 28
    # Eigen test drives are assumed (the real KITTI case: eigen/test_files.txt names exactly those).
    test_entries = None
    if test_split is not None:
        test_entries = _read_raw_split(test_split, root) if export_gt else read_split(test_split)
        excluded = {e.drive: f"drive of the test split {Path(test_split).name} (Table II)" for e in test_entries}
    else:
        excluded = {d: "Eigen test drive (Table II)" for d in EIGEN_TEST_DRIVES}
    if not keep_pose_test_drives:
        for seq, d in POSE_TEST_DRIVES.items():
            excluded.setdefault(d, f"raw drive of odometry sequence {seq} (pose benchmark test, Table I)")

    def _note(drive: str) -> None:
        summary.excluded[drive] = excluded[drive]

    if str(split) == "eigen":
        present = list_drives(root)
        for d in present:
            if d in excluded:
                _note(d)
        parts = build_split(present, [d for d in present if d in excluded], val_fraction, seed)
        train = {d: None for d in parts["train"]}
        val = {d: None for d in parts["val"]}
        if val_split is not None:
            val = {}
    else:
        train = {}
        for d, frames in _frames_by_drive(_read_raw_split(split, root)).items():
            if d in excluded:
                _note(d)
            else:
                train[d] = frames
        val = {}
    if val_split is not None:
        for d, frames in _frames_by_drive(_read_raw_split(val_split, root)).items():
            if d in excluded:
                _note(d)
            else:
                val[d] = frames
    static = read_static_frames(static_frames)
    drives = sorted(set(train) | set(val))
    units = [_raw_unit(root, d, static) for d in drives]  # validates every drive before writing anything
    records = _run_units("kitti-raw", units, out, opt, progress, summary)
    extra = {}
    if test_entries is not None and export_gt:
        gt = export_eigen_gt(root, test_split, out, progress=progress, entries=test_entries)
        summary.gt_written, summary.gt_skipped = gt["written"], gt["skipped"]
        extra["eigen_test"] = {"split": str(test_split), "frames": len(test_entries), "dir": "eigen_test"}
    _finish(summary, out, opt, records, {raw_folder_name(d): f for d, f in train.items()},
            {raw_folder_name(d): f for d, f in val.items()}, root, extra)
    summary.seconds = time.perf_counter() - t0
    return summary


def _gt_name(entry) -> str:
    return f"{entry.folder}_{entry.frame}.npz"


def export_eigen_gt(root: str | os.PathLike, test_split: str | os.PathLike, out: str | os.PathLike, *,
                    progress: bool = True, entries=None) -> dict:
    """Write the velodyne ground truth of every test-split frame to ``out/eigen_test/depth/*.npz``.

    Each file holds ``depth``: ``(H0, W0) float32`` metres at the frame's original size (0 = no point),
    from :func:`ganvo_lite.data.kitti.velodyne_to_depth` (the SfMLearner/monodepth projection). Existing
    files are kept (each is written atomically), so an interrupted export resumes. Returns counts.
    """
    from .data.kitti import RawDrive, read_velodyne, velodyne_to_depth
    from .data.splits import read_split, write_split

    root, out = Path(root), Path(out)
    entries = _read_raw_split(test_split, root) if entries is None else entries
    gt_dir = out / "eigen_test"
    write_split(gt_dir / "test_files.txt", entries)
    drives: dict[str, RawDrive] = {}
    written = skipped = 0
    for e in _bar(entries, progress, desc="Eigen test ground truth", unit="frame"):
        target = gt_dir / "depth" / _gt_name(e)
        if target.is_file():
            skipped += 1
            continue
        d = drives.get(e.drive)
        if d is None:
            d = drives[e.drive] = RawDrive(root, e.date, e.folder)
        depth = velodyne_to_depth(read_velodyne(d.velodyne_path(e.frame)), d.calib_dir, d.image_size,
                                  cam_to_cam=d.calib())
        with atomic_write(target, "wb") as f:
            np.savez_compressed(f, depth=depth)
        written += 1
    return {"written": written, "skipped": skipped, "frames": len(entries)}


def load_eigen_gt(out: str | os.PathLike) -> tuple[list, list[np.ndarray]]:
    """Read back an export: (split entries in file order, their ``(H0, W0)`` depth maps)."""
    from .data.splits import read_split

    gt_dir = Path(out) / "eigen_test"
    entries = read_split(gt_dir / "test_files.txt")
    depths = []
    for e in entries:
        path = gt_dir / "depth" / _gt_name(e)
        if not path.is_file():
            raise DataFormatError(path, "ground-truth file missing (export interrupted? run prepare again)")
        with np.load(path) as z:
            depths.append(z["depth"])
    return entries, depths


# ----------------------------------------------------------------------------------------------------
# KITTI odometry
# ----------------------------------------------------------------------------------------------------
def parse_sequences(spec: str | Iterable) -> list[str]:
    """``"00-08"``, ``"00,02,05"``, ``"0-2,7"`` or an iterable -> two-digit sequence ids in order."""
    if not isinstance(spec, str):
        return [f"{int(s):02d}" for s in spec]
    out = []
    for part in spec.split(","):
        part = part.strip()
        if not part:
            continue
        if "-" in part:
            a, b = part.split("-", 1)
            out += [f"{i:02d}" for i in range(int(a), int(b) + 1)]
        else:
            out.append(f"{int(part):02d}")
    return list(dict.fromkeys(out))


def _odometry_unit(root: Path, seq: str, static: set) -> _Unit:
    from .data.odometry import OdometrySequence

    s = OdometrySequence(root, seq)
    s.calib()  # fail early on a missing/malformed calib.txt
    has_poses = s.has_poses()
    return _Unit(
        folder=s.name, name=s.name, source=s.path, frames=list(s.frames),
        image_paths=[s.image_path(i) for i in range(len(s))], K=s.K,
        poses=(lambda: s.poses(camera=2)) if has_poses else None,
        speeds=(lambda: speeds_from_poses(s.poses(camera=2), s.times())) if has_poses else None,
        static_names={f for (q, f) in static if q == s.name})


def prepare_kitti_odometry(root: str | os.PathLike, out: str | os.PathLike, sequences="00-08", *,
                           val_sequences=None, val_fraction: float = 0.1, seed: int = 0, static_frames=None,
                           include_test: bool = False, options: PrepareOptions | None = None,
                           progress: bool = True) -> PrepareSummary:
    """Prepare KITTI odometry sequences (``image_2``) for training.

    ``sequences`` (default 00-08, the pose benchmark's training set) are split into train/val by whole
    sequences (``val_fraction``, seeded) unless ``val_sequences`` are given. Sequences 09 and 10 (the test
    set) are refused unless ``include_test``. ``poses.txt`` holds camera-2 ground truth when
    ``poses/<NN>.txt`` exists; static frames are then found by speed, else by image change.
    """
    t0 = time.perf_counter()
    root, out = Path(root), Path(out)
    opt = options or PrepareOptions()
    summary = PrepareSummary("kitti-odometry", out)
    if not root.is_dir():
        raise DataFormatError(root, "KITTI odometry root folder not found")
    seqs = parse_sequences(sequences)
    vals = parse_sequences(val_sequences) if val_sequences is not None else None
    for group in (seqs, vals or []):
        for s in list(group):
            if s in ODOMETRY_TEST_SEQUENCES and not include_test:
                summary.excluded[s] = "odometry test sequence (pose benchmark, Table I)"
                group.remove(s)
    if vals is None:
        train_seqs, vals = _choose_val(seqs, val_fraction, seed)
    else:
        train_seqs = [s for s in seqs if s not in vals]  # a sequence is either trained on or validated on
    static = read_static_frames(static_frames)
    units = [_odometry_unit(root, s, static) for s in sorted(set(train_seqs) | set(vals))]
    records = _run_units("kitti-odometry", units, out, opt, progress, summary)
    _finish(summary, out, opt, records, {s: None for s in train_seqs}, {s: None for s in vals}, root, {})
    summary.seconds = time.perf_counter() - t0
    return summary


# ----------------------------------------------------------------------------------------------------
# Cityscapes
# ----------------------------------------------------------------------------------------------------
def _cityscapes_units(root: Path, subset: str) -> list[_Unit]:
    from .data.cityscapes import find_camera_json, list_sequences, read_camera_json

    units = []
    for run in list_sequences(root, subset):
        first = run[0]
        camera = find_camera_json(root, subset, first)
        read_camera_json(camera)  # fail early, naming the file
        units.append(_Unit(
            folder=f"{first.city}_{first.seq}_{first.frame}", name=f"{first.city}_{first.seq}",
            source=first.path.parent, frames=[fr.frame for fr in run], image_paths=[fr.path for fr in run],
            K=(lambda c=camera: read_camera_json(c)), crop_hood=True, name_sep="_"))
    return units


def prepare_cityscapes(root: str | os.PathLike, out: str | os.PathLike, split: str = "train", *,
                       val_split: str | None = None, val_fraction: float = 0.1, seed: int = 0,
                       options: PrepareOptions | None = None, progress: bool = True) -> PrepareSummary:
    """Prepare Cityscapes ``leftImg8bit_sequence`` runs (pretraining, the "CS" of Table II's "CS + K").

    ``split``: comma-separated Cityscapes subsets (``train``, ``val``, ``test``; depth training is
    unsupervised, so every subset is usable). Each 30-frame run becomes a folder: hood cropped (bottom
    :data:`~ganvo_lite.data.cityscapes.HOOD_FRACTION`, K unchanged), resized (K scaled). Validation:
    ``val_split`` subsets, else a seeded ``val_fraction`` of the runs. No poses; static frames by image change.
    """
    t0 = time.perf_counter()
    root, out = Path(root), Path(out)
    opt = options or PrepareOptions()
    summary = PrepareSummary("cityscapes", out)
    if not root.is_dir():
        raise DataFormatError(root, "Cityscapes root folder not found")
    if not opt.crop_hood:
        warnings.warn("crop_hood=False: the ego car's hood stays in the images (it does not move with the scene)")
    train_units = [u for s in split.split(",") if s.strip() for u in _cityscapes_units(root, s.strip())]
    val_units = [u for s in (val_split or "").split(",") if s.strip() for u in _cityscapes_units(root, s.strip())]
    for u in train_units + val_units:
        u.crop_hood = opt.crop_hood
    if val_split is None:
        train_names, val_names = _choose_val([u.folder for u in train_units], val_fraction, seed)
    else:
        val_names = [u.folder for u in val_units]
        train_names = [u.folder for u in train_units if u.folder not in set(val_names)]
    units = {u.folder: u for u in train_units + val_units}
    records = _run_units("cityscapes", [units[k] for k in sorted(units)], out, opt, progress, summary)
    _finish(summary, out, opt, records, {k: None for k in train_names}, {k: None for k in val_names}, root, {})
    summary.seconds = time.perf_counter() - t0
    return summary


# ----------------------------------------------------------------------------------------------------
# reading prepared data for training
# ----------------------------------------------------------------------------------------------------
class PreparedSnippetDataset(SnippetDataset):
    """Snippets of a prepared folder: the item dict of :class:`~ganvo_lite.data.dataset.SnippetDataset`.

    Item: ``imgs (N,3,H,W)`` float32 in [0,1] (target = ``imgs[N // 2]``), ``K``/``K_inv`` ``(3,3)`` for
    ``(H,W)``, ``poses (N,4,4)`` camera-2-to-world when the folders have ``poses.txt`` (and ``load_poses``
    is not False), ``name`` = ``"<sequence> <frame id>"`` as SnippetDataset spells it.

    Args:
        root: a prepared folder (has ``prepared.json``).
        split: ``"train"``, ``"val"`` or a path to a list file of ``<folder> <frame>`` lines.
        snippet_length: N (odd); may differ from the one the lists were made for (centres without N//2
            kept neighbours on a side are left out, with a warning).
        size: output ``(H, W)``; default the prepared size (no resizing: the fastest path).
        augment, seed and the jitter keywords: as for SnippetDataset (the same reading, augmentation and
            per-item seeding code runs: this class only builds its :class:`Snippet` records).
    """

    def __init__(self, root: str | os.PathLike, split: str | os.PathLike = "train", snippet_length: int = 3,
                 size: tuple[int, int] | None = None, augment: bool = False, *, load_poses: bool | None = None,
                 **kwargs):
        root = Path(root)
        manifest = read_manifest(root)
        prepared_size = tuple(manifest["size"])
        if str(split) in ("train", "val"):
            list_path = root / f"{split}.txt"
        else:
            list_path = Path(split)
        entries = read_list(list_path)
        half = snippet_length // 2
        folders: dict[str, dict] = {}
        samples, dropped = [], 0
        for folder, frame in entries:
            info = folders.get(folder)
            if info is None:
                info = folders[folder] = self._folder_info(root / folder, list_path, load_poses)
            p = info["pos"].get(frame)
            if p is None:
                raise DataFormatError(list_path, f"entry '{folder} {frame}': no such prepared frame in "
                                                 f"{root / folder / DONE_NAME}")
            if p < half or p + half >= len(info["frames"]):
                dropped += 1
                continue
            window = info["frames"][p - half:p + half + 1]
            poses = None if info["poses"] is None else info["poses"][p - half:p + half + 1]
            samples.append(Snippet(image_paths=tuple(root / folder / f"{f}.png" for f in window), K=info["K"],
                                   name=f"{info['name']}{info['sep']}{frame}", image_size=prepared_size, poses=poses))
        if dropped:
            warnings.warn(f"{list_path}: {dropped} centres lack {half} kept neighbours on a side for "
                          f"snippet_length {snippet_length}; left out")
        self.root = root
        self.manifest = manifest
        super().__init__(samples, snippet_length, prepared_size if size is None else size, augment,
                         load_depth=False, load_poses=load_poses, **kwargs)

    @staticmethod
    def _folder_info(folder: Path, list_path: Path, load_poses: bool | None) -> dict:
        marker = folder / DONE_NAME
        if not marker.is_file():
            raise DataFormatError(marker, f"folder listed in {list_path.name} is not finished (no {DONE_NAME}); "
                                          "run prepare again to resume")
        record = _read_json(marker)
        frames = list(record["frames"])
        poses = None
        if record.get("has_poses") and load_poses is not False:
            from .data.odometry import read_poses

            poses = read_poses(folder / "poses.txt")
            if len(poses) != len(frames):
                raise DataFormatError(folder / "poses.txt", f"has {len(poses)} poses for {len(frames)} frames")
        return {"frames": frames, "pos": {f: i for i, f in enumerate(frames)}, "K": read_cam(folder / "cam.txt"),
                "name": record["name"], "sep": record.get("name_sep", " "), "poses": poses}
