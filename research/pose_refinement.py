"""The pose net's output against the same poses refined on the photometric loss (``ganvo_lite.refinement``).

For each checkpoint and each held-out odometry sequence: the pose net on every 3-frame window (the one
inference path), then the same windows refined for ``--steps`` Adam iterations with the model's own depth;
both chained into the full trajectory and scored with ``evaluation.sequence_pose_measures`` (5-frame ATE,
yaw correlation, heading drift, KITTI devkit t_err / r_err). The photometric error of the windows at the
net's and at the refined poses is printed as well. Writes one JSON object (``--out``) with every number.

Usage::

    python research/pose_refinement.py               # the committed model: 2 levels x 40 steps, up to 2x the net's size
    python research/pose_refinement.py runs/a/checkpoint.pt runs/b/checkpoint.pt --scale 1 --out refine.json

About 2.5 minutes per 800-frame sequence (40 steps at 64x208, then 40 at 128x416) on two cores.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from ganvo_lite import evaluation as ev
from ganvo_lite import inference, refinement
from ganvo_lite.data.dataset import SnippetDataset
from ganvo_lite.paths import REPO_ROOT, mini_root
from ganvo_lite.training import load_models

MEASURES = ("ate", "yaw_corr", "yaw_ratio", "heading_drift_pct", "heading_err_pct", "t_err", "r_err")


def sequence_rows(models, cfg, odo_root, name: str, steps: int, scale: int, levels: int, traj_dir=None) -> dict:
    """``{"net": measures, "refined": measures, "photometric_error": {...}}`` of one sequence; the refinement
    works on the frames at ``scale`` times the network's input size."""
    size = (cfg.data.height, cfg.data.width)
    ds = SnippetDataset.from_kitti_odometry(odo_root, [name], snippet_length=1, size=size, load_poses=True)
    items = [ds[i] for i in range(len(ds))]  # each frame read once
    frames = torch.stack([it["imgs"][0] for it in items])
    gt = torch.stack([it["poses"][0] for it in items]).double().numpy()
    big = SnippetDataset.from_kitti_odometry(odo_root, [name], snippet_length=1, size=(scale * size[0], scale * size[1]),
                                             load_poses=False)
    L = int(cfg.data.snippet_length)
    vecs = inference.predict_pose_vectors(models["pose"], frames, L)
    t0 = time.time()
    refined = refinement.refine_pose_vectors(models["depth"], inference.FrameSource(big), vecs, big[0]["K"], steps=steps,
                                             depth_size=size, levels=levels)
    wall = time.time() - t0
    K = items[0]["K"]
    out = {"frames": len(frames), "refine_wall_s": round(wall, 1)}
    for key, v in (("net", vecs), ("refined", refined)):
        m = ev.sequence_pose_measures(gt, ev.snippet_poses_from_vectors(v))
        out[key] = {k: float(m[k]) for k in MEASURES}
        if traj_dir is not None and key == "refined":
            aligned = ev.align_trajectory(gt, m["details"]["trajectory"], "scale")
            ev.write_kitti_trajectory(Path(traj_dir) / f"{name}.txt", aligned)
    # the loss both were judged by, at the network's size: the windows' mean photometric error (every 8th window)
    idx = list(range(0, len(vecs), 8))
    win = torch.stack([frames[k:k + L] for k in idx])
    c = L // 2
    with torch.no_grad():
        depth = models["depth"](win[:, c])[0]
        src = [win[:, j] for j in range(L) if j != c]
        out["photometric_error"] = {
            key: float(refinement.window_photometric_error(win[:, c], src, depth, torch.as_tensor(v[idx]).float(),
                                                           K).mean()) for key, v in (("net", vecs), ("refined", refined))}
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("checkpoints", nargs="*", default=[str(REPO_ROOT / "data" / "checkpoints" / "ganvo_mini.pt")])
    ap.add_argument("--data", default=None, help="dataset root (default: the miniature dataset)")
    ap.add_argument("--steps", type=int, default=40, help="Adam steps per level")
    ap.add_argument("--levels", type=int, default=2, help="coarse-to-fine levels (refinement.refine_pose_vectors)")
    ap.add_argument("--trajectories", default=None,
                    help="write the refined, scale-aligned trajectories of the FIRST checkpoint here (KITTI format)")
    ap.add_argument("--scale", type=int, default=2, help="refine at this many times the network's input size")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", default=None, help="write the results here as JSON")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    root = args.data or str(mini_root())
    results = {"steps": args.steps, "levels": args.levels, "scale": args.scale, "data": root, "checkpoints": {}}
    for i, ck in enumerate(args.checkpoints):
        models, cfg = load_models(ck, "cpu")
        rows = {name: sequence_rows(models, cfg, f"{root}/odometry", name, args.steps,
                                    args.scale, args.levels, args.trajectories if i == 0 else None) for name in cfg.data.pose_sequences}
        results["checkpoints"][ck] = rows
        for name, r in rows.items():
            for key in ("net", "refined"):
                print(f"{ck} {name} {key:<8} " + " ".join(f"{k} {r[key][k]:.4g}" for k in MEASURES)
                      + f" photometric {r['photometric_error'][key]:.4f}", flush=True)
    if args.out:
        with open(args.out, "w") as f:
            json.dump(results, f, indent=1)
            f.write("\n")


if __name__ == "__main__":
    main()
