"""``python -m ganvo_lite demo``: the whole course in one command, on the miniature dataset.

1. makes the miniature dataset if needed (``ensure_mini``, about a minute the first time);
2. trains the ``mini`` preset for a few minutes on the CPU, with a progress bar;
3. evaluates on the held-out sequences and prints a table: ours vs a constant (median-scaled) depth
   and the straight constant-speed / zero-motion priors for the 5-frame ATE;
4. writes ``depth.png`` (image / predicted / ground-truth depth), ``trajectory.png`` (sequence 09 top
   view, scale-aligned), ``metrics.json`` and the run (``checkpoint.pt``, ``log.csv``) into ``--out``.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("outputs/demo"), help="output folder (default outputs/demo)")
    p.add_argument("--minutes", type=float, default=4.5, help="training wall time in minutes (default 4.5)")
    p.add_argument("--max-steps", type=int, default=None, help="stop after this many steps instead (default: time)")
    p.add_argument("--data", default=None, help="miniature dataset root (default: made under data/mini)")
    p.add_argument("--checkpoint", type=Path, default=None,
                   help="skip training: evaluate this checkpoint (e.g. data/checkpoints/ganvo_mini.pt)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def results_table(ours: dict, base: dict) -> str:
    """Rows: ours and the baselines; columns: depth metrics and 5-frame ATE per sequence (pooled)."""
    seqs = sorted(k[4:] for k in ours if k.startswith("ate_"))
    cols = ["abs_rel", "sq_rel", "rmse", "a1"] + [f"ate_{s}" for s in seqs] + ["ate"]
    rows = {"ganvo_lite (ours)": ours, "constant depth (median)": base.get("constant_depth", {}),
            "zero motion": base.get("zero_motion", {}), "straight constant speed": base.get("constant_speed", {})}
    w = max(len(n) for n in rows) + 2
    lines = ["".ljust(w) + "".join(f"{c:>10}" for c in cols), "-" * (w + 10 * len(cols))]
    for name, r in rows.items():
        lines.append(name.ljust(w) + "".join(f"{r[c]:>10.3f}" if c in r else f"{'-':>10}" for c in cols))
    return "\n".join(lines)


def write_figures(models, val_sets, cfg, out: Path, device) -> list[Path]:
    """``depth.png`` (4 held-out frames) and ``trajectory.png`` (sequence 09, 5-frame snippets chained)."""
    from .. import evaluation as ev
    from .. import viz
    from ..training.validation import predict_depths, predict_snippet_poses

    written = []
    d = val_sets["depth"]
    idx = np.linspace(0, len(d["images"]) - 1, 4).round().astype(int)
    preds = predict_depths(models["depth"], d["images"][idx], device)
    fig = viz.depth_grid([d["images"][i] for i in idx], preds, [d["gt"][i] for i in idx])
    fig.savefig(out / "depth.png")
    written.append(out / "depth.png")
    seq = val_sets["pose"][0]
    Q = predict_snippet_poses(models["pose"], seq["images"], device, cfg.data.snippet_length, cfg.data.ate_length)
    traj = ev.align_trajectory(seq["poses"], ev.trajectory_from_snippets(Q), method="scale")
    straight = ev.align_trajectory(seq["poses"], ev.constant_velocity_baseline(len(seq["poses"])), method="scale")
    fig = viz.plot_trajectories(seq["poses"], {"ganvo_lite": traj, "straight constant speed": straight},
                                title=f"sequence {seq['name']} (scale-aligned)")
    fig.savefig(out / "trajectory.png")
    written.append(out / "trajectory.png")
    return written


def run(args: argparse.Namespace) -> int:
    from ..config import Config
    from ..fileio import atomic_write
    from ..training import Trainer, load_models
    from ..training.validation import baselines, validate

    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    if args.data is None:
        from ..data.synthetic import ensure_mini

        print("miniature dataset:", ensure_mini())
    if args.checkpoint is not None:
        models, cfg = load_models(args.checkpoint, "cpu")
        cfg.data.root = "" if args.data is None else str(args.data)  # not the training machine's folder
        from ..training.data import build_val_sets

        val_sets, device = build_val_sets(cfg), "cpu"
    else:
        cfg = Config.preset("mini")
        cfg.train.seed = args.seed
        if args.data is not None:
            cfg.data.root = str(args.data)
        cfg.train.max_minutes = 0.0 if args.max_steps else args.minutes
        if args.max_steps:
            cfg.train.max_steps = args.max_steps
        if (out / "checkpoint.pt").exists():
            (out / "checkpoint.pt").unlink()  # the demo always trains from scratch
        for name in ("log.csv", "val.csv"):
            (out / name).unlink(missing_ok=True)
        trainer = Trainer(cfg, out, quiet=args.quiet)
        budget = f"{args.max_steps} steps" if args.max_steps else f"{args.minutes:g} min"
        print(f"training the mini preset ({cfg.data.height}x{cfg.data.width}, batch {cfg.train.batch_size}) "
              f"for {budget} ...")
        ours = {k: v for k, v in trainer.fit().items() if k != "step"}  # fit ends with a validation
        print(f"trained {trainer.step} steps in {trainer.wall_time:.0f} s")
        models, val_sets, device = trainer.models, trainer.val_sets, trainer.device
    if args.checkpoint is not None:
        ours = validate(models, val_sets, cfg, device)
    base = baselines(val_sets, cfg.data.ate_length)
    print()
    print("held-out miniature sequences (depth: Eigen crop, cap 80 m, median-scaled; ATE: 5-frame snippets)")
    print(results_table(ours, base))
    figures = write_figures(models, val_sets, cfg, out, device)
    with atomic_write(out / "metrics.json", "w") as f:
        json.dump({"ours": ours, "baselines": base}, f, indent=2)
    print("\nwrote " + ", ".join(str(p) for p in [*figures, out / "metrics.json"]))
    return 0
