"""Photometric pose refinement at test time: the pose net's output, improved on the loss it was trained with.

Not part of GANVO (the paper evaluates the pose network's output as it is). It is here because it measures
how far the network is from what its own training signal says: for each window the depth net's
depth of the target is held fixed and the window's relative poses are moved, by a few Adam steps from the
network's prediction, to lower the L1 view-reconstruction error of eq. 1 (finest scale, valid pixels only).

Measured on the committed miniature model (held-out 09 / 10; 40 steps at the network's size, then 40 at
2x): at the network's own poses the error is 0.099 / 0.097 against 0.066 / 0.066 at the refined poses, the
refined yaw correlates 0.99 / 0.99 with the truth (the net: 0.93 / 0.91) and t_err falls from 27 % to 4 %
(seeds and details: README, ``research/pose_refinement.py``, ``data/results/pose_refinement.json``). What the
loss pins down only weakly is the sideways direction of a step (a small yaw and a sideways shift move the
image alike), so the 5-frame ATE improves less (to 0.5-0.65x the straight prior). The refined pose is a
diagnosis of the pose net's amortisation gap and a post-processing step, not a replacement for learning.

Units: translations are in the depth net's units (monocular scale), so the step is taken on the
translation divided by the median initial step length of the batch, ``u = t / s`` (one lr fits any depth
scale), and on the rotation in radians.
"""
from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from .geometry import inverse_warp_fused, pose_vec_to_mat, scale_intrinsics
from .inference import device_of, resize_frames
from .losses import photometric_error

__all__ = ["window_photometric_error", "refine_window_poses", "downsample_views", "refine_pose_vectors"]


def window_photometric_error(target: torch.Tensor, sources: list[torch.Tensor], depth: torch.Tensor,
                             vecs: torch.Tensor, K: torch.Tensor) -> torch.Tensor:
    """Mean L1 error over the valid pixels of each source warped into the target, summed over sources.

    Args:
        target: ``(B, 3, H, W)`` target frames.
        sources: ``N-1`` tensors ``(B, 3, H, W)``, the sources in temporal order (as the pose net's outputs).
        depth: ``(B, 1, H, W)`` target depth.
        vecs: ``(B, N-1, 6)`` ``T_tgt_to_src`` pose vectors ``[tx, ty, tz, rx, ry, rz]`` (Euler, radians).
        K: ``(B, 3, 3)`` or ``(3, 3)`` intrinsics at ``(H, W)``.
    Returns:
        ``(B,)`` error per window.
    """
    total = target.new_zeros(target.shape[0])
    for j, src in enumerate(sources):
        warped, valid = inverse_warp_fused(src, depth, pose_vec_to_mat(vecs[:, j]), K)
        err = photometric_error(target, warped) * valid  # (B, 1, H, W), the paper's pure L1
        total = total + err.sum((1, 2, 3)) / valid.sum((1, 2, 3)).clamp(min=1.0)
    return total


def refine_window_poses(target: torch.Tensor, sources: list[torch.Tensor], depth: torch.Tensor,
                        vecs: torch.Tensor, K: torch.Tensor, steps: int = 40, lr_trans: float = 0.02,
                        lr_rot: float = 3e-3) -> torch.Tensor:
    """Adam on :func:`window_photometric_error` from ``vecs``; same shapes as there, returns ``(B, N-1, 6)``.

    ``lr_trans`` is per unit of the median initial step length (0.02 = 2 % of a step per iteration at
    most), ``lr_rot`` in radians (3e-3 = 0.17 deg). Every window is independent (the error is a sum over
    windows), so a batch of windows refines as a batch.
    """
    vecs = vecs.detach().float()
    scale = vecs[..., :3].norm(dim=-1).median().clamp(min=1e-8)
    u = (vecs[..., :3] / scale).clone().requires_grad_(True)
    r = vecs[..., 3:].clone().requires_grad_(True)
    opt = torch.optim.Adam([{"params": [u], "lr": lr_trans}, {"params": [r], "lr": lr_rot}])
    target, depth = target.detach(), depth.detach()
    sources = [s.detach() for s in sources]
    for _ in range(int(steps)):
        opt.zero_grad(set_to_none=True)
        window_photometric_error(target, sources, depth, torch.cat([u * scale, r], -1), K).sum().backward()
        opt.step()
    return torch.cat([u * scale, r], -1).detach()


def downsample_views(images: list[torch.Tensor], depth: torch.Tensor, K: torch.Tensor, factor: int):
    """Images ``(B, 3, H, W)``, depth ``(B, 1, H, W)`` and intrinsics ``(3, 3)`` at ``1/factor`` of the size
    (area averages; ``factor = 1`` returns them unchanged).

    The intrinsics follow pixel centres exactly: ``f' = f s``, ``c' = (c + 0.5) s - 0.5`` with ``s`` the
    size ratio of each axis (``geometry.scale_intrinsics`` plus the centre term it leaves out: ``c' = c s`` is
    the literature's convention, a sub-pixel difference kept exact here, where the poses are fitted to pixels).
    """
    if factor == 1:
        return images, depth, K
    H, W = depth.shape[-2:]
    h, w = max(1, H // factor), max(1, W // factor)
    sx, sy = w / W, h / H
    K2 = scale_intrinsics(K, sx, sy)
    K2[0, 2] += 0.5 * sx - 0.5
    K2[1, 2] += 0.5 * sy - 0.5
    small = [F.interpolate(im, size=(h, w), mode="area") for im in images]
    return small, F.interpolate(depth, size=(h, w), mode="area"), K2


def refine_pose_vectors(depth_net, frames, vecs, K, steps: int = 40, depth_size: tuple[int, int] | None = None,
                        levels: int = 2, batch_size: int = 32, lr_trans: float = 0.02,
                        lr_rot: float = 3e-3) -> np.ndarray:
    """Refine the pose net's output over every window of a sequence (:func:`refine_window_poses`).

    Args:
        depth_net: the depth network (eval mode set here); its finest-scale depth of each target is used.
        frames: ``(M, 3, h, w)`` tensor or a sequence-like of ``(3, h, w)`` tensors (as
            :func:`ganvo_lite.inference.predict_pose_vectors`), at the size the refinement works at:
            the network's input size, or larger (finer pixels pin the poses down better).
        vecs: ``(M-L+1, L-1, 6)`` from :func:`ganvo_lite.inference.predict_pose_vectors` (window k = frames
            k..k+L-1, target k+L//2).
        K: ``(3, 3)`` intrinsics at the size of ``frames``.
        steps: Adam iterations per window and level (0 returns ``vecs`` unchanged).
        levels: coarse to fine: ``steps`` iterations at ``1/2^(levels-1)`` of the frames' size, then at each
            finer level up to the full size. A coarse start widens the basin: where the net's yaw is 2-3 deg
            off (a few windows in the turns of 09 / 10) a single level at 128x416 ended in a wrong minimum,
            with a higher error than the true pose's; so did a rotation lr of 1e-3 (at most 1.7 deg in 30
            steps: the sideways step made up the rest). Defaults chosen on those windows (2 levels, 40 steps
            each, lr_rot 3e-3).
        depth_size: the depth network's input size ``(h, w)`` when ``frames`` are larger: each target is
            resized to it (``cv2.INTER_AREA``), and the depth upsampled (bilinear) back to the frames' size
            (``None``: the frames are at the network's size).
    Returns:
        ``(M-L+1, L-1, 6)`` float64 refined ``T_tgt_to_src`` vectors.
    """
    vecs = np.asarray(vecs, dtype=np.float64)
    if vecs.ndim != 3 or vecs.shape[2] != 6 or vecs.shape[1] < 2 or vecs.shape[1] % 2:
        raise ValueError(f"vecs must be (windows, L-1, 6) with L odd >= 3, got shape {vecs.shape}")
    S, L = vecs.shape[0], vecs.shape[1] + 1
    if len(frames) != S + L - 1:
        raise ValueError(f"{len(frames)} frames do not match {S} windows of {L} frames (need {S + L - 1})")
    if steps <= 0:
        return vecs.copy()
    depth_net.eval()
    device = device_of(depth_net)
    K = torch.as_tensor(K, dtype=torch.float32, device=device)
    c, out = L // 2, []
    for k0 in range(0, S, batch_size):
        ks = range(k0, min(k0 + batch_size, S))
        block = resize_frames([frames[i] for i in range(k0, ks[-1] + L)], None).to(device)  # each frame read once
        win = torch.stack([block[k - k0:k - k0 + L] for k in ks])  # (b, L, 3, h, w)
        with torch.no_grad():
            if depth_size is None or tuple(depth_size) == tuple(win.shape[-2:]):
                depth = depth_net(win[:, c])[0]  # (b, 1, h, w), finest scale
            else:
                small = resize_frames(list(win[:, c].cpu()), depth_size).to(device)
                depth = F.interpolate(depth_net(small)[0], size=win.shape[-2:], mode="bilinear", align_corners=False)
        sources = [win[:, j] for j in range(L) if j != c]
        v = torch.as_tensor(vecs[k0:k0 + len(ks)], dtype=torch.float32, device=device)
        for level in reversed(range(int(levels))):
            views, d, K_l = downsample_views([win[:, c]] + sources, depth, K, 2 ** level)
            v = refine_window_poses(views[0], views[1:], d, v, K_l, steps, lr_trans, lr_rot)
        out.append(v.double().cpu())
    return torch.cat(out).numpy()
