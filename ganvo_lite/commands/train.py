"""``python -m ganvo_lite train``: train GANVO from a preset, resume, or run under torchrun.

Examples::

    python -m ganvo_lite train --preset mini --out runs/mini                      # CPU, miniature dataset
    python -m ganvo_lite train --preset mini --out runs/mini --resume             # continue after a crash
    python -m ganvo_lite train --preset kitti --data /data/kitti_prepared --out runs/kitti --amp bf16
    torchrun --nproc_per_node=4 -m ganvo_lite train --preset kitti --data ... --out runs/ddp
    python -m ganvo_lite train --preset mini --out runs/nogan --set loss.gan=false --set train.lr=1e-4
    python -m ganvo_lite train --preset kitti --data /data/cs_prepared --out runs/cs               # CS + K:
    python -m ganvo_lite train --preset kitti --data /data/kitti_prepared --out runs/cs_k --init-from runs/cs/checkpoint.pt

``--set section.field=value`` changes any field of :class:`ganvo_lite.config.Config`; the value is parsed
to the field's type (:meth:`Config.apply_overrides`): ``loss.gan=false``, ``train.lr=1e-4``,
``loss.beta=auto``, ``data.pose_sequences=09,10``. What does not parse is an error naming the key.

Ctrl-C stops after the current step, saves ``OUT/checkpoint.pt`` and prints the command that resumes
(exit status 130).
"""
from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

from ..config import PRESETS, Config, check_device
from ..errors import CheckpointError, ConfigError

CHECKPOINT_NAME = "checkpoint.pt"  # = ganvo_lite.training.CHECKPOINT_NAME (not imported: that loads torch)


def _preset_defaults(field: str) -> str:
    """``"mini 1e-3, kitti 2e-4"``: a TrainConfig field's value in each preset, for the help texts."""
    return ", ".join(f"{name} {getattr(Config.preset(name).train, field):g}" for name in PRESETS)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--preset", choices=PRESETS, default="mini", help="starting configuration (default: mini)")
    p.add_argument("--data", default=None, help="dataset root (default: the miniature dataset, made if needed)")
    p.add_argument("--out", required=True, type=Path, help="run directory: checkpoint.pt, log.csv, val.csv")
    p.add_argument("--resume", action="store_true",
                   help="continue from OUT/checkpoint.pt (exact resume); an error if there is none")
    p.add_argument("--init-from", type=Path, default=None, metavar="CKPT",
                   help="start from the network weights of CKPT (fresh optimisers and step 0), e.g. "
                        "Cityscapes pretraining before KITTI fine-tuning; ignored when --resume resumes")
    p.add_argument("--max-steps", type=int, default=None,
                   help=f"total optimiser steps (preset default: {_preset_defaults('max_steps')})")
    p.add_argument("--max-minutes", type=float, default=None, help="stop (and checkpoint) after this wall time")
    p.add_argument("--batch-size", type=int, default=None,
                   help=f"snippets per step and process (preset default: {_preset_defaults('batch_size')})")
    p.add_argument("--lr", type=float, default=None,
                   help=f"Adam learning rate of E/G/pose (preset default: {_preset_defaults('lr')})")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--device", default=None, help="auto (default), cpu, cuda, cuda:N, mps")
    p.add_argument("--threads", type=int, default=None,
                   help=f"torch CPU threads, 0 = torch's default (preset default: {_preset_defaults('threads')})")
    p.add_argument("--amp", choices=("none", "bf16", "fp16"), default=None, help="mixed precision")
    p.add_argument("--workers", type=int, default=None, help="DataLoader worker processes (default 0)")
    p.add_argument("--pin-memory", action="store_true", help="page-locked batches (GPU)")
    p.add_argument("--ckpt-every", type=int, default=None,
                   help=f"steps between checkpoints (preset default: {_preset_defaults('ckpt_every')})")
    p.add_argument("--val-every", type=int, default=None,
                   help=f"steps between validations, 0 = only at the end (preset default: "
                        f"{_preset_defaults('val_every')})")
    p.add_argument("--log-every", type=int, default=None,
                   help=f"steps between log rows (preset default: {_preset_defaults('log_every')})")
    p.add_argument("--no-gan", action="store_true", help="drop D and L_d (plain view-reconstruction training)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help="override any config field, e.g. loss.ssim_weight=0.85 (repeatable; parsed to the "
                        "field's type)")
    p.add_argument("--config", type=Path, default=None, help="start from a config.json of an earlier run")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def apply_overrides(cfg: Config, assignments: list[str]) -> Config:
    """Apply ``section.field=value`` strings to ``cfg`` in place (:meth:`Config.apply_overrides`)."""
    return cfg.apply_overrides(assignments)


#: train's own options -> the TrainConfig field each sets (checked by that field's rule, named by the option)
TRAIN_OPTIONS = {"max_steps": "max_steps", "max_minutes": "max_minutes", "batch_size": "batch_size", "lr": "lr",
                 "seed": "seed", "device": "device", "amp": "amp", "threads": "threads", "workers": "num_workers",
                 "ckpt_every": "ckpt_every", "val_every": "val_every", "log_every": "log_every"}


def read_config_file(path: Path) -> Config:
    """The :class:`Config` in a ``config.json`` of an earlier run; any problem is one ``ConfigError`` naming
    the file and the key."""
    if not path.is_file():
        raise FileNotFoundError(2, "no such config file (--config)", str(path))
    try:
        d = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: not a JSON file ({exc}); pass a config.json written by train") from None
    try:
        return Config.from_dict(d)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def config_from_args(args: argparse.Namespace) -> Config:
    """The run's :class:`Config`: the preset (or ``--config``), then the own options, then ``--set``; every
    value checked (``ConfigError`` naming the option or key)."""
    cfg = read_config_file(args.config) if args.config is not None else Config.preset(args.preset)
    t = cfg.train
    if args.data is not None:
        cfg.data.root = str(args.data)
    for option, attr in TRAIN_OPTIONS.items():
        value = getattr(args, option, None)
        if value is not None:
            t.check_field(attr, value, key="--" + option.replace("_", "-"))
            setattr(t, attr, value)
    if args.device is not None:
        check_device("--device", args.device)
    if args.pin_memory:
        t.pin_memory = True
    if args.no_gan:
        cfg.loss.gan = False
    return apply_overrides(cfg, args.set).validate()


def resume_command(argv: list[str] | None) -> str:
    """The command line that continues this run: the same arguments plus ``--resume``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--resume" not in argv:
        argv.append("--resume")
    return shlex.join([Path(sys.executable).name, "-m", "ganvo_lite", *argv])


def run(args: argparse.Namespace) -> int:
    cfg = config_from_args(args)  # first: a bad value is reported at once, before torch loads
    # imported on use, not at the top: building --help must not load torch / the library
    from ..errors import TrainingInterrupted
    from ..runtime import configure_torch
    from ..training import Trainer

    ckpt = args.out / CHECKPOINT_NAME
    if ckpt.is_file() and not args.resume:
        raise CheckpointError(ckpt, "exists; pass --resume to continue that run, or choose another --out")
    if args.resume and not ckpt.is_file():
        raise CheckpointError(ckpt, "not found, nothing to --resume; run without --resume to start a new run")
    # process-wide settings belong to the run, not to Trainer (a notebook kernel keeps its own); flushing
    # subnormals must stay on here: it makes a CPU GAN step ~10x faster (ganvo_lite.runtime)
    configure_torch(cfg.train.threads, flush_denormal=True)
    trainer = Trainer(cfg, args.out, quiet=args.quiet)
    rank0 = trainer.rank == 0
    if args.resume:
        trainer.resume()
        if rank0:
            print(f"resumed from {ckpt} at step {trainer.step}"
                  + (f" (--init-from {args.init_from} applied when this run started)" if args.init_from else ""))
    elif args.init_from is not None:
        trainer.init_from(args.init_from)
        if rank0:
            print(f"network weights from {args.init_from}; optimisers and step start fresh")
    try:
        metrics = trainer.fit()
    except TrainingInterrupted as stop:
        if rank0:
            print(f"\ninterrupted at step {stop.step}; saved {stop.checkpoint}\n"
                  f"resume with: {resume_command(getattr(args, 'argv', None))}", flush=True)
        return 130
    finally:
        if trainer.distributed:
            import torch.distributed as dist  # only under torchrun
            dist.destroy_process_group()
    if rank0:
        print(f"finished at step {trainer.step} ({trainer.wall_time:.0f} s of training); checkpoint {ckpt}")
        if cfg.train.average_last > 0:
            from ..training.checkpoint import average_last_kept

            print(f"the mean of the last {cfg.train.average_last} kept checkpoints: "
                  f"{average_last_kept(args.out, cfg.train.average_last)}")
        if metrics:
            print("held-out: " + ", ".join(f"{k}={v:.4f}" for k, v in metrics.items() if k != "step"))
    return 0
