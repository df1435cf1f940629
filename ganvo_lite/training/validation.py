"""Validation on the held-out sequences: median-scaled depth errors and the 5-frame ATE.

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
from ..config import Config

__all__ = ["predict_depths", "predict_snippet_poses", "depth_metrics", "pose_metrics", "validate",
           "baselines"]


@torch.no_grad()
def predict_depths(depth_net, images: torch.Tensor, device, batch_size: int = 16) -> list[np.ndarray]:
    """Full-resolution depth ``(H,W)`` per image of ``images (M,3,H,W)``, in eval mode."""
    depth_net.eval()
    out = []
    for i in range(0, len(images), batch_size):
        d = depth_net(images[i:i + batch_size].to(device))
        d = d[0] if isinstance(d, (list, tuple)) else d
        out.extend(d[:, 0].float().cpu().numpy())
    return out


@torch.no_grad()
def predict_snippet_poses(pose_net, images: torch.Tensor, device, train_length: int = 3,
                          snippet_length: int = ev.ATE_SNIPPET_LENGTH, batch_size: int = 16) -> np.ndarray:
    """Poses of every ``snippet_length``-frame snippet of a sequence, relative to its first frame.

    The net runs on every ``train_length``-frame window of ``images (M,3,H,W)``; its snippets are turned
    into ATE snippets by :func:`ganvo_lite.evaluation.snippets_for_ate` (unchanged when the lengths
    agree, chained consecutive motions otherwise). Returns ``(M-snippet_length+1, snippet_length, 4, 4)``.
    """
    pose_net.eval()
    L = train_length
    vecs = []
    for k0 in range(0, len(images) - L + 1, batch_size):
        ks = range(k0, min(k0 + batch_size, len(images) - L + 1))
        vecs.append(pose_net(torch.stack([images[k:k + L] for k in ks]).to(device)).float().cpu())
    net_snippets = ev.snippet_poses_from_vectors(torch.cat(vecs).double().numpy())  # (M-L+1, L, 4, 4)
    return ev.snippets_for_ate(net_snippets, snippet_length)


def depth_metrics(depth_net, depth_set: dict, device) -> dict[str, float]:
    """Median-scaled Eigen metrics (cap 80 m, Garg crop) over ``depth_set = {"images", "gt"}``,
    plus the mean per-image log-depth spread of the predictions (collapse indicator)."""
    preds = predict_depths(depth_net, depth_set["images"], device)
    res = ev.evaluate_depth(depth_set["gt"], preds)
    out = {k: res[k] for k in ev.DEPTH_METRICS}
    out["val_spread"] = float(np.mean([np.log(p).std() for p in preds]))
    return out


def pose_metrics(pose_net, sequences: list[dict], device, train_length: int,
                 snippet_length: int = ev.ATE_SNIPPET_LENGTH) -> dict[str, float]:
    """5-frame ATE per held-out sequence (``ate_<name>``) and pooled over all snippets (``ate``)."""
    out, pooled = {}, []
    for seq in sequences:
        Q = predict_snippet_poses(pose_net, seq["images"], device, train_length, snippet_length)
        res = ev.sequence_ate(seq["poses"], Q)
        out[f"ate_{seq['name']}"] = res["mean"]
        pooled.extend(res["per_snippet"])
    out["ate"] = float(np.mean(pooled))
    return out


def validate(models: dict, val_sets: dict, cfg: Config, device) -> dict[str, float]:
    """Depth and pose metrics of ``models`` on ``val_sets`` (keys ``"depth"`` and/or ``"pose"``)."""
    metrics = {}
    if val_sets.get("depth"):
        metrics.update(depth_metrics(models["depth"], val_sets["depth"], device))
    if val_sets.get("pose"):
        metrics.update(pose_metrics(models["pose"], val_sets["pose"], device, cfg.data.snippet_length,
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
