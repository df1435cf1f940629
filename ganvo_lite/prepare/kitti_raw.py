"""``prepare kitti-raw``: KITTI raw drives (camera 2) for depth training, and the Eigen test ground truth.

Output folders are ``<date>_drive_<NNNN>_sync_02`` (SfMLearner's name: drive + camera). Excluded from
train/val: the drives of the ``--test-split`` file, or without one the 28 Eigen test drives
(:data:`EIGEN_TEST_DRIVES`); by default also the raw drives of odometry 09/10 (:data:`POSE_TEST_DRIVES`),
so that one prepared set serves both benchmarks.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..data.dataset import read_static_frames
from ..data.kitti import RawDrive, read_velodyne, velodyne_to_depth
from ..data.splits import SplitEntry, build_split, check_split, list_drives, normalise_drive, read_split, write_split
from ..errors import DataFormatError
from ..fileio import atomic_write
from .units import PrepareOptions, PrepareRun, PrepareSummary, Unit, progress_bar

__all__ = ["EIGEN_TEST_DRIVES", "POSE_TEST_DRIVES", "RAW_LAYOUT", "raw_folder_name", "prepare_kitti_raw",
           "export_eigen_gt", "load_eigen_gt"]

#: What ``--root`` must hold (for the error on a root without frames).
RAW_LAYOUT = ("<root>/<date>/<date>_drive_<NNNN>_sync/image_02/data/<10 digits>.png "
              "and <root>/<date>/calib_cam_to_cam.txt (the KITTI raw 'synced+rectified' layout)")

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


def raw_folder_name(drive: str) -> str:
    """``2011_09_26/2011_09_26_drive_0001_sync`` -> ``2011_09_26_drive_0001_sync_02`` (drive + camera 2)."""
    return normalise_drive(drive).split("/")[1] + "_02"


def _raw_unit(root: Path, drive: str, static: set) -> Unit:
    date, folder = drive.split("/")
    d = RawDrive(root, date, folder)
    has_oxts = (d.path / "oxts" / "data").is_dir()
    d.calib()  # fail early, naming calib_cam_to_cam.txt, before any frame is written
    return Unit(
        folder=raw_folder_name(drive), name=d.name, source=d.path, frames=list(d.frames),
        image_paths=[d.image_path(i) for i in range(len(d))], K=d.K,
        poses=d.poses if has_oxts else None, speeds=d.speeds if has_oxts else None,
        static_names={f for (s, f) in static if s == d.name})


def _read_raw_split(path, root: Path) -> list:
    """Entries of a split file whose camera-2 frames all exist (a line naming a missing one raises
    :class:`DataFormatError` naming the split file and the line). ``r`` lines count as their camera-2 frame."""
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
        out: output folder (created; see :mod:`ganvo_lite.prepare` for its layout).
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
    frame that does not exist raises :class:`DataFormatError` naming the split file and the line. A root
    without any drive raises :class:`DataFormatError` naming the root and the expected layout.
    """
    run = PrepareRun.start("kitti-raw", root, out, options, RAW_LAYOUT)
    root, summary = run.root, run.summary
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
        if not present:
            raise run.no_input()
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
    records = run.prepare_units(units, progress)
    extra = {}
    if test_entries is not None and export_gt:
        gt = export_eigen_gt(root, test_split, run.out, progress=progress, entries=test_entries)
        summary.gt_written, summary.gt_skipped = gt["written"], gt["skipped"]
        extra["eigen_test"] = {"split": str(test_split), "frames": len(test_entries), "dir": "eigen_test"}
    return run.finish(records, {raw_folder_name(d): f for d, f in train.items()},
                      {raw_folder_name(d): f for d, f in val.items()}, extra)


def _gt_name(entry) -> str:
    return f"{entry.folder}_{entry.frame}.npz"


def export_eigen_gt(root: str | os.PathLike, test_split: str | os.PathLike, out: str | os.PathLike, *,
                    progress: bool = True, entries=None) -> dict:
    """Write the velodyne ground truth of every test-split frame to ``out/eigen_test/depth/*.npz``.

    Each file holds ``depth``: ``(H0, W0) float32`` metres at the frame's original size (0 = no point),
    from :func:`ganvo_lite.data.kitti.velodyne_to_depth` (the SfMLearner/monodepth projection). Existing
    files are kept (each is written atomically), so an interrupted export resumes. Returns counts.
    """
    root, out = Path(root), Path(out)
    entries = _read_raw_split(test_split, root) if entries is None else entries
    gt_dir = out / "eigen_test"
    write_split(gt_dir / "test_files.txt", entries)
    drives: dict[str, RawDrive] = {}
    written = skipped = 0
    for e in progress_bar(entries, progress, desc="Eigen test ground truth", unit="frame"):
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
