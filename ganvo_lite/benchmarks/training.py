"""Benchmark section ``training``: wall time of one full training step (D update + E/G/pose update).

Rows:

* ``train step <preset> ...``: both presets' networks and GAN settings at the paper's 128x416 with batch 4
  and 8, and the mini preset at its own training size (64x208, batch 4). The step counter starts at the
  preset's ``loss.gan_start_step``, so every timed step is a GAN step (D judges, L_d is in the loss).
  D is updated every ``loss.disc_every``-th step (kitti: 2), so one timed call is one such cycle of
  ``disc_every`` steps and the row reports the median over cycles of the *mean step time in a cycle*.
* ``GAN cost ...``: the kitti preset's step at 128x416, batch 4, with the GAN on as the
  preset configures it and with ``loss.gan=False`` (L_g only), timed **interleaved in one process** (on,
  off, off, on, on, off, ...: drift of the machine's load hits both alike), each as the mean over a
  2-step cycle (one step with a D update, one without, for ``disc_every = 2``; the no-GAN side runs the
  same number of steps); medians over the repeats, and their ratio (the target: <= 2).

Inputs are random snippets with a KITTI-like K (the step's cost does not depend on the pixel values).
``--quick`` runs tiny sizes for the harness' own tests (no numbers to report).
"""
from __future__ import annotations

import torch

from .. import set_seed
from ..config import Config
from ..losses import BetaEstimator
from ..models import build_models
from ..training import make_optimisers, train_step
from . import BenchContext, time_call, time_once, timing_stats

#: batch and size of the GAN-cost comparison (a kitti-preset step at batch 4)
GAN_COST_BATCH, GAN_COST_SIZE = 4, (128, 416)


def _cycle_fn(cfg: Config, batch: int, size: tuple[int, int], ctx: BenchContext, steps: int | None = None):
    """``(fn, k)``: ``fn()`` runs ``k`` consecutive training steps of ``cfg`` (networks built by
    ``build_models(cfg)``, seed 0) on one fixed random batch; ``k = steps``, by default
    ``cfg.loss.disc_every`` when the GAN is on (one D update per call), else 1. The step counter starts at
    ``cfg.loss.gan_start_step`` (the first GAN step) when the GAN is on."""
    cfg.train.amp = "none"
    set_seed(0)
    models = {k: m.to(ctx.device) for k, m in build_models(cfg).items()}
    opts = make_optimisers(models, cfg)
    beta = BetaEstimator(cfg.loss.beta_momentum)
    H, W = size
    K = torch.tensor([[0.58 * W, 0, 0.5 * W], [0, 1.92 * H, 0.5 * H], [0, 0, 1]], device=ctx.device)
    g = torch.Generator().manual_seed(0)
    batch_dict = {"imgs": torch.rand(batch, cfg.data.snippet_length, 3, H, W, generator=g).to(ctx.device),
                  "K": K.expand(batch, 3, 3).contiguous()}
    k = steps if steps is not None else (max(1, int(cfg.loss.disc_every)) if cfg.loss.gan else 1)
    counter = [cfg.loss.gan_start_step if cfg.loss.gan else 0]

    def fn():
        for _ in range(k):
            train_step(models, opts, batch_dict, cfg, beta, counter[0])
            counter[0] += 1

    return fn, k


def _per_step(timing: dict, k: int) -> dict:
    """Timings of ``k``-step calls as per-step times (the mean over the call's steps)."""
    return {**{key: timing[key] / k for key in ("median_ms", "min_ms", "max_ms")}, "repeats": timing["repeats"]}


def gan_cost(ctx: BenchContext, preset: str = "kitti", batch: int = GAN_COST_BATCH,
             size: tuple[int, int] = GAN_COST_SIZE) -> list[dict]:
    """The ``GAN cost`` rows: ``preset``'s step with its GAN settings vs the same with ``loss.gan=False``,
    timed interleaved (module docstring). Per-step times are means over ``k`` steps, ``k`` = the
    preset's ``disc_every`` (both sides run ``k`` steps per timed call)."""
    on = Config.preset(preset)
    on.loss.gan = True
    off = Config.preset(preset)
    off.loss.gan = False
    fn_on, k = _cycle_fn(on, batch, size, ctx)
    fn_off, _ = _cycle_fn(off, batch, size, ctx, steps=k)  # the same number of steps per timed call

    def timed(fn) -> float:
        return time_once(fn, ctx.device) / k

    for _ in range(ctx.warmup):
        timed(fn_on), timed(fn_off)
    t_on, t_off = [], []
    for i in range(ctx.repeats):
        order = ((fn_on, t_on), (fn_off, t_off)) if i % 2 == 0 else ((fn_off, t_off), (fn_on, t_on))
        for fn, times in order:
            times.append(timed(fn))
    lc, (H, W) = on.loss, size
    what = f"{preset} step b{batch} {H}x{W}"
    on_row, off_row = timing_stats(t_on), timing_stats(t_off)
    # "gan_cost" marks the three rows for readers of the JSON
    return [{"name": f"{what}, GAN on (D at 1/{lc.disc_downsample} res, updated every {lc.disc_every} "
                     f"steps; mean of {k}-step cycles)", "gan_cost": "on", **on_row},
            {"name": f"{what}, GAN off (L_g only; same cycles)", "gan_cost": "off", **off_row},
            {"name": f"  {preset} GAN on / off (median step times; target <= 2)", "gan_cost": "ratio",
             "value": round(on_row["median_ms"] / off_row["median_ms"], 3), "unit": "x"}]


def run(ctx: BenchContext) -> list[dict]:
    """Timing rows; the ``bench`` command has set flush-denormal as ``train`` does (ganvo_lite.runtime)."""
    if ctx.quick:
        cases = [("mini", 2, (32, 96))]
    else:
        cases = [(p, b, (128, 416)) for p in ("mini", "kitti") for b in (4, 8)] + [("mini", 4, (64, 208))]
    rows = []
    for preset, batch, (H, W) in cases:
        fn, k = _cycle_fn(Config.preset(preset), batch, (H, W), ctx)
        timing = _per_step(time_call(fn, ctx), k)
        rows.append({"name": f"train step {preset} nets b{batch} {H}x{W}", **timing})
        rows.append({"name": f"  throughput {preset} b{batch} {H}x{W}",
                     "value": round(1e3 * batch / timing["median_ms"], 2), "unit": "snippets/s"})
    if ctx.quick:
        rows += gan_cost(ctx, "kitti", 2, (32, 96))
    else:
        rows += gan_cost(ctx)
    return rows
