"""Checkpoints: atomic save, ``weights_only`` load, architecture checks, RNG-state capture.

A checkpoint is a plain dict (only tensors, numbers, strings, lists and dicts, so
``torch.load(weights_only=True)`` reads it without running any pickled code)::

    {"format": "ganvo_lite.checkpoint/1",
     "config": Config.to_dict(),             # model / loss / train / data sections as plain dicts
     "step": int, "epoch": int, "batch_in_epoch": int, "wall_time": float,
     "models": {"depth": state_dict, "disc": state_dict, "pose": state_dict},
     "optimizers": {"gen": state_dict, "disc": state_dict},
     "scalers": {"gen": state_dict, "disc": state_dict} or {},   # fp16 GradScalers
     "beta": BetaEstimator.state_dict(),
     "rng": {"python": [...], "numpy": [...], "torch": ByteTensor, "cuda": [ByteTensor, ...]},
     "metrics": {...}}                       # the last validation, for humans
"""
from __future__ import annotations

import os
import pickle
import random
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..config import Config
from ..errors import CheckpointError
from ..fileio import atomic_write
from ..models import build_models

CHECKPOINT_FORMAT = "ganvo_lite.checkpoint/1"

__all__ = ["CHECKPOINT_FORMAT", "save_checkpoint", "load_checkpoint", "kept_path", "kept_checkpoints",
           "average_checkpoints", "average_last_kept", "load_models", "load_weights", "check_state_dict",
           "export_checkpoint", "rng_state", "set_rng_state"]


def save_checkpoint(path: str | os.PathLike, state: dict[str, Any]) -> Path:
    """Write ``state`` to ``path`` atomically (temporary file in the same folder + ``os.replace``).

    A crash or SIGKILL during the write leaves the previous checkpoint intact.
    """
    path = Path(path)
    with atomic_write(path, "wb") as f:
        torch.save(state, f)
    return path


def load_checkpoint(path: str | os.PathLike, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Read a checkpoint with ``torch.load(weights_only=True)``; raises :class:`CheckpointError`."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(path, "checkpoint file not found")
    try:
        state = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # truncated/corrupt, or holding pickled python objects
        raise CheckpointError(path, _unreadable(path, exc)) from exc
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        found = state.get("format") if isinstance(state, dict) else type(state).__name__
        raise CheckpointError(path, f"not a ganvo_lite checkpoint (format {found!r}, expected {CHECKPOINT_FORMAT!r})")
    return state


def kept_path(run_dir: str | os.PathLike, step: int) -> Path:
    """Where a run keeps its copy of step ``step`` (``train.keep_every``): ``checkpoint_<step:07d>.pt``."""
    return Path(run_dir) / f"checkpoint_{step:07d}.pt"


def kept_checkpoints(run_dir: str | os.PathLike) -> list[Path]:
    """A run's kept copies (:func:`kept_path`), oldest first."""
    return sorted(Path(run_dir).glob("checkpoint_[0-9]*.pt"))


def average_last_kept(run_dir: str | os.PathLike, n: int) -> Path:
    """``run_dir/checkpoint_avg.pt``: the mean of the run's last ``n`` kept copies (:func:`average_checkpoints`).

    Raises:
        CheckpointError: fewer than ``n`` kept copies.
    """
    kept = kept_checkpoints(run_dir)[-n:]
    if len(kept) < n:
        raise CheckpointError(Path(run_dir), f"train.average_last={n} but only {len(kept)} kept checkpoints; "
                                             "lower it or keep more (train.keep_every)")
    return average_checkpoints(kept, Path(run_dir) / "checkpoint_avg.pt")


def average_checkpoints(paths, dst: str | os.PathLike) -> Path:
    """Write ``dst`` (atomically): the last of ``paths`` (training checkpoints of one run) with every
    network's floating-point weights and batch-norm statistics replaced by their mean over ``paths``.

    Integer buffers (batch-norm batch counters) and the optimiser state are the last checkpoint's: the
    file is for measuring and exporting (``export_checkpoint``), not for resuming. ``averaged_from`` lists
    the files. Raises :class:`CheckpointError` when ``paths`` is empty or the networks differ.
    """
    paths = [Path(p) for p in paths]
    if not paths:
        raise CheckpointError(Path(dst), "no checkpoints to average")
    states = [load_checkpoint(p) for p in paths]
    out = states[-1]
    for net, sd in out["models"].items():
        for other, p in zip(states, paths):
            if other["models"].get(net, {}).keys() != sd.keys():
                raise CheckpointError(p, f"its {net} network differs from {paths[-1].name}'s; average checkpoints "
                                         "of one run")
        for k, v in sd.items():
            if v.is_floating_point():
                sd[k] = torch.stack([s["models"][net][k].float() for s in states]).mean(0).to(v.dtype)
    out["averaged_from"] = [p.name for p in paths]
    return save_checkpoint(dst, out)


def _unreadable(path: Path, exc: Exception) -> str:
    """Why ``torch.load`` failed, in our words (torch's own text talks about miniz and pickling options)."""
    size = path.stat().st_size
    if size == 0:
        return "empty file (0 bytes): the write never finished; use another checkpoint or train again"
    if not zipfile.is_zipfile(path):  # torch.save writes a zip archive; a cut-off copy lacks its directory
        return (f"truncated or corrupt ({size} bytes, not a complete checkpoint archive): re-copy the file or use "
                "another checkpoint")
    if isinstance(exc, pickle.UnpicklingError):
        return ("holds python objects besides tensors, numbers, strings, lists and dicts, which "
                "torch.load(weights_only=True) refuses; it was not written by ganvo_lite")
    return f"cannot be read as a checkpoint ({type(exc).__name__}: {' '.join(str(exc).split())[:200]})"


def check_state_dict(path, name: str, stored: dict, module: torch.nn.Module) -> None:
    """Raise :class:`CheckpointError` unless ``stored`` has exactly ``module``'s keys and shapes."""
    expected = module.state_dict()
    missing = sorted(set(expected) - set(stored))
    extra = sorted(set(stored) - set(expected))
    if missing or extra:
        raise CheckpointError(path, f"{name} network has another architecture: "
                                    f"missing keys {missing[:5]}{'...' if len(missing) > 5 else ''}, "
                                    f"unexpected keys {extra[:5]}{'...' if len(extra) > 5 else ''}")
    for key, tensor in expected.items():
        if tuple(stored[key].shape) != tuple(tensor.shape):
            raise CheckpointError(path, f"{name} network has another architecture: {key} is "
                                        f"{tuple(stored[key].shape)} in the file, {tuple(tensor.shape)} in the model")


def load_models(path: str | os.PathLike, device: str | torch.device = "cpu", expect: Config | str | None = None):
    """Rebuild the networks stored in a checkpoint: ``(models dict(depth, disc, pose), Config)``.

    The networks are built from the checkpoint's own config (``build_models(cfg)``: D's variant, conditional
    or spectrally normalised, from its loss section), then its weights are checked key by key and shape by
    shape before loading. With ``expect`` (a :class:`Config` or a preset name) the stored
    model config and preset must match it too; any mismatch raises :class:`CheckpointError` naming the
    file and the first difference. Models come back in ``eval()`` mode on ``device``.
    """

    state = load_checkpoint(path)
    try:
        cfg = Config.from_dict(state["config"])
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(path, f"stored config is unreadable ({exc})") from exc
    if expect is not None:
        want = Config.preset(expect) if isinstance(expect, str) else expect
        if cfg.preset_name != want.preset_name:
            raise CheckpointError(path, f"trained with preset {cfg.preset_name!r}, requested {want.preset_name!r}")
        stored_model, want_model = cfg.to_dict()["model"], want.to_dict()["model"]
        diff = sorted(k for k in set(stored_model) | set(want_model) if stored_model.get(k) != want_model.get(k))
        if diff:
            k = diff[0]
            raise CheckpointError(path, f"model config differs from the requested one in {diff}: "
                                        f"{k}={stored_model.get(k)!r} in the file, {want_model.get(k)!r} requested")
    models = build_models(cfg)  # D's variant (condition, spectral norm) from the stored loss config
    load_weights(path, state, models)
    for module in models.values():
        module.to(device).eval()
    return models, cfg


def load_weights(path, state: dict[str, Any], models: dict[str, torch.nn.Module]) -> None:
    """Copy ``state["models"]`` (a loaded checkpoint of ``path``) into ``models``, all or nothing.

    Every network is checked (present, same keys and shapes) before any is changed; a mismatch raises
    :class:`CheckpointError` naming ``path``. Float16 exports are cast back by ``load_state_dict``.
    """
    stored = state.get("models", {})
    for name, module in models.items():
        if name not in stored:
            raise CheckpointError(path, f"no weights for the {name!r} network")
        check_state_dict(path, name, stored[name], module)
    for name, module in models.items():
        module.load_state_dict(stored[name])


def export_checkpoint(src: str | os.PathLike, dst: str | os.PathLike, dtype: torch.dtype = torch.float16) -> Path:
    """Write an inference-only copy of a training checkpoint: weights cast to ``dtype``, no optimiser or
    RNG state (a third of the size with float16; e.g. for committing). :func:`load_models` reads it as
    usual (``load_state_dict`` casts the weights back to the networks' float32); it cannot be resumed.
    """
    state = load_checkpoint(src)
    models = {name: {k: v.to(dtype) if v.is_floating_point() else v for k, v in sd.items()}
              for name, sd in state["models"].items()}
    keep = {k: state[k] for k in ("format", "config", "step", "epoch", "batch_in_epoch", "wall_time", "metrics")
            if k in state}
    return save_checkpoint(dst, {**keep, "models": models, "inference_only": True,
                                 "weights_dtype": str(dtype).replace("torch.", "")})


# --- RNG states as weights_only-safe values ---
def rng_state() -> dict[str, Any]:
    """Python, numpy, torch (CPU) and CUDA generator states as lists and uint8 tensors."""
    version, internal, gauss = random.getstate()
    name, keys, pos, has_gauss, cached = np.random.get_state()
    return {
        "python": [version, list(internal), gauss],
        "numpy": [name, keys.tolist(), int(pos), int(has_gauss), float(cached)],
        "torch": torch.get_rng_state(),
        "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
    }


def set_rng_state(state: dict[str, Any]) -> None:
    """Inverse of :func:`rng_state`."""
    version, internal, gauss = state["python"]
    random.setstate((version, tuple(internal), gauss))
    name, keys, pos, has_gauss, cached = state["numpy"]
    np.random.set_state((name, np.asarray(keys, dtype=np.uint32), pos, has_gauss, cached))
    torch.set_rng_state(state["torch"])
    if state.get("cuda") and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])
