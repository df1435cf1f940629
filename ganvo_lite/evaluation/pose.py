"""Pose measures: the 5-frame ATE (Table I), KITTI devkit odometry errors, RPE, per-frame yaw.

- **ATE** (SfMLearner's 5-frame protocol): every 5-frame snippet of a sequence is expressed
  relative to its first frame; the prediction is shifted so the first positions coincide, scaled by
  the least-squares factor ``sum(gt . pred) / sum(pred^2)``, and the error is
  ``sqrt(sum |scale * pred - gt|^2) / N`` -- divided by N (not sqrt(N)), exactly as the published
  numbers were computed. Sequences report mean +- std (population std) over all snippets.
- **Odometry** (KITTI devkit): sub-trajectories of 100..800 m starting every 10 frames,
  translation error in % of the length and rotation error in deg per 100 m, averaged over all
  segments. Monocular predictions are aligned first (:func:`~ganvo_lite.evaluation.alignment.align_trajectory`).
- **RPE**: the error of every ``delta``-frame relative motion.
- **Yaw**: does the trajectory turn with the ground truth (:func:`yaw_errors`).
- **ATE by component** (:func:`ate_components`): how much of the 5-frame ATE each part of the motion
  (rotation, step direction, step length) causes on its own.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from .alignment import align_trajectory
from .arrays import as_array, as_poses, invert, rotation_angle
from .trajectory import (ATE_SNIPPET_LENGTH, gt_snippet_positions, integrate_relative_poses, path_length, relative_poses,
                         snippets_from_trajectory)

__all__ = ["ODOMETRY_LENGTHS", "ODOMETRY_STEP", "snippet_ate", "sequence_ate", "odometry_errors",
           "relative_pose_error", "absolute_trajectory_error", "YAW_STD_MIN", "frame_yaws", "yaw_correlation",
           "yaw_errors", "ATE_COMPONENTS", "ate_components"]

ODOMETRY_LENGTHS = (100, 200, 300, 400, 500, 600, 700, 800)  #: metres, KITTI devkit segments
ODOMETRY_STEP = 10                    #: frames between segment starts (devkit ``step_size``)
#: rad; a per-frame yaw series spreading less than this is constant (a steady turn or a straight road):
#: its correlation and spread ratio are undefined (rounding alone gives ~1e-17)
YAW_STD_MIN = 1e-9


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
    gt, pred = as_array(gt_xyz, "gt_xyz"), as_array(pred_xyz, "pred_xyz")
    if gt.ndim != 2 or gt.shape[1] != 3 or pred.shape != gt.shape:
        raise ValueError(f"gt_xyz and pred_xyz must both be (N, 3), got {gt.shape} and {pred.shape}")
    if not (np.all(np.isfinite(gt)) and np.all(np.isfinite(pred))):
        raise ValueError("gt_xyz or pred_xyz contains NaN or inf")
    moved = np.abs(pred - pred[0]).max() > 1e-12 * (1.0 + np.abs(pred).max())
    pred = pred + (gt[0] - pred[0])
    # No motion: the least-squares scale would fit rounding noise (or divide 0 by 0); use 0.
    scale = np.sum(gt * pred) / np.sum(pred ** 2) if moved and np.sum(pred ** 2) > 0 else 0.0
    return float(np.sqrt(np.sum((scale * pred - gt) ** 2)) / len(gt))


def sequence_ate(gt_poses, pred_snippets, snippet_length: int | None = None, stride: int = 1) -> dict:
    """ATE mean +- std over all snippets of one sequence (Table I).

    Args:
        gt_poses: ``(M, 4, 4)`` ground-truth camera-to-world poses of the whole sequence.
        pred_snippets: ``(M-N+1, N, 3)`` predicted positions of snippet k (frames k..k+N-1, relative
            to frame k), e.g. from :func:`snippet_positions_from_vectors`; or ``(M-N+1, N, 4, 4)`` poses.
        snippet_length: N; default: read from ``pred_snippets``.
        stride: ``pred_snippets`` holds only the snippets starting at frames ``0, stride, 2*stride, ...``
            (a cheaper estimate of the mean, for validation during training; the benchmark uses 1).
    Returns:
        dict ``mean``, ``std`` (population std, as published), ``num_snippets``, ``per_snippet`` (list).
    """
    pred = as_array(pred_snippets, "pred_snippets")
    if pred.ndim == 4 and pred.shape[2:] == (4, 4):
        pred = pred[..., :3, 3]
    if pred.ndim != 3 or pred.shape[2] != 3:
        raise ValueError(f"pred_snippets must be (S, N, 3) positions or (S, N, 4, 4) poses, got {pred.shape}")
    N = pred.shape[1] if snippet_length is None else int(snippet_length)
    gt = gt_snippet_positions(gt_poses, N)[::int(stride)]
    if pred.shape[:2] != gt.shape[:2]:
        raise ValueError(f"pred_snippets has shape {pred.shape} but the ground truth gives {gt.shape[0]} "
                         f"snippets of {N} frames ({gt.shape[0] + N - 1} poses)")
    errs = np.array([snippet_ate(g, p) for g, p in zip(gt, pred)])
    return {"mean": float(errs.mean()), "std": float(errs.std()), "num_snippets": int(len(errs)),
            "per_snippet": errs.tolist()}


def odometry_errors(gt_poses, pred_poses, align: str = "scale",
                    lengths: Sequence[float] = ODOMETRY_LENGTHS, step: int = ODOMETRY_STEP,
                    pred_frames: Sequence[int] | None = None) -> dict:
    """KITTI odometry devkit errors: translation (%) and rotation (deg / 100 m) over sub-trajectories.

    For every start frame ``f = 0, step, 2*step, ...`` and every length L, the end frame is the first
    l with ``dist[l] > dist[f] + L`` (distances along the ground truth; pairs with no such l are
    skipped). The segment error is ``E = inv(inv(P_f) P_l) @ (inv(G_f) G_l)``; ``t_err = |t(E)| / L``,
    ``r_err = angle(E) / L``. Both are averaged over all segments of all lengths (the devkit's
    sequence number) and reported as % and deg/100 m.

    Args:
        gt_poses: ``(N, 4, 4)`` camera-to-world poses of every frame of the sequence.
        pred_poses: ``(M, 4, 4)``; frame-aligned with ``gt_poses`` (M = N) unless ``pred_frames``.
        align: how the prediction is aligned first (:func:`align_trajectory`, on the predicted
            frames); default ``"scale"`` (one least-squares scale, the usual choice for monocular
            methods). Relative segment motions are unchanged by a global rigid transform, so only
            the scale of the alignment matters.
        lengths: segment lengths in metres (devkit: 100..800; pass shorter ones for short sequences).
        pred_frames: ``(M,)`` ground-truth frame index of each prediction (a subset, as in
            kitti-odom-eval's 13-column files): distances run along the whole ground truth, and a
            segment counts only when both its ends were predicted.
    Returns:
        dict ``t_err`` (%), ``r_err`` (deg/100 m), ``num_segments``, ``align``, ``lengths`` and
        ``per_length`` ``{L: {"t_err", "r_err", "num_segments"}}`` for the lengths that had segments.
    Raises:
        ValueError if no segment fits (the trajectory is shorter than the smallest length).
    """
    G = as_poses(gt_poses, "gt_poses")
    P = as_poses(pred_poses, "pred_poses")
    if pred_frames is None:
        if len(P) != len(G):
            raise ValueError(f"gt_poses has {len(G)} poses but pred_poses has {len(P)} (pass pred_frames for a subset)")
        idx = np.arange(len(G))
    else:
        idx = np.asarray(pred_frames, dtype=np.int64)
        if idx.shape != (len(P),) or idx.min() < 0 or idx.max() >= len(G) or np.any(np.diff(idx) <= 0):
            raise ValueError(f"pred_frames must be {len(P)} increasing indices into the {len(G)} ground-truth frames")
    full = np.full((len(G), 4, 4), np.nan)
    full[idx] = align_trajectory(G[idx], P, align)
    have = np.zeros(len(G), dtype=bool)
    have[idx] = True
    dist = path_length(G)
    rows = []  # (L, t_err per metre, r_err rad per metre)
    for f in range(0, len(G), int(step)):
        if not have[f]:
            continue
        for L in lengths:
            after = np.flatnonzero(dist > dist[f] + L)
            if after.size == 0 or not have[after[0]]:
                continue
            l = int(after[0])
            E = invert(invert(full[f]) @ full[l]) @ (invert(G[f]) @ G[l])
            rows.append((float(L), np.linalg.norm(E[:3, 3]) / L, float(rotation_angle(E[:3, :3])) / L))
    if not rows:
        if dist[-1] > min(lengths):
            raise ValueError(f"no segment of {min(lengths):g} m or more has both its ends among the "
                             f"{len(idx)} predicted frames (the ground-truth path is {dist[-1]:.1f} m long)")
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


def absolute_trajectory_error(gt_poses, pred_poses, align: str = "scale") -> dict:
    """Full-trajectory ATE: RMSE (and mean) of the position errors after :func:`align_trajectory`.

    Both trajectories are re-anchored at their first frame first (``inv(P_0) @ P_i``), as
    kitti-odom-eval does, so ``align="none"`` compares two trajectories that start at the origin.
    (This is the evo / TUM-style ATE in metres, not the 5-frame snippet ATE of Table I.)
    Returns dict ``ate_rmse``, ``ate_mean`` (m), ``num_frames``.
    """
    G, P = as_poses(gt_poses, "gt_poses"), as_poses(pred_poses, "pred_poses")
    if G.shape != P.shape:
        raise ValueError(f"gt_poses has {len(G)} poses but pred_poses has {len(P)}")
    G, P = invert(G[:1]) @ G, invert(P[:1]) @ P
    e = np.linalg.norm(align_trajectory(G, P, align)[:, :3, 3] - G[:, :3, 3], axis=1)
    return {"ate_rmse": float(np.sqrt(np.mean(e ** 2))), "ate_mean": float(e.mean()), "num_frames": int(len(e))}


def relative_pose_error(gt_poses, pred_poses, delta: int = 1, align: str = "scale", pairs=None) -> dict:
    """Relative pose error (TUM RGB-D benchmark): drift per ``delta`` frames.

    ``E_i = inv(inv(G_i) G_{i+d}) @ (inv(P_i) P_{i+d})`` after :func:`align_trajectory` (``align``);
    ``pairs``: optional ``(K, 2)`` frame index pairs ``(i, j)`` to use instead of ``(i, i+delta)``.
    Returns dict ``trans_rmse`` / ``trans_mean`` (m) and ``rot_rmse`` / ``rot_mean`` (deg), ``num_pairs``.
    """
    G = as_poses(gt_poses, "gt_poses")
    P = align_trajectory(G, pred_poses, align)
    if pairs is None:
        E = invert(relative_poses(G, delta)) @ relative_poses(P, delta)
    else:
        ij = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        i, j = ij[:, 0], ij[:, 1]
        E = invert(invert(G[i]) @ G[j]) @ (invert(P[i]) @ P[j])
    t = np.linalg.norm(E[:, :3, 3], axis=1)
    r = np.degrees(rotation_angle(E[:, :3, :3]))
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


def yaw_correlation(gt_yaws, pred_yaws) -> float:
    """Pearson correlation of two ``(K,)`` yaw series; NaN when either spreads less than :data:`YAW_STD_MIN`."""
    g, p = as_array(gt_yaws, "gt_yaws").ravel(), as_array(pred_yaws, "pred_yaws").ravel()
    if g.shape != p.shape or len(g) < 2:
        raise ValueError(f"gt_yaws and pred_yaws must have the same length >= 2, got {g.shape} and {p.shape}")
    if g.std() <= YAW_STD_MIN or p.std() <= YAW_STD_MIN:
        return float("nan")
    return float(np.corrcoef(g, p)[0, 1])


def yaw_errors(gt_poses, pred_poses) -> dict:
    """Does the predicted trajectory turn with the ground truth? Per-frame yaw (:func:`frame_yaws`) compared.

    - ``yaw_corr``: Pearson correlation of predicted and true per-frame yaw (NaN when either is
      constant, std <= :data:`YAW_STD_MIN`: a correlation is undefined there, and a constant output
      has learnt no turn).
    - ``yaw_ratio``: spread ratio ``std(pred yaw) / std(gt yaw)`` (1 = turns of the right size;
      a net that turns too little gives < 1). NaN when the ground-truth yaw is constant.
    - ``heading_gt_deg`` / ``heading_pred_deg``: total heading change, the sum of the per-frame yaws
      (so a full loop is 360, not 0).
    - ``heading_err_deg = |heading_pred - heading_gt|`` and ``heading_err_pct`` = that in % of
      ``|heading_gt|`` (NaN when the ground truth turns by less than 1e-9 deg in total).
    - ``turn_gt_deg``: the ground truth's total turning ``sum |yaw|`` -- an S-bend or a there-and-back
      turns a lot with a net heading change near 0, where ``heading_err_pct`` is not informative;
      ``heading_drift_deg``: the worst heading error along the way, ``max_k |sum_{i<k} (pred_i - gt_i)|``,
      and ``heading_drift_pct`` that in % of ``turn_gt_deg``.
    - ``yaw_std_gt_deg`` / ``yaw_std_pred_deg``: the two spreads; ``num_frames`` = M.

    Args:
        gt_poses, pred_poses: ``(M, 4, 4)`` camera-to-world poses of the same frames (any scale).
    """
    G, P = as_poses(gt_poses, "gt_poses"), as_poses(pred_poses, "pred_poses")
    if G.shape != P.shape:
        raise ValueError(f"gt_poses has {len(G)} poses but pred_poses has {len(P)}")
    if len(G) < 3:
        raise ValueError(f"need at least 3 poses (2 motions) for yaw statistics, got {len(G)}")
    g, p = frame_yaws(G), frame_yaws(P)
    sg, sp = float(g.std()), float(p.std())
    corr = yaw_correlation(g, p)
    hg, hp = float(np.degrees(g.sum())), float(np.degrees(p.sum()))
    err = abs(hp - hg)
    turn = float(np.degrees(np.abs(g).sum()))
    drift = float(np.degrees(np.abs(np.cumsum(p) - np.cumsum(g)).max()))
    return {"yaw_corr": corr, "yaw_ratio": sp / sg if sg > YAW_STD_MIN else float("nan"),
            "heading_gt_deg": hg, "heading_pred_deg": hp, "heading_err_deg": err,
            "heading_err_pct": 100.0 * err / abs(hg) if abs(hg) > 1e-9 else float("nan"),
            "turn_gt_deg": turn, "heading_drift_deg": drift,
            "heading_drift_pct": 100.0 * drift / turn if turn > 1e-9 else float("nan"),
            "yaw_std_gt_deg": float(np.degrees(sg)), "yaw_std_pred_deg": float(np.degrees(sp)),
            "num_frames": int(len(G))}


#: the parts of a frame-to-frame motion :func:`ate_components` separates
ATE_COMPONENTS = ("rotation", "direction", "length")


def ate_components(gt_poses, pred_poses, snippet_length: int | None = None) -> dict:
    """Which part of the motion the 5-frame ATE comes from: the ATE with only one part predicted.

    Every frame-to-frame motion ``inv(P_i) @ P_{i+1}`` splits into its rotation ``R``, the direction
    ``t / |t|`` and the length ``|t|`` of its step. For each part, the predicted part is combined with the
    two other parts of the ground truth, the hybrid motions are chained into a trajectory and scored with
    :func:`sequence_ate` (all snippets, the same protocol as Table I). A part the prediction gets right
    scores 0; the three do not add up to the full ATE (the errors interact), but they rank the causes: on
    the miniature held-out sequences the direction of each step, not its rotation, sets the ATE
    (notebook 06). The scale of the prediction does not matter (each snippet is scaled by the protocol).

    A step of length 0 has no direction: there the other trajectory's direction is used (so a
    prediction that stands still is judged by its length, not its direction).

    Args:
        gt_poses, pred_poses: ``(M, 4, 4)`` camera-to-world poses of the same frames (prediction at any scale).
        snippet_length: N (default :data:`~ganvo_lite.evaluation.trajectory.ATE_SNIPPET_LENGTH`, 5).
    Returns:
        dict ``ate`` (the prediction as it is) and one mean ATE per part of :data:`ATE_COMPONENTS`
        (``rotation``: only the rotations predicted, ``direction``: only the step directions,
        ``length``: only the step lengths), all floats, same units as :func:`sequence_ate`.
    """
    G, P = as_poses(gt_poses, "gt_poses"), as_poses(pred_poses, "pred_poses")
    if G.shape != P.shape:
        raise ValueError(f"gt_poses has {len(G)} poses but pred_poses has {len(P)}")
    N = ATE_SNIPPET_LENGTH if snippet_length is None else int(snippet_length)
    rel_g, rel_p = relative_poses(G), relative_poses(P)
    len_g = np.linalg.norm(rel_g[:, :3, 3], axis=1)
    len_p = np.linalg.norm(rel_p[:, :3, 3], axis=1)
    tiny = 1e-12 * (1.0 + max(len_g.max(), len_p.max()))
    dir_g = rel_g[:, :3, 3] / np.maximum(len_g, tiny)[:, None]
    dir_p = rel_p[:, :3, 3] / np.maximum(len_p, tiny)[:, None]
    dir_g = np.where((len_g > tiny)[:, None], dir_g, dir_p)  # no direction of its own: borrow the other's
    dir_p = np.where((len_p > tiny)[:, None], dir_p, dir_g)

    def ate_of(R, d, length) -> float:
        rel = np.tile(np.eye(4), (len(R), 1, 1))
        rel[:, :3, :3], rel[:, :3, 3] = R, d * length[:, None]
        return sequence_ate(G, snippets_from_trajectory(integrate_relative_poses(rel), N))["mean"]

    Rg, Rp = rel_g[:, :3, :3], rel_p[:, :3, :3]
    return {"ate": sequence_ate(G, snippets_from_trajectory(P, N))["mean"],
            "rotation": ate_of(Rp, dir_g, len_g), "direction": ate_of(Rg, dir_p, len_g),
            "length": ate_of(Rg, dir_g, len_p)}
