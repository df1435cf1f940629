"""Evaluation: Eigen-split depth metrics, the 5-frame ATE, KITTI odometry errors, trajectory files.

Every number here is meant to be comparable with the published tables of GANVO (Tables I and II),
so each protocol follows the public evaluation code it comes from:

- **Depth** (Eigen et al. split, as in SfMLearner / monodepth2): ground truth valid in
  ``(MIN_DEPTH, cap)`` with ``cap`` = 80 m (or 50 m for the "cap 50m" rows), Garg crop, prediction
  resized to the ground-truth size (bilinear), scaled per image by ``median(gt) / median(pred)``,
  clamped to ``[MIN_DEPTH, cap]``; the seven metrics are averaged over images.
- **ATE** (SfMLearner's 5-frame protocol): every 5-frame snippet of a sequence is expressed
  relative to its first frame; the prediction is shifted so the first positions coincide, scaled by
  the least-squares factor ``sum(gt . pred) / sum(pred^2)``, and the error is
  ``sqrt(sum |scale * pred - gt|^2) / N`` -- divided by N (not sqrt(N)), exactly as the published
  numbers were computed. Sequences report mean +- std (population std) over all snippets.
- **Odometry** (KITTI devkit): sub-trajectories of 100..800 m starting every 10 frames,
  translation error in % of the length and rotation error in deg per 100 m. Monocular predictions
  have no scale: they are aligned first (default: one least-squares scale on the positions, both
  trajectories anchored at their first frame; ``align="sim3"`` uses Umeyama's 7-DoF fit).

All functions take numpy arrays or torch tensors and return numpy arrays / Python floats.
Poses are 4x4 camera-to-world matrices (``T_w_cam``: they map camera points into the world), the
convention of the KITTI odometry ``poses/<NN>.txt`` files.
"""
from __future__ import annotations

import math
import os
from typing import Iterable, Sequence

import cv2
import numpy as np

from .fileio import atomic_write

# ---------------------------------------------------------------------------------------------
# Protocol constants (named once; every function below reads them from here)
# ---------------------------------------------------------------------------------------------
MIN_DEPTH = 1e-3                      #: metres; ground truth at or below this is "no measurement"
DEPTH_CAP = 80.0                      #: metres; the standard Eigen-split cap (Table II, upper rows)
DEPTH_CAP_GARG = 50.0                 #: metres; the cap of Garg et al. (Table II, "cap 50m" rows)
#: Garg crop as fractions of the ground-truth size: rows [top, bottom), columns [left, right).
GARG_CROP = (0.40810811, 0.99189189, 0.03594771, 0.96405229)
DELTA_BASE = 1.25                     #: threshold accuracy a_k = share of max(g/p, p/g) < 1.25^k
DEPTH_METRICS = ("abs_rel", "sq_rel", "rmse", "rmse_log", "a1", "a2", "a3")  #: Table II columns
ATE_SNIPPET_LENGTH = 5                #: frames per snippet in the ATE benchmark (Table I)
ODOMETRY_LENGTHS = (100, 200, 300, 400, 500, 600, 700, 800)  #: metres, KITTI devkit segments
ODOMETRY_STEP = 10                    #: frames between segment starts (devkit ``step_size``)

__all__ = [
    "MIN_DEPTH", "DEPTH_CAP", "DEPTH_CAP_GARG", "GARG_CROP", "DEPTH_METRICS", "ATE_SNIPPET_LENGTH",
    "ODOMETRY_LENGTHS", "ODOMETRY_STEP",
    "depth_errors", "garg_crop_box", "depth_eval_mask", "resize_depth", "evaluate_depth",
    "depth_error_image", "snippet_ate", "gt_snippet_positions", "snippets_from_trajectory",
    "snippets_for_ate", "sequence_ate",
    "snippet_poses_from_vectors", "snippet_positions_from_vectors", "integrate_relative_poses",
    "relative_poses", "trajectory_from_snippets", "umeyama_alignment", "align_trajectory",
    "odometry_errors", "relative_pose_error", "frame_yaws", "yaw_errors", "path_length", "matrix_to_quaternion",
    "quaternion_to_matrix", "write_kitti_trajectory", "read_kitti_trajectory",
    "write_tum_trajectory", "read_tum_trajectory", "constant_depth_baseline",
    "constant_velocity_baseline", "constant_velocity_snippets", "format_depth_table",
    "format_ate_table", "format_pose_table", "PAPER_DEPTH_ROWS", "PAPER_ATE_ROWS",
]

# Published numbers (GANVO paper, KITTI; Table II cap 80 m / cap 50 m, Table I ATE seq 09 / 10).
PAPER_DEPTH_ROWS = {
    "SfM-Learner (paper, KITTI)": (0.183, 1.595, 6.709, 0.270, 0.734, 0.902, 0.959),
    "GeoNet (paper, KITTI)": (0.155, 1.296, 5.857, 0.233, 0.793, 0.931, 0.973),
    "GANVO (paper, KITTI)": (0.150, 1.141, 5.448, 0.216, 0.808, 0.939, 0.975),
    "GANVO cap 50m (paper, KITTI)": (0.137, 0.892, 3.671, 0.201, 0.867, 0.970, 0.983),
}
PAPER_ATE_ROWS = {  # method -> {sequence: (mean, std)}
    "ORB-SLAM (paper, KITTI)": {"09": (0.014, 0.008), "10": (0.012, 0.011)},
    "SfM-Learner (paper, KITTI)": {"09": (0.016, 0.009), "10": (0.013, 0.009)},
    "GeoNet (paper, KITTI)": {"09": (0.012, 0.007), "10": (0.012, 0.009)},
    "GANVO (paper, KITTI)": {"09": (0.009, 0.005), "10": (0.010, 0.013)},
}


# ---------------------------------------------------------------------------------------------
# Input handling
# ---------------------------------------------------------------------------------------------
def _np(x, name: str, dtype=np.float64) -> np.ndarray:
    """numpy copy of an array-like or torch tensor (detached, on the CPU) as ``dtype``."""
    if hasattr(x, "detach"):  # torch.Tensor without importing torch here
        x = x.detach().cpu().numpy()
    try:
        return np.asarray(x, dtype=dtype)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name} must be numeric array-like, got {type(x).__name__}: {e}") from None


def _image_list(images, name: str) -> list[np.ndarray]:
    """A list of (H, W) depth maps from a list/tuple or an (N, H, W) / (N, 1, H, W) array."""
    if isinstance(images, (list, tuple)):
        out = [_np(im, f"{name}[{i}]") for i, im in enumerate(images)]
    else:
        arr = _np(images, name)
        if arr.ndim == 4 and arr.shape[1] == 1:
            arr = arr[:, 0]
        if arr.ndim != 3:
            raise ValueError(f"{name} must be a list of (H, W) maps or an (N, H, W) array, got shape {arr.shape}")
        out = list(arr)
    for i, im in enumerate(out):
        if im.ndim == 3 and im.shape[0] == 1:
            out[i] = im = im[0]
        if im.ndim != 2:
            raise ValueError(f"{name}[{i}] must be an (H, W) depth map, got shape {im.shape}")
    return out


def _poses(poses, name: str) -> np.ndarray:
    """(N, 4, 4) float64 from (N, 4, 4) or (N, 3, 4) poses."""
    T = _np(poses, name)
    if T.ndim != 3 or T.shape[1:] not in ((4, 4), (3, 4)):
        raise ValueError(f"{name} must be (N, 4, 4) or (N, 3, 4) poses, got shape {T.shape}")
    if T.shape[1] == 3:
        T = np.concatenate([T, np.broadcast_to([[[0.0, 0.0, 0.0, 1.0]]], (len(T), 1, 4))], axis=1)
    if not np.all(np.isfinite(T)):
        bad = int(np.flatnonzero(~np.isfinite(T).reshape(len(T), -1).all(1))[0])
        raise ValueError(f"{name}[{bad}] contains NaN or inf")
    return T


def _inv(T: np.ndarray) -> np.ndarray:
    """Inverse of rigid 4x4 transforms (..., 4, 4) via [R^T | -R^T t] (exact for rotations)."""
    R, t = T[..., :3, :3], T[..., :3, 3:]
    out = np.zeros_like(T)
    out[..., :3, :3] = np.swapaxes(R, -1, -2)
    out[..., :3, 3:] = -np.swapaxes(R, -1, -2) @ t
    out[..., 3, 3] = 1.0
    return out


# ---------------------------------------------------------------------------------------------
# Depth (Table II)
# ---------------------------------------------------------------------------------------------
def depth_errors(gt, pred) -> dict[str, float]:
    """The seven Eigen depth metrics over matching 1-D arrays of valid pixels.

    Args:
        gt: ``(M,)`` ground-truth depths in metres, all > 0.
        pred: ``(M,)`` predicted depths (already scaled/clamped), all > 0.
    Returns:
        dict ``abs_rel, sq_rel, rmse, rmse_log, a1, a2, a3`` (Python floats).
    """
    gt, pred = _np(gt, "gt").ravel(), _np(pred, "pred").ravel()
    if gt.shape != pred.shape:
        raise ValueError(f"gt and pred must have the same number of pixels, got {gt.shape} and {pred.shape}")
    if gt.size == 0:
        raise ValueError("gt is empty: no valid pixels to evaluate")
    for name, a in (("gt", gt), ("pred", pred)):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} contains NaN or inf")
        if np.any(a <= 0):
            raise ValueError(f"{name} must be > 0 everywhere (got min {a.min():.3g})")
    thresh = np.maximum(gt / pred, pred / gt)
    return {
        "abs_rel": float(np.mean(np.abs(gt - pred) / gt)),
        "sq_rel": float(np.mean((gt - pred) ** 2 / gt)),
        "rmse": float(np.sqrt(np.mean((gt - pred) ** 2))),
        "rmse_log": float(np.sqrt(np.mean((np.log(gt) - np.log(pred)) ** 2))),
        "a1": float(np.mean(thresh < DELTA_BASE)),
        "a2": float(np.mean(thresh < DELTA_BASE ** 2)),
        "a3": float(np.mean(thresh < DELTA_BASE ** 3)),
    }


def garg_crop_box(height: int, width: int) -> tuple[int, int, int, int]:
    """Garg crop ``(top, bottom, left, right)``: rows ``top:bottom``, columns ``left:right`` (ends excluded).

    Fractions of the ground-truth size truncated to int, as the public code does
    (``np.array([...]).astype(np.int32)``). For 375 x 1242: ``(153, 371, 44, 1197)``.
    """
    top, bottom, left, right = GARG_CROP
    return int(top * height), int(bottom * height), int(left * width), int(right * width)


def depth_eval_mask(gt, cap: float = DEPTH_CAP, crop: str | None = "garg", min_depth: float = MIN_DEPTH) -> np.ndarray:
    """Boolean ``(H, W)`` mask of evaluated pixels: ``min_depth < gt < cap`` inside the crop.

    The public evaluation code uses open bounds on both sides (``gt > 1e-3`` and ``gt < 80``),
    so a ground truth of exactly ``cap`` metres is not evaluated; we do the same.
    ``crop``: ``"garg"`` (Table II) or ``None`` (whole image).
    """
    gt = _np(gt, "gt")
    if gt.ndim != 2:
        raise ValueError(f"gt must be an (H, W) depth map, got shape {gt.shape}")
    mask = (gt > min_depth) & (gt < cap)
    if crop == "garg":
        top, bottom, left, right = garg_crop_box(*gt.shape)
        box = np.zeros_like(mask)
        box[top:bottom, left:right] = True
        mask &= box
    elif crop is not None:
        raise ValueError(f"crop must be 'garg' or None, got {crop!r}")
    return mask


def resize_depth(pred, shape: tuple[int, int]) -> np.ndarray:
    """Bilinear resize of an ``(h, w)`` depth map to ``shape = (H, W)`` (like the public code's cv2.resize)."""
    pred = _np(pred, "pred")
    if pred.ndim != 2:
        raise ValueError(f"pred must be an (h, w) depth map, got shape {pred.shape}")
    H, W = int(shape[0]), int(shape[1])
    if pred.shape == (H, W):
        return pred
    # cv2 interpolates float32 (like the public code, which resizes float32 network outputs)
    return cv2.resize(pred.astype(np.float32), (W, H), interpolation=cv2.INTER_LINEAR).astype(np.float64)


def evaluate_depth(gt_depths, pred_depths, cap: float = DEPTH_CAP, median_scaling: bool = True,
                   crop: str | None = "garg", min_depth: float = MIN_DEPTH) -> dict:
    """Eigen-protocol depth evaluation of a set of images (Table II).

    For every image i: resize ``pred_depths[i]`` to the size of ``gt_depths[i]``; keep pixels with
    ``min_depth < gt < cap`` inside the Garg crop; if ``median_scaling``, multiply the prediction by
    ``median(gt) / median(pred)`` over those pixels (``median_scaling=False`` for metric depth);
    clamp to ``[min_depth, cap]``; compute :func:`depth_errors`. Metrics are averaged over images.

    Args:
        gt_depths: list of ``(H_i, W_i)`` ground-truth maps in metres (0 = no measurement) or an
            ``(N, H, W)`` / ``(N, 1, H, W)`` array/tensor.
        pred_depths: the same number of ``(h, w)`` predicted depth maps (any resolution).
    Returns:
        dict with the mean of each metric (``abs_rel`` ... ``a3``), ``num_images``, ``cap``,
        ``median_scaling``, ``scale_median`` / ``scale_std`` (spread of the per-image factors,
        1.0 / 0.0 without scaling) and ``per_image`` (list of per-image metric dicts with ``scale``
        and ``num_pixels``).
    Raises:
        ValueError naming the image index for a count mismatch, an image with no valid ground
        truth, or a prediction with NaN/inf or a non-positive median.
    """
    gts = _image_list(gt_depths, "gt_depths")
    preds = _image_list(pred_depths, "pred_depths")
    if len(gts) != len(preds):
        raise ValueError(f"gt_depths has {len(gts)} images but pred_depths has {len(preds)}")
    if not gts:
        raise ValueError("gt_depths is empty: nothing to evaluate")
    per_image = []
    for i, (gt, pred) in enumerate(zip(gts, preds)):
        if not np.all(np.isfinite(pred)):
            raise ValueError(f"pred_depths[{i}] contains {int(np.sum(~np.isfinite(pred)))} NaN/inf values")
        pred = resize_depth(pred, gt.shape)
        mask = depth_eval_mask(gt, cap=cap, crop=crop, min_depth=min_depth)
        if not mask.any():
            raise ValueError(f"gt_depths[{i}] has no valid depth in ({min_depth:g}, {cap:g}) m"
                             f"{' inside the Garg crop' if crop else ''}")
        g, p = gt[mask], pred[mask]
        scale = 1.0
        if median_scaling:
            med = np.median(p)
            if not med > 0:
                raise ValueError(f"pred_depths[{i}]: median prediction over valid pixels is {med:.3g}; depth must be > 0")
            scale = float(np.median(g) / med)
        p = np.clip(p * scale, min_depth, cap)
        per_image.append(dict(depth_errors(g, p), scale=scale, num_pixels=int(mask.sum())))
    scales = np.array([r["scale"] for r in per_image])
    result = {k: float(np.mean([r[k] for r in per_image])) for k in DEPTH_METRICS}
    result.update(num_images=len(per_image), cap=float(cap), median_scaling=bool(median_scaling),
                  scale_median=float(np.median(scales)), scale_std=float(np.std(scales / np.median(scales))),
                  per_image=per_image)
    return result


def depth_error_image(gt, pred, cap: float = DEPTH_CAP, median_scaling: bool = True,
                      crop: str | None = "garg") -> np.ndarray:
    """Per-pixel absolute relative error ``|g - p| / g`` as an ``(H, W)`` map (NaN where not evaluated).

    The prediction goes through the same resize / median scaling / clamp as :func:`evaluate_depth`;
    this is for pictures (``viz.error_map``), not for tables.
    """
    gt = _image_list([gt], "gt")[0]
    pred = resize_depth(_image_list([pred], "pred")[0], gt.shape)
    mask = depth_eval_mask(gt, cap=cap, crop=crop)
    if not mask.any():
        raise ValueError(f"gt has no valid depth in ({MIN_DEPTH:g}, {cap:g}) m")
    scale = float(np.median(gt[mask]) / np.median(pred[mask])) if median_scaling else 1.0
    p = np.clip(pred * scale, MIN_DEPTH, cap)
    err = np.full(gt.shape, np.nan)
    err[mask] = np.abs(gt[mask] - p[mask]) / gt[mask]
    return err


# ---------------------------------------------------------------------------------------------
# 5-frame ATE (Table I)
# ---------------------------------------------------------------------------------------------
def snippet_ate(gt_xyz, pred_xyz) -> float:
    """ATE of one snippet, SfMLearner protocol (divides by N).

    Both position sets are relative to the snippet's first frame. The prediction is shifted so the
    first positions coincide, scaled by ``s = sum(gt . pred) / sum(pred^2)``, and
    ``ate = sqrt(sum_i |s * pred_i - gt_i|^2) / N``. A prediction with no motion (all positions
    equal) gets ``s = 0`` (every scale fits it equally badly), so with
    ``gt[0] = 0`` its ATE is ``sqrt(sum |gt|^2) / N`` -- a number, never NaN.

    Args:
        gt_xyz: ``(N, 3)`` ground-truth camera positions.
        pred_xyz: ``(N, 3)`` predicted camera positions (any scale).
    """
    gt, pred = _np(gt_xyz, "gt_xyz"), _np(pred_xyz, "pred_xyz")
    if gt.ndim != 2 or gt.shape[1] != 3 or pred.shape != gt.shape:
        raise ValueError(f"gt_xyz and pred_xyz must both be (N, 3), got {gt.shape} and {pred.shape}")
    if not (np.all(np.isfinite(gt)) and np.all(np.isfinite(pred))):
        raise ValueError("gt_xyz or pred_xyz contains NaN or inf")
    moved = np.abs(pred - pred[0]).max() > 1e-12 * (1.0 + np.abs(pred).max())
    pred = pred + (gt[0] - pred[0])
    # No motion: the least-squares scale would fit rounding noise (or divide 0 by 0); use 0.
    scale = np.sum(gt * pred) / np.sum(pred ** 2) if moved and np.sum(pred ** 2) > 0 else 0.0
    return float(np.sqrt(np.sum((scale * pred - gt) ** 2)) / len(gt))


def gt_snippet_positions(gt_poses, snippet_length: int = ATE_SNIPPET_LENGTH) -> np.ndarray:
    """Ground-truth positions of every snippet of a sequence, each relative to its own first frame.

    Snippet k covers frames ``k .. k+N-1`` (k = 0 .. M-N: the targets ``N//2 .. M-1-N//2`` of the
    public protocol); position j is the translation of ``inv(P_k) @ P_{k+j}``.

    Args:
        gt_poses: ``(M, 4, 4)`` (or ``(M, 3, 4)``) camera-to-world poses of the sequence.
    Returns:
        ``(M-N+1, N, 3)``.
    """
    return snippets_from_trajectory(gt_poses, snippet_length, name="gt_poses")[..., :3, 3]


def snippets_from_trajectory(poses, snippet_length: int = ATE_SNIPPET_LENGTH, name: str = "poses") -> np.ndarray:
    """Cut a trajectory into its overlapping snippets: ``out[k, j] = inv(P_k) @ P_{k+j}``.

    Args:
        poses: ``(M, 4, 4)`` camera-to-world poses.
    Returns:
        ``(M-N+1, N, 4, 4)`` poses relative to each snippet's first frame.
    """
    P = _poses(poses, name)
    N = int(snippet_length)
    if N < 2 or len(P) < N:
        raise ValueError(f"{name} has {len(P)} frames; need at least snippet_length={N} (>= 2)")
    S = len(P) - N + 1
    idx = np.arange(S)[:, None] + np.arange(N)[None, :]          # (S, N) frame indices
    return _inv(P[:S])[:, None] @ P[idx]                           # (S, N, 4, 4)


def snippets_for_ate(net_snippets, snippet_length: int = ATE_SNIPPET_LENGTH) -> np.ndarray:
    """Predicted ATE snippets from the pose net's own snippets (every window of a sequence, in order).

    A net that sees ``snippet_length`` frames (SfMLearner's set-up) is evaluated on its own output:
    returned unchanged. A net trained on shorter windows (GANVO trains on 3 frames) gives the motion
    between consecutive frames (:func:`trajectory_from_snippets`), which is chained over every
    ``snippet_length``-frame window (:func:`snippets_from_trajectory`).

    Args:
        net_snippets: ``(M-L+1, L, 4, 4)`` from :func:`snippet_poses_from_vectors` (L = net window).
    Returns:
        ``(M-N+1, N, 4, 4)``, N = ``snippet_length``.
    """
    Q = _np(net_snippets, "net_snippets")
    if Q.ndim != 4 or Q.shape[2:] != (4, 4):
        raise ValueError(f"net_snippets must be (S, L, 4, 4), got shape {Q.shape}")
    if Q.shape[1] == snippet_length:
        return Q
    return snippets_from_trajectory(trajectory_from_snippets(Q), snippet_length, name="trajectory")


def sequence_ate(gt_poses, pred_snippets, snippet_length: int | None = None) -> dict:
    """ATE mean +- std over all snippets of one sequence (Table I).

    Args:
        gt_poses: ``(M, 4, 4)`` ground-truth camera-to-world poses of the whole sequence.
        pred_snippets: ``(M-N+1, N, 3)`` predicted positions of snippet k (frames k..k+N-1, relative
            to frame k), e.g. from :func:`snippet_positions_from_vectors`; or ``(M-N+1, N, 4, 4)`` poses.
        snippet_length: N; default: read from ``pred_snippets``.
    Returns:
        dict ``mean``, ``std`` (population std, as published), ``num_snippets``, ``per_snippet`` (list).
    """
    pred = _np(pred_snippets, "pred_snippets")
    if pred.ndim == 4 and pred.shape[2:] == (4, 4):
        pred = pred[..., :3, 3]
    if pred.ndim != 3 or pred.shape[2] != 3:
        raise ValueError(f"pred_snippets must be (S, N, 3) positions or (S, N, 4, 4) poses, got {pred.shape}")
    N = pred.shape[1] if snippet_length is None else int(snippet_length)
    gt = gt_snippet_positions(gt_poses, N)
    if pred.shape[:2] != gt.shape[:2]:
        raise ValueError(f"pred_snippets has shape {pred.shape} but the ground truth gives {gt.shape[0]} "
                         f"snippets of {N} frames ({gt.shape[0] + N - 1} poses)")
    errs = np.array([snippet_ate(g, p) for g, p in zip(gt, pred)])
    return {"mean": float(errs.mean()), "std": float(errs.std()), "num_snippets": int(len(errs)),
            "per_snippet": errs.tolist()}


def snippet_poses_from_vectors(pose_vecs, rotation: str = "euler") -> np.ndarray:
    """Camera poses of a snippet relative to its first frame, from the pose net's T_tgt_to_src vectors.

    The pose net returns, for a snippet of N frames with the target at the centre ``c = N//2``, one
    6-vector per source in temporal order (all frames but the target): ``T_tgt_to_src``, which maps
    target-camera points into the source camera, i.e. ``inv(P_src) @ P_tgt`` in camera-to-world
    terms. With ``T_j`` for every frame (``T_c = I``), frame j's pose in the first frame's
    coordinates is ``inv(P_0) @ P_j = T_0 @ inv(T_j)``.

    Args:
        pose_vecs: ``(N-1, 6)`` or ``(B, N-1, 6)`` ``[tx, ty, tz, rx, ry, rz]`` (R = Rx Ry Rz).
        rotation: passed to :func:`ganvo_lite.geometry.pose_vec_to_mat`.
    Returns:
        ``(N, 4, 4)`` or ``(B, N, 4, 4)`` float64; element 0 is the identity.
    """
    import torch

    from .geometry import pose_vec_to_mat

    v = _np(pose_vecs, "pose_vecs")
    single = v.ndim == 2
    if single:
        v = v[None]
    if v.ndim != 3 or v.shape[2] != 6 or v.shape[1] < 1:
        raise ValueError(f"pose_vecs must be (N-1, 6) or (B, N-1, 6), got shape {_np(pose_vecs, 'pose_vecs').shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError("pose_vecs contains NaN or inf")
    B, S = v.shape[:2]
    N, c = S + 1, (S + 1) // 2
    T_src = pose_vec_to_mat(torch.from_numpy(v.reshape(-1, 6)), rotation=rotation).double().numpy()
    T_src = T_src.reshape(B, S, 4, 4)
    T = np.empty((B, N, 4, 4))
    T[:, :c], T[:, c], T[:, c + 1:] = T_src[:, :c], np.eye(4), T_src[:, c:]
    # The pose net's rotations are exact matrices, but use the general inverse: it costs nothing here.
    poses = T[:, :1] @ np.linalg.inv(T)
    return poses[0] if single else poses


def snippet_positions_from_vectors(pose_vecs, rotation: str = "euler") -> np.ndarray:
    """``(N, 3)`` / ``(B, N, 3)`` camera positions relative to the first frame (see :func:`snippet_poses_from_vectors`)."""
    return snippet_poses_from_vectors(pose_vecs, rotation)[..., :3, 3]


# ---------------------------------------------------------------------------------------------
# Full trajectories: integration, alignment
# ---------------------------------------------------------------------------------------------
def integrate_relative_poses(rel_poses, first_pose=None) -> np.ndarray:
    """Chain relative motions into a trajectory: ``P_0 = first_pose`` (identity), ``P_{i+1} = P_i @ rel[i]``.

    Args:
        rel_poses: ``(M-1, 4, 4)``; ``rel[i] = inv(P_i) @ P_{i+1}`` is frame i+1's pose in frame i
            (for a pose-net output ``T_tgt_to_src`` with tgt = i+1, src = i this is ``T`` itself; with
            tgt = i, src = i+1 it is ``inv(T)``).
    Returns:
        ``(M, 4, 4)`` camera-to-world poses.
    """
    rel = _poses(rel_poses, "rel_poses")
    if len(rel) == 0:
        raise ValueError("rel_poses is empty: need at least one (4, 4) motion")
    P = np.empty((len(rel) + 1, 4, 4))
    P[0] = np.eye(4) if first_pose is None else _poses(_np(first_pose, "first_pose")[None], "first_pose")[0]
    for i, T in enumerate(rel):
        P[i + 1] = P[i] @ T
    return P


def relative_poses(poses, delta: int = 1) -> np.ndarray:
    """``(M-delta, 4, 4)`` motions ``inv(P_i) @ P_{i+delta}`` (the inverse of :func:`integrate_relative_poses`)."""
    P = _poses(poses, "poses")
    if not 1 <= delta < len(P):
        raise ValueError(f"delta must be in [1, {len(P) - 1}] for {len(P)} poses, got {delta}")
    return _inv(P[:-delta]) @ P[delta:]


def trajectory_from_snippets(snippet_poses) -> np.ndarray:
    """Full trajectory from the overlapping snippets of a sequence (snippet k = frames k..k+N-1).

    Each consecutive motion ``j -> j+1`` is taken from the snippet whose target (centre ``c``) is
    frame j, i.e. snippet ``k = j - c``, which sees the pair right next to its target; the first ``c``
    and last ``c`` motions come from the first and last snippet. The motions are then chained with
    :func:`integrate_relative_poses` (the scale stays arbitrary: align before comparing).

    Args:
        snippet_poses: ``(S, N, 4, 4)`` poses relative to each snippet's first frame
            (:func:`snippet_poses_from_vectors`).
    Returns:
        ``(S + N - 1, 4, 4)`` camera-to-world poses, frame 0 = identity.
    """
    Q = _np(snippet_poses, "snippet_poses")
    if Q.ndim != 4 or Q.shape[2:] != (4, 4) or Q.shape[1] < 2 or len(Q) < 1:
        raise ValueError(f"snippet_poses must be (S, N, 4, 4) with N >= 2, got shape {Q.shape}")
    S, N = Q.shape[:2]
    c = N // 2
    rel = []
    for j in range(S + N - 2):
        k = min(max(j - c, 0), S - 1)
        a = j - k  # position of frame j inside snippet k
        rel.append(np.linalg.inv(Q[k, a]) @ Q[k, a + 1])
    return integrate_relative_poses(np.stack(rel))


def umeyama_alignment(src, dst, with_scale: bool = True) -> tuple[float, np.ndarray, np.ndarray]:
    """Least-squares similarity ``dst ~ s * R @ src + t`` (Umeyama 1991).

    Args:
        src, dst: ``(M, 3)`` corresponding points (M >= 3, not all collinear for a unique R).
        with_scale: False fixes ``s = 1`` (rigid fit).
    Returns:
        ``(s, R (3, 3), t (3,))``.
    """
    x, y = _np(src, "src"), _np(dst, "dst")
    if x.ndim != 2 or x.shape[1] != 3 or x.shape != y.shape or len(x) < 2:
        raise ValueError(f"src and dst must both be (M, 3) with M >= 2, got {x.shape} and {y.shape}")
    mx, my = x.mean(0), y.mean(0)
    xc, yc = x - mx, y - my
    cov = yc.T @ xc / len(x)                      # (3, 3) cross-covariance Sigma_xy
    U, D, Vt = np.linalg.svd(cov)
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:  # reflection: flip the weakest axis
        S[2, 2] = -1.0
    R = U @ S @ Vt
    var_x = np.mean(np.sum(xc ** 2, axis=1))
    s = float(np.trace(np.diag(D) @ S) / var_x) if with_scale and var_x > 0 else 1.0
    t = my - s * R @ mx
    return s, R, t


def align_trajectory(gt_poses, pred_poses, method: str = "scale") -> np.ndarray:
    """Bring a (scale-free) predicted trajectory into the ground-truth frame.

    Methods:
        ``"scale"``: both trajectories are re-anchored at their first frame (``inv(P_0) @ P_i``) and the
            predicted translations are multiplied by ``s = sum(gt_t . pred_t) / sum(pred_t^2)``;
            the result is expressed in the ground truth's world frame (``G_0 @ ...``).
        ``"sim3"``: Umeyama 7-DoF fit of the positions; poses become ``[R_a R_i | s R_a t_i + t_a]``.
        ``"se3"``: Umeyama rigid fit (no scale). ``"none"``: returned unchanged.
    Args:
        gt_poses, pred_poses: ``(M, 4, 4)`` camera-to-world poses (same M).
    Returns:
        ``(M, 4, 4)`` aligned prediction.
    """
    G, P = _poses(gt_poses, "gt_poses"), _poses(pred_poses, "pred_poses")
    if G.shape != P.shape:
        raise ValueError(f"gt_poses has {len(G)} poses but pred_poses has {len(P)}")
    if method == "none":
        return P.copy()
    if method == "scale":
        g = (_inv(G[:1]) @ G)[:, :3, 3]
        Pr = _inv(P[:1]) @ P
        p = Pr[:, :3, 3]
        denom = np.sum(p ** 2)
        s = np.sum(g * p) / denom if denom > 0 else 1.0
        Pr[:, :3, 3] *= s
        return G[:1] @ Pr
    if method in ("sim3", "se3"):
        s, R, t = umeyama_alignment(P[:, :3, 3], G[:, :3, 3], with_scale=method == "sim3")
        out = P.copy()
        out[:, :3, :3] = R @ P[:, :3, :3]
        out[:, :3, 3] = s * P[:, :3, 3] @ R.T + t
        return out
    raise ValueError(f"method must be 'scale', 'sim3', 'se3' or 'none', got {method!r}")


def path_length(poses) -> np.ndarray:
    """``(M,)`` cumulative distance travelled along the positions (devkit ``trajectoryDistances``)."""
    t = _poses(poses, "poses")[:, :3, 3]
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(t, axis=0), axis=1))])


def _rotation_angle(R: np.ndarray) -> np.ndarray:
    """Angle (rad) of rotation matrices (..., 3, 3): ``acos(clip((trace - 1) / 2))`` as in the devkit."""
    return np.arccos(np.clip(0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0), -1.0, 1.0))


def odometry_errors(gt_poses, pred_poses, align: str = "scale",
                    lengths: Sequence[float] = ODOMETRY_LENGTHS, step: int = ODOMETRY_STEP) -> dict:
    """KITTI odometry devkit errors: translation (%) and rotation (deg / 100 m) over sub-trajectories.

    For every start frame ``f = 0, step, 2*step, ...`` and every length L, the end frame is the first
    l with ``dist[l] > dist[f] + L`` (distances along the ground truth; pairs with no such l are
    skipped). The segment error is ``E = inv(inv(P_f) P_l) @ (inv(G_f) G_l)``; ``t_err = |t(E)| / L``,
    ``r_err = angle(E) / L``. Both are averaged over all segments of all lengths (the devkit's
    sequence number) and reported as % and deg/100 m.

    Args:
        gt_poses, pred_poses: ``(M, 4, 4)`` camera-to-world poses, frame-aligned.
        align: how the prediction is aligned first (:func:`align_trajectory`); default ``"scale"``
            (one least-squares scale, the usual choice for monocular methods). Relative segment
            motions are unchanged by a global rigid transform, so only the scale of the alignment matters.
        lengths: segment lengths in metres (devkit: 100..800; pass shorter ones for short sequences).
    Returns:
        dict ``t_err`` (%), ``r_err`` (deg/100 m), ``num_segments``, ``align``, ``lengths`` and
        ``per_length`` ``{L: {"t_err", "r_err", "num_segments"}}`` for the lengths that had segments.
    Raises:
        ValueError if no segment fits (the trajectory is shorter than the smallest length).
    """
    G = _poses(gt_poses, "gt_poses")
    P = align_trajectory(G, pred_poses, align)
    dist = path_length(G)
    rows = []  # (L, t_err per metre, r_err rad per metre)
    for f in range(0, len(G), int(step)):
        for L in lengths:
            after = np.flatnonzero(dist > dist[f] + L)
            if after.size == 0:
                continue
            l = int(after[0])
            E = _inv(_inv(P[f]) @ P[l]) @ (_inv(G[f]) @ G[l])
            rows.append((float(L), np.linalg.norm(E[:3, 3]) / L, float(_rotation_angle(E[:3, :3])) / L))
    if not rows:
        raise ValueError(f"no segment of length {min(lengths):g} m fits: the ground-truth path is only "
                         f"{dist[-1]:.1f} m long (pass shorter `lengths`)")
    arr = np.array(rows)
    per_length = {}
    for L in lengths:
        sel = arr[arr[:, 0] == float(L)]
        if len(sel):
            per_length[float(L)] = {"t_err": float(100 * sel[:, 1].mean()),
                                    "r_err": float(100 * np.degrees(sel[:, 2].mean())),
                                    "num_segments": int(len(sel))}
    return {"t_err": float(100 * arr[:, 1].mean()), "r_err": float(100 * np.degrees(arr[:, 2].mean())),
            "num_segments": int(len(arr)), "align": align, "lengths": [float(L) for L in lengths],
            "per_length": per_length}


def relative_pose_error(gt_poses, pred_poses, delta: int = 1, align: str = "scale") -> dict:
    """Relative pose error (TUM RGB-D benchmark): drift per ``delta`` frames.

    ``E_i = inv(inv(G_i) G_{i+d}) @ (inv(P_i) P_{i+d})`` after :func:`align_trajectory` (``align``).
    Returns dict ``trans_rmse`` / ``trans_mean`` (m) and ``rot_rmse`` / ``rot_mean`` (deg), ``num_pairs``.
    """
    G = _poses(gt_poses, "gt_poses")
    P = align_trajectory(G, pred_poses, align)
    E = _inv(relative_poses(G, delta)) @ relative_poses(P, delta)
    t = np.linalg.norm(E[:, :3, 3], axis=1)
    r = np.degrees(_rotation_angle(E[:, :3, :3]))
    return {"trans_rmse": float(np.sqrt(np.mean(t ** 2))), "trans_mean": float(t.mean()),
            "rot_rmse": float(np.sqrt(np.mean(r ** 2))), "rot_mean": float(r.mean()), "num_pairs": int(len(E))}


def frame_yaws(poses) -> np.ndarray:
    """Yaw (rad) of every frame-to-frame motion: the turn about the camera's vertical axis.

    For ``rel_i = inv(P_i) @ P_{i+1}`` (frame i+1 in camera i's coordinates, KITTI camera frame:
    x right, y down, z forward) the yaw is the heading of the new optical axis in camera i's
    x-z plane: ``atan2(R[0, 2], R[2, 2])`` of ``rel_i``'s rotation -- exactly theta for a pure
    rotation ``R_y(theta)``, and the yaw of the yaw-pitch-roll decomposition
    ``R = R_y(yaw) R_x(pitch) R_z(roll)`` in general; positive when the camera turns towards +x
    (to the right). Rotation only, so the scale of a monocular trajectory does not matter.

    Args:
        poses: ``(M, 4, 4)`` camera-to-world poses, M >= 2.
    Returns:
        ``(M-1,)`` radians in (-pi, pi].
    """
    R = relative_poses(poses, 1)[:, :3, :3]
    return np.arctan2(R[:, 0, 2], R[:, 2, 2])


def yaw_errors(gt_poses, pred_poses) -> dict:
    """Does the predicted trajectory turn with the ground truth? Per-frame yaw (:func:`frame_yaws`) compared.

    - ``yaw_corr``: Pearson correlation of predicted and true per-frame yaw (NaN when either is
      constant: a correlation is undefined there, and a constant output has learnt no turn).
    - ``yaw_ratio``: spread ratio ``std(pred yaw) / std(gt yaw)`` (1 = turns of the right size;
      the issue-11 symptom is about 1/3). NaN when the ground truth does not turn at all.
    - ``heading_gt_deg`` / ``heading_pred_deg``: total heading change, the sum of the per-frame yaws
      (so a full loop is 360, not 0).
    - ``heading_err_deg = |heading_pred - heading_gt|`` and ``heading_err_pct`` = that in % of
      ``|heading_gt|`` (NaN when the ground truth turns by less than 1e-9 deg in total).
    - ``yaw_std_gt_deg`` / ``yaw_std_pred_deg``: the two spreads; ``num_frames`` = M.

    Args:
        gt_poses, pred_poses: ``(M, 4, 4)`` camera-to-world poses of the same frames (any scale).
    """
    G, P = _poses(gt_poses, "gt_poses"), _poses(pred_poses, "pred_poses")
    if G.shape != P.shape:
        raise ValueError(f"gt_poses has {len(G)} poses but pred_poses has {len(P)}")
    if len(G) < 3:
        raise ValueError(f"need at least 3 poses (2 motions) for yaw statistics, got {len(G)}")
    g, p = frame_yaws(G), frame_yaws(P)
    sg, sp = float(g.std()), float(p.std())
    corr = float(np.corrcoef(g, p)[0, 1]) if sg > 0 and sp > 0 else float("nan")
    hg, hp = float(np.degrees(g.sum())), float(np.degrees(p.sum()))
    err = abs(hp - hg)
    return {"yaw_corr": corr, "yaw_ratio": sp / sg if sg > 0 else float("nan"),
            "heading_gt_deg": hg, "heading_pred_deg": hp, "heading_err_deg": err,
            "heading_err_pct": 100.0 * err / abs(hg) if abs(hg) > 1e-9 else float("nan"),
            "yaw_std_gt_deg": float(np.degrees(sg)), "yaw_std_pred_deg": float(np.degrees(sp)),
            "num_frames": int(len(G))}


# ---------------------------------------------------------------------------------------------
# Trajectory files (KITTI: 12 numbers a line; TUM: `t tx ty tz qx qy qz qw`)
# ---------------------------------------------------------------------------------------------
def matrix_to_quaternion(R) -> np.ndarray:
    """``(..., 3, 3)`` rotation matrices -> ``(..., 4)`` unit quaternions ``(qx, qy, qz, qw)``, ``qw >= 0``.

    Uses the largest of the four "trace" terms for the square root (numerically safe for any angle).
    """
    R = _np(R, "R")
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"R must be (..., 3, 3), got {R.shape}")
    m = R.reshape(-1, 3, 3)
    q = np.empty((len(m), 4))
    for i, r in enumerate(m):
        tr = np.trace(r)
        cand = [tr, r[0, 0], r[1, 1], r[2, 2]]
        k = int(np.argmax(cand))
        if k == 0:
            w = 0.5 * math.sqrt(max(1.0 + tr, 0.0))
            q[i] = [(r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w), (r[1, 0] - r[0, 1]) / (4 * w), w]
        else:
            a = k - 1                       # x, y or z carries the largest component
            b, c = (a + 1) % 3, (a + 2) % 3
            s = 0.5 * math.sqrt(max(1.0 + r[a, a] - r[b, b] - r[c, c], 0.0))
            v = np.empty(3)
            v[a] = s
            v[b] = (r[b, a] + r[a, b]) / (4 * s)
            v[c] = (r[c, a] + r[a, c]) / (4 * s)
            q[i] = [*v, (r[c, b] - r[b, c]) / (4 * s)]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 3] < 0] *= -1
    return q.reshape(R.shape[:-2] + (4,))


def quaternion_to_matrix(q) -> np.ndarray:
    """``(..., 4)`` quaternions ``(qx, qy, qz, qw)`` (normalised here) -> ``(..., 3, 3)`` rotations."""
    q = _np(q, "q")
    if q.shape[-1] != 4:
        raise ValueError(f"q must be (..., 4) (qx, qy, qz, qw), got {q.shape}")
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n == 0):
        raise ValueError("q contains a zero quaternion")
    x, y, z, w = np.moveaxis(q / n, -1, 0)
    R = np.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
        2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
        2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
    ], axis=-1)
    return R.reshape(q.shape[:-1] + (3, 3))


def write_kitti_trajectory(path: str | os.PathLike, poses) -> None:
    """Write ``(M, 4, 4)`` poses as KITTI odometry lines: the 3x4 ``[R|t]`` row-major, 12 numbers a line."""
    from .data.odometry import write_poses  # the one KITTI pose-file writer

    write_poses(path, _poses(poses, "poses"))


def read_kitti_trajectory(path: str | os.PathLike) -> np.ndarray:
    """Read a KITTI pose file (12 numbers a line) -> ``(M, 4, 4)``.

    The format of odometry ``poses/<NN>.txt``, so this is :func:`ganvo_lite.data.odometry.read_poses`
    (one reader, one set of errors: :class:`DataFormatError` naming the file and the line).
    """
    from .data.odometry import read_poses

    return read_poses(path)


def write_tum_trajectory(path: str | os.PathLike, poses, timestamps=None) -> None:
    """Write poses in the TUM RGB-D format ``t tx ty tz qx qy qz qw`` (one line per pose).

    ``timestamps``: ``(M,)`` seconds (default: the frame index). evo / the TUM tools read this format.
    """
    P = _poses(poses, "poses")
    ts = np.arange(len(P), dtype=np.float64) if timestamps is None else _np(timestamps, "timestamps").ravel()
    if len(ts) != len(P):
        raise ValueError(f"timestamps has {len(ts)} entries but poses has {len(P)}")
    q = matrix_to_quaternion(P[:, :3, :3])
    with atomic_write(path, "w") as f:
        f.write("# timestamp tx ty tz qx qy qz qw\n")
        for t, T, qi in zip(ts, P, q):
            f.write(" ".join(f"{v:.9e}" for v in (t, *T[:3, 3], *qi)) + "\n")


def read_tum_trajectory(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read a TUM trajectory -> ``(timestamps (M,), poses (M, 4, 4))``; ``#`` lines are comments."""
    from .errors import DataFormatError

    rows = []
    try:
        lines = open(path).read().splitlines()
    except OSError as e:
        raise DataFormatError(path, f"cannot read: {e.strerror}") from None
    for n, line in enumerate(lines, 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        try:
            vals = [float(v) for v in line.replace(",", " ").split()]
        except ValueError:
            raise DataFormatError(path, f"line {n} is not numeric") from None
        if len(vals) != 8 or not np.all(np.isfinite(vals)):
            raise DataFormatError(path, f"line {n} has {len(vals)} numbers (expected 8: t tx ty tz qx qy qz qw)")
        rows.append(vals)
    if not rows:
        raise DataFormatError(path, "no poses")
    a = np.array(rows)
    P = np.tile(np.eye(4), (len(a), 1, 1))
    P[:, :3, :3] = quaternion_to_matrix(a[:, 4:8])
    P[:, :3, 3] = a[:, 1:4]
    return a[:, 0], P


# ---------------------------------------------------------------------------------------------
# Baselines: what a model must beat
# ---------------------------------------------------------------------------------------------
def constant_depth_baseline(gt_depths, value: float = 1.0) -> list[np.ndarray]:
    """A constant depth map per image (same size as each ground truth).

    With median scaling every constant becomes the image's ground-truth median, so this is the
    "constant median depth" baseline of :func:`evaluate_depth`.
    """
    if not value > 0:
        raise ValueError(f"value must be > 0, got {value}")
    return [np.full(g.shape, float(value)) for g in _image_list(gt_depths, "gt_depths")]


def constant_velocity_baseline(num_frames: int, step: float = 1.0) -> np.ndarray:
    """``(num_frames, 4, 4)`` poses of a camera driving straight ahead (+z) at ``step`` metres per frame."""
    if num_frames < 1:
        raise ValueError(f"num_frames must be >= 1, got {num_frames}")
    P = np.tile(np.eye(4), (int(num_frames), 1, 1))
    P[:, 2, 3] = step * np.arange(num_frames)
    return P


def constant_velocity_snippets(num_snippets: int, snippet_length: int = ATE_SNIPPET_LENGTH) -> np.ndarray:
    """``(S, N, 3)`` snippet positions for straight constant-speed motion (the ATE is scale-free, so 1 m/frame)."""
    return np.broadcast_to(constant_velocity_baseline(snippet_length)[:, :3, 3],
                           (int(num_snippets), int(snippet_length), 3)).copy()


# ---------------------------------------------------------------------------------------------
# Tables in the paper's layout
# ---------------------------------------------------------------------------------------------
def format_depth_table(rows: dict[str, dict | Sequence[float]], title: str | None = None) -> str:
    """Table II layout: one row per method, columns abs_rel sq_rel rmse rmse_log a1 a2 a3 (3 decimals)."""
    names = list(rows)
    w = max([len("Method")] + [len(n) for n in names]) + 2
    head = "Method".ljust(w) + "".join(f"{c:>10}" for c in DEPTH_METRICS)
    lines = ([title] if title else []) + [head, "-" * len(head)]
    for n in names:
        r = rows[n]
        vals = [r[k] for k in DEPTH_METRICS] if isinstance(r, dict) else list(r)
        lines.append(n.ljust(w) + "".join(f"{v:>10.3f}" for v in vals))
    return "\n".join(lines)


def format_ate_table(rows: dict[str, dict], sequences: Iterable[str], title: str | None = None) -> str:
    """Table I layout: one row per method, a ``mean ± std`` column per sequence (3 decimals).

    ``rows[method][seq]`` is either a :func:`sequence_ate` dict or a ``(mean, std)`` pair; missing -> ``-``.
    """
    seqs = list(sequences)
    names = list(rows)
    w = max([len("Method")] + [len(n) for n in names]) + 2
    head = "Method".ljust(w) + "".join(f"{'Seq.' + s:>18}" for s in seqs)
    lines = ([title] if title else []) + [head, "-" * len(head)]
    for n in names:
        cells = []
        for s in seqs:
            v = rows[n].get(s)
            if v is None:
                cells.append(f"{'-':>18}")
                continue
            m, sd = (v["mean"], v["std"]) if isinstance(v, dict) else v
            cells.append(f"{f'{m:.3f} ± {sd:.3f}':>18}")
        lines.append(n.ljust(w) + "".join(cells))
    return "\n".join(lines)


def format_pose_table(metrics: dict, sequences: Iterable[str], title: str | None = None,
                      rows: dict[str, dict] | None = None) -> str:
    """The pose measures of :func:`ganvo_lite.training.validation.pose_metrics` as a table, one column a sequence.

    Args:
        metrics: flat dict with keys ``<measure>_<seq>`` (``ate``, ``ate_direct``, ``yaw_corr``,
            ``yaw_ratio``, ``heading_gt_deg``, ``heading_pred_deg``, ``heading_err_pct``,
            ``t_err``, ``r_err``, ``path_m``, ``rpe_trans``, ``rpe_rot``); missing keys print ``-``.
        sequences: the sequence names (column order).
        rows: optional extra ``{label: metrics}`` whose ``ate_<seq>`` is printed under the ATE rows
            (baselines: zero motion, straight constant speed).
    A NaN ``t_err`` / ``r_err`` with a path shorter than 100 m prints "path < 100 m: no segment"
    (the devkit has no segment to measure, which is not an error of 0).
    """
    seqs = list(sequences)
    labels = [
        ("ate", "ATE 5-frame, 3-frame windows chained", "{:.4f}"),
        ("ate_direct", "ATE 5-frame, net on 5-frame snippets", "{:.4f}"),
        ("yaw_corr", "yaw correlation per frame", "{:.3f}"),
        ("yaw_ratio", "yaw spread ratio pred/GT", "{:.3f}"),
        ("heading_gt_deg", "total heading GT (deg)", "{:+.1f}"),
        ("heading_pred_deg", "total heading pred (deg)", "{:+.1f}"),
        ("heading_err_pct", "heading error (% of GT turn)", "{:.1f}"),
        ("t_err", "t_err (%, scale-aligned)", "{:.2f}"),
        ("r_err", "r_err (deg/100 m)", "{:.2f}"),
        ("rpe_trans", "RPE 1-frame trans RMSE (m)", "{:.4f}"),
        ("rpe_rot", "RPE 1-frame rot RMSE (deg)", "{:.4f}"),
    ]
    extra = [(f"ATE 5-frame, {name}", r) for name, r in (rows or {}).items()
             if any(f"ate_{s}" in r for s in seqs)]
    w = max(len(l) for _, l, _ in labels + [(None, n, None) for n, _ in extra]) + 2
    cw = max(18, *(len(f"Seq.{s}") + 2 for s in seqs))
    head = "Measure".ljust(w) + "".join(f"{'Seq.' + s:>{cw}}" for s in seqs)
    lines = ([title] if title else []) + [head, "-" * len(head)]

    def cell(m: dict, key: str, s: str, fmt: str) -> str:
        v = m.get(f"{key}_{s}")
        if v is None:
            return "-"
        if isinstance(v, float) and math.isnan(v):
            length = m.get(f"path_m_{s}")
            if key in ("t_err", "r_err") and length is not None and length <= min(ODOMETRY_LENGTHS):
                return f"n/a: {length:.0f} m < 100"
            return "undefined"
        return fmt.format(v)

    for key, label, fmt in labels:
        lines.append(label.ljust(w) + "".join(f"{cell(metrics, key, s, fmt):>{cw}}" for s in seqs))
    for name, r in extra:
        lines.append(name.ljust(w) + "".join(f"{cell(r, 'ate', s, '{:.4f}'):>{cw}}" for s in seqs))
    return "\n".join(lines)
