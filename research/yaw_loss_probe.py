"""Is the pose net's too-small yaw what the photometric loss wants, or is the net short of the loss's optimum?

On evenly spread training snippets of the checkpoint's own data (no augmentation, networks in eval mode), the
script computes the training loss L_g (``training.step.forward_snippet``: the model's depth, its pose, the
multi-scale warps) twice over a range of gains g: with the net's yaw output times g, and with the
ground-truth yaw (from the drives' poses) times g in its place, every other pose number the net's. It also
prints the least-squares slope, correlation and spread ratio of the net's per-source yaw against the truth on
the same snippets.

Reading it: if L_g with the net's own yaw is lowest near g = 1 while the true yaw gives a clearly lower L_g,
the net sits where scaling its output cannot help -- its yaw errors are per snippet, not one gain -- and the
loss would reward a net that measured yaw better (under-fitting, not a biased loss); a minimum of the
ground-truth curve far from g = 1 would instead mean the loss, with this depth, prefers other turns.

Usage: ``python research/yaw_loss_probe.py [CHECKPOINT] [--snippets 120]`` (default: the committed model).
Prints a JSON object.
"""
from __future__ import annotations

import argparse
import json

import numpy as np
import torch
from torch import nn

from ganvo_lite.data.dataset import SnippetDataset
from ganvo_lite.geometry import pose_mat_to_vec
from ganvo_lite.paths import REPO_ROOT
from ganvo_lite.training import load_models
from ganvo_lite.training.data import data_root
from ganvo_lite.training.step import forward_snippet

YAW = 4  #: index of the yaw (rotation about the camera's vertical y axis) in ``[tx, ty, tz, rx, ry, rz]``
GAINS = (0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.4)


def gt_pose_vectors(poses: torch.Tensor) -> torch.Tensor:
    """``(B, 3, 4, 4)`` camera-to-world poses of 3-frame snippets -> ``(B, 2, 6)`` T_tgt_to_src vectors."""
    P = poses.double()
    return torch.stack([pose_mat_to_vec((torch.linalg.inv(P[:, s]) @ P[:, 1]).float()) for s in (0, 2)], dim=1)


class YawOverride(nn.Module):
    """The pose net with its yaw output replaced by ``gain * (net's yaw)`` or ``gain * (given yaw)``."""

    def __init__(self, net: nn.Module):
        super().__init__()
        self.net, self.gain, self.yaw = net, 1.0, None

    def forward(self, snippet: torch.Tensor) -> torch.Tensor:
        out = self.net(snippet).clone()
        out[..., YAW] = self.gain * (out[..., YAW] if self.yaw is None else self.yaw)
        return out


@torch.no_grad()
def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoint", nargs="?", default=str(REPO_ROOT / "data" / "checkpoints" / "ganvo_mini.pt"))
    ap.add_argument("--snippets", type=int, default=120, help="training snippets, evenly spread (batches of 4)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    models, cfg = load_models(args.checkpoint, "cpu")
    if cfg.data.snippet_length != 3:
        raise SystemExit(f"{args.checkpoint}: this probe handles 3-frame snippets, the checkpoint trains on "
                         f"{cfg.data.snippet_length}")
    root = data_root(cfg)
    ds = SnippetDataset.from_kitti_raw(root / "raw", root / cfg.data.train_split, snippet_length=3,
                                       size=(cfg.data.height, cfg.data.width), load_depth=False, load_poses=True)
    picks = np.linspace(0, len(ds) - 1, min(args.snippets, len(ds))).round().astype(int)
    batches = [torch.utils.data.default_collate([ds[int(i)] for i in picks[b:b + 4]]) for b in range(0, len(picks), 4)]
    for m in models.values():
        m.eval()
    gt = [gt_pose_vectors(b["poses"])[..., YAW] for b in batches]
    net = torch.cat([models["pose"](b["imgs"])[..., YAW] for b in batches]).flatten().numpy()
    truth = torch.cat(gt).flatten().numpy()
    wrap = YawOverride(models["pose"])
    nets = dict(models, pose=wrap)
    curves = {}
    for name in ("net", "ground_truth"):
        curves[name] = {}
        for g in GAINS:
            wrap.gain, losses = g, []
            for b, y in zip(batches, gt):
                wrap.yaw = y if name == "ground_truth" else None
                losses.append(forward_snippet(nets, b, cfg)["l_g"].item())
            curves[name][f"{g:g}"] = round(float(np.mean(losses)), 5)
    print(json.dumps({"checkpoint": args.checkpoint, "snippets": int(len(picks)),
                      "net_yaw_vs_truth": {"slope": round(float(np.polyfit(truth, net, 1)[0]), 3),
                                           "corr": round(float(np.corrcoef(truth, net)[0, 1]), 3),
                                           "std_ratio": round(float(net.std() / truth.std()), 3)},
                      "l_g_by_yaw_gain": curves}, indent=1))


if __name__ == "__main__":
    main()
