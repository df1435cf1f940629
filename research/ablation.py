"""Run the GAN / pose ablation of README "The adversarial term": named variants of the mini preset, several seeds.

Each run trains the ``mini`` preset from scratch for ``--steps`` steps on ONE torch thread (validation only at the
end), then validates on the held-out data of the same dataset root (a run the collapse guard stops is validated where
it stopped, its ``step`` < ``--steps``), and appends one JSON line to ``--out``:
``{"tag", "data", "seed", "sets", "step", "wall_s", <every metric of training.validation.validate>}``.
``data/results/ablation.json`` (read by notebook 05) holds the runs of 2026-12-16 made with this recipe by a runner
that initialised D separately from the other networks: this script (D from ``build_models``, as ``train``) repeats
such a run exactly up to ``loss.gan_start_step`` and is another draw of the same distribution after it.

Usage::

    python research/ablation.py --variants off default cond --seeds 0 1 2 --data data/mini --out runs/ablation.jsonl
    python research/ablation.py --list

A run takes ~3 minutes on one quiet core (1000 steps). The hard variant's runs need ``make-mini --variant hard`` and
were made with ``--set train.collapse_warmup=1000``: depth spreads more slowly there, and the preset's collapse guard
(log-depth spread < 0.3 after 400 steps) stopped one GAN-off run at step 475 with spread 0.298.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from ganvo_lite import set_seed
from ganvo_lite.commands.train import apply_overrides
from ganvo_lite.config import Config
from ganvo_lite.errors import DepthCollapseError
from ganvo_lite.runtime import configure_torch
from ganvo_lite.training import Trainer
from ganvo_lite.training.data import build_val_sets
from ganvo_lite.training.validation import validate

#: variant name -> ``--set`` overrides of the mini preset (README's table rows). Every row but ``hflip_side_5e-4``
#: was measured before the preset took the sideways output scale (``model.pose_side_scale``), so they
#: carry ``model.pose_side_scale=none``; the GAN rows were measured before the preset mirrored its training
#: snippets, so they also carry ``data.hflip=false``.
_ONE_T = ["model.pose_side_scale=none"]
_NO_FLIP = ["data.hflip=false"] + _ONE_T
VARIANTS = {
    "off": ["loss.gan=false"] + _NO_FLIP,
    "default": [] + _NO_FLIP,                        # masked D, beta 0.02 x running ratio, from step 300
    "cond": ["loss.disc_condition=source"] + _NO_FLIP,  # D judges (source, target) pairs
    "filled": ["loss.disc_input=filled"] + _NO_FLIP,    # the paper's D input: out-of-view pixels = real target
    "frozen": ["loss.beta_rule=frozen"] + _NO_FLIP,     # the paper's beta rule (measured, then fixed)
    "sn": ["loss.disc_spectral_norm=true"] + _NO_FLIP,
    "fm": ["loss.feature_matching=true"] + _NO_FLIP,
    "literal": ["loss.disc_input=filled", "loss.beta_rule=frozen", "loss.beta_scale=1.0",
                "loss.gan_start_step=0"] + _NO_FLIP,
    "pose5": ["data.snippet_length=5"] + _NO_FLIP,    # pose net and loss on 5-frame snippets
    # the pose round: mirrored snippets, and variants of that preset
    "hflip": [] + _ONE_T,                            # mirrored snippets, one translation scale
    "hflip2000": ["train.max_steps=2000"] + _ONE_T,
    "hflip_off": ["loss.gan=false"] + _ONE_T,
    "hflip_ssim": ["loss.ssim_weight=0.85"] + _ONE_T,
    "hflip_minrep": ["loss.min_reprojection=true"] + _ONE_T,
    "hflip_wide": ["model.pose_channels=16,32,64,128,256,256,256"] + _ONE_T,  # the kitti preset's pose CNN widths
    "hflip_side_2e-3": ["model.pose_side_scale=0.002"],  # the sideways output tx at 1/5 of the other translations
    "hflip_side_5e-4": [],                           # ... at 1/20: the mini preset since the pose round
    "side_stacked": ["model.pose_input=stacked"],    # the pose CNN reads the whole 3-frame snippet stacked
    "side_grid": ["model.pose_pool=grid"],           # the last map pooled onto 1x2 cells, not one average
    "side_nozoom": ["data.max_scale=0"],             # no scale-crop zoom (focal length fixed in training)
    "side_nobn": ["model.pose_batch_norm=false"],    # no batch norm in the pose CNN
    "side_k75": ["model.pose_kernels=7,5,3,3,3,3,3"],  # SfMLearner's pose stem kernels (7x7, 5x5, then 3x3)
    "side_poselr2": ["train.pose_lr_scale=2"],       # the pose net's Adam lr twice the depth net's
    "side_poselr05": ["train.pose_lr_scale=0.5"],    # ... and half of it
    "side_step0.1": ["loss.step_consistency_weight=0.1"],  # consecutive steps of similar length (a prior)
    "side_step0.02": ["loss.step_consistency_weight=0.02"],
    "side_step0.002": ["loss.step_consistency_weight=0.002"],
}


def run_one(tag: str, root: str, seed: int, steps: int, out_dir: Path, extra: list[str]) -> dict:
    """Train one variant from scratch and validate it; returns the JSON record."""
    cfg = Config.preset("mini")
    cfg.data.root = root
    cfg.train.seed, cfg.train.max_steps = seed, steps
    cfg = apply_overrides(cfg, ["train.threads=1", "train.val_every=0"] + VARIANTS[tag] + extra)
    set_seed(seed)
    t0 = time.time()
    trainer = Trainer(cfg, out_dir / f"{tag}_{Path(root).name}_s{seed}", quiet=True)
    try:
        trainer.fit()
    except DepthCollapseError as exc:  # a measured outcome: validate the networks where the guard stopped them
        print(f"{tag} seed {seed}: {exc}", flush=True)
    wall = time.time() - t0
    metrics = validate(trainer.models, build_val_sets(cfg), cfg, torch.device("cpu"))
    return {"tag": tag, "data": Path(root).name, "seed": seed, "sets": VARIANTS[tag] + extra,
            "step": trainer.step, "wall_s": round(wall, 1), **{k: float(v) for k, v in metrics.items()}}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--variants", nargs="+", default=["off", "default"], choices=sorted(VARIANTS))
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--data", default="data/mini", help="dataset root (data/mini or data/mini_hard)")
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--out", default="runs/ablation.jsonl")
    ap.add_argument("--set", action="append", default=[], help="extra SECTION.FIELD=VALUE for every run")
    ap.add_argument("--list", action="store_true", help="print the variants and exit")
    args = ap.parse_args(argv)
    if args.list:
        for k, v in VARIANTS.items():
            print(f"{k:<13} {' '.join(v) or '(the mini preset)'}")
        return
    configure_torch(1)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for seed in args.seeds:
        for tag in args.variants:
            rec = run_one(tag, args.data, seed, args.steps, out.parent / "ablation_runs", args.set)
            with out.open("a") as f:
                f.write(json.dumps(rec) + "\n")
            print(f"{tag:<9} {rec['data']:<10} seed {seed}: abs_rel {rec['abs_rel']:.3f}  a1 {rec['a1']:.3f}  "
                  f"yaw corr {rec['yaw_corr']:.2f}  ATE {rec['ate']:.4f}  ({rec['wall_s']:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
