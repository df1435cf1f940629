"""``python -m ganvo_lite train``: train GANVO from a preset, resume, or run under torchrun.

Examples::

    python -m ganvo_lite train --preset mini --out runs/mini                      # CPU, miniature dataset
    python -m ganvo_lite train --preset mini --out runs/mini --resume             # continue after a crash
    python -m ganvo_lite train --preset kitti --data /data/kitti_prepared --out runs/kitti --amp bf16
    torchrun --nproc_per_node=4 -m ganvo_lite train --preset kitti --data ... --out runs/ddp
    python -m ganvo_lite train --preset mini --out runs/nogan --set loss.gan=false --set train.lr=1e-4
    python -m ganvo_lite train --preset kitti --data /data/cs_prepared --out runs/cs               # CS + K:
    python -m ganvo_lite train --preset kitti --data /data/kitti_prepared --out runs/cs_k --init-from runs/cs/checkpoint.pt

``--set section.field=value`` changes any field of :class:`ganvo_lite.config.Config` (values are read as
JSON when they parse, e.g. ``true``, ``3``, ``[64, 208]``, else as strings).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from ..config import PRESETS, Config


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--preset", choices=PRESETS, default="mini", help="starting configuration (default: mini)")
    p.add_argument("--data", default=None, help="dataset root (default: the miniature dataset, made if needed)")
    p.add_argument("--out", required=True, type=Path, help="run directory: checkpoint.pt, log.csv, val.csv")
    p.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt (exact resume)")
    p.add_argument("--init-from", type=Path, default=None, metavar="CKPT",
                   help="start from the network weights of CKPT (fresh optimisers and step 0), e.g. "
                        "Cityscapes pretraining before KITTI fine-tuning; ignored when --resume resumes")
    p.add_argument("--max-steps", type=int, default=None, help="total optimiser steps (preset default otherwise)")
    p.add_argument("--max-minutes", type=float, default=None, help="stop (and checkpoint) after this wall time")
    p.add_argument("--batch-size", type=int, default=None, help="snippets per step and process")
    p.add_argument("--lr", type=float, default=None, help="Adam learning rate of E/G/pose (default 2e-4)")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--device", default=None, help="auto (default), cpu, cuda, cuda:N, mps")
    p.add_argument("--amp", choices=("none", "bf16", "fp16"), default=None, help="mixed precision")
    p.add_argument("--workers", type=int, default=None, help="DataLoader worker processes (default 0)")
    p.add_argument("--pin-memory", action="store_true", help="page-locked batches (GPU)")
    p.add_argument("--ckpt-every", type=int, default=None, help="steps between checkpoints")
    p.add_argument("--val-every", type=int, default=None, help="steps between validations (0 = only at the end)")
    p.add_argument("--log-every", type=int, default=None, help="steps between log rows")
    p.add_argument("--no-gan", action="store_true", help="drop D and L_d (plain view-reconstruction training)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help="override any config field, e.g. loss.ssim_weight=0.85 (repeatable)")
    p.add_argument("--config", type=Path, default=None, help="start from a config.json of an earlier run")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def apply_overrides(cfg: Config, assignments: list[str]) -> Config:
    """Apply ``section.field=value`` strings to ``cfg`` (in place) and return it."""
    for item in assignments:
        if "=" not in item or "." not in item.split("=", 1)[0]:
            raise SystemExit(f"train: --set expects SECTION.FIELD=VALUE, got {item!r}")
        key, raw = item.split("=", 1)
        section_name, field_name = key.split(".", 1)
        section = getattr(cfg, section_name, None)
        if section is None or not dataclasses.is_dataclass(section):
            raise SystemExit(f"train: unknown config section {section_name!r} (model, loss, train, data)")
        if field_name not in {f.name for f in dataclasses.fields(section)}:
            raise SystemExit(f"train: {section_name} has no field {field_name!r}")
        try:
            value = json.loads(raw)
        except json.JSONDecodeError:
            value = raw
        current = getattr(section, field_name)
        if isinstance(current, tuple) and isinstance(value, list):
            value = tuple(value)
        elif isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        setattr(section, field_name, value)
    return cfg


def config_from_args(args: argparse.Namespace) -> Config:
    if args.config is not None:
        cfg = Config.from_dict(json.loads(Path(args.config).read_text()))
    else:
        cfg = Config.preset(args.preset)
    t = cfg.train
    if args.data is not None:
        cfg.data.root = str(args.data)
    for name, attr in (("max_steps", "max_steps"), ("max_minutes", "max_minutes"), ("batch_size", "batch_size"),
                       ("lr", "lr"), ("seed", "seed"), ("device", "device"), ("amp", "amp"),
                       ("workers", "num_workers"), ("ckpt_every", "ckpt_every"), ("val_every", "val_every"),
                       ("log_every", "log_every")):
        value = getattr(args, name)
        if value is not None:
            setattr(t, attr, value)
    if args.pin_memory:
        t.pin_memory = True
    if args.no_gan:
        cfg.loss.gan = False
    return apply_overrides(cfg, args.set)


def run(args: argparse.Namespace) -> int:
    from ..training import CHECKPOINT_NAME, Trainer

    cfg = config_from_args(args)
    ckpt = args.out / CHECKPOINT_NAME
    if ckpt.is_file() and not args.resume:
        raise SystemExit(f"train: {ckpt} exists; pass --resume to continue it or choose another --out")
    trainer = Trainer(cfg, args.out, quiet=args.quiet)
    rank0 = trainer.rank == 0
    if args.resume and trainer.resume():
        if rank0:
            print(f"resumed from {ckpt} at step {trainer.step}"
                  + (f" (--init-from {args.init_from} applied when this run started)" if args.init_from else ""))
    elif args.init_from is not None:
        trainer.init_from(args.init_from)
        if rank0:
            print(f"network weights from {args.init_from}; optimisers and step start fresh")
    metrics = trainer.fit()
    if rank0:
        print(f"finished at step {trainer.step} ({trainer.wall_time:.0f} s of training); checkpoint {ckpt}")
        if metrics:
            print("held-out: " + ", ".join(f"{k}={v:.4f}" for k, v in metrics.items() if k != "step"))
    if trainer.distributed:
        import torch.distributed as dist
        dist.destroy_process_group()
    return 0
