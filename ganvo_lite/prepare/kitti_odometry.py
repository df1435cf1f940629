"""``prepare kitti-odometry``: KITTI odometry sequences for pose training, from either download.

The colour archive (``data_odometry_color``) holds ``image_2`` (left colour camera, intrinsics ``P2``);
the grey one (``data_odometry_gray``, the smaller download) holds ``image_0`` (left grey camera, ``P0``).
``camera=2`` or ``camera=0`` picks one; ``camera=None`` takes ``image_2`` where a sequence has it and
``image_0`` otherwise. Grey frames are written with the grey value in all three channels (the networks
read RGB; a model trained on colour then sees colourless images, so grey and colour training frames are
not interchangeable for depth). ``cam.txt`` holds the K of the camera used, ``poses.txt`` its poses.

Output folders are the two-digit sequence ids. Sequences 09 and 10 (the pose benchmark's test set,
:data:`ODOMETRY_TEST_SEQUENCES`) are refused unless asked for.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable

from ..data.dataset import read_static_frames, speeds_from_poses
from ..data.odometry import OdometrySequence
from ..errors import ConfigError
from .units import PrepareOptions, PrepareRun, PrepareSummary, Unit, choose_val

__all__ = ["ODOMETRY_TEST_SEQUENCES", "ODOMETRY_LAYOUT", "ODOMETRY_CAMERAS", "parse_sequences", "find_camera",
           "prepare_kitti_odometry"]

#: odometry sequences kept out of kitti-odometry training lists by default (the pose benchmark's test set)
ODOMETRY_TEST_SEQUENCES = ("09", "10")

#: The cameras ``prepare kitti-odometry`` reads: 2 (left colour, ``image_2``) and 0 (left grey, ``image_0``),
#: in the order the automatic choice tries them.
ODOMETRY_CAMERAS = (2, 0)

#: What ``--root`` must hold (for the error on a root without frames).
ODOMETRY_LAYOUT = ("<root>/sequences/<NN>/image_2/<6 digits>.png (colour download) or "
                   "<root>/sequences/<NN>/image_0/<6 digits>.png (grey download), and "
                   "<root>/sequences/<NN>/calib.txt (poses/<NN>.txt optional)")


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


def find_camera(root, seq: str, camera: int | None = None) -> int | None:
    """The camera to read for sequence ``seq``: ``camera`` when its ``image_<camera>`` folder exists, or with
    ``camera=None`` the first of :data:`ODOMETRY_CAMERAS` that exists; ``None`` when there is none."""
    folder = Path(root) / "sequences" / seq
    for c in ODOMETRY_CAMERAS if camera is None else (camera,):
        if (folder / f"image_{c}").is_dir():
            return c
    return None


def _odometry_unit(root, seq: str, camera: int, static: set) -> Unit:
    s = OdometrySequence(root, seq, camera=camera)
    s.calib()  # fail early on a missing/malformed calib.txt
    has_poses = s.has_poses()
    return Unit(
        folder=s.name, name=s.name, source=s.path, frames=list(s.frames),
        image_paths=[s.image_path(i) for i in range(len(s))], K=s.K,
        poses=(lambda: s.poses(camera=camera)) if has_poses else None,
        speeds=(lambda: speeds_from_poses(s.poses(camera=camera), s.times())) if has_poses else None,
        static_names={f for (q, f) in static if q == s.name}, camera=camera, grey=s.grey)


#: The default training sequences (the pose benchmark's training set).
DEFAULT_SEQUENCES = "00-08"


def prepare_kitti_odometry(root: str | os.PathLike, out: str | os.PathLike, sequences=None, *,
                           val_sequences=None, val_fraction: float = 0.1, seed: int = 0, static_frames=None,
                           include_test: bool = False, camera: int | None = None,
                           options: PrepareOptions | None = None, progress: bool = True) -> PrepareSummary:
    """Prepare KITTI odometry sequences (``image_2`` or ``image_0``, see the module docstring) for training.

    ``sequences`` (default: those of 00-08, the pose benchmark's training set, that the root holds; a
    sequence named explicitly must exist) are split into train/val by whole
    sequences (``val_fraction``, seeded) unless ``val_sequences`` are given. Sequences 09 and 10 (the test
    set) are refused unless ``include_test``. ``camera``: 2 (colour), 0 (grey) or None (per sequence,
    ``image_2`` if present, else ``image_0``). ``poses.txt`` holds that camera's ground truth when
    ``poses/<NN>.txt`` exists; static frames are then found by speed, else by image change. A root where
    none of the requested sequences has an image folder of the camera raises :class:`DataFormatError`
    naming the root and the folders looked for (one requested sequence missing among present ones names
    that folder). The manifest's ``"camera"`` maps each folder to the camera it was made from.
    """
    if camera is not None and camera not in ODOMETRY_CAMERAS:
        raise ConfigError(f"camera must be one of {', '.join(map(str, ODOMETRY_CAMERAS))} (2 = colour image_2, "
                          f"0 = grey image_0) or None (automatic), got {camera!r}")
    run = PrepareRun.start("kitti-odometry", root, out, options, ODOMETRY_LAYOUT)
    summary = run.summary
    if sequences is None:  # the default set: what the root has of it (a sample, one sequence of the grey download)
        seqs = [s for s in parse_sequences(DEFAULT_SEQUENCES) if (run.root / "sequences" / s).is_dir()]
        seqs = seqs or parse_sequences(DEFAULT_SEQUENCES)  # none there: the error below names them all
    else:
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
    cameras = {s: find_camera(run.root, s, camera) for s in wanted}
    if wanted and all(c is None for c in cameras.values()):
        looked = " or ".join(f"image_{c}" for c in (ODOMETRY_CAMERAS if camera is None else (camera,)))
        raise run.no_input(f" for sequences {', '.join(wanted)} (looked for sequences/<NN>/{looked})")
    static = read_static_frames(static_frames)
    # a sequence without the camera's folder gets the default camera: its error names the missing folder
    units = [_odometry_unit(run.root, s, cameras[s] if cameras[s] is not None else (camera or 2), static)
             for s in wanted]
    records = run.prepare_units(units, progress)
    return run.finish(records, {s: None for s in train_seqs}, {s: None for s in vals},
                      extra={"camera": {u.folder: u.camera for u in units}})
