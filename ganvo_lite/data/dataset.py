"""The snippet dataset: N-frame windows of a video with intrinsics, for training and evaluation.

An item (a dict) holds

- ``imgs``  ``(N,3,H,W)`` float32 in [0,1], frames in temporal order; the target is ``imgs[N // 2]``;
- ``K``, ``K_inv``  ``(3,3)`` float32 intrinsics for the ``(H,W)`` of ``imgs`` (after resizing/cropping);
- ``depth``  ``(1,H0,W0)`` float32 ground truth of the target at its original size, if the dataset has depth;
- ``poses``  ``(N,4,4)`` float32 ground-truth camera-to-world poses of the frames, if the dataset has poses;
- ``name``  str, e.g. ``"2011_09_26/2011_09_26_drive_0001_sync 0000000005"`` (the target frame).

Pipeline per frame: read (cv2, :func:`ganvo_lite.fileio.read_png`) -> check its size equals the sequence's
first frame -> optional bottom crop (Cityscapes hood) -> resize to ``size`` (``cv2.INTER_AREA`` when shrinking,
``INTER_LINEAR`` when growing; K scaled: fx, cx by W/W0 and fy, cy by H/H0) -> with ``augment``: random
scale-crop (zoom by up to ``max_scale`` then crop back to ``size``; K scaled then cx, cy shifted by the
crop offset) and photometric jitter (brightness, contrast, saturation, gamma), the same for every frame;
with ``hflip`` also a left-right mirror of the whole snippet with probability 1/2 (K: ``cx -> W - 1 - cx``,
poses ``S P S`` with ``S = diag(-1, 1, 1, 1)``), which makes the training motions symmetric in yaw and
sideways translation.

All randomness comes from a ``torch.Generator`` seeded with ``seed + epoch * len(dataset) + index``: an item
depends only on (seed, epoch, index), so training is exactly reproducible and resumable whatever the
number of DataLoader workers. Call :meth:`SnippetDataset.set_epoch` at the start of each epoch.
"""
from __future__ import annotations

import functools
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Sequence

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from ..errors import DataFormatError
from ..fileio import read_png
from ..geometry import crop_intrinsics, flip_intrinsics, scale_intrinsics
from .cityscapes import find_camera_json, hood_rows_kept, list_sequences, read_camera_json
from .kitti import RawDrive
from .odometry import OdometrySequence
from .sequence import read_rgb
from .splits import normalise_drive, read_split

__all__ = ["Snippet", "SnippetDataset", "speeds_from_poses", "snippet_windows", "resize_with_intrinsics", "scale_crop",
           "photometric_jitter", "read_static_frames", "collate_snippets"]

#: ``S = diag(-1, 1, 1, 1)``: a pose P of a snippet is ``S P S`` in its left-right mirror image.
_MIRROR = np.diag([-1.0, 1.0, 1.0, 1.0]).astype(np.float32)


@dataclass
class Snippet:
    """Where to find one snippet.

    Attributes:
        image_paths: N frame files in temporal order (target = the centre one).
        K: ``(3,3)`` intrinsics at the original image size (before ``crop_bottom``).
        name: id of the target frame.
        image_size: ``(H, W)`` every frame must have (the sequence's first frame).
        poses: optional ``(N,4,4)`` camera-to-world poses.
        depth: optional callable returning the target's ``(H0,W0)`` ground-truth depth (metres, 0 = none).
        crop_bottom: rows removed at the bottom before resizing (Cityscapes hood), 0 for KITTI.
        grey: the frames are single-channel PNGs (KITTI odometry cameras 0/1), read replicated to 3 channels.
    """

    image_paths: tuple
    K: np.ndarray
    name: str
    image_size: tuple
    poses: np.ndarray | None = None
    depth: Callable[[], np.ndarray] | None = None
    crop_bottom: int = 0
    grey: bool = False


def snippet_windows(n_frames: int, snippet_length: int, keep: Sequence[bool] | None = None,
                    targets: Iterable[int] | None = None, stride: int = 1) -> list[list[int]]:
    """Frame-index windows of a sequence, each centred on its target.

    Args:
        n_frames: frames in the sequence.
        snippet_length: N (odd).
        keep: ``(n_frames,)`` mask; frames with False (static frames) are skipped, so a window is N
            consecutive *kept* frames.
        targets: target frame indices (default: every kept frame, every ``stride``-th one); targets that
            are not kept or lack N//2 kept neighbours on either side are left out.

    Returns:
        list of windows, each a list of N frame indices in temporal order.
    """
    if snippet_length < 1 or snippet_length % 2 == 0:
        raise ValueError(f"snippet_length must be odd and >= 1, got {snippet_length}")
    keep = np.ones(n_frames, bool) if keep is None else np.asarray(keep, bool)
    if keep.shape != (n_frames,):
        raise ValueError(f"keep must be ({n_frames},), got {keep.shape}")
    kept = np.flatnonzero(keep)
    position = {int(f): p for p, f in enumerate(kept)}
    half = snippet_length // 2
    if targets is None:
        candidates = [int(f) for f in kept[half:len(kept) - half]][::stride]
    else:
        candidates = [int(t) for t in targets]
    windows = []
    for t in candidates:
        p = position.get(t)
        if p is None or p < half or p + half >= len(kept):
            continue
        windows.append([int(f) for f in kept[p - half:p + half + 1]])
    return windows


def resize_with_intrinsics(img: np.ndarray, K: np.ndarray, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Resize ``img (H0,W0,C)`` to ``size = (H, W)`` and scale ``K``: fx, cx by W/W0; fy, cy by H/H0.

    Uses ``cv2.INTER_AREA`` when shrinking (no aliasing), ``cv2.INTER_LINEAR`` otherwise.
    """
    H, W = size
    H0, W0 = img.shape[:2]
    K = np.array(K, dtype=np.float64, copy=True)
    if (H0, W0) == (H, W):
        return img, K
    interp = cv2.INTER_AREA if (H <= H0 and W <= W0) else cv2.INTER_LINEAR
    out = cv2.resize(img, (W, H), interpolation=interp)
    return out, scale_intrinsics(K, W / W0, H / H0)


def scale_crop(imgs: list[np.ndarray], K: np.ndarray, scale: float, top_frac: float, left_frac: float):
    """Zoom all frames by ``scale >= 1`` then crop back to their size at offsets ``round(frac * room)``.

    Returns the frames and ``K`` scaled by the real size ratio and shifted by ``(-left, -top)``.
    """
    H, W = imgs[0].shape[:2]
    Hs, Ws = int(round(H * scale)), int(round(W * scale))
    if (Hs, Ws) == (H, W):
        return imgs, np.array(K, dtype=np.float64, copy=True)
    top, left = int(round(top_frac * (Hs - H))), int(round(left_frac * (Ws - W)))
    K = crop_intrinsics(scale_intrinsics(np.asarray(K, dtype=np.float64), Ws / W, Hs / H), top, left)
    out = [cv2.resize(im, (Ws, Hs), interpolation=cv2.INTER_LINEAR)[top:top + H, left:left + W] for im in imgs]
    return out, K


def photometric_jitter(imgs: torch.Tensor, brightness: float, contrast: float, saturation: float,
                       gamma: float) -> torch.Tensor:
    """One colour change for all frames ``imgs (N,3,H,W)`` in [0,1] (factors 1 = no change).

    brightness scales intensities; contrast scales around the snippet's mean grey; saturation blends
    with each pixel's grey (ITU-R 601 luma); gamma raises to a power; the result is clamped to [0,1].
    Using one mapping for the whole snippet keeps brightness constancy between its frames.
    """
    x = imgs * brightness
    grey_w = torch.tensor([0.299, 0.587, 0.114], dtype=x.dtype).view(1, 3, 1, 1)
    mean_grey = (x * grey_w).sum(1).mean()
    x = (x - mean_grey) * contrast + mean_grey
    grey = (x * grey_w).sum(1, keepdim=True)
    x = grey + (x - grey) * saturation
    return x.clamp(0.0, 1.0) ** gamma


def read_static_frames(source) -> set[tuple[str, str]]:
    """Static frames to drop, as a set of ``(sequence name, frame id)``.

    ``source``: a path to a file or an iterable of lines/tuples. Lines look like SfMLearner's
    ``2011_09_26 2011_09_26_drive_0009_sync 0000000386``, or ``2011_09_26/2011_09_26_drive_0009_sync 0000000386``,
    or for odometry ``09 000123``. Raw drive names are normalised like :func:`.splits.normalise_drive`.
    """
    if source is None:
        return set()
    if isinstance(source, (str, os.PathLike)):
        path = Path(source)
        if not path.is_file():
            raise DataFormatError(path, "static-frames file not found")
        items = [ln for ln in path.read_text().splitlines() if ln.strip()]
    else:
        items = list(source)
    out = set()
    for item in items:
        tokens = item.split() if isinstance(item, str) else [str(t) for t in item]
        if len(tokens) == 3:
            tokens = [f"{tokens[0]}/{tokens[1]}", tokens[2]]
        if len(tokens) != 2:
            raise ValueError(f"static frame entry must be 'sequence frame', got {item!r}")
        seq, frame = tokens
        try:
            seq = normalise_drive(seq)
            frame = f"{int(frame):010d}"
        except ValueError:
            seq, frame = f"{int(seq):02d}", f"{int(frame):06d}"
        out.add((seq, frame))
    return out


def collate_snippets(batch: list[dict]) -> dict:
    """Like the default collate, but entries whose shapes differ (e.g. ``depth`` of drives with different
    image sizes) become lists instead of failing."""
    out = {}
    for key in batch[0]:
        vals = [b[key] for b in batch]
        if isinstance(vals[0], torch.Tensor) and all(v.shape == vals[0].shape for v in vals):
            out[key] = torch.stack(vals)
        else:
            out[key] = vals
    return out


class SnippetDataset(Dataset):
    """N-frame snippets resized to ``size`` with matching intrinsics (see the module docstring).

    Args:
        samples: :class:`Snippet` records, each with ``snippet_length`` frames.
        snippet_length: N, odd (3 for training, 5 for the pose benchmark).
        size: ``(H, W)`` of the returned images.
        augment: random scale-crop and photometric jitter (training only).
        hflip: with ``augment``, mirror half of the snippets left-right (drawn after the other augmentation
            draws, so the scale-crop and jitter of every item are the same with and without it).
        seed: base seed of the per-item generators.
        max_scale: scale-crop zoom up to ``1 + max_scale``.
        brightness, contrast, saturation, gamma: jitter factors drawn uniformly in ``[1 - v, 1 + v]``.
        load_depth: include ``depth``; None = when every sample has a depth source.
        load_poses: include ``poses``; None = when every sample has poses.
    """

    def __init__(self, samples: Sequence[Snippet], snippet_length: int = 3, size: tuple[int, int] = (128, 416),
                 augment: bool = False, *, hflip: bool = False, seed: int = 0, max_scale: float = 0.15,
                 brightness: float = 0.2, contrast: float = 0.2, saturation: float = 0.2, gamma: float = 0.2,
                 load_depth: bool | None = None, load_poses: bool | None = None):
        if snippet_length < 1 or snippet_length % 2 == 0:
            raise ValueError(f"snippet_length must be odd and >= 1, got {snippet_length}")
        if len(size) != 2 or min(size) < 1:
            raise ValueError(f"size must be (H, W) with positive entries, got {size}")
        self.samples = list(samples)
        for s in self.samples:
            if len(s.image_paths) != snippet_length:
                raise ValueError(f"sample {s.name!r} has {len(s.image_paths)} frames, snippet_length is {snippet_length}")
        self.snippet_length = snippet_length
        self.size = (int(size[0]), int(size[1]))
        self.augment = augment
        self.hflip = bool(hflip)
        self.seed = int(seed)
        if not max_scale >= 0:  # also catches NaN
            raise ValueError(f"max_scale must be >= 0 (zoom up to 1 + max_scale), got {max_scale}")
        self.max_scale = float(max_scale)
        self.jitter = dict(brightness=brightness, contrast=contrast, saturation=saturation, gamma=gamma)
        self.epoch = 0
        have_depth = all(s.depth is not None for s in self.samples)
        have_poses = all(s.poses is not None for s in self.samples)
        if load_depth and not have_depth:
            missing = next(s.name for s in self.samples if s.depth is None)
            raise ValueError(f"load_depth=True but sample {missing!r} has no ground-truth depth")
        if load_poses and not have_poses:
            missing = next(s.name for s in self.samples if s.poses is None)
            raise ValueError(f"load_poses=True but sample {missing!r} has no poses")
        self.load_depth = have_depth if load_depth is None else bool(load_depth)
        self.load_poses = have_poses if load_poses is None else bool(load_poses)

    def __len__(self) -> int:
        return len(self.samples)

    def set_epoch(self, epoch: int) -> None:
        """Select the augmentation stream of ``epoch`` (call before iterating an epoch)."""
        self.epoch = int(epoch)

    def generator(self, index: int) -> torch.Generator:
        """The item's generator, seeded with ``seed + epoch * len(self) + index``."""
        return torch.Generator().manual_seed(self.seed + self.epoch * len(self) + int(index))

    def _read_frame(self, path: Path, s: Snippet) -> np.ndarray:
        img = read_rgb(path, grey=s.grey)
        if tuple(img.shape[:2]) != tuple(s.image_size):
            H, W = img.shape[:2]
            raise DataFormatError(path, f"frame is {W}x{H} (WxH) but the sequence's first frame is "
                                        f"{s.image_size[1]}x{s.image_size[0]}")
        if s.crop_bottom:
            img = img[:img.shape[0] - s.crop_bottom]
        return img

    def __getitem__(self, index: int) -> dict:
        if not 0 <= index < len(self):
            raise IndexError(f"index {index} out of range for {len(self)} snippets")
        s = self.samples[index]
        frames, K, flipped = [], None, False
        for p in s.image_paths:
            img, K = resize_with_intrinsics(self._read_frame(Path(p), s), s.K, self.size)
            frames.append(img)
        if self.augment:
            g = self.generator(index)
            u = torch.rand(7, generator=g, dtype=torch.float64).tolist()  # fixed draw order
            frames, K = scale_crop(frames, K, 1.0 + self.max_scale * u[0], u[1], u[2])
            flipped = self.hflip and torch.rand(1, generator=g, dtype=torch.float64).item() < 0.5
            if flipped:
                frames = [np.ascontiguousarray(f[:, ::-1]) for f in frames]
                K = flip_intrinsics(K, self.size[1])
        imgs = torch.from_numpy(np.stack(frames)).permute(0, 3, 1, 2).float() / 255.0  # (N,3,H,W)
        if self.augment:
            j = self.jitter
            factors = [1.0 + v * (2.0 * r - 1.0) for v, r in
                       zip((j["brightness"], j["contrast"], j["saturation"], j["gamma"]), u[3:])]
            imgs = photometric_jitter(imgs, *factors)
        item = {
            "imgs": imgs.contiguous(),
            "K": torch.from_numpy(K).float(),
            "K_inv": torch.from_numpy(np.linalg.inv(K)).float(),
            "name": s.name,
        }
        if self.load_depth:
            item["depth"] = torch.from_numpy(np.asarray(s.depth(), dtype=np.float32))[None]
        if self.load_poses:
            poses = np.asarray(s.poses, dtype=np.float32)
            if flipped:
                poses = _MIRROR @ poses @ _MIRROR
            item["poses"] = torch.from_numpy(np.ascontiguousarray(poses))
        return item

    # ------------------------------------------------------------------------------------------------
    # constructors
    # ------------------------------------------------------------------------------------------------
    @classmethod
    def from_kitti_raw(cls, root: str | os.PathLike, split_file_or_drives, snippet_length: int = 3,
                       size: tuple[int, int] = (128, 416), augment: bool = False, *, min_speed: float | None = None,
                       static_frames=None, stride: int = 1, load_depth: bool | None = None,
                       load_poses: bool | None = None, **kwargs) -> "SnippetDataset":
        """Snippets of KITTI raw drives (camera 2).

        Args:
            root: KITTI raw root (holding ``<date>/<date>_drive_<NNNN>_sync``).
            split_file_or_drives: a split file (:mod:`.splits`; each line names a target frame, which must
                exist) or an iterable of drive names (every frame with a full window is a target,
                every ``stride``-th).
            min_speed: drop frames whose OXTS speed ``|(vf, vl, vu)|`` is below this (m/s).
            static_frames: frames to drop (see :func:`read_static_frames`).

        The other arguments are those of :class:`SnippetDataset`. A drive with fewer frames than ``snippet_length`` raises :class:`DataFormatError`; a drive left
        with too few frames after static-frame removal is skipped with a warning.
        """
        root = Path(root)
        if not root.is_dir():
            raise DataFormatError(root, "KITTI raw root folder not found")
        targets: dict[str, list[str] | None] = {}
        if isinstance(split_file_or_drives, (str, os.PathLike)) and not _looks_like_drive(split_file_or_drives):
            for e in read_split(split_file_or_drives, root=root):
                if e.side != "l":
                    raise DataFormatError(split_file_or_drives, f"entry {e.line()} uses image_03; only image_02 is supported")
                targets.setdefault(e.drive, []).append(e.frame)
        else:
            names = [split_file_or_drives] if isinstance(split_file_or_drives, str) else split_file_or_drives
            targets = {normalise_drive(d): None for d in names}
        static = read_static_frames(static_frames)
        half = snippet_length // 2
        samples = []
        for name, frame_ids in targets.items():
            date, folder = name.split("/")
            drive = RawDrive(root, date, folder)
            n = len(drive)
            if n < snippet_length:
                raise DataFormatError(drive.path, f"sequence has {n} frames, shorter than the snippet length {snippet_length}")
            keep = np.array([(name, f) not in static for f in drive.frames])
            has_oxts = (drive.path / "oxts" / "data").is_dir()
            if min_speed is not None:
                if not has_oxts:
                    raise DataFormatError(drive.path / "oxts", "min_speed needs OXTS data, folder not found")
                keep &= drive.speeds() >= min_speed
            if keep.sum() < snippet_length:
                warnings.warn(f"{drive.path}: only {keep.sum()} moving frames, fewer than {snippet_length}; drive skipped")
                continue
            index_of = {f: i for i, f in enumerate(drive.frames)}
            idx = None if frame_ids is None else [index_of[f] for f in frame_ids]
            windows = snippet_windows(n, snippet_length, keep, idx, stride)
            if frame_ids is not None and len(windows) < len(idx):
                warnings.warn(f"{drive.path}: {len(idx) - len(windows)} split frames are static or lack "
                              f"{half} neighbours on a side; left out")
            poses = drive.poses() if (has_oxts and load_poses is not False) else None
            K = drive.K()
            for w in windows:
                target = drive.frames[w[half]]
                samples.append(Snippet(
                    image_paths=tuple(drive.image_path(i) for i in w), K=K, name=f"{name} {target}",
                    image_size=drive.image_size, poses=None if poses is None else poses[w],
                    depth=functools.partial(drive.depth, target) if drive.has_depth(target) else None))
        return cls(samples, snippet_length, size, augment, load_depth=load_depth, load_poses=load_poses, **kwargs)

    @classmethod
    def from_kitti_odometry(cls, root: str | os.PathLike, sequences: Iterable, snippet_length: int = 3,
                            size: tuple[int, int] = (128, 416), augment: bool = False, *,
                            min_speed: float | None = None, static_frames=None, stride: int = 1,
                            load_poses: bool | None = None, camera: int = 2, **kwargs) -> "SnippetDataset":
        """Snippets of KITTI odometry sequences (``image_<camera>``, default 2: the left colour camera).

        ``camera=0`` reads the grey left camera (the official grey download, e.g. real sequence 07 in
        ``../shared/real``), replicated to 3 channels, with ``K`` from ``P0``. ``poses`` are
        camera-to-world of that camera (:meth:`.OdometrySequence.poses` with ``camera=camera``) when
        ``poses/<NN>.txt`` exists. ``min_speed`` (m/s) uses the ground-truth displacement to the next
        frame over the ``times.txt`` interval (to the previous one for the last frame).
        """
        root = Path(root)
        if not root.is_dir():
            raise DataFormatError(root, "KITTI odometry root folder not found")
        if isinstance(sequences, (int, str)):
            sequences = [sequences]
        static = read_static_frames(static_frames)
        half = snippet_length // 2
        samples = []
        for sq in sequences:
            seq = OdometrySequence(root, sq, camera=camera)
            n = len(seq)
            if n < snippet_length:
                raise DataFormatError(seq.path, f"sequence has {n} frames, shorter than the snippet length {snippet_length}")
            keep = np.array([(seq.name, f) not in static for f in seq.frames])
            poses = seq.poses(camera=camera) if (seq.has_poses() and load_poses is not False) else None
            if min_speed is not None:
                if poses is None:
                    raise DataFormatError(seq.poses_path, "min_speed needs ground-truth poses, file not found")
                keep &= speeds_from_poses(poses, seq.times()) >= min_speed
            if keep.sum() < snippet_length:
                warnings.warn(f"{seq.path}: only {keep.sum()} moving frames, fewer than {snippet_length}; skipped")
                continue
            K = seq.K()
            for w in snippet_windows(n, snippet_length, keep, None, stride):
                samples.append(Snippet(
                    image_paths=tuple(seq.image_path(i) for i in w), K=K, name=f"{seq.name} {seq.frames[w[half]]}",
                    image_size=seq.image_size, poses=None if poses is None else poses[w], grey=seq.grey))
        return cls(samples, snippet_length, size, augment, load_poses=load_poses, **kwargs)

    @classmethod
    def from_cityscapes(cls, root: str | os.PathLike, split: str = "train", snippet_length: int = 3,
                        size: tuple[int, int] = (128, 416), augment: bool = False, *, stride: int = 1,
                        crop_hood: bool = True, **kwargs) -> "SnippetDataset":
        """Snippets of Cityscapes ``leftImg8bit_sequence`` runs, hood cropped (K unchanged by the crop)."""
        half = snippet_length // 2
        samples = []
        for run in list_sequences(root, split):
            if len(run) < snippet_length:
                warnings.warn(f"{run[0].path.parent}: run {run[0].name} has {len(run)} frames, "
                              f"fewer than {snippet_length}; skipped")
                continue
            K = read_camera_json(find_camera_json(root, split, run[0]))
            H, W = read_png(run[0].path).shape[:2]
            crop = H - hood_rows_kept(H) if crop_hood else 0
            for w in snippet_windows(len(run), snippet_length, None, None, stride):
                samples.append(Snippet(image_paths=tuple(run[i].path for i in w), K=K, name=run[w[half]].name,
                                       image_size=(H, W), crop_bottom=crop))
        return cls(samples, snippet_length, size, augment, **kwargs)


def _looks_like_drive(x) -> bool:
    try:
        normalise_drive(str(x))
        return True
    except ValueError:
        return False


def speeds_from_poses(poses: np.ndarray, times: np.ndarray) -> np.ndarray:
    """``(N,)`` m/s: distance to the next frame over the time step (previous frame for the last)."""
    pos = poses[:, :3, 3]
    if len(pos) < 2:
        return np.zeros(len(pos))
    step = np.linalg.norm(np.diff(pos, axis=0), axis=1) / np.maximum(np.diff(times), 1e-9)
    return np.append(step, step[-1])
