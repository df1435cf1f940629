"""How smooth a predicted depth map is where the true surface is flat: the road.

A flat road seen by a pinhole camera has an inverse depth that is *linear* in the pixel coordinates: a
plane ``n . X = h`` with ``X = Z K^-1 (u, v, 1)`` gives ``1 / Z = n . K^-1 (u, v, 1) / h``. So the discrete
Laplacian of the true disparity vanishes on the road, and whatever Laplacian a prediction shows there is
texture it added -- the regular grid of a transposed-convolution generator, for instance. On a 2x2
checkerboard ``eps * (-1)^(i+j)`` the 4-neighbour Laplacian has magnitude ``8 eps``.

- :func:`ground_plane_mask` -- the pixels of a ground-truth depth map whose inverse depth fits one plane
  (a linear function of ``(u, v)``), grown from the bottom rows; no calibration needed.
- :func:`laplacian_roughness` -- ``mean |Laplacian(1/depth)| / mean(1/depth)`` over a mask (scale-free).
- :func:`road_roughness` -- both over a set of frames, for the prediction and the ground truth itself.
"""
from __future__ import annotations

import cv2
import numpy as np

from .arrays import as_depth_list
from .depth import MIN_DEPTH

__all__ = ["ground_plane_mask", "laplacian_roughness", "road_roughness"]


def _fit_inverse_depth_plane(u: np.ndarray, v: np.ndarray, inv: np.ndarray) -> np.ndarray:
    """Least-squares ``(a, b, c)`` of ``inv ~ a u + b v + c`` over 1-D arrays."""
    A = np.stack([u, v, np.ones_like(u)], axis=1)
    return np.linalg.lstsq(A, inv, rcond=None)[0]


def ground_plane_mask(gt, seed_rows: float = 0.15, search_rows: float = 0.5, tol: float = 0.02,
                      iterations: int = 4, min_pixels: int = 50) -> np.ndarray:
    """Pixels of a ground-truth depth map that lie on the road plane.

    The plane is fitted to the inverse depth of the bottom ``seed_rows`` of the image (in a driving scene
    mostly road), then refitted ``iterations`` times to the pixels of the bottom ``search_rows`` that it
    explains within a relative ``tol`` (``|fit - 1/Z| <= tol / Z``): cars, kerbs and walls drop out.

    Args:
        gt: ``(H, W)`` depth in metres, 0 (or less than ``MIN_DEPTH``) where not measured.
    Returns:
        ``(H, W)`` bool mask; all False when fewer than ``min_pixels`` valid seed pixels exist.
    """
    gt = as_depth_list([gt], "gt")[0]
    H, W = gt.shape
    vv, uu = np.mgrid[0:H, 0:W].astype(np.float64)
    valid = gt > MIN_DEPTH
    inv = np.where(valid, 1.0 / np.maximum(gt, MIN_DEPTH), 0.0)
    region = valid & (vv >= H * (1.0 - search_rows))
    chosen = valid & (vv >= H * (1.0 - seed_rows))
    if chosen.sum() < min_pixels:
        return np.zeros((H, W), bool)
    for _ in range(iterations):
        abc = _fit_inverse_depth_plane(uu[chosen], vv[chosen], inv[chosen])
        fit = abc[0] * uu + abc[1] * vv + abc[2]
        chosen = region & (np.abs(fit - inv) <= tol * inv)
        if chosen.sum() < min_pixels:
            return np.zeros((H, W), bool)
    return chosen


def laplacian_roughness(depth, mask) -> float:
    """``mean |L(1/depth)| / mean(1/depth)`` over the mask pixels whose 4 neighbours are in the mask too.

    ``L`` is the 4-neighbour Laplacian ``p[i-1,j] + p[i+1,j] + p[i,j-1] + p[i,j+1] - 4 p[i,j]``; it is 0 on
    any disparity linear in ``(u, v)`` (a plane seen by a pinhole camera), so the number is texture only.
    The ratio does not change when the depth is scaled. NaN when no pixel qualifies.

    Args:
        depth: ``(H, W)`` depth > 0; ``mask``: ``(H, W)`` bool.
    """
    depth = as_depth_list([depth], "depth")[0]
    mask = np.asarray(mask, bool)
    if mask.shape != depth.shape:
        raise ValueError(f"mask has shape {mask.shape}, depth {depth.shape}")
    inner = cv2.erode(mask.astype(np.uint8), np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], np.uint8),
                      borderType=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)
    if not inner.any():
        return float("nan")
    p = 1.0 / np.maximum(depth, MIN_DEPTH)
    lap = np.zeros_like(p)
    lap[1:-1, 1:-1] = p[:-2, 1:-1] + p[2:, 1:-1] + p[1:-1, :-2] + p[1:-1, 2:] - 4.0 * p[1:-1, 1:-1]
    return float(np.abs(lap[inner]).mean() / p[inner].mean())


def road_roughness(gt_depths, pred_depths, **mask_options) -> dict:
    """:func:`laplacian_roughness` on the road of every frame, at the prediction's own resolution.

    Each ground-truth map is resized to its prediction's size (nearest neighbour, so the road stays exactly
    planar) and :func:`ground_plane_mask` finds the road on it. Frames with no road found are skipped.

    Args:
        gt_depths, pred_depths: M ``(H_i, W_i)`` ground-truth and ``(h_i, w_i)`` predicted depth maps.
        mask_options: passed to :func:`ground_plane_mask`.
    Returns:
        ``{"pred": mean over frames, "gt": the same measure of the resized ground truth, "num_images",
        "road_share": mean share of pixels on the road, "per_image": [(pred, gt), ...]}``.
    """
    gts, preds = as_depth_list(gt_depths, "gt"), as_depth_list(pred_depths, "pred")
    if len(gts) != len(preds):
        raise ValueError(f"{len(gts)} ground-truth maps but {len(preds)} predictions")
    rows, shares = [], []
    for g, p in zip(gts, preds):
        g_small = cv2.resize(g.astype(np.float32), (p.shape[1], p.shape[0]), interpolation=cv2.INTER_NEAREST)
        mask = ground_plane_mask(g_small, **mask_options)
        if not mask.any():
            continue
        r_pred, r_gt = laplacian_roughness(p, mask), laplacian_roughness(np.maximum(g_small, MIN_DEPTH), mask)
        if np.isfinite(r_pred):
            rows.append((r_pred, r_gt))
            shares.append(float(mask.mean()))
    if not rows:
        raise ValueError("no frame has a road plane in its ground truth")
    arr = np.array(rows)
    return {"pred": float(arr[:, 0].mean()), "gt": float(arr[:, 1].mean()), "num_images": len(rows),
            "road_share": float(np.mean(shares)), "per_image": [tuple(map(float, r)) for r in rows]}
