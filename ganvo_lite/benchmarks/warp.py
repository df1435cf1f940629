"""Benchmark section ``warp``: median times of the two inverse warps of :mod:`ganvo_lite.geometry`,
:func:`~ganvo_lite.geometry.inverse_warp` (the literal four steps of eq. 2-3) and
:func:`~ganvo_lite.geometry.inverse_warp_fused` (the same result, fused; what training calls).

Rows per warp (batch 4, 3 x 128 x 416, float32, on ``ctx.device`` with the harness's thread count):

- forward under ``torch.no_grad()`` (fused target on 2 CPU cores: <= 2.5 ms);
- forward with autograd recording (the training path: depth and pose require gradients);
- forward + backward to the depth map and the 6-vector pose (``pose_vec_to_mat`` inside, as in training),
  driven by a fixed upstream gradient so that no loss computation is timed.
"""
from __future__ import annotations

import torch

from .. import geometry
from . import BenchContext, time_call

B, H, W = 4, 128, 416


def _inputs(device: torch.device, size: tuple[int, int]):
    gen = torch.Generator().manual_seed(0)
    h, w = size
    src = torch.rand(B, 3, h, w, generator=gen)
    depth = 1.0 + 79.0 * torch.rand(B, 1, h, w, generator=gen)          # 1 .. 80 m, like KITTI
    vec = 0.02 * torch.randn(B, 6, generator=gen)                       # a few cm and ~1 degree
    f = 0.58 * w                                                        # KITTI-like focal length
    K = torch.tensor([[f, 0.0, (w - 1) / 2], [0.0, 1.92 * 0.58 * h, (h - 1) / 2], [0.0, 0.0, 1.0]]).repeat(B, 1, 1)
    return [x.to(device) for x in (src, depth, vec, K)]


WARPS = {"inverse_warp": geometry.inverse_warp, "inverse_warp_fused": geometry.inverse_warp_fused}


def run(ctx: BenchContext) -> list[dict]:
    size = (32, 104) if ctx.quick else (H, W)
    src, depth, vec, K = _inputs(ctx.device, size)
    T = geometry.pose_vec_to_mat(vec)
    shape = f"{B}x3x{size[0]}x{size[1]}"
    depth_p = depth.clone().requires_grad_(True)
    vec_p = vec.clone().requires_grad_(True)
    upstream = torch.rand(src.shape, generator=torch.Generator().manual_seed(1)).to(ctx.device)
    rows = []
    for name, warp in WARPS.items():
        def forward(warp=warp):
            with torch.no_grad():
                return warp(src, depth, T, K)

        def forward_autograd(warp=warp):
            return warp(src, depth_p, geometry.pose_vec_to_mat(vec_p), K)

        def forward_backward(warp=warp):
            warped, _ = warp(src, depth_p, geometry.pose_vec_to_mat(vec_p), K)
            torch.autograd.backward(warped, upstream)
            depth_p.grad = vec_p.grad = None

        rows += [
            {"name": f"{name} forward {shape} no_grad", **time_call(forward, ctx)},
            {"name": f"{name} forward {shape} with autograd", **time_call(forward_autograd, ctx)},
            {"name": f"{name} forward+backward {shape} (depth, pose)", **time_call(forward_backward, ctx)},
        ]
    return rows
