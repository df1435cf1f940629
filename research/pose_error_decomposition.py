"""Where does a pose net's 5-frame ATE come from? Swap the predicted rotation or translation for the truth.

For each held-out sequence the checkpoint's pose net runs on every 3-frame window (the one inference path,
``inference.predict_trajectory``); the frame-to-frame motions are then recombined with the ground truth's
(rotation from one, translation from the other; or the predicted direction of travel with the true step
length), re-chained (``evaluation.integrate_relative_poses``) and scored over every 5-frame snippet with
``evaluation.sequence_ate``
(least-squares scale per snippet, as the paper's protocol). The rows with a single predicted part come from
``evaluation.ate_components``. Also printed: the spread of the predicted step
length relative to the truth (after one global scale), the mean and spread of the sideways component of the
predicted direction of travel, and the mean per-frame yaw bias.

Usage: ``python research/pose_error_decomposition.py [CHECKPOINT] [--data ROOT]`` (default: the committed model
on the miniature dataset).
"""
from __future__ import annotations

import argparse

import numpy as np
import torch

from ganvo_lite import evaluation as ev
from ganvo_lite import inference
from ganvo_lite.paths import REPO_ROOT, mini_root
from ganvo_lite.training import load_models
from ganvo_lite.training.data import build_val_sets


def ate5(gt: np.ndarray, pred: np.ndarray) -> float:
    """Mean 5-frame ATE over every snippet of two ``(M, 4, 4)`` trajectories (the paper's protocol)."""
    return ev.sequence_ate(gt, ev.snippets_from_trajectory(pred, ev.ATE_SNIPPET_LENGTH))["mean"]


def combine(rot_from: np.ndarray, trans: np.ndarray) -> np.ndarray:
    """Motions with the rotations of ``rot_from`` and the translations ``trans (K, 3)``."""
    out = np.tile(np.eye(4), (len(rot_from), 1, 1))
    out[:, :3, :3], out[:, :3, 3] = rot_from[:, :3, :3], trans
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("checkpoint", nargs="?", default=str(REPO_ROOT / "data" / "checkpoints" / "ganvo_mini.pt"))
    ap.add_argument("--data", default=str(mini_root()))
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    models, cfg = load_models(args.checkpoint, "cpu")
    cfg.data.root = args.data
    for seq in build_val_sets(cfg)["pose"]:
        gt = seq["poses"]
        pred = inference.predict_trajectory(models["pose"], seq["images"], cfg.data.snippet_length)
        rg, rp = ev.relative_poses(gt), ev.relative_poses(pred)
        tg, tp = rg[:, :3, 3], rp[:, :3, 3]
        ng, npred = np.linalg.norm(tg, axis=1), np.linalg.norm(tp, axis=1)
        direction = tp / npred[:, None]
        scale = np.median(ng) / np.median(npred)
        parts = ev.ate_components(gt, pred)
        rows = {"predicted": parts["ate"],
                "straight constant speed": ate5(gt, ev.constant_velocity_baseline(len(gt))),
                "true rotation + predicted translation": ate5(gt, ev.integrate_relative_poses(combine(rg, tp))),
                "predicted rotation + true translation": parts["rotation"],
                "predicted rotation + predicted direction x true length":
                    ate5(gt, ev.integrate_relative_poses(combine(rp, direction * ng[:, None]))),
                "true rotation + predicted direction x true length": parts["direction"],
                "true rotation + true direction x predicted length": parts["length"]}
        yaw_bias = np.degrees(np.mean(ev.frame_yaws(pred) - ev.frame_yaws(gt)))
        print(f"sequence {seq['name']}: step length (x{scale:.3g}) / true: spread {np.std(npred * scale / ng):.3f}; "
              f"sideways direction mean {direction[:, 0].mean():+.4f} (true {(tg[:, 0] / ng).mean():+.4f}), "
              f"spread {direction[:, 0].std():.4f} (true {(tg[:, 0] / ng).std():.4f}); yaw bias {yaw_bias:+.4f} deg/frame")
        for name, value in rows.items():
            print(f"   {name:<56} 5-frame ATE {value:.4f}")


if __name__ == "__main__":
    main()
