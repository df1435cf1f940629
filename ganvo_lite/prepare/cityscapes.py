"""``prepare cityscapes``: Cityscapes ``leftImg8bit_sequence`` runs for pretraining (Table II's "CS + K").

Each 30-frame run becomes a folder ``<city>_<seq>_<first frame>``: hood cropped (the bottom
:data:`~ganvo_lite.data.cityscapes.HOOD_FRACTION`, K unchanged), resized (K scaled); no poses, so static
frames are found by image change.
"""
from __future__ import annotations

import os
import warnings
from pathlib import Path

from ..data.cityscapes import find_camera_json, list_sequences, read_camera_json
from .units import PrepareOptions, PrepareRun, PrepareSummary, Unit, choose_val

__all__ = ["CITYSCAPES_LAYOUT", "prepare_cityscapes"]

#: What ``--root`` must hold (for the error on a root without frames).
CITYSCAPES_LAYOUT = ("<root>/leftImg8bit_sequence/<subset>/<city>/<city>_<seq>_<frame>_leftImg8bit.png and "
                     "<root>/camera/<subset>/<city>/<city>_<seq>_<frame>_camera.json")


def _cityscapes_units(root: Path, subset: str) -> list[Unit]:
    units = []
    for run in list_sequences(root, subset):
        first = run[0]
        camera = find_camera_json(root, subset, first)
        read_camera_json(camera)  # fail early, naming the file
        units.append(Unit(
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
    A root without any of the requested subsets' frame folders raises :class:`DataFormatError` naming the
    root and the expected layout.
    """
    run = PrepareRun.start("cityscapes", root, out, options, CITYSCAPES_LAYOUT)
    root, opt = run.root, run.opt
    if not opt.crop_hood:
        warnings.warn("crop_hood=False: the ego car's hood stays in the images (it does not move with the scene)")
    subsets = [s.strip() for s in split.split(",") if s.strip()]
    val_subsets = [s.strip() for s in (val_split or "").split(",") if s.strip()]
    if not any((root / "leftImg8bit_sequence" / s).is_dir() for s in subsets + val_subsets):
        raise run.no_input(f" for subsets {', '.join(subsets + val_subsets)}")
    train_units = [u for s in subsets for u in _cityscapes_units(root, s)]
    val_units = [u for s in val_subsets for u in _cityscapes_units(root, s)]
    for u in train_units + val_units:
        u.crop_hood = opt.crop_hood
    if val_split is None:
        train_names, val_names = choose_val([u.folder for u in train_units], val_fraction, seed)
    else:
        val_names = [u.folder for u in val_units]
        train_names = [u.folder for u in train_units if u.folder not in set(val_names)]
    units = {u.folder: u for u in train_units + val_units}
    records = run.prepare_units([units[k] for k in sorted(units)], progress)
    return run.finish(records, {k: None for k in train_names}, {k: None for k in val_names})
