"""``python -m ganvo_lite infer``: depth maps and the camera trajectory of one's own images.

Reads the images of a folder (sorted by name; PNG or JPEG, grey ones replicated to 3 channels) or of a
glob pattern, resizes them to the checkpoint's input size the way the training data was resized, and
writes under ``--out``:

- ``depth/<name>.png``: 16-bit PNG in the KITTI depth convention (value = metres * 256, 0 = invalid),
  at the image's own size; read it with ``ganvo_lite.data.kitti.read_depth_png``.
- ``depth_color/<name>.png``: a colour picture of it (``viz.colorize_depth``: inverse depth, near = bright).
- for a frame sequence (at least 3 frames; all images of one size): ``trajectory_kitti.txt`` (12 numbers a
  line, frame i on line i) and ``trajectory_tum.txt`` (``t tx ty tz qx qy qz qw``, t = frame index unless
  ``--fps``), readable by ``evaluate-trajectory``, the KITTI devkit and evo.

Monocular depth and motion have no absolute scale: depth is in the network's metres (median-scale it
against a measurement to compare), and the trajectory's scale is the pose net's (``evaluate-trajectory``
aligns it). The pose net runs on every 3-frame window and each motion j -> j+1 comes from the window
centred on frame j (the rule of ``evaluate``).

Example::

    python -m ganvo_lite infer --checkpoint data/checkpoints/ganvo_mini.pt \\
        --images data/mini/odometry/sequences/09/image_2 --out runs/infer/09
"""
from __future__ import annotations

import argparse
from pathlib import Path

from ..config import COUNT, NON_NEGATIVE, check_device

MIN_SEQUENCE = 3  #: frames needed for a trajectory (one pose-net window)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--checkpoint", required=True, type=Path, help="checkpoint written by `train`")
    p.add_argument("--images", required=True,
                   help="folder of images (sorted by name) or a quoted glob pattern, e.g. 'frames/*.jpg'")
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/infer/<images folder name>)")
    p.add_argument("--device", default="auto", help="cpu, cuda, or auto")
    p.add_argument("--batch-size", type=int, default=8)
    p.add_argument("--fps", type=float, default=0.0, help="frame rate for the TUM timestamps (default: frame index)")
    p.add_argument("--no-trajectory", action="store_true", help="depth only, even for a sequence")


def check_options(args: argparse.Namespace) -> None:
    """One-line ``ConfigError`` for an option out of range (before anything is loaded)."""
    COUNT.check("--batch-size", args.batch_size)
    NON_NEGATIVE.check("--fps", args.fps)
    check_device("--device", args.device)


def run(args: argparse.Namespace) -> int:
    check_options(args)
    # heavy imports here, not at the top: `--help` must not wait for torch
    import numpy as np
    import torch

    from .. import evaluation as ev
    from .. import inference
    from ..data.kitti import write_depth_png
    from ..fileio import write_png
    from ..training import load_models
    from ..viz import colorize_depth

    device = torch.device("cuda" if args.device == "auto" and torch.cuda.is_available() else
                          ("cpu" if args.device == "auto" else args.device))
    paths = inference.find_images(args.images)
    models, cfg = load_models(args.checkpoint, device)
    size = (cfg.data.height, cfg.data.width)
    files = inference.ImageFiles(paths, size=None)  # checks every image against the first one's size
    src = Path(args.images)
    out = args.out or Path("runs") / "infer" / (src.name if src.is_dir() else src.parent.name or "images")
    H, W = files.input_size
    print(f"{len(paths)} image(s) of {W}x{H} from {args.images}; network input {size[1]}x{size[0]}")
    for i in range(0, len(paths), args.batch_size):
        idx = range(i, min(i + args.batch_size, len(paths)))
        batch = [files[j] for j in idx]  # (3, H, W) each, at the image's size
        for j, d in zip(idx, inference.predict_depth(models["depth"], batch, size=size, batch_size=args.batch_size)):
            name = paths[j].stem + ".png"
            write_depth_png(out / "depth" / name, d)
            write_png(out / "depth_color" / name, colorize_depth(d))
    print(f"depth: {len(paths)} maps in {out / 'depth'} (uint16, metres * 256, 0 = invalid) and {out / 'depth_color'}")
    if args.no_trajectory or len(paths) < MIN_SEQUENCE:
        if not args.no_trajectory:
            print(f"trajectory: not written ({len(paths)} image(s); a sequence needs at least {MIN_SEQUENCE})")
        return 0
    frames = inference.ImageFiles(paths, size=size)
    traj = inference.predict_trajectory(models["pose"], frames, int(cfg.data.snippet_length), batch_size=args.batch_size)
    ev.write_kitti_trajectory(out / "trajectory_kitti.txt", traj)
    times = np.arange(len(traj), dtype=np.float64) / (args.fps if args.fps > 0 else 1.0)
    ev.write_tum_trajectory(out / "trajectory_tum.txt", traj, times)
    length = float(ev.path_length(traj)[-1])
    heading = float(np.degrees(ev.frame_yaws(traj).sum()))
    print(f"trajectory: {len(traj)} poses in {out / 'trajectory_kitti.txt'} and {out / 'trajectory_tum.txt'} "
          f"(network scale: path {length:.2f}, total heading change {heading:+.1f} deg)")
    return 0
