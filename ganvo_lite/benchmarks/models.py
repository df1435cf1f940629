"""Benchmark section ``models``: parameter counts and inference times of the networks, both presets.

Rows: parameter counts of E, G, D and the pose regressor (value + unit), then the median time of one
inference at 128x416, batch 1, eval mode, ``torch.no_grad()``: depth (E + G) on one image and pose on a
3-frame snippet. Targets for the "kitti" preset on 2 CPU cores: depth <= 27 ms, pose <= 10 ms.
"""
from __future__ import annotations

import torch

from ..models import ModelConfig, build_models, count_parameters
from . import BenchContext, time_call

H, W = 128, 416


def run(ctx: BenchContext) -> list[dict]:
    rows: list[dict] = []
    presets = ("mini",) if ctx.quick else ("mini", "kitti")
    size = (64, 208) if ctx.quick else (H, W)
    gen = torch.Generator().manual_seed(0)
    img = torch.rand(1, 3, *size, generator=gen).to(ctx.device)
    snippet = torch.rand(1, 3, 3, *size, generator=gen).to(ctx.device)
    for preset in presets:
        nets = build_models(ModelConfig.preset(preset))
        depth, disc, pose = (nets[k].to(ctx.device).eval() for k in ("depth", "disc", "pose"))
        for name, module in (("E", depth.encoder), ("G", depth.generator), ("D", disc), ("pose", pose)):
            rows.append({"name": f"{preset}: parameters {name}", "value": count_parameters(module),
                         "unit": "params"})
        with torch.no_grad():
            rows.append({"name": f"{preset}: depth E+G 1x3x{size[0]}x{size[1]} eval",
                         **time_call(lambda: depth(img), ctx)})
            rows.append({"name": f"{preset}: pose 3-frame 1x3x3x{size[0]}x{size[1]} eval",
                         **time_call(lambda: pose(snippet), ctx)})
    return rows
