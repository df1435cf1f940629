"""Validation on the held-out sequences: median-scaled depth errors and the 5-frame ATE.

Both follow the public protocols implemented in :mod:`ganvo_lite.evaluation` (Eigen crop, 80 m cap,
per-image median scaling; SfMLearner's 5-frame ATE with a least-squares scale). This module only runs
the networks and hands their outputs to those functions.

5-frame snippets from a 3-frame pose net: the net is applied to every 3-frame window of the sequence;
the window centred at frame ``j`` gives ``T_{j->j+1}`` (and, for the first window, ``T_{1->0}``); the
motions ``inv(P_j) P_{j+1} = inv(T_{j->j+1})`` are chained into each 5-frame snippet. A net trained on
5-frame snippets is applied to the 5-frame snippets directly (the SfMLearner set-up).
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

    images ``(M,3,H,W)`` -> ``(M-snippet_length+1, snippet_length, 4, 4)`` (input of ``sequence_ate``).
    """
    from ..geometry import invert_pose, pose_vec_to_mat

    pose_net.eval()
    M, N = len(images), snippet_length
    if train_length == N:  # the net sees the whole snippet
        vecs = []
        for k0 in range(0, M - N + 1, batch_size):
            ks = range(k0, min(k0 + batch_size, M - N + 1))
            snip = torch.stack([images[k:k + N] for k in ks]).to(device)  # (b,N,3,H,W)
            vecs.append(pose_net(snip).float().cpu())
        return ev.snippet_poses_from_vectors(torch.cat(vecs).double().numpy())
    if train_length != 3:
        raise ValueError(f"ATE over {N}-frame snippets needs a net trained on 3 or {N} frames, got {train_length}")
    # window centred at j = 1..M-2 -> vectors [T_{j->j-1}, T_{j->j+1}]
    vecs = []
    for j0 in range(1, M - 1, batch_size):
        js = range(j0, min(j0 + batch_size, M - 1))
        snip = torch.stack([images[j - 1:j + 2] for j in js]).to(device)  # (b,3,3,H,W)
        vecs.append(pose_net(snip).float().cpu())
    vecs = torch.cat(vecs).double()                                          # (M-2, 2, 6)
    fwd = invert_pose(pose_vec_to_mat(vecs[:, 1]))                            # inv(T_{j->j+1}), j = 1..M-2
    first = pose_vec_to_mat(vecs[:1, 0])                                     # T_{1->0} = inv(P_0) P_1
    rel = torch.cat([first, fwd]).numpy()                                    # (M-1, 4, 4): rel[j] = inv(P_j) P_{j+1}
    S = M - N + 1
    Q = np.tile(np.eye(4), (S, N, 1, 1))
    for i in range(1, N):
        Q[:, i] = Q[:, i - 1] @ rel[i - 1:i - 1 + S]
    return Q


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
