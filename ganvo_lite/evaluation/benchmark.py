"""``evaluate_trajectory``: the KITTI odometry measures of one predicted trajectory against its ground truth.

What kitti-odom-eval (Huangying-Zhan/kitti-odom-eval) reports for a sequence, computed with this
package's functions: both trajectories re-anchored at the first predicted frame, the prediction
aligned (``scale`` / ``scale_7dof`` / ``se3`` = ``6dof`` / ``sim3`` = ``7dof`` / ``none``), then

- ``t_err`` (%), ``r_err`` (deg/100 m): KITTI devkit segments of 100..800 m starting every 10 frames,
  averaged over all segments (:func:`~ganvo_lite.evaluation.pose.odometry_errors`);
- ``ate``: RMSE of the aligned positions (m) (:func:`~ganvo_lite.evaluation.pose.absolute_trajectory_error`);
- ``rpe_trans`` (m), ``rpe_rot`` (deg): the *mean* error of consecutive-frame motions (kitti-odom-eval
  prints means, not RMSEs; the RMSEs are returned too).

Inputs are arrays or files: KITTI files with 12 numbers a line (every frame) or 13 (a frame index first:
a subset of the frames, matched to the ground truth by index), or TUM files (``t tx ty tz qx qy qz qw``,
matched to the ground truth by nearest timestamp).
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import DataFormatError
from .alignment import ALIGNMENTS
from .arrays import as_poses, invert
from .io import kitti_columns, read_kitti_trajectory_indexed, read_tum_trajectory
from .pose import (ODOMETRY_LENGTHS, absolute_trajectory_error, odometry_errors, relative_pose_error, sequence_ate,
                   yaw_errors)
from .trajectory import ATE_SNIPPET_LENGTH, path_length, snippets_for_ate, trajectory_from_snippets

__all__ = ["TRAJECTORY_FORMATS", "POSE_MEASURES", "read_trajectory", "evaluate_trajectory", "format_trajectory_result",
           "sequence_pose_measures"]

TRAJECTORY_FORMATS = ("kitti", "tum")
#: the flat per-sequence measures of :func:`sequence_pose_measures` (``validate`` names them ``<measure>_<seq>``)
POSE_MEASURES = ("ate", "ate_direct", "yaw_corr", "yaw_ratio", "heading_gt_deg", "heading_pred_deg",
                 "heading_err_deg", "heading_err_pct", "turn_gt_deg", "heading_drift_deg", "heading_drift_pct",
                 "t_err", "r_err", "path_m", "rpe_trans", "rpe_rot")
TUM_MAX_DT = 0.01  #: seconds; a TUM prediction is matched to the ground-truth pose nearest in time within this


def read_trajectory(path: str | os.PathLike, format: str = "kitti") -> tuple[np.ndarray, np.ndarray]:
    """``(keys (M,), poses (M, 4, 4))`` of a trajectory file; keys are frame indices (KITTI) or seconds (TUM)."""
    if format == "kitti":
        return read_kitti_trajectory_indexed(path)
    if format == "tum":
        return read_tum_trajectory(path)
    raise ValueError(f"format must be one of {TRAJECTORY_FORMATS}, got {format!r}")


def _match(gt_keys, pred_keys, fmt: str, pred_name) -> np.ndarray:
    """Index into the ground truth of every prediction: by frame index (KITTI) or nearest time (TUM)."""
    if fmt == "kitti":
        pos = {int(k): i for i, k in enumerate(gt_keys)}
        missing = [int(k) for k in pred_keys if int(k) not in pos]
        if missing:
            raise DataFormatError(pred_name, f"frame {missing[0]} is not in the ground truth "
                                             f"({len(gt_keys)} frames, indices {int(gt_keys[0])}..{int(gt_keys[-1])})")
        return np.array([pos[int(k)] for k in pred_keys], dtype=np.int64)
    t = np.asarray(gt_keys, dtype=np.float64)
    if np.any(np.diff(t) <= 0):
        raise DataFormatError(pred_name, "ground-truth timestamps must increase")
    pk = np.asarray(pred_keys, dtype=np.float64)
    j = np.clip(np.searchsorted(t, pk), 0, len(t) - 1)
    left = np.clip(j - 1, 0, len(t) - 1)
    j = np.where(np.abs(t[left] - pk) <= np.abs(t[j] - pk), left, j)
    far = np.flatnonzero(np.abs(t[j] - pk) > TUM_MAX_DT)
    if far.size:
        raise DataFormatError(pred_name, f"pose at t={pk[far[0]]:.6f} s has no ground-truth pose within {TUM_MAX_DT} s")
    if np.any(np.diff(j) <= 0):
        raise DataFormatError(pred_name, "timestamps must increase and match distinct ground-truth poses")
    return j.astype(np.int64)


def evaluate_trajectory(gt, pred, format: str = "kitti", align: str = "scale") -> dict:
    """kitti-odom-eval's measures of a predicted trajectory (see the module docstring).

    Args:
        gt: ground truth: a file path, or ``(N, 4, 4)`` camera-to-world poses of every frame.
        pred: prediction: a file path, ``(N, 4, 4)`` poses of the same frames, or a pair
            ``(frame indices (M,), poses (M, 4, 4))`` for a subset.
        format: ``"kitti"`` or ``"tum"``, the layout of both files.
        align: ``"scale"`` (default, one least-squares scale: the monocular convention),
            ``"scale_7dof"``, ``"se3"``/``"6dof"``, ``"sim3"``/``"7dof"`` or ``"none"``.
    Returns:
        dict ``t_err`` (%), ``r_err`` (deg/100 m) -- ``None`` with ``odometry_note`` saying why when the
        path is shorter than 100 m (no devkit segment exists) --, ``num_segments``, ``per_length``,
        ``ate`` (m, RMSE), ``rpe_trans`` / ``rpe_rot`` (means over consecutive predicted frames, m / deg),
        ``rpe_trans_rmse`` / ``rpe_rot_rmse``, ``num_gt_frames``, ``num_matched``, ``path_length_m``, ``align``.
    Raises:
        DataFormatError for unreadable files or predictions with no ground-truth counterpart;
        ValueError for a bad ``align`` / ``format`` or fewer than 2 matched frames.
    """
    if align not in ALIGNMENTS + ("6dof", "7dof"):
        raise ValueError(f"align must be one of {ALIGNMENTS} (or '6dof' / '7dof'), got {align!r}")
    if format not in TRAJECTORY_FORMATS:
        raise ValueError(f"format must be one of {TRAJECTORY_FORMATS}, got {format!r}")
    if isinstance(gt, (str, os.PathLike)):
        gt_keys, G = read_trajectory(gt, format)
    else:
        G = as_poses(gt, "gt")
        gt_keys = np.arange(len(G))
    if isinstance(pred, (str, os.PathLike)):
        pred_name = Path(pred)
        pred_keys, P = read_trajectory(pred, format)
        if format == "kitti" and len(P) != len(G) and kitti_columns(pred) == 12:
            raise DataFormatError(pred, f"{len(P)} poses of 12 numbers but the ground truth has {len(G)}: a file "
                                        "covering a subset of the frames needs a frame index first (13 columns)")
    elif isinstance(pred, tuple):
        pred_name, pred_keys, P = "pred", np.asarray(pred[0]), as_poses(pred[1], "pred poses")
    else:
        pred_name, P = "pred", as_poses(pred, "pred")
        if len(P) != len(G):
            raise ValueError(f"gt has {len(G)} poses but pred has {len(P)} (pass (frame indices, poses) for a subset)")
        pred_keys = gt_keys
    idx = _match(gt_keys, pred_keys, "kitti" if not isinstance(gt, (str, os.PathLike)) else format, pred_name)
    if len(idx) < 2:
        raise ValueError(f"only {len(idx)} predicted frame(s) match the ground truth: nothing to evaluate")
    # re-anchor both at the first predicted frame, as kitti-odom-eval does (relative measures ignore it)
    G = invert(G[idx[0]])[None] @ G
    P = invert(P[0])[None] @ P
    Gm = G[idx]
    result = {"align": align, "num_gt_frames": int(len(G)), "num_matched": int(len(idx)),
              "path_length_m": float(path_length(G)[-1])}
    try:
        odo = odometry_errors(G, P, align=align, pred_frames=idx)
        result.update(t_err=odo["t_err"], r_err=odo["r_err"], num_segments=odo["num_segments"],
                      per_length=odo["per_length"], odometry_note=None)
    except ValueError as exc:  # no devkit segment: say why instead of giving a number
        note = (f"the ground-truth path is {result['path_length_m']:.1f} m long: no KITTI devkit segment "
                f"({min(ODOMETRY_LENGTHS)}..{max(ODOMETRY_LENGTHS)} m) fits"
                if result["path_length_m"] <= min(ODOMETRY_LENGTHS) else str(exc))
        result.update(t_err=None, r_err=None, num_segments=0, per_length={}, odometry_note=note)
    result["ate"] = absolute_trajectory_error(Gm, P, align)["ate_rmse"]
    pairs = np.flatnonzero(np.diff(idx) == 1)  # consecutive predicted frames (i, i+1)
    if pairs.size:
        rpe = relative_pose_error(Gm, P, align=align, pairs=np.stack([pairs, pairs + 1], 1))
        result.update(rpe_trans=rpe["trans_mean"], rpe_rot=rpe["rot_mean"], rpe_trans_rmse=rpe["trans_rmse"],
                      rpe_rot_rmse=rpe["rot_rmse"], rpe_pairs=rpe["num_pairs"])
    else:
        result.update(rpe_trans=None, rpe_rot=None, rpe_trans_rmse=None, rpe_rot_rmse=None, rpe_pairs=0)
    return result


def format_trajectory_result(r: dict, title: str | None = None) -> str:
    """kitti-odom-eval's printed block for one result of :func:`evaluate_trajectory` (3 decimals)."""
    def num(v, fmt="{:.3f}"):
        return "n/a" if v is None else fmt.format(v)

    lines = [title] if title else []
    lines += [f"frames: {r['num_matched']} predicted of {r['num_gt_frames']} (path {r['path_length_m']:.1f} m), "
              f"alignment: {r['align']}"]
    if r["t_err"] is None:
        lines += [f"Translational error (%):       n/a ({r['odometry_note']})",
                  "Rotational error (deg/100m):   n/a"]
    else:
        lines += [f"Translational error (%):       {num(r['t_err'])}   ({r['num_segments']} segments)",
                  f"Rotational error (deg/100m):   {num(r['r_err'])}"]
    lines += [f"ATE (m):                       {num(r['ate'])}",
              f"RPE (m):                       {num(r['rpe_trans'])}",
              f"RPE (deg):                     {num(r['rpe_rot'])}"]
    return "\n".join(lines)


def sequence_pose_measures(gt_poses, net_snippets, direct_snippets=None,
                           snippet_length: int = ATE_SNIPPET_LENGTH, direct_stride: int = 1) -> dict:
    """Every pose measure of one sequence from the pose net's output (used by ``validate`` and ``evaluate``).

    Args:
        gt_poses: ``(M, 4, 4)`` ground-truth camera-to-world poses.
        net_snippets: ``(M-L+1, L, 4, 4)`` the net's snippets on its training windows
            (:func:`~ganvo_lite.evaluation.trajectory.snippet_poses_from_vectors`, L = 3 for GANVO).
        direct_snippets: ``(M-N+1, N, 4, 4)`` the net run on N-frame snippets directly (the paper's
            Table I set-up), or ``None`` when L = N (then the same as ``ate``); with ``direct_stride`` k
            only every k-th of them (an estimate, see :func:`~ganvo_lite.evaluation.pose.sequence_ate`);
            ``False`` when the net cannot read N-frame snippets (a "stacked" pose net trained on L frames):
            ``ate_direct`` is then NaN over 0 snippets.
        snippet_length: N, the ATE snippet length (5).
    Returns:
        dict with the floats of :data:`POSE_MEASURES` -- ``ate`` (training windows, chained when L < N),
        ``ate_direct``, the :func:`yaw_errors` measures of the chained full trajectory, ``t_err`` /
        ``r_err`` of the KITTI devkit segments after one least-squares scale (NaN when the path,
        ``path_m``, is shorter than 100 m: no segment exists), ``rpe_trans`` (m) / ``rpe_rot`` (deg),
        1-frame RMSEs after the same scale -- and ``details``: the full result dicts (``ate``,
        ``ate_direct``, ``yaw``, ``odometry`` (None when too short), ``rpe``) and ``trajectory``
        ``(M, 4, 4)`` (network scale).
    """
    G = as_poses(gt_poses, "gt_poses")
    ate = sequence_ate(G, snippets_for_ate(net_snippets, snippet_length))
    if direct_snippets is False:
        direct = {"mean": float("nan"), "std": float("nan"), "num_snippets": 0, "per_snippet": []}
    else:
        direct = ate if direct_snippets is None else sequence_ate(G, direct_snippets, stride=direct_stride)
    traj = trajectory_from_snippets(net_snippets)
    yaw = yaw_errors(G, traj)
    length = float(path_length(G)[-1])
    odo = odometry_errors(G, traj, align="scale") if length > min(ODOMETRY_LENGTHS) else None
    rpe = relative_pose_error(G, traj, align="scale")
    nan = float("nan")
    out = {"ate": ate["mean"], "ate_direct": direct["mean"],
           **{k: yaw[k] for k in ("yaw_corr", "yaw_ratio", "heading_gt_deg", "heading_pred_deg",
                                  "heading_err_deg", "heading_err_pct", "turn_gt_deg", "heading_drift_deg",
                                  "heading_drift_pct")},
           "t_err": odo["t_err"] if odo else nan, "r_err": odo["r_err"] if odo else nan, "path_m": length,
           "rpe_trans": rpe["trans_rmse"], "rpe_rot": rpe["rot_rmse"]}
    out["details"] = {"ate": ate, "ate_direct": direct, "yaw": yaw, "odometry": odo, "rpe": rpe, "trajectory": traj}
    return out
