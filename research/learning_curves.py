"""Learning curves of long training runs: every kept checkpoint through ``evaluate --task all``.

A long run keeps a copy of its checkpoint every ``train.keep_every`` steps (``checkpoint_<step>.pt``). This
script evaluates the chosen steps of each run exactly as ``python -m ganvo_lite evaluate --task all`` does
(Eigen-protocol depth on the held-out frames; 5-frame ATE, per-frame yaw, heading drift and the devkit's
t_err / r_err on the held-out routes 09 and 10) and stores a compact summary per (run, step) in
``data/results/learning_curves.json``, with the command that trained each run.

The runs behind the committed file (one thread each; 20 000 steps took 40-90 min per run on the 2-core course
machine, depending on how many ran beside it)::

    python -m ganvo_lite train --preset mini --out runs/long_gan_s0 --max-steps 20000 --threads 1 \\
        --val-every 0 --seed 0 --set train.keep_every=1000
    python -m ganvo_lite train --preset mini --out runs/long_nogan_s0 --max-steps 20000 --threads 1 \\
        --val-every 0 --seed 0 --no-gan --set train.keep_every=1000
    python -m ganvo_lite train --preset mini --out runs/long_gan_s1 --max-steps 20000 --threads 1 \\
        --val-every 0 --seed 1 --set train.keep_every=1000
    python -m ganvo_lite train --preset mini --out runs/long_nearest_s0 --max-steps 20000 --threads 1 \\
        --val-every 0 --seed 0 --set train.keep_every=1000 --set model.gen_upsample=nearest

then::

    python research/learning_curves.py runs/long_gan_s0 runs/long_nogan_s0 runs/long_gan_s1 \\
        runs/long_nearest_s0 --steps 1000,2000,5000,10000,14000,16000,18000,20000 \\
        --figure docs/img/learning_curves.png

Each entry also holds the road roughness of the predicted depth on the same held-out frames
(``evaluation.road_roughness``: mean |Laplacian| of the disparity on the road plane over its mean, at the
network's output size; the ground truth's own value beside it), the measure of the generator's grid.
The upsampling comparison is ``runs/long_nearest_s0``. ``long_gan_s0`` was trained on another machine than the
other three (a rerun of the same command there is another draw: floating-point order differs between CPUs).

Already evaluated (run, step) pairs in the JSON are kept and skipped, so the script can be re-run as runs
progress; entries from before the roughness measure get it added. Each evaluation takes ~30 s on one thread.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT_OUT = REPO / "data" / "results" / "learning_curves.json"
SEQUENCES = ("09", "10")


def summarise(depth: dict, pose: dict) -> dict:
    """The curve's measures from ``evaluate``'s ``depth_results.json`` and ``pose_results.json``."""
    row = {"abs_rel": depth["metrics"]["abs_rel"], "a1": depth["metrics"]["a1"],
           "abs_rel_constant_depth": depth["baselines"]["constant_median_depth"]["abs_rel"]}
    for seq in SEQUENCES:
        s = pose["sequences"][seq]
        prior = s["baselines"]["constant_speed"]
        row[seq] = {
            "ate": s["ate"]["mean"],
            "ate_prior": prior["ate"]["mean"],
            "ate_over_prior": s["ate"]["mean"] / prior["ate"]["mean"],
            "yaw_corr": s["yaw"]["yaw_corr"],
            "yaw_ratio": s["yaw"]["yaw_ratio"],
            "worst_drift_pct": s["yaw"]["heading_drift_pct"],
            "t_err": s["odometry"]["t_err"],
            "r_err": s["odometry"]["r_err"],
            "t_err_prior": prior["odometry"]["t_err"],
            "r_err_prior": prior["odometry"]["r_err"],
        }
    return row


def evaluate(checkpoint: Path, threads: int) -> dict:
    """Run ``evaluate --task all`` on ``checkpoint`` in a subprocess; the summary of its result files."""
    env = {**os.environ, "OMP_NUM_THREADS": str(threads), "TQDM_DISABLE": "1"}
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, "-m", "ganvo_lite", "evaluate", "--checkpoint", str(checkpoint),
                        "--task", "all", "--out", tmp, "--no-figures"], check=True, env=env,
                       stdout=subprocess.DEVNULL)
        depth = json.loads((Path(tmp) / "depth_results.json").read_text())
        pose = json.loads((Path(tmp) / "pose_results.json").read_text())
    return summarise(depth, pose)


def roughness(checkpoint: Path, threads: int) -> dict:
    """Road roughness of the checkpoint's depth on the held-out depth frames (see the module docstring)."""
    import torch

    from ganvo_lite import evaluation, inference
    from ganvo_lite.mini import ensure_mini
    from ganvo_lite.training import load_models

    torch.set_num_threads(threads)
    root = Path(ensure_mini())
    models, cfg = load_models(checkpoint, torch.device("cpu"))
    raw = root / "raw"
    ds = evaluation.load_depth_split(raw, root / "splits" / "eigen_test_files.txt", (cfg.data.height, cfg.data.width))
    with torch.no_grad():
        preds = inference.predict_depth(models["depth"], inference.FrameSource(ds), out_size="net")
    r = evaluation.road_roughness(evaluation.split_ground_truth(ds, raw), preds)
    return {"road_roughness": r["pred"], "road_roughness_gt": r["gt"], "road_frames": r["num_images"]}


def run_settings(run: Path) -> dict:
    """What distinguishes a run: its seed, GAN switch, schedule and length (from its config.json)."""
    cfg = json.loads((run / "config.json").read_text())
    t = cfg["train"]
    return {"seed": t["seed"], "gan": cfg["loss"]["gan"], "max_steps": t["max_steps"], "lr": t["lr"],
            "lr_schedule": t.get("lr_schedule", "step"),
            "lr_decay_every_fraction": t.get("lr_decay_every_fraction", 0.0),
            "lr_decay_every": t["lr_decay_every"], "gen_upsample": cfg["model"].get("gen_upsample", "transposed"),
            "threads": t["threads"]}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("runs", nargs="*", type=Path, help="run directories holding checkpoint_<step>.pt files")
    p.add_argument("--steps", default="1000,2000,5000,10000,20000", help="comma-separated steps to evaluate")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--figure", type=Path, help="then draw the long runs' curves from the JSON into this PNG "
                   "(docs/img/learning_curves.png)")
    args = p.parse_args(argv)
    steps = [int(s) for s in args.steps.split(",")]
    results = json.loads(args.out.read_text()) if args.out.is_file() else {"runs": {}}
    results["how"] = ("research/learning_curves.py: each kept checkpoint through `python -m ganvo_lite evaluate "
                      "--task all` (held-out depth frames; routes 09 and 10); runs trained as in the script's "
                      "docstring")
    for run in args.runs:
        entry = results["runs"].setdefault(run.name, {"settings": run_settings(run), "steps": {}})
        for step in steps:
            ckpt = run / f"checkpoint_{step:07d}.pt"
            if not ckpt.is_file() or "road_roughness" in entry["steps"].get(str(step), {}):
                continue
            print(f"{run.name} step {step} ...", flush=True)
            if str(step) not in entry["steps"]:
                entry["steps"][str(step)] = evaluate(ckpt, args.threads)
            entry["steps"][str(step)].update(roughness(ckpt, args.threads))
            entry["evaluated"] = datetime.date.today().isoformat()
            entry["machine"] = f"{platform.machine()}, {os.cpu_count()} cores"
            args.out.parent.mkdir(parents=True, exist_ok=True)
            args.out.write_text(json.dumps(results, indent=1, sort_keys=True) + "\n")
    if args.figure:
        draw(results, args.figure)
    return 0


def draw(results: dict, out: Path) -> None:
    """The figure of the docs: ``viz.learning_curves_figure`` over the long runs of ``results.CURVE_RUNS``."""
    from ganvo_lite import viz
    from ganvo_lite.results import CURVE_RUNS

    runs = {label: results["runs"][name]["steps"] for name, label in CURVE_RUNS.items() if name in results["runs"]}
    fig = viz.learning_curves_figure(runs)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    print("wrote", out)


if __name__ == "__main__":
    sys.exit(main())
