"""Aligning a scale-free predicted trajectory to the ground truth: one scale, Umeyama SE(3) / Sim(3)."""
from __future__ import annotations

import numpy as np

from .arrays import as_array, as_poses, invert

__all__ = ["ALIGNMENTS", "umeyama_alignment", "align_trajectory"]


def umeyama_alignment(src, dst, with_scale: bool = True) -> tuple[float, np.ndarray, np.ndarray]:
    """Least-squares similarity ``dst ~ s * R @ src + t`` (Umeyama 1991).

    Args:
        src, dst: ``(M, 3)`` corresponding points (M >= 3, not all collinear for a unique R).
        with_scale: False fixes ``s = 1`` (rigid fit).
    Returns:
        ``(s, R (3, 3), t (3,))``.
    """
    x, y = as_array(src, "src"), as_array(dst, "dst")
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


#: alignment names accepted by :func:`align_trajectory` (kitti-odom-eval's ``6dof`` / ``7dof`` are aliases)
ALIGNMENTS = ("scale", "scale_7dof", "se3", "sim3", "none")
_ALIASES = {"6dof": "se3", "7dof": "sim3"}


def align_trajectory(gt_poses, pred_poses, method: str = "scale") -> np.ndarray:
    """Bring a (scale-free) predicted trajectory into the ground-truth frame.

    Methods:
        ``"scale"``: both trajectories are re-anchored at their first frame (``inv(P_0) @ P_i``) and the
            predicted translations are multiplied by ``s = sum(gt_t . pred_t) / sum(pred_t^2)``;
            the result is expressed in the ground truth's world frame (``G_0 @ ...``).
        ``"scale_7dof"``: as ``"scale"``, but with the scale of the Umeyama 7-DoF fit of the
            re-anchored positions (kitti-odom-eval's ``scale_7dof``).
        ``"sim3"`` (alias ``"7dof"``): Umeyama 7-DoF fit of the positions; poses become
            ``[R_a R_i | s R_a t_i + t_a]``.
        ``"se3"`` (alias ``"6dof"``): Umeyama rigid fit (no scale). ``"none"``: returned unchanged.
    Relative motions (devkit segments, RPE) depend only on the scale; the rigid part matters for
    absolute errors (ATE).
    Args:
        gt_poses, pred_poses: ``(M, 4, 4)`` camera-to-world poses (same M).
    Returns:
        ``(M, 4, 4)`` aligned prediction.
    """
    G, P = as_poses(gt_poses, "gt_poses"), as_poses(pred_poses, "pred_poses")
    if G.shape != P.shape:
        raise ValueError(f"gt_poses has {len(G)} poses but pred_poses has {len(P)}")
    method = _ALIASES.get(method, method)
    if method == "none":
        return P.copy()
    if method in ("scale", "scale_7dof"):
        g = (invert(G[:1]) @ G)[:, :3, 3]
        Pr = invert(P[:1]) @ P
        p = Pr[:, :3, 3]
        if method == "scale":
            denom = np.sum(p ** 2)
            s = np.sum(g * p) / denom if denom > 0 else 1.0
        else:
            s = umeyama_alignment(p, g, with_scale=True)[0]
        Pr[:, :3, 3] *= s
        return G[:1] @ Pr
    if method in ("sim3", "se3"):
        s, R, t = umeyama_alignment(P[:, :3, 3], G[:, :3, 3], with_scale=method == "sim3")
        out = P.copy()
        out[:, :3, :3] = R @ P[:, :3, :3]
        out[:, :3, 3] = s * P[:, :3, 3] @ R.T + t
        return out
    raise ValueError(f"method must be one of {ALIGNMENTS} (or '6dof' / '7dof'), got {method!r}")
