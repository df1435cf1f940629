"""Depth metrics of Table II (Eigen split, as in SfMLearner / monodepth2).

Ground truth valid in ``(MIN_DEPTH, cap)`` with ``cap`` = 80 m (or 50 m for the "cap 50m" rows), Garg
crop, prediction resized to the ground-truth size (bilinear), scaled per image by
``median(gt) / median(pred)``, clamped to ``[MIN_DEPTH, cap]``; the seven metrics are averaged over images.
"""
from __future__ import annotations

import cv2
import numpy as np

from .arrays import as_array, as_depth_list

__all__ = ["MIN_DEPTH", "DEPTH_CAP", "DEPTH_CAP_GARG", "GARG_CROP", "DELTA_BASE", "DEPTH_METRICS",
           "depth_errors", "garg_crop_box", "depth_eval_mask", "resize_depth", "evaluate_depth", "depth_error_image"]

MIN_DEPTH = 1e-3                      #: metres; ground truth at or below this is "no measurement"
DEPTH_CAP = 80.0                      #: metres; the standard Eigen-split cap (Table II, upper rows)
DEPTH_CAP_GARG = 50.0                 #: metres; the cap of Garg et al. (Table II, "cap 50m" rows)
#: Garg crop as fractions of the ground-truth size: rows [top, bottom), columns [left, right).
GARG_CROP = (0.40810811, 0.99189189, 0.03594771, 0.96405229)
DELTA_BASE = 1.25                     #: threshold accuracy a_k = share of max(g/p, p/g) < 1.25^k
DEPTH_METRICS = ("abs_rel", "sq_rel", "rmse", "rmse_log", "a1", "a2", "a3")  #: Table II columns


def depth_errors(gt, pred) -> dict[str, float]:
    """The seven Eigen depth metrics over matching 1-D arrays of valid pixels.

    Args:
        gt: ``(M,)`` ground-truth depths in metres, all > 0.
        pred: ``(M,)`` predicted depths (already scaled/clamped), all > 0.
    Returns:
        dict ``abs_rel, sq_rel, rmse, rmse_log, a1, a2, a3`` (Python floats).
    """
    gt, pred = as_array(gt, "gt").ravel(), as_array(pred, "pred").ravel()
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
    gt = as_array(gt, "gt")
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
    pred = as_array(pred, "pred")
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
    gts = as_depth_list(gt_depths, "gt_depths")
    preds = as_depth_list(pred_depths, "pred_depths")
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
    gt = as_depth_list([gt], "gt")[0]
    pred = resize_depth(as_depth_list([pred], "pred")[0], gt.shape)
    mask = depth_eval_mask(gt, cap=cap, crop=crop)
    if not mask.any():
        raise ValueError(f"gt has no valid depth in ({MIN_DEPTH:g}, {cap:g}) m")
    scale = float(np.median(gt[mask]) / np.median(pred[mask])) if median_scaling else 1.0
    p = np.clip(pred * scale, MIN_DEPTH, cap)
    err = np.full(gt.shape, np.nan)
    err[mask] = np.abs(gt[mask] - p[mask]) / gt[mask]
    return err
