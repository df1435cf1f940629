"""Benchmark section ``models``: parameter counts and inference times of the networks, both presets.

Rows: parameter counts of E, G, D and the pose regressor (value + unit), then the median time of one
inference at 128x416, batch 1, eval mode, ``torch.no_grad()``: depth (E + G) on one image and pose on a
3-frame snippet. Targets for the "kitti" preset on 2 CPU cores: depth <= 27 ms, pose <= 10 ms.

On a CPU each timing also gets a row with the *CPU time* of the call on one thread (median of
``time.thread_time`` differences): on a shared machine wall times with 2 threads swing by 10x with the
other load (each parallel region waits for its slowest, preempted thread), while single-thread CPU time
stays within a few percent. On a quiet machine the 2-thread wall time is the CPU time divided by the
parallel speed-up (1.3-1.6x measured on this 2-core machine at a lightly loaded moment, more for the
wider layers).

For scale, a last row times a DispNetS-like depth network (the SfMLearner layout: seven stages of two
convolutions, kernels 7-5-3, widths 32-64-128-256-512-512-512, a transposed-conv + 3x3 decoder with
four sigmoid outputs), built here from its layer list, under the same conditions.
"""
from __future__ import annotations

import statistics
import time

import torch
from torch import nn

from ..models import ModelConfig, build_models, count_parameters
from . import BenchContext, time_call

H, W = 128, 416


class _DispNetSLike(nn.Module):
    """Reference only: the layer layout of SfMLearner's DispNetS, to compare inference cost."""

    def __init__(self):
        super().__init__()
        widths, kernels = (32, 64, 128, 256, 512, 512, 512), (7, 5, 3, 3, 3, 3, 3)

        def conv(c_in, c_out, k, s):
            return nn.Sequential(nn.Conv2d(c_in, c_out, k, s, k // 2), nn.ReLU(inplace=True))

        self.down = nn.ModuleList()
        c_in = 3
        for c, k in zip(widths, kernels):
            self.down.append(nn.Sequential(conv(c_in, c, k, 2), conv(c, c, k, 1)))
            c_in = c
        up_widths = (512, 512, 256, 128, 64, 32, 16)
        skip_widths = (512, 512, 256, 128, 64, 32, 0)
        self.up, self.iconv, self.pred = nn.ModuleList(), nn.ModuleList(), nn.ModuleList()
        for j, (c, c_skip) in enumerate(zip(up_widths, skip_widths)):
            self.up.append(nn.Sequential(nn.ConvTranspose2d(c_in, c, 3, 2, 1, output_padding=1), nn.ReLU(inplace=True)))
            self.iconv.append(conv(c + c_skip + (1 if j >= 4 else 0), c, 3, 1))
            if j >= 3:
                self.pred.append(nn.Conv2d(c, 1, 3, 1, 1))
            c_in = c

    def forward(self, x):
        feats = []
        for stage in self.down:
            x = stage(x)
            feats.append(x)
        disp, outs = None, []
        for j, (up, iconv) in enumerate(zip(self.up, self.iconv)):
            skip = feats[5 - j] if j < 6 else None
            h, w = skip.shape[-2:] if skip is not None else (x.shape[-2] * 2, x.shape[-1] * 2)
            parts = [up(x)[..., :h, :w]] + ([skip] if skip is not None else [])
            if disp is not None:
                parts.append(nn.functional.interpolate(disp, size=(h, w), mode="bilinear", align_corners=False))
            x = iconv(torch.cat(parts, dim=1))
            if j >= 3:
                disp = torch.sigmoid(self.pred[j - 3](x))
                outs.append(disp)
        return outs[::-1]


def cpu_time_row(name: str, fn, ctx: BenchContext) -> dict:
    """Median single-thread CPU time of ``fn()`` in ms (robust to other processes on the machine)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        for _ in range(ctx.warmup):
            fn()
        times = []
        for _ in range(ctx.repeats):
            t0 = time.thread_time()
            fn()
            times.append((time.thread_time() - t0) * 1e3)
    finally:
        torch.set_num_threads(threads)
    return {"name": name, "value": round(statistics.median(times), 2), "unit": "ms CPU, 1 thread"}


def _timed_rows(name: str, fn, ctx: BenchContext) -> list[dict]:
    rows = [{"name": name, **time_call(fn, ctx)}]
    if ctx.device.type == "cpu":
        rows.append(cpu_time_row(f"{name} (CPU time)", fn, ctx))
    return rows


def run(ctx: BenchContext) -> list[dict]:
    rows: list[dict] = []
    presets = ("mini",) if ctx.quick else ("mini", "kitti")
    size = (64, 208) if ctx.quick else (H, W)
    gen = torch.Generator().manual_seed(0)
    img = torch.rand(1, 3, *size, generator=gen).to(ctx.device)
    snippet = torch.rand(1, 3, 3, *size, generator=gen).to(ctx.device)
    for preset in presets:
        torch.manual_seed(0)
        nets = build_models(ModelConfig.preset(preset))
        depth, disc, pose = (nets[k].to(ctx.device).eval() for k in ("depth", "disc", "pose"))
        for name, module in (("E", depth.encoder), ("G", depth.generator), ("D", disc), ("pose", pose)):
            rows.append({"name": f"{preset}: parameters {name}", "value": count_parameters(module),
                         "unit": "params"})
        with torch.no_grad():
            rows += _timed_rows(f"{preset}: depth E+G 1x3x{size[0]}x{size[1]} eval", lambda: depth(img), ctx)
            rows += _timed_rows(f"{preset}: pose 3-frame 1x3x3x{size[0]}x{size[1]} eval", lambda: pose(snippet), ctx)
    if not ctx.quick:
        ref = _DispNetSLike().to(ctx.device).eval()
        rows.append({"name": "reference: DispNetS-like parameters", "value": count_parameters(ref), "unit": "params"})
        with torch.no_grad():
            rows += _timed_rows(f"reference: DispNetS-like depth 1x3x{H}x{W} eval", lambda: ref(img), ctx)
    return rows
