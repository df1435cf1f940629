"""The training loop: data order, logging, validation, checkpoints, exact resume, torchrun/DDP.

``Trainer(cfg, out_dir).fit()`` runs until ``cfg.train.max_steps`` (or ``max_minutes``), writing into
``out_dir``:

* ``checkpoint.pt`` — every ``ckpt_every`` steps and at the end (atomic: temporary file + ``os.replace``);
* ``checkpoint_<step>.pt`` — kept copies every ``keep_every`` steps, when set (learning curves);
* ``log.csv`` — one row every ``log_every`` steps (losses, beta, D's outputs, log-depth spread);
* ``val.csv`` — one row per validation (held-out abs_rel, 5-frame ATE);
* ``config.json`` — the run's config (also stored inside every checkpoint).

Ctrl-C during ``fit()`` (SIGINT, in the main thread) stops after the step in progress, saves the
checkpoint of that whole step and raises :class:`ganvo_lite.errors.TrainingInterrupted`; a second
Ctrl-C interrupts at once (the last periodic checkpoint stays). The trainer sets no process-wide torch
state (threads, flush-denormal): :func:`ganvo_lite.runtime.configure_torch` does, where a run starts.

Exact resume: a checkpoint holds the weights, both optimisers, the beta estimator, the python/numpy/
torch RNG states, the step, and the position in the data order (epoch + batches consumed). The data
order of epoch ``e`` is a permutation drawn from ``seed + e`` (``DistributedSampler.set_epoch``), so a
resumed run replays the same remaining batches of that epoch; with ``num_workers=0`` augmentation draws
from the restored torch RNG, so the resumed run is bit-identical to an uninterrupted one on CPU.
"""
from __future__ import annotations

import csv
import json
import os
import signal
import sys
import threading
import time
import warnings
from pathlib import Path
from typing import Any

import torch
# part of every torch build (is_available() is False where it is compiled out); used only when world > 1
import torch.distributed as dist
from torch.nn.parallel import DistributedDataParallel as DDP
from torch.utils.data import DataLoader, Dataset, DistributedSampler
from tqdm.auto import tqdm

from .. import losses, set_seed
from ..config import Config
from ..errors import CheckpointError, ConfigError, DepthCollapseError, TrainingInterrupted
from ..fileio import atomic_write
from ..models import build_models
from .checkpoint import (CHECKPOINT_FORMAT, kept_path, load_checkpoint, load_weights, rng_state, save_checkpoint,
                         set_rng_state)
from .data import build_train_set, build_val_sets
from .step import make_optimisers, set_train_mode, train_step
from .validation import validate as validate_models

__all__ = ["Trainer", "DepthCollapseError", "ResumableSampler", "select_device", "init_distributed",
           "CHECKPOINT_NAME"]

CHECKPOINT_NAME = "checkpoint.pt"
LOG_FIELDS = ["step", "epoch", "time_s", "loss", "l_g", "l_adv", "l_disc", "beta", "d_real", "d_fake",
              "d_gap", "d_acc_real", "d_acc_fake", "depth_spread", "trans"]


class ResumableSampler(DistributedSampler):
    """``DistributedSampler`` that can start an epoch part-way through (for exact resume).

    ``set_position(epoch, batches_done, batch_size)`` makes the next ``__iter__`` yield epoch ``epoch``'s
    order (a permutation seeded by ``seed + epoch``, split across ranks as usual) minus the first
    ``batches_done * batch_size`` indices of this rank.
    """

    def __init__(self, dataset, num_replicas=1, rank=0, seed=0):
        super().__init__(dataset, num_replicas=num_replicas, rank=rank, shuffle=True, seed=seed, drop_last=True)
        self.skip = 0

    def set_position(self, epoch: int, batches_done: int, batch_size: int) -> None:
        self.set_epoch(epoch)
        self.skip = batches_done * batch_size

    def __iter__(self):
        indices = list(super().__iter__())
        return iter(indices[self.skip:])

    def __len__(self):
        return self.num_samples - self.skip


def select_device(name: str = "auto", local_rank: int = 0) -> torch.device:
    """``"auto"``: this rank's CUDA device if there is one, else Apple MPS, else the CPU."""
    if name != "auto":
        return torch.device(name)
    if torch.cuda.is_available():
        return torch.device("cuda", local_rank % torch.cuda.device_count())
    if getattr(torch.backends, "mps", None) is not None and torch.backends.mps.is_available():
        return torch.device("mps")
    return torch.device("cpu")


def init_distributed() -> tuple[int, int, int]:
    """Join the process group torchrun describes in the environment; ``(rank, world_size, local_rank)``.

    Backend: NCCL when CUDA is available, gloo otherwise (CPU). Single process: ``(0, 1, 0)``.
    """
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return 0, 1, 0
    rank, local_rank = int(os.environ["RANK"]), int(os.environ.get("LOCAL_RANK", "0"))
    if not dist.is_initialized():
        backend = "nccl" if torch.cuda.is_available() else "gloo"
        if backend == "nccl":
            torch.cuda.set_device(local_rank % torch.cuda.device_count())
        dist.init_process_group(backend=backend)
    return rank, world, local_rank


def _collate_device(batch: dict, device: torch.device, non_blocking: bool) -> dict:
    return {k: v.to(device, non_blocking=non_blocking) if torch.is_tensor(v) else v for k, v in batch.items()}


class Trainer:
    """Holds the networks, optimisers and data order of one run; ``fit()`` trains, ``resume()`` continues.

    Args:
        cfg: the run's :class:`Config`.
        out_dir: where checkpoints and logs go.
        train_set: a Dataset of snippet dicts (``imgs (N,3,H,W)``, ``K (3,3)``); default: built from
            ``cfg.data`` (:func:`ganvo_lite.training.data.build_train_set`).
        val_sets: ``{"depth": Dataset, "pose": Dataset}`` for validation, or ``None`` to build them from
            ``cfg.data`` when ``cfg.train.val_every > 0``; ``{}`` disables validation.
        quiet: no progress bar (tests).
        models: networks to train instead of ``build_models(cfg)`` (ablations with a variant
            network, e.g. a CNN-only pose regressor); same keys ``depth``, ``disc``, ``pose``. The default
            builds the D that ``cfg.loss`` names (``disc_condition``, ``disc_spectral_norm``).
    """

    def __init__(self, cfg: Config, out_dir: str | os.PathLike, train_set: Dataset | None = None,
                 val_sets: dict | None = None, quiet: bool = False, models: dict | None = None):
        self.cfg = cfg
        self.out_dir = Path(out_dir)
        self.quiet = quiet
        self.rank, self.world, self.local_rank = init_distributed()
        self.distributed = self.world > 1
        self.device = select_device(cfg.train.device, self.local_rank)
        if cfg.train.amp not in ("none", "bf16", "fp16"):
            raise ConfigError(f"train.amp must be 'none', 'bf16' or 'fp16', got {cfg.train.amp!r}")
        set_seed(cfg.train.seed)  # same initial weights on every rank (DDP also broadcasts rank 0's)
        models = build_models(cfg) if models is None else models  # D's variant from cfg.loss
        self.models = {k: m.to(self.device) for k, m in models.items()}
        self.step_models = self.models
        if self.distributed:
            ids = [self.device.index] if self.device.type == "cuda" else None
            self.step_models = {k: DDP(m, device_ids=ids) for k, m in self.models.items()}
        self.opts = make_optimisers(self.models, cfg)
        self.beta_est = losses.BetaEstimator(cfg.loss.beta_momentum)
        self.train_set = build_train_set(cfg) if train_set is None else train_set
        if val_sets is None:
            val_sets = build_val_sets(cfg) if cfg.train.val_every > 0 else {}
        self.val_sets = val_sets
        self.sampler = ResumableSampler(self.train_set, self.world, self.rank, cfg.train.seed)
        if len(self.sampler) // cfg.train.batch_size == 0:
            raise ConfigError(f"the training set has {len(self.train_set)} snippets, fewer than one batch of "
                              f"{cfg.train.batch_size} per rank ({self.world} ranks); lower train.batch_size")
        self.step = 0
        self.epoch = 0
        self.batch_in_epoch = 0
        self.wall_time = 0.0       # training seconds summed over runs (resumes add to it)
        self.metrics: dict[str, float] = {}
        self.history: list[dict] = []   # the log rows of this process (for notebooks)
        self._low_spread = 0
        self._interrupt_requested = False
        self._saved_step = -1      # step of the last checkpoint this trainer wrote

    # ---------------------------------------------------------------- state
    @property
    def checkpoint_path(self) -> Path:
        return self.out_dir / CHECKPOINT_NAME

    def state_dict(self) -> dict[str, Any]:
        self._sync_buffers()
        return {
            "format": CHECKPOINT_FORMAT,
            "config": self.cfg.to_dict(),
            "step": self.step, "epoch": self.epoch, "batch_in_epoch": self.batch_in_epoch,
            "wall_time": self.wall_time,
            "models": {k: m.state_dict() for k, m in self.models.items()},
            "optimizers": {"gen": self.opts.gen.state_dict(),
                           "disc": self.opts.disc.state_dict() if self.opts.disc is not None else {}},
            "scalers": {k: s.state_dict() for k, s in self.opts.scalers.items()},
            "beta": self.beta_est.state_dict(),
            "rng": rng_state(),
            "metrics": dict(self.metrics),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        load_weights(self.checkpoint_path, state, self.models)
        self.opts.gen.load_state_dict(state["optimizers"]["gen"])
        if self.opts.disc is not None and state["optimizers"]["disc"]:
            self.opts.disc.load_state_dict(state["optimizers"]["disc"])
        for k, s in self.opts.scalers.items():
            if k in state["scalers"]:
                s.load_state_dict(state["scalers"][k])
        self.beta_est.load_state_dict(state["beta"])
        set_rng_state(state["rng"])
        self.step, self.epoch, self.batch_in_epoch = state["step"], state["epoch"], state["batch_in_epoch"]
        self.wall_time = float(state.get("wall_time", 0.0))
        self.metrics = dict(state.get("metrics", {}))

    def save(self, path: str | os.PathLike | None = None) -> Path | None:
        """Write ``checkpoint.pt`` (or ``path``: the kept copies of ``train.keep_every``) atomically (rank 0
        only; every rank takes part in the buffer sync)."""
        state = self.state_dict()
        if path is None:
            self._saved_step = self.step
        if self.rank != 0:
            return None
        return save_checkpoint(self.checkpoint_path if path is None else path, state)

    def resume(self, path: str | os.PathLike | None = None) -> bool:
        """Continue from ``path`` (default ``out_dir/checkpoint.pt``); False when there is none yet."""
        path = Path(path) if path is not None else self.checkpoint_path
        if not path.is_file():
            return False
        state = load_checkpoint(path, map_location=self.device)
        if state.get("inference_only"):
            raise CheckpointError(path, "is an inference-only export (no optimiser state); it cannot be resumed")
        stored = Config.from_dict(state["config"])
        if stored.to_dict()["model"] != self.cfg.to_dict()["model"]:
            raise CheckpointError(path, "checkpoint was trained with another model config; "
                                        "use a new --out directory or the same preset")
        for name in ("disc_condition", "disc_spectral_norm"):  # they decide D's architecture
            was, now = getattr(stored.loss, name), getattr(self.cfg.loss, name)
            if was != now:
                raise CheckpointError(path, f"checkpoint's D was trained with loss.{name}={was!r}, this run asks "
                                            f"for {now!r}; resume with --set loss.{name}={was} or use a new --out")
        self.load_state_dict(state)
        if self.rank == 0:
            self._truncate_logs(self.step)
        return True

    def init_from(self, path: str | os.PathLike) -> None:
        """Start this run from the network weights of another one (e.g. Cityscapes pretraining before
        KITTI fine-tuning, the "CS + K" rows of Table II).

        Weights only: optimisers, beta, step counter and data order start fresh, as at a new run. Reads
        training checkpoints and inference-only exports (float16 weights are cast back). Every network
        must match this run's architecture key by key and shape by shape (:class:`CheckpointError`
        naming the file otherwise); only allowed before the first step.
        """
        if self.step != 0:
            raise ValueError(f"init_from must be called before training starts (this run is at step {self.step})")
        path = Path(path)
        load_weights(path, load_checkpoint(path, map_location=self.device), self.models)

    def _sync_buffers(self) -> None:
        """Copy rank 0's BatchNorm statistics to every rank (DDP syncs weights, not running stats)."""
        if not self.distributed:
            return
        for m in self.models.values():
            for b in m.buffers():
                dist.broadcast(b, 0)

    # ---------------------------------------------------------------- logs
    def _truncate_logs(self, step: int) -> None:
        """Drop log rows written after the checkpoint we resume from (the killed run's tail)."""
        for name in ("log.csv", "val.csv"):
            path = self.out_dir / name
            if not path.is_file():
                continue
            with open(path, newline="") as f:
                rows = list(csv.DictReader(f))
                fields = list(rows[0].keys()) if rows else None
            if fields is None:
                continue
            with atomic_write(path, "w") as f:
                w = csv.DictWriter(f, fieldnames=fields, lineterminator="\n")
                w.writeheader()
                w.writerows(r for r in rows if int(r["step"]) <= step)

    def _append_csv(self, name: str, row: dict, fields: list[str]) -> None:
        path = self.out_dir / name
        new = not path.is_file()
        with open(path, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore", lineterminator="\n")
            if new:
                w.writeheader()
            w.writerow({k: row.get(k, "") for k in fields})

    # ---------------------------------------------------------------- validation
    def validate(self) -> dict[str, float]:
        """Held-out metrics with the current weights (rank 0; others get ``{}``)."""
        if self.rank != 0 or not self.val_sets:
            return {}
        metrics = validate_models(self.models, self.val_sets, self.cfg, self.device)
        set_train_mode(self.models, self.cfg.train)
        return metrics

    # ---------------------------------------------------------------- loop
    def _loader(self) -> DataLoader:
        t = self.cfg.train
        self.sampler.set_position(self.epoch, self.batch_in_epoch, t.batch_size)
        if hasattr(self.train_set, "set_epoch"):  # SnippetDataset: augmentation stream of this epoch
            self.train_set.set_epoch(self.epoch)
        return DataLoader(self.train_set, batch_size=t.batch_size, sampler=self.sampler, drop_last=True,
                          num_workers=t.num_workers, pin_memory=t.pin_memory and self.device.type == "cuda",
                          persistent_workers=False)

    def _should_stop(self, start: float, max_minutes: float) -> bool:
        out_of_time = max_minutes > 0 and (time.perf_counter() - start) / 60 >= max_minutes
        if self.distributed:  # rank 0's clock and Ctrl-C decide for everybody
            flags = torch.tensor([float(out_of_time), float(self._interrupt_requested)],
                                 device=self.device if self.device.type == "cuda" else "cpu")
            dist.broadcast(flags, 0)
            out_of_time, self._interrupt_requested = bool(flags[0].item()), bool(flags[1].item())
        return out_of_time or self._interrupt_requested

    def _check_collapse(self, row: dict) -> None:
        t = self.cfg.train
        if self.step < t.collapse_warmup:
            return
        self._low_spread = self._low_spread + 1 if row["depth_spread"] < t.collapse_spread else 0
        if self._low_spread >= t.collapse_patience:
            msg = (f"depth collapse at step {self.step}: log-depth spread {row['depth_spread']:.3f} < "
                   f"{t.collapse_spread} for {self._low_spread} log rows (depth nearly constant). Try a lower "
                   "learning rate, a smaller input size, or more texture; the last checkpoint is unchanged")
            if t.collapse_action == "stop":
                raise DepthCollapseError(msg)
            warnings.warn(msg, RuntimeWarning)
            self._low_spread = 0

    def fit(self, max_steps: int | None = None, max_minutes: float | None = None) -> dict[str, float]:
        """Train until ``max_steps`` total steps (default ``cfg.train.max_steps``) or ``max_minutes`` of
        this call; checkpoint at the end. Returns the last validation metrics (``{}`` if none ran).

        Ctrl-C: saves the checkpoint of the last whole step, then raises :class:`TrainingInterrupted`."""
        t = self.cfg.train
        max_steps = t.max_steps if max_steps is None else max_steps
        max_minutes = t.max_minutes if max_minutes is None else max_minutes
        self.out_dir.mkdir(parents=True, exist_ok=True)
        if self.rank == 0:
            with atomic_write(self.out_dir / "config.json", "w") as f:
                json.dump(self.cfg.to_dict(), f, indent=2)
        writer = self._tensorboard()
        start = time.perf_counter()
        last = start
        bar = tqdm(total=max_steps, initial=self.step, desc="train", unit="step", dynamic_ncols=True,
                   disable=self.quiet or self.rank != 0)
        self._interrupt_requested = False
        previous_handler = self._catch_sigint()
        try:
            while self.step < max_steps:
                for batch in self._loader():
                    batch = _collate_device(batch, self.device, non_blocking=t.pin_memory)
                    values = train_step(self.step_models, self.opts, batch, self.cfg, self.beta_est,
                                        self.step, self.distributed)
                    self.step += 1
                    self.batch_in_epoch += 1
                    now = time.perf_counter()
                    self.wall_time += now - last
                    last = now
                    bar.update(1)
                    if self.step % t.log_every == 0 or self.step == max_steps:
                        row = {"step": self.step, "epoch": self.epoch, "time_s": round(self.wall_time, 3), **values}
                        self.history.append(row)
                        if self.rank == 0:
                            self._append_csv("log.csv", row, LOG_FIELDS)
                            if writer is not None:
                                for k, v in values.items():
                                    writer.add_scalar(f"train/{k}", v, self.step)
                        bar.set_postfix(l_g=f"{values['l_g']:.4f}", spread=f"{values['depth_spread']:.2f}")
                        self._check_collapse(row)
                    if t.val_every > 0 and self.step % t.val_every == 0:
                        self._run_validation(writer)
                    stop = self.step >= max_steps or self._should_stop(start, max_minutes)
                    if self.step % t.ckpt_every == 0 or stop:
                        self.save()
                    if t.keep_every > 0 and self.step % t.keep_every == 0:
                        self.save(kept_path(self.out_dir, self.step))
                    if stop:
                        break
                else:  # epoch finished
                    self.epoch += 1
                    self.batch_in_epoch = 0
                    continue
                break
        finally:
            if previous_handler is not None:
                signal.signal(signal.SIGINT, previous_handler)
            bar.close()
            if writer is not None:
                writer.close()
        if self._interrupt_requested:  # no final validation; the loop normally saved this step already
            if self._saved_step != self.step:
                self.save()
            raise TrainingInterrupted(self.step, self.checkpoint_path if self.rank == 0 else None)
        if self.val_sets and (not self.metrics or self.metrics.get("step") != self.step):
            self._run_validation(writer=None)
            self.save()
        return dict(self.metrics)

    def _run_validation(self, writer) -> None:
        metrics = self.validate()
        if self.rank == 0 and metrics:
            self.metrics = {"step": self.step, **metrics}
            self._append_csv("val.csv", self.metrics, ["step", *metrics.keys()])
            if writer is not None:
                for k, v in metrics.items():
                    writer.add_scalar(f"val/{k}", v, self.step)
        if self.distributed:
            dist.barrier()

    def _catch_sigint(self):
        """Make the first Ctrl-C a request to stop after the current step; returns the previous handler
        (``None`` where none can be installed: outside the main thread)."""
        if threading.current_thread() is not threading.main_thread():
            return None

        def request_stop(signum, frame):
            if self._interrupt_requested:  # second Ctrl-C: stop now, the last periodic checkpoint stays
                raise KeyboardInterrupt
            self._interrupt_requested = True
            if self.rank == 0:
                print("\nCtrl-C: stopping after this step and saving a checkpoint (Ctrl-C again to abort)",
                      file=sys.stderr, flush=True)

        return signal.signal(signal.SIGINT, request_stop)

    def _tensorboard(self):
        if self.rank != 0:
            return None
        try:
            # optional: TensorBoard is not a dependency; without it the CSV logs are the record
            from torch.utils.tensorboard import SummaryWriter
        except Exception:  # tensorboard not installed: CSV logs only
            return None
        return SummaryWriter(log_dir=str(self.out_dir / "tb"))
