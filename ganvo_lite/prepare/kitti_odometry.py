"""``prepare kitti-odometry``: KITTI odometry sequences (camera 2, ``image_2``) for pose training.

Output folders are the two-digit sequence ids. Sequences 09 and 10 (the pose benchmark's test set,
:data:`ODOMETRY_TEST_SEQUENCES`) are refused unless asked for.
"""
from __future__ import annotations

import os
from typing import Iterable

from ..data.dataset import read_static_frames, speeds_from_poses
from ..data.odometry import OdometrySequence
from .units import PrepareOptions, PrepareRun, PrepareSummary, Unit, choose_val

__all__ = ["ODOMETRY_TEST_SEQUENCES", "ODOMETRY_LAYOUT", "parse_sequences", "prepare_kitti_odometry"]

#: odometry sequences kept out of kitti-odometry training lists by default (the pose benchmark's test set)
ODOMETRY_TEST_SEQUENCES = ("09", "10")

#: What ``--root`` must hold (for the error on a root without frames).
ODOMETRY_LAYOUT = ("<root>/sequences/<NN>/image_2/<6 digits>.png and <root>/sequences/<NN>/calib.txt "
                   "(the KITTI odometry colour layout; poses/<NN>.txt optional)")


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


def _odometry_unit(root, seq: str, static: set) -> Unit:
    s = OdometrySequence(root, seq)
    s.calib()  # fail early on a missing/malformed calib.txt
    has_poses = s.has_poses()
    return Unit(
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
    ``poses/<NN>.txt`` exists; static frames are then found by speed, else by image change. A root where
    none of the requested sequences has an ``image_2`` folder raises :class:`DataFormatError` naming the
    root and the expected layout (one requested sequence missing among present ones names that folder).
    """
    run = PrepareRun.start("kitti-odometry", root, out, options, ODOMETRY_LAYOUT)
    summary = run.summary
    seqs = parse_sequences(sequences)
    vals = parse_sequences(val_sequences) if val_sequences is not None else None
    for group in (seqs, vals or []):
        for s in list(group):
            if s in ODOMETRY_TEST_SEQUENCES and not include_test:
                summary.excluded[s] = "odometry test sequence (pose benchmark, Table I)"
                group.remove(s)
    if vals is None:
        train_seqs, vals = choose_val(seqs, val_fraction, seed)
    else:
        train_seqs = [s for s in seqs if s not in vals]  # a sequence is either trained on or validated on
    wanted = sorted(set(train_seqs) | set(vals))
    if wanted and not any((run.root / "sequences" / s / "image_2").is_dir() for s in wanted):
        raise run.no_input(f" for sequences {', '.join(wanted)}")
    static = read_static_frames(static_frames)
    units = [_odometry_unit(run.root, s, static) for s in wanted]
    records = run.prepare_units(units, progress)
    return run.finish(records, {s: None for s in train_seqs}, {s: None for s in vals})
