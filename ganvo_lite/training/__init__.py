"""Training GANVO: one step (:mod:`.step`), the loop with logs/validation/resume/DDP (:mod:`.loop`),
checkpoints (:mod:`.checkpoint`), run data (:mod:`.data`) and validation (:mod:`.validation`).

The names used by the rest of the course are re-exported here::

    from ganvo_lite.training import Trainer, train_step, save_checkpoint, load_checkpoint, load_models
"""
from __future__ import annotations

from .checkpoint import (CHECKPOINT_FORMAT, export_checkpoint, load_checkpoint, load_models, rng_state, save_checkpoint,
                         set_rng_state)
from .loop import CHECKPOINT_NAME, DepthCollapseError, ResumableSampler, Trainer, init_distributed, select_device
from .step import (Optimisers, forward_snippet, make_optimisers, reconstructed_targets, set_train_mode, split_snippet,
                   train_step)

__all__ = ["CHECKPOINT_FORMAT", "CHECKPOINT_NAME", "save_checkpoint", "load_checkpoint", "load_models", "export_checkpoint",
           "rng_state",
           "set_rng_state", "Trainer", "DepthCollapseError", "ResumableSampler", "init_distributed",
           "select_device", "Optimisers", "make_optimisers", "forward_snippet", "reconstructed_targets",
           "set_train_mode", "split_snippet", "train_step"]
