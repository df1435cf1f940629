"""Validation on the held-out sequences: median-scaled depth errors, the 5-frame ATE and the yaw measures.

Both follow the public protocols implemented in :mod:`ganvo_lite.evaluation` (Eigen crop, 80 m cap,
per-image median scaling; SfMLearner's 5-frame ATE with a least-squares scale). This module only runs
the networks and hands their outputs to those functions.

5-frame snippets from a 3-frame pose net: the net runs on every 3-frame window and the consecutive
motions are chained into 5-frame snippets (``evaluation.snippets_for_ate``, the same rule as
``python -m ganvo_lite evaluate``); a net trained on 5-frame snippets is evaluated on its own output.
"""
from __future__ import annotations

import numpy as np
import torch

from .. import evaluation as ev
from .. import inference
from ..config import Config

#: validation runs the pose net on every 4th 5-frame snippet for ``ate_direct`` (an estimate of the mean over
#: all snippets, which ``evaluate`` computes): all of them cost twice the rest of the pose validation
#: (measured: 7.6 s vs 3.7 s per 820-frame sequence, 1 thread)
DIRECT_STRIDE = 4

__all__ = ["DIRECT_STRIDE", "predict_depths", "predict_snippet_poses", "depth_metrics", "pose_metrics", "validate",
           "baselines"]


def predict_depths(depth_net, images: torch.Tensor, device=None, batch_size: int = 16) -> list[np.ndarray]:
    """Depth ``(H, W)`` per image of ``images (M, 3, H, W)`` (already at the network's size), eval mode.

    :func:`ganvo_lite.inference.predict_depth` (the one inference path); ``device`` is unused
    (the network runs where its weights are) and kept for callers of the old signature.
    """
    return inference.predict_depth(depth_net, images, batch_size=batch_size)


def predict_snippet_poses(pose_net, images: torch.Tensor, device=None, train_length: int = 3,
                          snippet_length: int = ev.ATE_SNIPPET_LENGTH, batch_size: int = 16) -> np.ndarray:
    """``(M-N+1, N, 4, 4)`` ATE snippets of ``images (M, 3, H, W)``: :func:`ganvo_lite.inference.predict_snippets`
    with the net run on ``train_length``-frame windows (chained when shorter than N = ``snippet_length``)."""
    return inference.predict_snippets(pose_net, images, train_length, snippet_length, batch_size=batch_size)


def depth_metrics(depth_net, depth_set: dict, device=None) -> dict[str, float]:
    """Median-scaled Eigen metrics (cap 80 m, Garg crop) over ``depth_set = {"images", "gt"}``,
    plus the mean per-image log-depth spread of the predictions (collapse indicator)."""
    preds = predict_depths(depth_net, depth_set["images"])
    res = ev.evaluate_depth(depth_set["gt"], preds)
    out = {k: res[k] for k in ev.DEPTH_METRICS}
    out["val_spread"] = float(np.mean([np.log(p).std() for p in preds]))
    return out


def pose_metrics(pose_net, sequences: list[dict], device=None, train_length: int = 3,
                 snippet_length: int = ev.ATE_SNIPPET_LENGTH) -> dict[str, float]:
    """Pose measures per held-out sequence ``<name>`` and pooled (names below).

    Per sequence: ``ate_<name>`` (5-frame ATE from the training-length windows, chained when
    shorter: the number training has always logged), ``ate_direct_<name>`` (the net run on
    5-frame snippets directly, the paper's Table I set-up; estimated on every :data:`DIRECT_STRIDE`-th
    snippet; NaN for a ``pose_input="stacked"`` net, which reads only its training length), the yaw measures of
    :func:`ganvo_lite.evaluation.yaw_errors` on the chained full trajectory (``yaw_corr_<name>``,
    ``yaw_ratio_<name>``, ``heading_gt_deg_<name>``, ``heading_pred_deg_<name>``,
    ``heading_err_deg_<name>``, ``heading_err_pct_<name>``, ``turn_gt_deg_<name>``, ``heading_drift_deg_<name>``,
    ``heading_drift_pct_<name>``), the scale-aligned KITTI devkit errors
    ``t_err_<name>`` (%) / ``r_err_<name>`` (deg/100 m) -- NaN when the path (``path_m_<name>``,
    metres) is shorter than the devkit's shortest segment (100 m): no segment exists, so no
    number -- and the 1-frame RPE ``rpe_trans_<name>`` (m) / ``rpe_rot_<name>`` (deg)
    (:func:`ganvo_lite.evaluation.sequence_pose_measures`, the function ``evaluate`` uses too).
    Pooled: ``ate`` / ``ate_direct`` (mean over all snippets), ``yaw_corr`` / ``yaw_ratio`` (over
    all frames of all sequences), ``heading_err_pct_max`` / ``heading_drift_pct_max`` (the worst sequence).
    The keys are the same at every call (NaN where undefined), so ``val.csv`` keeps its columns.
    Cost: a pose-net pass over every 3-frame window and over every :data:`DIRECT_STRIDE`-th 5-frame
    snippet; the rest is numpy (about 0.5 s per 820-frame sequence).
    """
    out, pooled, pooled_direct, yaw_g, yaw_p, heading_pct, drift_pct = {}, [], [], [], [], [], []
    for seq in sequences:
        name, gt, images = seq["name"], seq["poses"], seq["images"]
        net = ev.snippet_poses_from_vectors(inference.predict_pose_vectors(pose_net, images, train_length))
        direct = inference.predict_direct_snippets(pose_net, images, train_length, snippet_length, stride=DIRECT_STRIDE)
        m = ev.sequence_pose_measures(gt, net, direct, snippet_length, direct_stride=DIRECT_STRIDE)
        out.update({f"{k}_{name}": m[k] for k in ev.POSE_MEASURES})
        d = m["details"]
        pooled.extend(d["ate"]["per_snippet"])
        pooled_direct.extend(d["ate_direct"]["per_snippet"])
        heading_pct.append(m["heading_err_pct"])
        drift_pct.append(m["heading_drift_pct"])
        yaw_g.append(ev.frame_yaws(gt))
        yaw_p.append(ev.frame_yaws(d["trajectory"]))
    out["ate"] = float(np.mean(pooled))
    out["ate_direct"] = float(np.mean(pooled_direct)) if pooled_direct else float("nan")
    g, p = np.concatenate(yaw_g), np.concatenate(yaw_p)
    out["yaw_corr"] = ev.yaw_correlation(g, p)
    out["yaw_ratio"] = float(p.std() / g.std()) if g.std() > ev.YAW_STD_MIN else float("nan")
    out["heading_err_pct_max"] = float(np.max(heading_pct))  # NaN if any sequence's is undefined
    out["heading_drift_pct_max"] = float(np.max(drift_pct))
    return out


def validate(models: dict, val_sets: dict, cfg: Config, device) -> dict[str, float]:
    """Depth and pose metrics of ``models`` on ``val_sets`` (keys ``"depth"`` and/or ``"pose"``)."""
    metrics = {}
    if val_sets.get("depth"):
        metrics.update(depth_metrics(models["depth"], val_sets["depth"]))
    if val_sets.get("pose"):
        metrics.update(pose_metrics(models["pose"], val_sets["pose"], None, cfg.data.snippet_length,
                                    cfg.data.ate_length))
    return metrics


def baselines(val_sets: dict, snippet_length: int = ev.ATE_SNIPPET_LENGTH) -> dict[str, dict]:
    """What a model must beat: constant (median-scaled) depth, zero motion, straight constant speed."""
    out = {}
    if val_sets.get("depth"):
        gts = val_sets["depth"]["gt"]
        res = ev.evaluate_depth(gts, ev.constant_depth_baseline(gts))
        out["constant_depth"] = {k: res[k] for k in ev.DEPTH_METRICS}
    if val_sets.get("pose"):
        for name, make in (("zero_motion", lambda S: np.zeros((S, snippet_length, 3))),
                           ("constant_speed", lambda S: ev.constant_velocity_snippets(S, snippet_length))):
            row, pooled = {}, []
            for seq in val_sets["pose"]:
                S = len(seq["poses"]) - snippet_length + 1
                res = ev.sequence_ate(seq["poses"], make(S))
                row[f"ate_{seq['name']}"] = res["mean"]
                pooled.extend(res["per_snippet"])
            row["ate"] = float(np.mean(pooled))
            out[name] = row
    return out
