"""Writing the whole miniature dataset: calibration, drives (in worker processes), the odometry layout of the
test drives, the split files and the manifest; :func:`ensure_mini` renders it once and returns its root.
"""
from __future__ import annotations

import contextlib
import json
import os
import shutil
import time
import uuid
from dataclasses import asdict
from pathlib import Path

import numpy as np

from .. import paths
from ..data import kitti, odometry, splits
from ..fileio import atomic_write
from .drive import render_task
from .lock import remove_orphans, render_lock
from .spec import (DEFAULT_SEED, DEPTH_TEST_STRIDE, DRIVES, EFFECTS_VERSION, FRAME_RATE, GENERATOR_VERSION, IMAGE_HW,
                   MAX_DEPTH, DriveSpec, Effects, depth_frames, write_date_calib)
from .workers import progress_reporter, render_in_workers, say

__all__ = ["GENERATOR_NAME", "render_mini", "render_drives", "write_odometry_layout", "write_splits", "mini_manifest",
           "read_mini_manifest", "variant_root", "ensure_mini"]


def _split_entries(spec: DriveSpec) -> list:
    """Split entries (Eigen lines ``<date>/<folder> <10-digit frame> l``): every frame with two
    neighbours of a train/val drive, the depth test frames (:func:`depth_frames`) of a test drive."""
    frames = depth_frames(spec) if spec.split == "test" else range(1, spec.n_frames - 1)
    return [splits.SplitEntry(spec.name, f"{i:010d}", "l") for i in frames]


_SPLITS_README = """Split files of the ganvo_lite miniature dataset (Eigen-style lines: <date>/<drive folder> <frame> l).

eigen_train_files.txt  every frame with both neighbours of the {n_train} train drives (static frames included;
                       the snippet dataset drops them by speed)
eigen_val_files.txt    the separate validation drive(s): {val}
eigen_test_files.txt   every {stride}th frame (the ones with ground-truth depth and a LiDAR scan) of the held-out
                       test drives {test} (never in train/val); all their frames are also KITTI odometry
                       sequences {seqs} under odometry/ with ground-truth poses.
"""


#: the manifest's ``generator`` entry: the name the renderer had when the current datasets were rendered,
#: kept so that their MANIFEST.json (and its hash) is the same whichever module renders it
GENERATOR_NAME = "ganvo_lite.data.synthetic"


def render_drives(root: Path, drives, seed: int, effects: Effects, workers: int, verbose: bool = False,
                  progress=False) -> dict:
    """Render every drive into ``root/raw`` (the dates' calibration written first) -> ``{name: render_drive
    summary}``; ``workers`` > 1: in that many worker processes (:func:`~ganvo_lite.mini.workers.render_in_workers`)."""
    for date in sorted({d.date for d in drives}):
        write_date_calib(root / "raw", date)
    tasks = sorted(drives, key=lambda d: -d.n_frames)  # longest first: better load balance
    results = {}
    on_frame, close = progress_reporter(progress, sum(d.n_frames for d in drives))
    try:
        if workers <= 1:
            for spec in tasks:
                results[spec.name] = render_task((str(root), asdict(spec), seed, asdict(effects)), on_frame)
                if verbose:
                    say(f"  {spec.name}: {spec.n_frames} frames in {results[spec.name]['seconds']:.1f} s")
        else:
            results = render_in_workers(root, tasks, seed, workers, verbose, on_frame, effects)
    finally:
        close()
    return results


def write_odometry_layout(root: Path, spec: DriveSpec, rendered: dict) -> None:
    """The KITTI odometry layout of one test drive (``spec.odometry`` = its sequence id) under ``root/odometry``:
    the images (hard links to the raw drive's), ``calib.txt``, ``times.txt`` and ``poses/<NN>.txt``.
    ``rendered``: the drive's :func:`~ganvo_lite.mini.drive.render_drive` summary (its poses and times)."""
    odo = root / "odometry"
    date_dir = root / "raw" / spec.date
    seq_dir = odo / "sequences" / spec.odometry
    (seq_dir / "image_2").mkdir(parents=True, exist_ok=True)
    for i in range(spec.n_frames):
        src = date_dir / spec.folder / "image_02" / "data" / f"{i:010d}.png"
        dst = seq_dir / "image_2" / f"{i:06d}.png"
        try:
            os.link(src, dst)  # same bytes, no extra disk
        except OSError:
            shutil.copyfile(src, dst)
    cam = kitti.read_calib_cam_to_cam(date_dir / "calib_cam_to_cam.txt")
    T_velo_to_cam0 = kitti.read_calib_velo_to_cam(date_dir / "calib_velo_to_cam.txt")
    K = cam["P_rect_02"][:, :3]
    odometry.write_odometry_calib(seq_dir / "calib.txt", odometry.odometry_projections(K), T_velo_to_cam0)
    times = np.asarray(rendered["times"])
    odometry.write_times(seq_dir / "times.txt", times - times[0])
    # KITTI odometry poses are camera 0's, relative to its first frame: T0_i = B^-1 T2rel_i B with
    # B = T_cam0_to_cam2 (OdometrySequence.poses(camera=2) turns them back into camera-2 poses)
    T2 = np.asarray(rendered["T_w_cam2"])
    B = kitti.transform_cam0_to_cam2(cam)
    rel = np.linalg.inv(T2[0]) @ T2
    odometry.write_poses(odo / "poses" / f"{spec.odometry}.txt", np.linalg.inv(B) @ rel @ B)


def write_splits(root: Path, by_split: dict) -> None:
    """``root/splits/eigen_{train,val,test}_files.txt`` and their README; ``by_split``: split -> DriveSpecs."""
    split_dir = root / "splits"
    for split, specs in by_split.items():
        splits.write_split(split_dir / f"eigen_{split}_files.txt", [e for d in specs for e in _split_entries(d)])
    with atomic_write(split_dir / "README.txt", "w") as f:
        f.write(_SPLITS_README.format(n_train=len(by_split["train"]),
                                      val=", ".join(d.name for d in by_split["val"]) or "none",
                                      test=", ".join(d.name for d in by_split["test"]),
                                      seqs=", ".join(d.odometry for d in by_split["test"] if d.odometry),
                                      stride=DEPTH_TEST_STRIDE))


def mini_manifest(drives, by_split: dict, results: dict, seed: int, effects: Effects) -> dict:
    """The ``MANIFEST.json`` dict: versions, seed, variant, sizes, every drive with its render statistics
    (``results``: name -> :func:`~ganvo_lite.mini.drive.render_drive` summary), the splits and frame counts."""
    return {
        "generator": GENERATOR_NAME,
        "generator_version": GENERATOR_VERSION,
        "seed": int(seed),
        "variant": effects.name,
        "effects": asdict(effects),
        **({"effects_version": EFFECTS_VERSION} if effects.any else {}),
        "image_hw": list(IMAGE_HW),
        "frame_rate_hz": FRAME_RATE,
        "max_depth_m": MAX_DEPTH,
        "drives": [dict(name=d.name, date=d.date, drive=d.drive, split=d.split, frames=d.n_frames,
                        odometry_sequence=d.odometry, **{k: v for k, v in results[d.name]["stats"].items()
                                                         if k != "frames"}) for d in drives],
        "train_drives": [d.name for d in by_split["train"]],
        "val_drives": [d.name for d in by_split["val"]],
        "test_drives": [d.name for d in by_split["test"]],
        "odometry_sequences": {d.odometry: d.name for d in drives if d.odometry},
        "splits": {s: f"splits/eigen_{s}_files.txt" for s in by_split},
        "frames": {s: int(sum(d.n_frames for d in specs)) for s, specs in by_split.items()},
        "depth_test_frames": int(sum(len(depth_frames(d)) for d in by_split["test"])),
    }


def render_mini(root: str | os.PathLike, seed: int = DEFAULT_SEED, workers: int | None = None,
                drives=DRIVES, verbose: bool = False, progress=False, variant="clean") -> dict:
    """Render the whole miniature dataset into ``root`` (created; should be empty) -> the manifest dict.

    Steps: :func:`render_drives` (raw layout), :func:`write_odometry_layout` for every test drive,
    :func:`write_splits`, then ``MANIFEST.json`` (:func:`mini_manifest`), written last: the completion marker.
    ``workers``: render processes, one drive per task (default ``$GANVO_MINI_WORKERS`` or min(2, cpus));
    1 renders in this process. ``progress``: see :func:`ensure_mini`. ``variant``: ``"clean"``,
    ``"hard"``, or an :class:`~ganvo_lite.mini.spec.Effects` / dict of switches.
    Deterministic: the bytes depend only on ``seed``, the variant and :data:`GENERATOR_VERSION`, not on
    ``workers``.
    """
    root = Path(root)
    effects = Effects.of(variant)
    start = time.perf_counter()
    if workers is None:
        workers = int(os.environ.get("GANVO_MINI_WORKERS", min(2, os.cpu_count() or 1)))
    results = render_drives(root, drives, seed, effects, workers, verbose, progress)
    for spec in drives:
        if spec.odometry is not None:
            write_odometry_layout(root, spec, results[spec.name])
    by_split = {s: [d for d in drives if d.split == s] for s in ("train", "val", "test")}
    write_splits(root, by_split)
    manifest = mini_manifest(drives, by_split, results, seed, effects)
    with atomic_write(root / "MANIFEST.json", "w") as f:  # last: marks the folder complete
        json.dump(manifest, f, indent=1)
        f.write("\n")
    if verbose:
        say(f"rendered {sum(d.n_frames for d in drives)} frames of {len(drives)} drives in "
            f"{time.perf_counter() - start:.1f} s with {workers} worker(s) -> {root}")
    return manifest


def read_mini_manifest(root: str | os.PathLike) -> dict | None:
    """The ``MANIFEST.json`` of ``root`` as a dict, or ``None`` if missing or unreadable."""
    path = Path(root) / "MANIFEST.json"
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _is_current(root: Path, seed: int | None, effects: Effects = Effects()) -> bool:
    m = read_mini_manifest(root)
    return (bool(m) and m.get("generator_version") == GENERATOR_VERSION and (seed is None or m.get("seed") == seed)
            and m.get("effects") == asdict(effects)
            and (not effects.any or m.get("effects_version") == EFFECTS_VERSION))


def variant_root(variant="clean") -> Path:
    """Default folder of a variant: :func:`ganvo_lite.paths.mini_root` for the clean one, a sibling
    ``<name>_<variant>`` (``data/mini_hard``, ``data/mini_custom``) for the others."""
    effects = Effects.of(variant)
    base = paths.mini_root()
    return base if not effects.any else base.parent / f"{base.name}_{effects.name}"


def ensure_mini(root: str | os.PathLike | None = None, seed: int | None = None, *, force: bool = False,
                workers: int | None = None, verbose: bool = False, drives=DRIVES, progress=None,
                variant="clean") -> Path:
    """Return the root of the miniature dataset, rendering it first if needed.

    Args:
        root: target folder (default :func:`variant_root` of ``variant``: ``data/mini`` for the clean
            dataset, ``data/mini_hard`` for the harder one).
        seed: ``None`` accepts any complete dataset of the current :data:`GENERATOR_VERSION`; an int
            also requires that seed (rendering with it if needed; ``None`` renders :data:`DEFAULT_SEED`).
        force: re-render even if a current dataset is there.
        workers: render processes (see :func:`render_mini`); ``drives``: the drive list (tests use tiny ones).
        progress: while rendering, ``True`` shows a tqdm bar on stderr (one step per frame; silenced by
            ``TQDM_DISABLE=1``), ``False`` nothing, a callable is called as ``progress(frames_done,
            frames_total)`` after every frame; ``None`` (default): a bar only when stderr is a terminal.
            Nothing is reported when the dataset is already there.
        variant: ``"clean"`` (default), ``"hard"`` (every :class:`Effects` switch on), or an
            :class:`Effects` / dict of switches. A folder rendered with other switches is re-rendered.

    The dataset is rendered into a temporary sibling folder and moved into place with ``os.replace``,
    so readers never see half a dataset. Concurrent callers wait on a lock file (in the system temp
    folder) and then find the dataset ready; without the lock (Windows) the loser of a race
    discards its copy.
    """
    effects = Effects.of(variant)
    root = Path(root) if root is not None else variant_root(effects)
    if not force and _is_current(root, seed, effects):
        return root
    root.parent.mkdir(parents=True, exist_ok=True)
    with render_lock(root):
        # whoever held the lock before us may have rendered it meanwhile
        if not force and _is_current(root, seed, effects):
            return root
        remove_orphans(root)
        tmp = root.parent / f".{root.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        try:
            render_mini(tmp, DEFAULT_SEED if seed is None else seed, workers=workers, drives=drives, verbose=verbose,
                        progress=progress, variant=effects)
            if root.exists() and (force or not _is_current(root, seed, effects)):
                # move the stale (old version, other seed or incomplete) folder aside, then delete it
                trash = root.parent / f".{root.name}.old-{os.getpid()}-{uuid.uuid4().hex[:8]}"
                with contextlib.suppress(FileNotFoundError):
                    os.replace(root, trash)
                    shutil.rmtree(trash, ignore_errors=True)
            try:
                os.replace(tmp, root)
            except OSError:
                if not _is_current(root, seed, effects):  # not a lost race (lock-less platform): a real error
                    raise
        finally:
            shutil.rmtree(tmp, ignore_errors=True)  # the loser of a race, or a failed render
    return root
