"""Reading a prepared folder (written by :mod:`ganvo_lite.prepare`): its manifest, lists, ``cam.txt`` and
the snippet dataset :class:`PreparedSnippetDataset` that training reads.

The format (``ganvo_lite.prepared`` version 1) is described in :mod:`ganvo_lite.prepare`; in short::

    OUT/prepared.json             the manifest, written last (the preparation finished)
    OUT/train.txt, OUT/val.txt    snippet centres, "<folder> <frame id>" per line
    OUT/<folder>/<frame id>.png   kept frames at the prepared size
    OUT/<folder>/cam.txt          3 x 3 K at that size
    OUT/<folder>/poses.txt        camera-2-to-world per kept frame (when the source has poses)
    OUT/<folder>/.done.json       kept frame ids in order (the folder is finished)
"""
from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import numpy as np

from ..errors import DataFormatError
from .dataset import Snippet, SnippetDataset
from .odometry import read_poses

__all__ = ["PREPARED_FORMAT", "FORMAT_VERSION", "MANIFEST_NAME", "DONE_NAME", "read_json", "read_cam", "read_list",
           "read_prepared_manifest", "is_prepared", "PreparedSnippetDataset"]

PREPARED_FORMAT = "ganvo_lite.prepared"
FORMAT_VERSION = 1
MANIFEST_NAME = "prepared.json"
DONE_NAME = ".done.json"


def read_json(path: str | os.PathLike) -> dict:
    """A JSON file of the prepared format; DataFormatError naming it when missing or unreadable."""
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise DataFormatError(path, "file not found") from None
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DataFormatError(path, f"not a readable JSON file ({exc})") from None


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


def read_prepared_manifest(root: str | os.PathLike) -> dict:
    """``prepared.json`` of a prepared folder (DataFormatError if absent: preparation never finished)."""
    path = Path(root) / MANIFEST_NAME
    if not path.is_file():
        raise DataFormatError(path, "no manifest: not a prepared folder, or its preparation never finished "
                                    "(run `python -m ganvo_lite prepare ...` again to resume)")
    manifest = read_json(path)
    if manifest.get("format") != PREPARED_FORMAT:
        raise DataFormatError(path, f"format is {manifest.get('format')!r}, expected {PREPARED_FORMAT!r}")
    if manifest.get("version") != FORMAT_VERSION:
        raise DataFormatError(path, f"format version {manifest.get('version')!r}, this code reads {FORMAT_VERSION}")
    return manifest


def is_prepared(root: str | os.PathLike) -> bool:
    """True when ``root`` holds a finished preparation (its ``prepared.json``)."""
    return (Path(root) / MANIFEST_NAME).is_file()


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
        manifest = read_prepared_manifest(root)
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
        record = read_json(marker)
        frames = list(record["frames"])
        poses = None
        if record.get("has_poses") and load_poses is not False:
            poses = read_poses(folder / "poses.txt")
            if len(poses) != len(frames):
                raise DataFormatError(folder / "poses.txt", f"has {len(poses)} poses for {len(frames)} frames")
        return {"frames": frames, "pos": {f: i for i, f in enumerate(frames)}, "K": read_cam(folder / "cam.txt"),
                "name": record["name"], "sep": record.get("name_sep", " "), "poses": poses}
