"""``python -m ganvo_lite evaluate-trajectory``: a trajectory file against its ground truth, no checkpoint.

Prints what kitti-odom-eval prints for one sequence -- t_err (%) and r_err (deg/100 m) over the KITTI
devkit's 100..800 m segments, the full-trajectory ATE (m, RMSE) and the mean 1-frame RPE (m, deg) --
for one's own trajectories, ORB-SLAM's, kitti-odom-eval's or those ``evaluate`` / ``infer`` write.

Files: KITTI (12 numbers a line for every frame, or 13 with a frame index first for a subset of the
frames, matched to the ground truth by index) or TUM (``t tx ty tz qx qy qz qw``, matched by time).
Alignment (``--align``, default ``scale``: monocular predictions have no scale): ``scale`` (one
least-squares factor on the positions, both trajectories anchored at the first predicted frame),
``scale_7dof``, ``se3`` (= kitti-odom-eval's ``6dof``), ``sim3`` (= ``7dof``), ``none``.

Examples::

    python -m ganvo_lite evaluate-trajectory --gt poses/09.txt --pred result/09.txt
    python -m ganvo_lite evaluate-trajectory --gt gt_tum.txt --pred orbslam_tum.txt --format tum --align sim3
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

ALIGN_CHOICES = ("scale", "scale_7dof", "se3", "sim3", "6dof", "7dof", "none")  # evaluation.ALIGNMENTS + aliases


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--gt", required=True, type=Path, help="ground-truth trajectory file (KITTI poses/<NN>.txt or TUM)")
    p.add_argument("--pred", required=True, type=Path, help="predicted trajectory file (same format)")
    p.add_argument("--format", choices=("kitti", "tum"), default="kitti",
                   help="file format: kitti (12 or 13 numbers a line) or tum (t tx ty tz qx qy qz qw); default kitti")
    p.add_argument("--align", choices=ALIGN_CHOICES, default="scale",
                   help="alignment of the prediction before measuring (default scale, the monocular convention)")
    p.add_argument("--json", type=Path, default=None, help="also write all numbers (per segment length too) here")


def run(args: argparse.Namespace) -> int:
    # imported here, not at the top: the package imports torch, and `--help` should not wait for it
    from .. import evaluation as ev
    from ..fileio import atomic_write

    res = ev.evaluate_trajectory(args.gt, args.pred, format=args.format, align=args.align)
    print(ev.format_trajectory_result(res, title=f"{args.pred} against {args.gt}"))
    if args.json is not None:
        with atomic_write(args.json, "w") as f:
            json.dump({"gt": str(args.gt), "pred": str(args.pred), "format": args.format, **res}, f, indent=2)
            f.write("\n")
    return 0
