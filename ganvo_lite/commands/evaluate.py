"""``python -m ganvo_lite evaluate``: a checkpoint's depth (Table II) and pose (Table I) numbers.

Argument parsing around :func:`ganvo_lite.evaluation.evaluate_checkpoint` (the pipeline, in documented
pieces); the printed tables and the files are the library's.

Depth: the frames of an Eigen-style split file (default ``<data>/splits/eigen_test_files.txt``) from a
KITTI raw root (default ``<data>/raw``); ground truth from ``proj_depth/groundtruth`` when present,
else the projected velodyne scan (``--gt velodyne`` forces the scan: the published protocol).
Pose: KITTI odometry sequences (default ``09,10`` under ``<data>/odometry``), 5-frame ATE over every
snippet, plus the full trajectory (scale-aligned) with KITTI devkit errors and RPE.

Writes under ``--out``: ``depth_results.json`` / ``pose_results.json`` (all numbers, the protocol, the
baselines), ``trajectories/{kitti,kitti_unaligned,kitti_gt}/<NN>.txt`` (12 numbers a line, readable by
the KITTI devkit and evo), ``trajectories/{tum,tum_gt}/<NN>.txt`` (``t tx ty tz qx qy qz qw``) and
``figures/*.png``.

Examples::

    python -m ganvo_lite evaluate --checkpoint data/checkpoints/ganvo_mini.pt          # miniature dataset
    python -m ganvo_lite evaluate --checkpoint ckpt.pt --task depth --gt velodyne \
        --split splits/eigen_test_files.txt --raw-root /data/kitti_raw                 # real KITTI, Table II
    python -m ganvo_lite evaluate --checkpoint ckpt.pt --task pose \
        --odometry-root /data/kitti_odometry/dataset --sequences 09,10                 # real KITTI, Table I
"""
from __future__ import annotations

import argparse
from pathlib import Path

# the library (torch, numpy) is imported in run(): `evaluate --help` only builds the parser
# (python -m ganvo_lite imports the chosen command's module)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--checkpoint", required=True, type=Path, help="checkpoint written by `train`")
    p.add_argument("--data", type=Path, default=None,
                   help="dataset root in the miniature layout (raw/, odometry/, splits/); default: the miniature "
                        "dataset (rendered on first use)")
    p.add_argument("--task", choices=("depth", "pose", "all"), default="all", help="what to evaluate (default: all)")
    p.add_argument("--split", type=Path, default=None,
                   help="depth: Eigen-style test split file (default <data>/splits/eigen_test_files.txt)")
    p.add_argument("--raw-root", type=Path, default=None, help="depth: KITTI raw root (default <data>/raw)")
    p.add_argument("--gt", choices=("auto", "velodyne", "png"), default="auto",
                   help="depth ground truth: annotated PNG if present else velodyne (auto), or force one")
    p.add_argument("--cap", type=float, default=None, help="depth cap in metres (default 80; 50 for Garg's rows)")
    p.add_argument("--no-median-scaling", action="store_true", help="metric depth: skip per-image median scaling")
    p.add_argument("--max-frames", type=int, default=0, help="depth: evaluate at most this many split frames (0 = all)")
    p.add_argument("--odometry-root", type=Path, default=None, help="pose: KITTI odometry root (default <data>/odometry)")
    p.add_argument("--sequences", default="09,10", help="pose: comma-separated odometry sequences (default 09,10)")
    p.add_argument("--ate-length", type=int, default=None, help="frames per ATE snippet (default 5, Table I)")
    p.add_argument("--refine-steps", type=int, default=0,
                   help="pose: also report the net's poses refined by this many Adam steps per level on the photometric "
                        "loss with the model's depth (ganvo_lite.refinement; not part of GANVO; 0 = off; 40 = the "
                        "measured setting)")
    p.add_argument("--refine-levels", type=int, default=2, help="coarse-to-fine levels of the refinement (default 2)")
    p.add_argument("--refine-scale", type=int, default=2,
                   help="pose refinement on the frames at this many times the network's input size (default 2: "
                        "finer pixels pin the sideways motion down better; 1 = the network's size, 4x cheaper)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/evaluate/<checkpoint name>)")
    p.add_argument("--device", default="auto", help="cpu, cuda, or auto")
    p.add_argument("--batch-size", type=int, default=8)
    p.add_argument("--no-figures", action="store_true", help="do not write PNG figures")


#: option checks of ganvo_lite.evaluation.check_evaluation_options, named as typed here
_OPTION_NAMES = {"cap": "--cap", "max_frames": "--max-frames", "ate_length": "--ate-length",
                 "refine_steps": "--refine-steps", "refine_levels": "--refine-levels",
                 "refine_scale": "--refine-scale", "batch_size": "--batch-size", "gt": "--gt", "task": "--task"}


def run(args: argparse.Namespace) -> int:
    # imported on use, not at the top: building --help must not load torch / the library
    from .. import evaluation as ev

    cap = ev.DEPTH_CAP if args.cap is None else args.cap
    ate_length = ev.ATE_SNIPPET_LENGTH if args.ate_length is None else args.ate_length
    options = dict(task=args.task, gt=args.gt, cap=cap, max_frames=args.max_frames, ate_length=ate_length,
                   refine_steps=args.refine_steps, refine_levels=args.refine_levels, refine_scale=args.refine_scale,
                   batch_size=args.batch_size)
    ev.check_evaluation_options(**options, names=_OPTION_NAMES)  # before loading anything: one line, exit 1
    out = args.out or Path("runs") / "evaluate" / args.checkpoint.stem
    report = ev.evaluate_checkpoint(
        args.checkpoint, data=args.data, out=out, split=args.split, raw_root=args.raw_root,
        median_scaling=not args.no_median_scaling, odometry_root=args.odometry_root,
        sequences=[s.strip() for s in args.sequences.split(",") if s.strip()], device=args.device,
        figures=not args.no_figures, **options)
    print(report)
    print(f"results written to {out}")
    return 0
