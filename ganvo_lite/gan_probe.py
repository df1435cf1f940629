"""What does a trained D say about candidate reconstructions?

The adversarial term can only help if D prefers good reconstructions of the target to bad ones. This module
shows D a set of candidates for the same target frames and reports D's mean judgement ``sigmoid(logit)``
(1 = "real target", 0 = "reconstruction") for each:

* ``real_target``        the target itself (what D is trained to call real);
* ``ground_truth_warp``  each source warped with the ground-truth depth and relative pose (the best the
                         generator could do: the reconstruction L_g is meant to reach);
* ``trained_warp``       the warp with the trained networks' depth and pose;
* ``untrained_warp``     the warp with freshly initialised networks (a bad reconstruction);
* ``unwarped_source``    the source frame as it is (zero motion: a real image, but the wrong one);
* ``blurred_target``     the target blurred by a 3x3 box filter (right content, resampled look).

A D that helps ranks ``ground_truth_warp`` and ``trained_warp`` above ``untrained_warp`` and
``unwarped_source``. Every candidate is turned into D's input exactly as in training
(:func:`ganvo_lite.training.step.discriminator_inputs`: filled or masked, conditioned or not).

:func:`train_probe_discriminator` trains a fresh D on real targets against a fixed model's reconstructions
(the probe's set-up of docs/results.md, "The adversarial term"), for a checkpoint whose own D never played the game.
"""
from __future__ import annotations

from pathlib import Path
from typing import Iterable

import torch
import torch.nn.functional as F

from . import losses, set_seed
from .config import Config
from .data.dataset import SnippetDataset
from .geometry import inverse_warp, invert_pose
from .models import build_models
from .models.discriminator import build_discriminator
from .training.step import discriminator_inputs, forward_snippet, split_snippet

__all__ = ["CANDIDATES", "probe_batches", "candidate_reconstructions", "judge", "train_probe_discriminator",
           "probe_discriminator"]

CANDIDATES = ("real_target", "ground_truth_warp", "trained_warp", "untrained_warp", "unwarped_source",
              "blurred_target")


def probe_batches(cfg: Config, root: str | Path, split: str = "splits/eigen_test_files.txt",
                  batch_size: int = 8, max_items: int = 64) -> list[dict]:
    """Held-out snippets with ground truth, at the config's size: a list of batches ``imgs (B,N,3,H,W)``,
    ``K (B,3,3)``, ``depth (B,1,H,W)`` (target's GT depth in metres, nearest-resized; pixels without a
    measurement, the sky, set to ``cfg.model.max_depth``) and ``poses (B,N,4,4)`` (camera-to-world)."""
    root = Path(root)
    ds = SnippetDataset.from_kitti_raw(root / "raw", root / split, snippet_length=cfg.data.snippet_length,
                                       size=(cfg.data.height, cfg.data.width), augment=False,
                                       load_depth=True, load_poses=True)
    idx = torch.linspace(0, len(ds) - 1, min(max_items, len(ds))).round().long().unique().tolist()
    batches = []
    for i in range(0, len(idx), batch_size):
        items = [ds[j] for j in idx[i:i + batch_size]]
        imgs = torch.stack([it["imgs"] for it in items])
        depth = torch.stack([it["depth"] for it in items]).float()          # (B,1,H0,W0), 0 = no measurement
        depth = F.interpolate(depth, size=imgs.shape[-2:], mode="nearest")
        depth = torch.where(depth > 0, depth, torch.full_like(depth, cfg.model.max_depth))
        batches.append({"imgs": imgs, "K": torch.stack([it["K"] for it in items]), "depth": depth,
                        "poses": torch.stack([it["poses"] for it in items]).float()})
    return batches


def _blur3(x: torch.Tensor) -> torch.Tensor:
    """3x3 box blur with reflection padding, same size."""
    return F.avg_pool2d(F.pad(x, (1, 1, 1, 1), mode="reflect"), 3, 1)


@torch.no_grad()
def candidate_reconstructions(batch: dict, trained: dict, untrained: dict, cfg: Config) -> dict[str, dict]:
    """Each candidate of :data:`CANDIDATES` (but ``real_target``) as a training-style ``out`` dict
    (``target``, ``sources``, ``warped``, ``valid``) for :func:`discriminator_inputs`.

    ``batch`` as from :func:`probe_batches` (``depth`` and ``poses`` are needed for the ground-truth warp);
    ``trained`` / ``untrained``: model dicts (``depth``, ``pose``), used in eval mode.
    """
    target, sources = split_snippet(batch["imgs"])
    c = batch["imgs"].shape[1] // 2
    src_ids = [i for i in range(batch["imgs"].shape[1]) if i != c]
    ones = [torch.ones_like(target[:, :1]) for _ in sources]
    base = {"target": target, "sources": sources}
    cands = {}
    # ground truth: T_tgt_to_src = inv(T_w_src) @ T_w_tgt
    poses, K = batch["poses"], batch["K"]
    gt = [inverse_warp(src, batch["depth"], invert_pose(poses[:, i]) @ poses[:, c], K)
          for src, i in zip(sources, src_ids)]
    cands["ground_truth_warp"] = dict(base, warped=[g[0] for g in gt], valid=[g[1] for g in gt])
    for name, models in (("trained_warp", trained), ("untrained_warp", untrained)):
        for m in models.values():
            m.eval()
        out = forward_snippet(models, batch, cfg)
        cands[name] = dict(base, warped=out["warped"], valid=out["valid"])
    cands["unwarped_source"] = dict(base, warped=list(sources), valid=ones)
    cands["blurred_target"] = dict(base, warped=[_blur3(target)] * len(sources), valid=ones)
    return cands


@torch.no_grad()
def judge(disc, out: dict, cfg: Config, real: bool = False) -> float:
    """D's mean ``sigmoid(logit)`` over the patches of one candidate (its fake input, or with ``real=True``
    the real input built from the same ``out``); masked variants weigh patches by their valid share."""
    r, f, mask = discriminator_inputs(out, cfg.loss)
    x = r if real else f
    p = torch.sigmoid(disc(x).float())
    if mask is None:
        return float(p.mean())
    w = losses.patch_weights(mask, p.shape[-2:])
    return float((p * w).sum() / w.sum().clamp(min=1e-6))


def train_probe_discriminator(models: dict, batches: Iterable[dict], cfg: Config, steps: int,
                              seed: int = 0):
    """A fresh D (the variant of ``cfg.loss``) trained ``steps`` D updates on real targets vs the fixed
    ``models``' reconstructions (eval mode, no gradient into them), cycling through ``batches``
    (``imgs``, ``K``). Returns D in eval mode."""
    set_seed(seed)
    disc = build_discriminator(cfg.model, cfg.loss)
    opt = torch.optim.Adam(disc.parameters(), lr=cfg.train.lr_disc, betas=(cfg.train.adam_beta1, cfg.train.adam_beta2))
    for m in models.values():
        m.eval()
    disc.train()
    done = 0
    while done < steps:
        n_before = done
        for batch in batches:
            with torch.no_grad():
                out = forward_snippet(models, batch, cfg)
            real, fake, mask = discriminator_inputs(out, cfg.loss)
            d_real, d_fake = disc(real), disc(fake)
            w = None if mask is None else losses.patch_weights(mask, d_fake.shape[-2:])
            loss = losses.discriminator_loss(d_real, d_fake, w, w)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            done += 1
            if done >= steps:
                break
        if done == n_before:
            raise ValueError("train_probe_discriminator: batches is empty")
    return disc.eval()


def probe_discriminator(disc, trained: dict, batches: list[dict], cfg: Config, seed: int = 0) -> dict[str, float]:
    """Mean D judgement per candidate of :data:`CANDIDATES` over ``batches`` (from :func:`probe_batches`).

    ``trained``: the model dict whose warp is ``trained_warp``; the ``untrained_warp`` uses fresh networks
    built from ``cfg.model`` with ``seed``. Returns ``{candidate: mean sigmoid(D)}``, batches weighted equally.
    """
    set_seed(seed)
    untrained = build_models(cfg.model)
    disc.eval()
    sums = {k: 0.0 for k in CANDIDATES}
    for batch in batches:
        cands = candidate_reconstructions(batch, trained, untrained, cfg)
        sums["real_target"] += judge(disc, cands["trained_warp"], cfg, real=True)
        for name, out in cands.items():
            sums[name] += judge(disc, out, cfg)
    return {k: v / len(batches) for k, v in sums.items()}
