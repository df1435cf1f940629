"""Benchmark section ``training``: wall time of one full training step (D update + E/G/pose update).

Rows: both presets' networks at the paper's 128x416 with batch 4 and 8, and the mini preset at its own
training size (64x208, batch 4). Inputs are random snippets with a KITTI-like K (the step's cost does not
depend on the pixel values). ``--quick`` runs tiny sizes for the harness' own tests.
"""
from __future__ import annotations

import torch

from .. import set_seed
from ..config import Config
from ..losses import BetaEstimator
from ..models import build_models
from ..training import make_optimisers, train_step
from . import BenchContext, time_call


def _step_fn(preset: str, batch: int, size: tuple[int, int], ctx: BenchContext):
    cfg = Config.preset(preset)
    cfg.train.amp = "none"
    set_seed(0)
    models = {k: m.to(ctx.device) for k, m in build_models(cfg.model).items()}
    opts = make_optimisers(models, cfg)
    beta = BetaEstimator(cfg.loss.beta_momentum)
    H, W = size
    K = torch.tensor([[0.58 * W, 0, 0.5 * W], [0, 1.92 * H, 0.5 * H], [0, 0, 1]], device=ctx.device)
    g = torch.Generator().manual_seed(0)
    batch_dict = {"imgs": torch.rand(batch, cfg.data.snippet_length, 3, H, W, generator=g).to(ctx.device),
                  "K": K.expand(batch, 3, 3).contiguous()}
    counter = [0]

    def fn():
        train_step(models, opts, batch_dict, cfg, beta, counter[0])
        counter[0] += 1

    return fn


def run(ctx: BenchContext) -> list[dict]:
    """Timing rows; the ``bench`` command has set flush-denormal as ``train`` does (ganvo_lite.runtime)."""
    if ctx.quick:
        cases = [("mini", 2, (32, 96))]
    else:
        cases = [(p, b, (128, 416)) for p in ("mini", "kitti") for b in (4, 8)] + [("mini", 4, (64, 208))]
    rows = []
    for preset, batch, (H, W) in cases:
        timing = time_call(_step_fn(preset, batch, (H, W), ctx), ctx)
        rows.append({"name": f"train step {preset} nets b{batch} {H}x{W}", **timing})
        rows.append({"name": f"  throughput {preset} b{batch} {H}x{W}",
                     "value": round(1e3 * batch / timing["median_ms"], 2), "unit": "snippets/s"})
    return rows
