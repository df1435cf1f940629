"""``python -m ganvo_lite demo``: the whole course in one command, on the miniature dataset.

1. makes the miniature dataset if needed (``ensure_mini``, with a progress bar while it renders);
2. trains the ``mini`` preset for a fixed number of steps (default :data:`DEMO_STEPS`, the budget of the
   committed model and of the learning test) on the CPU, with a progress bar whose total is those steps;
   ``--minutes`` adds an optional wall-time limit;
3. evaluates on the held-out sequences and prints a short summary (:func:`summary`: depth abs_rel and a1
   against a constant median-scaled depth; per route the 5-frame ATE against the straight constant-speed
   prior, the yaw correlation, the worst heading drift and the devkit's t_err / r_err; the training time;
   the committed model's numbers beside them (from ``data/results/committed_model.json``: what a longer run
   buys); where the files are). ``--verbose`` adds the full table (:func:`results_table`) of every measure that
   :func:`ganvo_lite.training.validation.validate` returns, without those that are undefined or
   meaningless here (:func:`printable`); ``metrics.json`` keeps them all;
4. writes ``depth.png`` (image / predicted / ground-truth depth), ``trajectory.png`` (sequence 09 top
   view, scale-aligned), ``metrics.json`` and the run (``checkpoint.pt``, ``log.csv``) into ``--out``.

A run that a time limit stopped before :data:`MIN_STEPS_TO_LEARN` steps has not learnt yet: the table
says so instead of presenting its numbers. Ctrl-C saves a checkpoint and prints the ``--resume`` command.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from ..config import Config
from ..errors import ConfigError
from .train import resume_command

#: default training steps: the committed model (data/checkpoints/ganvo_mini.pt) and the learning test
#: (tests/test_learning.py) are 1000-step runs; eight measured runs reached abs_rel 0.19-0.24 there
DEMO_STEPS = 1000
#: below this many steps a run is not a result: depth starts constant and needs ~300-400 steps to spread
#: (the collapse guard's warm-up, 400 in the mini preset). Measured held-out abs_rel (constant depth
#: 0.49): 0.511 after an 88-step run (worse than constant); seed 0, 1 thread, miniature data mini-4:
#: 0.293 at 500 steps, 0.217 at 1000
MIN_STEPS_TO_LEARN = 500


COLUMNS = {"ours": "ganvo_lite (ours)", "constant_depth": "constant depth (median)", "zero_motion": "zero motion",
           "constant_speed": "straight constant speed"}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("outputs/demo"), help="output folder (default outputs/demo)")
    p.add_argument("--steps", "--max-steps", dest="steps", type=int, default=DEMO_STEPS,
                   help=f"training steps (default {DEMO_STEPS}: the committed model's and the learning test's "
                        "budget)")
    p.add_argument("--minutes", type=float, default=None,
                   help="optional wall-time limit in minutes; a run it stops before "
                        f"{MIN_STEPS_TO_LEARN} steps is reported as not a result")
    p.add_argument("--threads", type=int, default=None,
                   help=f"torch CPU threads (default: the mini preset's {Config.preset('mini').train.threads})")
    p.add_argument("--resume", action="store_true",
                   help="continue the run in --out (after Ctrl-C) instead of training from scratch")
    p.add_argument("--data", default=None, help="miniature dataset root (default: made under data/mini)")
    p.add_argument("--checkpoint", type=Path, default=None,
                   help="skip training: evaluate this checkpoint (e.g. data/checkpoints/ganvo_mini.pt)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--verbose", action="store_true",
                   help="also print the table of every measure (all of them are in metrics.json)")


def _fmt(value) -> str:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return str(value)
    if isinstance(value, int):
        return str(value)
    return f"{value:.4f}" if 0 < abs(value) < 0.1 else f"{value:.3f}"


def printable(ours: dict) -> tuple[dict, dict]:
    """Split measures into ``(shown, not_shown)``; ``not_shown`` maps a key to why it is not printed:
    undefined (NaN, e.g. the direct 5-frame ATE of a net that reads only 3 frames) or a percentage of a
    near-zero denominator (the heading error in % of a net turn below
    ``ganvo_lite.evaluation.tables.MIN_NET_TURN_DEG``)."""
    from ..evaluation.tables import MIN_NET_TURN_DEG  # here: `demo --help` must not load torch
    shown, not_shown = {}, {}
    small_turn = [k[len("heading_gt_deg_"):] for k, v in ours.items()
                  if k.startswith("heading_gt_deg_") and isinstance(v, float) and abs(v) < MIN_NET_TURN_DEG]
    for k, v in ours.items():
        if isinstance(v, float) and not math.isfinite(v):
            not_shown[k] = "undefined"
        elif k in [f"heading_err_pct_{s}" for s in small_turn] or (k == "heading_err_pct_max" and small_turn):
            not_shown[k] = (f"a percentage of a net turn below {MIN_NET_TURN_DEG:g} deg "
                            f"(route {', '.join(small_turn)}); see heading_err_deg and heading_drift_pct")
        else:
            shown[k] = v
    return shown, not_shown


def _routes(ours: dict) -> list[str]:
    return [k[len("ate_"):] for k in ours if k.startswith("ate_") and not k.startswith("ate_direct")]


def committed_reference() -> dict | None:
    """The committed model's held-out numbers, as measured by ``evaluate --task all``
    (``data/results/committed_model.json``), or None where that file is not there (an installed copy)."""
    from .. import results

    try:
        return results.load("committed_model")
    except FileNotFoundError:
        return None


def reference_line(ref: dict) -> str:
    """Two lines with the committed model's numbers, in the summary's own terms (``ref``: the
    ``committed_model.json`` dict): what a longer (or the same) training reached, beside this run's."""
    pose = [ref["pose"][r] for r in ("09", "10") if r in ref.get("pose", {})]

    def both(fmt, get, unit="") -> str:
        return " / ".join(format(get(p), fmt) + unit for p in pose)

    d, m = ref["depth"]["ours"], ref["model"]
    line = f"committed model ({m['checkpoint']}, {m['steps']} steps): abs_rel {d['abs_rel']:.3f}, a1 {d['a1']:.3f}"
    if pose:
        line += (f"\n       5-frame ATE {both('.2f', lambda p: p['ate'] / p['baselines']['straight']['ate'], 'x')} "
                 f"the prior, yaw correlation {both('.2f', lambda p: p['yaw_corr'])}, drift "
                 f"{both('.0f', lambda p: p['heading_drift_pct'], ' %')}, t_err {both('.1f', lambda p: p['t_err'], ' %')}")
    return line


def summary(ours: dict, base: dict, trained: str, files: list[Path], not_a_result: str | None = None,
            depth_frames: int | None = None, reference: dict | None = None) -> str:
    """The demo's closing lines (at most about 10): depth and pose against the baselines, per route
    ``a / b``; measures that :func:`printable` leaves out are not used. ``reference`` (a
    ``committed_model.json`` dict, see :func:`committed_reference`) adds the committed model's numbers
    beside this run's, so a learner sees what more training buys."""
    shown, _ = printable(ours)
    routes = _routes(ours)
    lines = [f"held-out miniature data, routes {' / '.join(routes) or '-'} ({trained})"]
    cd, cs = base.get("constant_depth", {}), base.get("constant_speed", {})

    def per_route(key: str, fmt: str, col: dict | None = None, unit: str = "") -> str | None:
        col = shown if col is None else col
        vals = [col.get(f"{key}_{r}") for r in routes]
        return None if not vals or None in vals else " / ".join(format(v, fmt) + unit for v in vals)

    if not_a_result:
        lines.append(f"ganvo_lite: NOT A RESULT: {not_a_result}")
    else:
        if "abs_rel" in shown:
            frames = f"{depth_frames} frames, " if depth_frames else ""
            lines.append(f"depth  abs_rel {shown['abs_rel']:.3f} (constant depth {cd.get('abs_rel', math.nan):.3f}), "
                         f"a1 {shown['a1']:.3f} ({cd.get('a1', math.nan):.3f}); {frames}Garg crop, cap 80 m, "
                         "median-scaled")
        ate, prior = per_route("ate", ".4f"), per_route("ate", ".4f", cs)
        if ate:
            ratio = " / ".join(f"{shown[f'ate_{r}'] / cs[f'ate_{r}']:.2f}x" for r in routes if f"ate_{r}" in cs)
            lines.append(f"pose   5-frame ATE {ate} (straight constant speed {prior}: {ratio})")
        turns = [part for part in (
            f"yaw correlation {per_route('yaw_corr', '.2f')}" if per_route("yaw_corr", ".2f") else None,
            f"worst heading drift {per_route('heading_drift_pct', '.0f', unit=' %')} of the turning"
            if per_route("heading_drift_pct", ".0f") else None) if part]
        if turns:
            lines.append("       " + ", ".join(turns))
        t_err, r_err = per_route("t_err", ".1f", unit=" %"), per_route("r_err", ".1f")
        if t_err and r_err:
            lines.append(f"       t_err {t_err}, r_err {r_err} deg/100 m (KITTI devkit, 100..800 m, one scale)")
    if reference is not None:
        lines.append(reference_line(reference))
    pictures = [str(p) for p in files if p.suffix == ".png"]
    data = [str(p) for p in files if p.suffix != ".png"]
    lines.append("pictures: " + ", ".join(pictures))
    lines.append(f"every measure: {', '.join(data)} (--verbose prints the table)")
    return "\n".join(lines)


def results_table(ours: dict, base: dict, not_a_result: str | None = None) -> str:
    """One row per metric (every key of ``ours``, in its order, then any the baselines add), one column
    for ours and each baseline; ``-`` where a column has no such metric. With ``not_a_result`` (why),
    our column is left empty and the reason is printed under the table instead of numbers."""
    cols = {name: (ours if name == "ours" else base.get(name, {})) for name in COLUMNS}
    metrics = [k for k in ours if k != "step"]
    metrics += [k for col in cols.values() for k in col if k not in metrics and k != "step"]
    cells = [["metric", *COLUMNS.values()]]
    for m in metrics:
        row = [m]
        for name, col in cols.items():
            if name == "ours" and not_a_result:
                row.append("n/a")
            else:
                row.append(_fmt(col[m]) if m in col else "-")
        cells.append(row)
    widths = [max(len(r[i]) for r in cells) for i in range(len(cells[0]))]
    lines = ["  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths)))
             for r in cells]
    lines.insert(1, "-" * len(lines[0]))
    if not_a_result:
        lines.append(f"ganvo_lite (ours): NOT A RESULT: {not_a_result}")
    return "\n".join(lines)


def write_figures(models, val_sets, cfg, out: Path, device) -> list[Path]:
    """``depth.png`` (4 held-out frames) and ``trajectory.png`` (sequence 09, 5-frame snippets chained)."""
    # imported on use, not at the top: building --help must not load torch / the library
    import numpy as np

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


def _ensure_mini(quiet: bool) -> Path:
    """The miniature dataset, rendered first if needed, with a progress bar (frames rendered, ETA) on
    stderr while it renders (about half a minute on 2 idle cores, several on a busy machine)."""
    # imported on use, not at the top: building --help must not load torch / the library
    from ..mini import ensure_mini

    return ensure_mini(progress=not quiet)


def demo_config(args: argparse.Namespace) -> Config:
    cfg = Config.preset("mini")
    cfg.train.seed = args.seed
    if args.data is not None:
        cfg.data.root = str(args.data)
    cfg.train.max_steps = args.steps
    cfg.train.max_minutes = args.minutes or 0.0
    if args.threads is not None:
        cfg.train.threads = args.threads
    return cfg


def check_options(args: argparse.Namespace) -> None:
    """Out-of-range options stop with a one-line :class:`ConfigError` before anything runs."""
    if args.steps < 1:
        raise ConfigError(f"demo --steps: must be >= 1, got {args.steps}")
    if args.minutes is not None and not args.minutes > 0:
        raise ConfigError(f"demo --minutes: must be > 0 (leave it out for no time limit), got {args.minutes:g}")
    if args.threads is not None and args.threads < 1:
        raise ConfigError(f"demo --threads: must be >= 1, got {args.threads}")
    if args.seed < 0:
        raise ConfigError(f"demo --seed: must be >= 0, got {args.seed}")
    if args.checkpoint is not None and args.resume:
        raise ConfigError("demo: --resume continues a training run; --checkpoint evaluates without training")


def run(args: argparse.Namespace) -> int:
    # imported on use, not at the top: building --help must not load torch / the library
    from ..errors import CheckpointError, TrainingInterrupted
    from ..fileio import atomic_write
    from ..runtime import configure_torch
    from ..training import CHECKPOINT_NAME, Trainer, load_models
    from ..training.checkpoint import load_checkpoint
    from ..training.data import build_val_sets
    from ..training.validation import baselines, validate

    check_options(args)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    if args.data is None:
        print("miniature dataset:", _ensure_mini(args.quiet))
    not_a_result = None
    if args.checkpoint is not None:
        models, cfg = load_models(args.checkpoint, "cpu")
        cfg.data.root = "" if args.data is None else str(args.data)  # not the training machine's folder
        configure_torch(cfg.train.threads if args.threads is None else args.threads)
        val_sets, device = build_val_sets(cfg), "cpu"
        ours = validate(models, val_sets, cfg, device)
        state = load_checkpoint(args.checkpoint)
        trained, steps = (f"no training: checkpoint {args.checkpoint}, trained {state['step']} steps in "
                          f"{state['wall_time']:.0f} s"), None
    else:
        cfg = demo_config(args)
        ckpt = out / CHECKPOINT_NAME
        if args.resume and not ckpt.is_file():
            raise CheckpointError(ckpt, "not found, nothing to --resume; run the demo without --resume")
        if not args.resume:  # the demo trains from scratch
            for name in (CHECKPOINT_NAME, "log.csv", "val.csv"):
                (out / name).unlink(missing_ok=True)
        # process-wide torch settings for this run; flush-denormal keeps CPU steps fast (ganvo_lite.runtime)
        configure_torch(cfg.train.threads, flush_denormal=True)
        trainer = Trainer(cfg, out, quiet=args.quiet)
        if args.resume:
            trainer.resume()
            print(f"resumed from {ckpt} at step {trainer.step}")
        limit = f", or {args.minutes:g} min, whichever comes first" if args.minutes else ""
        print(f"training the mini preset ({cfg.data.height}x{cfg.data.width}, batch {cfg.train.batch_size}, "
              f"{cfg.train.threads or 'default'} threads) for {args.steps} steps{limit} ...")
        try:
            ours = {k: v for k, v in trainer.fit().items() if k != "step"}  # fit ends with a validation
        except TrainingInterrupted as stop:
            print(f"\ninterrupted at step {stop.step}; saved {stop.checkpoint}\n"
                  f"resume with: {resume_command(getattr(args, 'argv', None))}", flush=True)
            return 130
        steps = trainer.step
        trained = f"trained {steps} of {args.steps} steps in {trainer.wall_time:.0f} s"
        if steps < MIN_STEPS_TO_LEARN:
            if steps < args.steps:
                not_a_result = (f"the --minutes {args.minutes:g} limit stopped training after {steps} of "
                                f"{args.steps} steps; at least {MIN_STEPS_TO_LEARN} are needed to learn on this "
                                "data. Run again without --minutes (or with a larger limit).")
            else:
                not_a_result = (f"only {steps} steps were asked for (--steps); at least {MIN_STEPS_TO_LEARN} "
                                f"are needed to learn on this data (default {DEMO_STEPS}).")
        models, val_sets, device = trainer.models, trainer.val_sets, trainer.device
    base = baselines(val_sets, cfg.data.ate_length)
    figures = write_figures(models, val_sets, cfg, out, device)
    shown, not_shown = printable(ours)
    with atomic_write(out / "metrics.json", "w") as f:
        json.dump({"ours": ours, "baselines": base, "steps": steps, "result": not_a_result is None,
                   "not_a_result": not_a_result, "not_printed": not_shown}, f, indent=2)
    print()
    if args.verbose:
        print("every measure (depth: Garg crop, cap 80 m, median-scaled; ATE: 5-frame snippets)")
        print(results_table(shown, base, not_a_result))
        print()
    depth_frames = len(val_sets["depth"]["images"]) if val_sets.get("depth") else None
    # beside a training run, the committed model's numbers; not beside the committed model itself
    reference = committed_reference() if args.checkpoint is None else None
    print(summary(ours, base, trained, [*figures, out / "metrics.json"], not_a_result, depth_frames, reference))
    return 0
