"""Running the trained networks: the one inference path of the project.

``python -m ganvo_lite evaluate``, validation during training (:mod:`ganvo_lite.training.validation`),
``python -m ganvo_lite infer`` and notebook 06 all predict through these functions, so a depth map or a
trajectory means the same everywhere.

- :func:`load_frames` reads image files (PNG/JPEG; grey ones are replicated to 3 channels) into
  ``(M, 3, H, W)`` float32 in [0, 1], checking that a sequence has one size.
- :func:`resize_frames` brings frames to the network's input size ``(h, w)`` (``cv2.INTER_AREA`` when
  shrinking, like the training data).
- :func:`predict_depth`: depth in metres (the network's own scale) at each image's input size.
- :func:`predict_pose_vectors` / :func:`predict_snippets` / :func:`predict_trajectory`: the pose net
  over every window of a frame sequence, its 5-frame ATE snippets (chained from 3-frame windows, or
  direct from 5-frame windows) and the full trajectory; :func:`reads_snippets` says whether a net takes
  a given snippet length (a ``pose_input="stacked"`` net reads only its own), :func:`predict_direct_snippets`
  runs the direct set-up where it exists.

Frames may be a tensor ``(M, 3, h, w)`` or any sequence-like object with ``len()`` and indexing that
returns ``(3, h, w)`` tensors (:class:`ImageFiles` over files, :class:`FrameSource` over a dataset), so a
long sequence is read and resized a window at a time and never sits in memory at once.
"""
from __future__ import annotations

import glob
import os
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np
import torch

from . import evaluation as ev
from .data.dataset import resize_with_intrinsics
from .errors import DataFormatError
from .fileio import read_png

__all__ = ["IMAGE_SUFFIXES", "find_images", "read_frame", "load_frames", "resize_frames", "ImageFiles", "FrameSource",
           "predict_depth", "predict_pose_vectors", "predict_snippets", "predict_direct_snippets", "predict_trajectory",
           "reads_snippets", "device_of"]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")  #: what :func:`find_images` picks up in a folder


def find_images(dir_or_glob: str | os.PathLike) -> list[Path]:
    """The image files of a folder (sorted by name) or of a glob pattern (sorted).

    Raises:
        DataFormatError naming the folder/pattern when it holds no image (or does not exist).
    """
    s = os.fspath(dir_or_glob)
    p = Path(s)
    if p.is_dir():
        files = sorted(f for f in p.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES and f.is_file())
        if not files:
            raise DataFormatError(p, f"folder holds no image ({', '.join(IMAGE_SUFFIXES)})")
        return files
    files = sorted(Path(f) for f in glob.glob(s) if Path(f).is_file())
    if not files:
        raise DataFormatError(s, "no image file matches (not a folder, and the pattern matches nothing)")
    return files


def read_frame(path: str | os.PathLike) -> np.ndarray:
    """One image file -> ``(H, W, 3)`` uint8 RGB (grey replicated to 3 channels).

    Raises DataFormatError naming the file when it is missing, undecodable, or not 8-bit.
    """
    img = read_png(path)  # decodes any format cv2 reads; names the file on failure
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    return img


def resize_frames(frames, size: tuple[int, int] | None) -> torch.Tensor:
    """``(M, 3, H, W)`` tensor in [0, 1] (or a list of ``(3, H_i, W_i)``) -> ``(M, 3, h, w)`` at ``size``.

    ``cv2.INTER_AREA`` when shrinking, bilinear when enlarging (as :func:`data.dataset.resize_with_intrinsics`
    does for the training data). ``size=None`` keeps the size (all frames must then share one).
    """
    out = []
    for i, f in enumerate(frames):
        if not isinstance(f, torch.Tensor) or f.dim() != 3 or f.shape[0] != 3:
            shape = tuple(f.shape) if isinstance(f, torch.Tensor) else type(f).__name__
            raise ValueError(f"frames[{i}] must be a (3, H, W) tensor, got {shape}")
        if size is None or tuple(f.shape[1:]) == tuple(size):
            out.append(f.float())
            continue
        h, w = int(size[0]), int(size[1])
        interp = cv2.INTER_AREA if (h <= f.shape[1] and w <= f.shape[2]) else cv2.INTER_LINEAR
        a = cv2.resize(f.permute(1, 2, 0).float().cpu().numpy(), (w, h), interpolation=interp)
        out.append(torch.from_numpy(np.ascontiguousarray(a)).permute(2, 0, 1))
    if not out:
        raise ValueError("frames is empty")
    shapes = {tuple(t.shape) for t in out}
    if len(shapes) != 1:
        raise ValueError(f"frames have different sizes {sorted(shapes)}; pass size=(h, w)")
    return torch.stack(out)


def load_frames(paths: Sequence[str | os.PathLike], size: tuple[int, int] | None = None,
                same_size: bool = True):
    """Read image files -> ``(frames, input sizes [(H_i, W_i)])``, frames float32 in [0, 1].

    Args:
        paths: image files (:func:`find_images`).
        size: the network's input size ``(h, w)`` to resize to; ``None`` keeps the files' size.
        same_size: require every file to have the size of the first (a frame sequence); the error
            names the first file that differs. Then (or when ``size`` is given) frames is one
            ``(M, 3, h, w)`` tensor; otherwise a list of ``(3, H_i, W_i)`` tensors.
    Raises:
        DataFormatError naming the file (unreadable, or of another size when ``same_size``).
    """
    frames, sizes = [], []
    for p in paths:
        img = read_frame(p)
        if same_size and sizes and img.shape[:2] != sizes[0]:
            raise DataFormatError(p, f"image is {img.shape[1]}x{img.shape[0]} (WxH) but the sequence's first "
                                     f"image {Path(paths[0]).name} is {sizes[0][1]}x{sizes[0][0]}")
        sizes.append(tuple(img.shape[:2]))
        if size is not None:  # the training data's resize (uint8, INTER_AREA when shrinking)
            img = resize_with_intrinsics(img, np.eye(3), size)[0]
        frames.append(torch.from_numpy(np.ascontiguousarray(img)).permute(2, 0, 1).float() / 255.0)
    if not frames:
        raise ValueError("paths is empty: no image to read")
    if size is None and len(set(sizes)) > 1:
        return frames, sizes
    return torch.stack(frames), sizes


class ImageFiles:
    """Sequence-like view of image files: ``files[i]`` = frame i as ``(3, h, w)`` float32 in [0, 1].

    Reads a file when asked (a long sequence never sits in memory), resized to ``size`` (the
    network's ``(h, w)``; ``None`` keeps the file's size). Every file must have the size of the first
    (:attr:`input_size`, ``(H, W)``): a :class:`DataFormatError` names the first file that differs.
    """

    def __init__(self, paths: Sequence[str | os.PathLike], size: tuple[int, int] | None = None):
        self.paths = [Path(p) for p in paths]
        if not self.paths:
            raise ValueError("paths is empty: no image to read")
        self.size = None if size is None else (int(size[0]), int(size[1]))
        self.input_size = tuple(read_frame(self.paths[0]).shape[:2])

    def __len__(self) -> int:
        return len(self.paths)

    def read(self, i: int) -> np.ndarray:
        """Frame i at its file's size, ``(H, W, 3)`` uint8 (size checked against the first file)."""
        img = read_frame(self.paths[i])
        if img.shape[:2] != self.input_size:
            raise DataFormatError(self.paths[i], f"image is {img.shape[1]}x{img.shape[0]} (WxH) but the sequence's "
                                                 f"first image {self.paths[0].name} is "
                                                 f"{self.input_size[1]}x{self.input_size[0]}")
        return img

    def __getitem__(self, i: int) -> torch.Tensor:
        img = self.read(i)
        if self.size is not None:  # the training data's resize (uint8, INTER_AREA when shrinking)
            img = resize_with_intrinsics(img, np.eye(3), self.size)[0]
        return torch.from_numpy(np.ascontiguousarray(img)).permute(2, 0, 1).float() / 255.0


class FrameSource:
    """Sequence-like view of a one-frame-per-item dataset: ``src[i]`` = ``dataset[i]["imgs"][0]`` ``(3, h, w)``.

    Lets the pose functions read a long sequence (thousands of frames) a window at a time.
    """

    def __init__(self, dataset):
        self.dataset = dataset

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, i: int) -> torch.Tensor:
        return self.dataset[i]["imgs"][0]


def device_of(net) -> torch.device:
    """The device of ``net``'s first parameter (the CPU for a network without parameters)."""
    p = next(net.parameters(), None)
    return p.device if p is not None else torch.device("cpu")


@torch.no_grad()
def predict_depth(depth_net, images, size: tuple[int, int] | None = None, batch_size: int = 16,
                  out_size: str = "input") -> list[np.ndarray]:
    """Depth in metres (the network's scale) of every image.

    Args:
        depth_net: the depth network (put in eval mode here; runs on its own device).
        images: ``(M, 3, H, W)`` tensor in [0, 1] or a list of ``(3, H_i, W_i)`` tensors.
        size: the network's input size ``(h, w)``; images are resized to it (``None``: fed as they are).
        out_size: ``"input"``: each map resized (bilinear) back to its image's ``(H_i, W_i)``;
            ``"net"``: left at the network's ``(h, w)``.
    Returns:
        list of M ``(H_i, W_i)`` (or ``(h, w)``) float32 arrays, metres > 0.
    """
    if out_size not in ("input", "net"):
        raise ValueError(f"out_size must be 'input' or 'net', got {out_size!r}")
    depth_net.eval()
    device = device_of(depth_net)
    n = len(images)
    out = []
    for i in range(0, n, batch_size):
        chunk = [images[j] for j in range(i, min(i + batch_size, n))]
        x = resize_frames(chunk, size)
        d = depth_net(x.to(device))
        d = d[0] if isinstance(d, (list, tuple)) else d  # multi-scale output: the finest
        for img, dj in zip(chunk, d[:, 0].float().cpu().numpy()):
            if out_size == "input":
                dj = ev.resize_depth(dj, tuple(img.shape[1:])).astype(np.float32)
            out.append(dj)
    return out


def reads_snippets(pose_net, num_frames: int) -> bool:
    """Whether ``pose_net`` takes ``num_frames``-frame snippets: :meth:`PoseRegressor.reads` (a
    ``pose_input="stacked"`` net reads only its own length), True for a module without that method."""
    reads = getattr(pose_net, "reads", None)
    return True if reads is None else bool(reads(num_frames))


@torch.no_grad()
def predict_pose_vectors(pose_net, frames, snippet_length: int = 3, size: tuple[int, int] | None = None,
                         batch_size: int = 16, stride: int = 1) -> np.ndarray:
    """The pose net on every ``snippet_length``-frame window of a sequence.

    Args:
        pose_net: the pose network (eval mode set here).
        frames: ``(M, 3, h, w)`` tensor or a sequence-like of ``(3, h, w)`` tensors (:class:`FrameSource`).
        snippet_length: L, odd >= 3 (3: the training window; 5: the paper's Table I set-up).
        size: resize frames to this ``(h, w)`` first (``None``: already at the network's size).
        stride: run only the windows starting at ``0, stride, 2*stride, ...`` (1: every window).
    Returns:
        ``(ceil((M-L+1)/stride), L-1, 6)`` float64 ``T_tgt_to_src`` vectors (window k = frames k..k+L-1,
        target k+L//2).
    """
    M, L = len(frames), int(snippet_length)
    if L < 3 or L % 2 == 0:
        raise ValueError(f"snippet_length must be odd and >= 3, got {L}")
    if M < L:
        raise ValueError(f"a sequence of {M} frames has no {L}-frame window")
    pose_net.eval()
    device = device_of(pose_net)
    cache: dict[int, torch.Tensor] = {}  # each frame read and resized once; dropped when passed

    def frame(i: int) -> torch.Tensor:
        if i not in cache:
            cache[i] = resize_frames([frames[i]], size)[0]
        return cache[i]

    starts = list(range(0, M - L + 1, int(stride)))
    vecs = []
    for b0 in range(0, len(starts), batch_size):
        ks = starts[b0:b0 + batch_size]
        snip = torch.stack([torch.stack([frame(k + j) for j in range(L)]) for k in ks])  # (b, L, 3, h, w)
        vecs.append(pose_net(snip.to(device)).double().cpu())
        for i in [i for i in cache if i <= ks[-1]]:  # the next batch starts after ks[-1]
            del cache[i]
    return torch.cat(vecs).numpy()


def predict_snippets(pose_net, frames, snippet_length: int = 3, ate_length: int = ev.ATE_SNIPPET_LENGTH,
                     size: tuple[int, int] | None = None, batch_size: int = 16, stride: int = 1) -> np.ndarray:
    """Predicted ``ate_length``-frame snippets (poses relative to each snippet's first frame).

    ``snippet_length == ate_length`` (e.g. 5): the net's own 5-frame output, the paper's Table I
    set-up. ``snippet_length < ate_length`` (3, the training window): the net runs on every 3-frame
    window and consecutive motions are chained into 5-frame snippets (:func:`evaluation.snippets_for_ate`).

    ``stride`` (direct case only): only the snippets starting at ``0, stride, ...`` (pass the same
    stride to :func:`evaluation.sequence_ate`).

    Returns:
        ``(M-N+1, N, 4, 4)`` float64 (``ceil((M-N+1)/stride)`` snippets with a stride), N = ``ate_length``.
    """
    if stride != 1 and snippet_length != ate_length:
        raise ValueError("stride needs snippet_length == ate_length (chained snippets need every window)")
    vecs = predict_pose_vectors(pose_net, frames, snippet_length, size, batch_size, stride)
    return ev.snippets_for_ate(ev.snippet_poses_from_vectors(vecs), ate_length)


def predict_direct_snippets(pose_net, frames, train_length: int = 3, ate_length: int = ev.ATE_SNIPPET_LENGTH,
                            batch_size: int = 16, stride: int = 1):
    """The net run on ``ate_length``-frame snippets directly, in the form
    :func:`evaluation.sequence_pose_measures` takes as ``direct_snippets``: ``None`` when
    ``train_length == ate_length`` (the chained windows already are that set-up), ``False`` when the net
    cannot read ``ate_length`` frames (:func:`reads_snippets`: a stacked net), else
    :func:`predict_snippets`' ``(ceil((M-N+1)/stride), N, 4, 4)``."""
    if train_length == ate_length:
        return None
    if not reads_snippets(pose_net, ate_length):
        return False
    return predict_snippets(pose_net, frames, ate_length, ate_length, batch_size=batch_size, stride=stride)


def predict_trajectory(pose_net, frames, snippet_length: int = 3, size: tuple[int, int] | None = None,
                       batch_size: int = 16) -> np.ndarray:
    """Full trajectory of a frame sequence: ``(M, 4, 4)`` camera-to-world poses, frame 0 = identity.

    Each motion j -> j+1 comes from the window centred on frame j (:func:`evaluation.trajectory_from_snippets`);
    the scale is the network's (align before comparing with a ground truth).
    """
    vecs = predict_pose_vectors(pose_net, frames, snippet_length, size, batch_size)
    return ev.trajectory_from_snippets(ev.snippet_poses_from_vectors(vecs))
