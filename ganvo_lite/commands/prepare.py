"""``python -m ganvo_lite prepare``: resize KITTI raw / KITTI odometry / Cityscapes once for training.

Examples::

    # KITTI raw, Eigen split by drives (test drives and the raw drives of odometry 09/10 left out),
    # plus the velodyne ground truth of the 697 Eigen test frames
    python -m ganvo_lite prepare kitti-raw --root /data/kitti_raw --out /data/prep/kitti \\
        --test-split monodepth2/splits/eigen/test_files.txt
    # the same drives, but the frame lists of Zhou et al. (monodepth2's eigen_zhou)
    python -m ganvo_lite prepare kitti-raw --root /data/kitti_raw --out /data/prep/kitti_zhou \\
        --split monodepth2/splits/eigen_zhou/train_files.txt --val-split monodepth2/splits/eigen_zhou/val_files.txt \\
        --test-split monodepth2/splits/eigen/test_files.txt
    python -m ganvo_lite prepare kitti-odometry --root /data/kitti_odometry --out /data/prep/odom --split 00-08
    # the grey download (data_odometry_gray: image_0), found automatically or asked for with --camera 0
    python -m ganvo_lite prepare kitti-odometry --root /data/kitti_odometry_gray --out /data/prep/odom_grey --camera 0
    python -m ganvo_lite prepare cityscapes --root /data/cityscapes --out /data/prep/cs --split train,val

Re-running the same command resumes: finished folders are skipped. The output layout is described in
:mod:`ganvo_lite.prepare`; :class:`ganvo_lite.prepare.PreparedSnippetDataset` reads it (e.g.
``Trainer(cfg, run_dir, train_set=PreparedSnippetDataset(OUT, "train", augment=True))``, notebook 07).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

DATASETS = ("kitti-raw", "kitti-odometry", "cityscapes")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.epilog = __doc__.split("Examples::", 1)[1].split("Re-running", 1)[0]
    p.add_argument("dataset", choices=DATASETS, help="which dataset layout --root holds")
    p.add_argument("--root", required=True, type=Path, help="dataset root as downloaded (KITTI raw: the folder "
                   "holding the <date> folders; odometry: the folder holding sequences/ and poses/; Cityscapes: "
                   "the folder holding leftImg8bit_sequence/ and camera/)")
    p.add_argument("--out", required=True, type=Path, help="output folder (created; re-run to resume)")
    p.add_argument("--split", default=None,
                   help="training material. kitti-raw: 'eigen' (default: every drive but the test drives, split "
                        "by drive) or a split FILE of frames (e.g. eigen_zhou/train_files.txt); kitti-odometry: "
                        "sequences (default: those of 00-08 that --root holds); cityscapes: subsets (default train; e.g. train,val)")
    p.add_argument("--val-split", default=None,
                   help="validation material in the same form as --split (default: --val-fraction of the "
                        "training drives/sequences/runs; with a kitti-raw split file, none)")
    p.add_argument("--val-fraction", type=float, default=0.1, help="share of whole drives/sequences for val (0.1)")
    p.add_argument("--test-split", type=Path, default=None,
                   help="kitti-raw: the Eigen test file (eigen/test_files.txt); its drives are excluded and its "
                        "frames' velodyne ground truth is written to OUT/eigen_test")
    p.add_argument("--no-gt", action="store_true", help="kitti-raw: do not export the test ground truth")
    p.add_argument("--keep-pose-test-drives", action="store_true",
                   help="kitti-raw: also train on 2011_09_30_drive_0033/0034 (odometry 09/10: invalidates Table I)")
    p.add_argument("--include-test", action="store_true", help="kitti-odometry: allow sequences 09 and 10")
    p.add_argument("--camera", type=int, default=None, choices=(0, 2),
                   help="kitti-odometry: 2 = the colour download (image_2, P2), 0 = the grey one (image_0, P0; "
                        "written as 3 equal channels). Default: image_2 where present, else image_0")
    p.add_argument("--static-frames", type=Path, default=None,
                   help="a static-frames file (SfMLearner's static_frames.txt) of frames to drop")
    p.add_argument("--min-speed", type=float, default=1.0,
                   help="m/s; slower frames are static where a speed exists (OXTS, odometry poses). Default 1.0")
    p.add_argument("--min-image-change", type=float, default=0.003,
                   help="without a speed: mean |grey change| (0..1) to the last kept frame below which a frame "
                        "is static. Default 0.003 (near-duplicates only)")
    p.add_argument("--keep-static", action="store_true", help="keep every frame (no static-frame removal)")
    p.add_argument("--no-hood-crop", action="store_true", help="cityscapes: keep the bottom 25%% (the hood)")
    p.add_argument("--height", type=int, default=128, help="output height (paper: 128)")
    p.add_argument("--width", type=int, default=416, help="output width (paper: 416)")
    p.add_argument("--snippet-length", type=int, default=3, help="frames per snippet the lists are made for (3)")
    p.add_argument("--seed", type=int, default=0, help="seed of the train/val drive shuffle")
    p.add_argument("--workers", type=int, default=1,
                   help="drives/sequences prepared in parallel threads (e.g. the number of cores; default 1)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--json", type=Path, default=None, help="also write the summary as JSON here")


def check_options(args: argparse.Namespace) -> None:
    """Refuse out-of-range options before anything is read or written: :class:`ConfigError` naming the
    option, its value and the allowed range (the CLI prints it on one line and exits with status 1)."""
    from ..errors import ConfigError

    problems = [
        (args.snippet_length < 1 or args.snippet_length % 2 == 0, "--snippet-length", args.snippet_length,
         "an odd number >= 1 (the target is the centre frame)"),
        (args.height < 1, "--height", args.height, "a positive number of pixels"),
        (args.width < 1, "--width", args.width, "a positive number of pixels"),
        (not 0.0 <= args.val_fraction < 1.0, "--val-fraction", args.val_fraction, "in [0, 1)"),
        (not args.min_speed >= 0.0, "--min-speed", args.min_speed, ">= 0 (m/s)"),
        (not 0.0 <= args.min_image_change <= 1.0, "--min-image-change", args.min_image_change, "in [0, 1]"),
        (args.workers < 1, "--workers", args.workers, ">= 1"),
    ]
    for bad, option, value, allowed in problems:
        if bad:
            raise ConfigError(f"prepare: {option} must be {allowed}, got {value}")
    if args.camera is not None and args.dataset != "kitti-odometry":
        raise ConfigError(f"prepare: --camera applies to kitti-odometry only (got it with {args.dataset})")


def run(args: argparse.Namespace) -> int:
    # imported on use, not at the top: building --help must not load torch / the library
    from .. import prepare as prep
    from ..fileio import atomic_write

    check_options(args)
    opt = prep.PrepareOptions(height=args.height, width=args.width, snippet_length=args.snippet_length,
                              min_speed=args.min_speed, min_image_change=args.min_image_change,
                              remove_static=not args.keep_static, crop_hood=not args.no_hood_crop,
                              workers=args.workers)
    common = dict(val_fraction=args.val_fraction, seed=args.seed, options=opt, progress=not args.quiet)
    if args.dataset == "kitti-raw":
        summary = prep.prepare_kitti_raw(
            args.root, args.out, args.split or "eigen", val_split=args.val_split, test_split=args.test_split,
            static_frames=args.static_frames, keep_pose_test_drives=args.keep_pose_test_drives,
            export_gt=not args.no_gt, **common)
    elif args.dataset == "kitti-odometry":
        summary = prep.prepare_kitti_odometry(
            args.root, args.out, args.split, val_sequences=args.val_split,
            static_frames=args.static_frames, include_test=args.include_test, camera=args.camera, **common)
    else:
        summary = prep.prepare_cityscapes(args.root, args.out, args.split or "train", val_split=args.val_split,
                                          **common)
    print(summary.format())
    if args.json is not None:
        with atomic_write(args.json, "w") as f:
            json.dump(summary.to_dict(), f, indent=1)
    return 0
