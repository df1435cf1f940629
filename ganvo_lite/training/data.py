"""Training and validation data of a run, built from ``cfg.data`` with :class:`SnippetDataset`.

Expected layout under the root (the miniature dataset's, ``python -m ganvo_lite make-mini``)::

    raw/<date>/<date>_drive_<NNNN>_sync/...   KITTI raw drives (training + depth validation)
    odometry/sequences/<NN>/, odometry/poses/  KITTI odometry (held-out sequences for the ATE)
    splits/eigen_{train,val,test}_files.txt   Eigen-style frame lists

* training: snippets around the frames of ``cfg.data.train_split`` (test drives never appear there),
  resized to ``(height, width)``, augmented; or, when ``cfg.data.root`` is a folder written by
  ``python -m ganvo_lite prepare`` (it has ``prepared.json``), the snippets of its ``train.txt``
  (:class:`ganvo_lite.data.prepared.PreparedSnippetDataset`); validation then reads ``cfg.data.val_root``;
* validation, depth: the frames of ``cfg.data.depth_split`` with ground-truth depth at full size:
  ``{"images": (M,3,h,w) tensor at the training size, "gt": list of (H0,W0) arrays}``;
* validation, pose: the held-out odometry sequences ``cfg.data.pose_sequences`` as whole sequences:
  ``[{"name", "images": (M,3,h,w), "poses": (M,4,4) camera-2-to-world}]``.

Validation frames go through the same reader and resizing as training frames (single-frame snippets).
"""
from __future__ import annotations

from pathlib import Path

import torch

from ..config import Config
from ..data.dataset import SnippetDataset
from ..data.prepared import PreparedSnippetDataset, is_prepared
from ..mini import ensure_mini

__all__ = ["data_root", "val_data_root", "CachedSnippetDataset", "MixedSnippets", "mix_in", "build_train_set",
           "build_val_sets", "build_depth_val_set", "build_pose_val_set"]


def data_root(cfg: Config) -> Path:
    """``cfg.data.root``, or the miniature dataset (rendered on first use) when it is empty."""
    if cfg.data.root:
        return Path(cfg.data.root)
    return Path(ensure_mini())


def val_data_root(cfg: Config) -> Path:
    """Root of the held-out data: ``cfg.data.val_root`` when set, else :func:`data_root`."""
    if cfg.data.val_root:
        return Path(cfg.data.val_root)
    root = data_root(cfg)
    if is_prepared(root):
        raise ValueError(f"{root} is a prepared folder (training snippets only): set data.val_root to a root "
                         "with raw/, odometry/ and splits/ for validation (e.g. --set data.val_root=...)")
    return root


class CachedSnippetDataset(SnippetDataset):
    """:class:`SnippetDataset` that keeps every decoded frame in memory after its first read.

    Decoding three PNGs was most of an item's cost (~12 of ~15 ms at 128x416); the miniature
    dataset's frames fit in ~130 MB. Cached arrays are read-only, so a later in-place change would
    fail loudly instead of corrupting the cache. Items stay identical to the uncached dataset's.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._frames: dict[str, object] = {}

    def _read_frame(self, path, s):
        key = str(path)
        img = self._frames.get(key)
        if img is None:
            img = super()._read_frame(path, s)
            img.setflags(write=False)
            self._frames[key] = img
        return img


class MixedSnippets(torch.utils.data.ConcatDataset):
    """Snippets of several datasets in one stream (a shuffled loader mixes them in every batch); forwards
    ``set_epoch`` (the augmentation's per-epoch draws) to the parts that have it. A ``Subset`` part (the
    mixed-in snippets of ``data.mix_root``) has none and keeps its first epoch's draws: that is the recipe
    as it was measured (``research/real_finetune.py``), so the committed real model is what this gives."""

    def set_epoch(self, epoch: int) -> None:
        for d in self.datasets:
            if hasattr(d, "set_epoch"):
                d.set_epoch(epoch)


def _train_snippets(root: Path, cfg: Config):
    d = cfg.data
    common = dict(snippet_length=d.snippet_length, size=(d.height, d.width), augment=d.augment, hflip=d.hflip,
                  max_scale=d.max_scale, seed=cfg.train.seed, load_poses=False)
    if is_prepared(root):
        return PreparedSnippetDataset(root, "train", **common)
    klass = CachedSnippetDataset if d.cache_frames else SnippetDataset
    return klass.from_kitti_raw(root / "raw", root / d.train_split, load_depth=False, **common)


def build_train_set(cfg: Config):
    """The training snippets of ``cfg.data`` (see the module docstring); with ``data.mix_root``, as many
    snippets of that root (evenly spread over its list) in the same stream (:class:`MixedSnippets`)."""
    first = _train_snippets(data_root(cfg), cfg)
    if not cfg.data.mix_root:
        return first
    mix = Path(ensure_mini()) if cfg.data.mix_root == "mini" else Path(cfg.data.mix_root)
    return mix_in(first, _train_snippets(mix, cfg))


def mix_in(first, second) -> MixedSnippets:
    """``first``'s snippets and as many of ``second``'s, evenly spread over it, in one stream."""
    return MixedSnippets([first, torch.utils.data.Subset(second, _spread(len(second), len(first)))])


def _spread(n: int, k: int) -> list[int]:
    """``k`` indices evenly spread over ``range(n)`` (repeating some when ``k`` > ``n``)."""
    return [round(i * (n - 1) / (k - 1)) if k > 1 else 0 for i in range(k)]


def _subsample(n: int, cap: int) -> list[int]:
    """``cap`` evenly spread indices out of ``n`` (all of them when ``cap`` is 0 or >= n)."""
    return list(range(n)) if cap <= 0 or cap >= n else _spread(n, cap)


def build_depth_val_set(cfg: Config) -> dict:
    root, d = val_data_root(cfg), cfg.data
    ds = SnippetDataset.from_kitti_raw(root / "raw", root / d.depth_split, snippet_length=1,
                                       size=(d.height, d.width), load_depth=True, load_poses=False)
    items = [ds[i] for i in _subsample(len(ds), d.val_max_frames)]
    return {"images": torch.stack([it["imgs"][0] for it in items]),
            "gt": [it["depth"][0].numpy() for it in items],
            "names": [it["name"] for it in items]}


def build_pose_val_set(cfg: Config) -> list[dict]:
    root, d = val_data_root(cfg), cfg.data
    out = []
    for name in d.pose_sequences:
        ds = SnippetDataset.from_kitti_odometry(root / "odometry", [name], snippet_length=1,
                                                size=(d.height, d.width), load_poses=True)
        items = [ds[i] for i in range(len(ds))]
        out.append({"name": name,
                    "images": torch.stack([it["imgs"][0] for it in items]),
                    "poses": torch.stack([it["poses"][0] for it in items]).double().numpy()})
    return out


def build_val_sets(cfg: Config) -> dict:
    """``{"depth": ..., "pose": ...}`` (see the module docstring)."""
    return {"depth": build_depth_val_set(cfg), "pose": build_pose_val_set(cfg)}
