"""One GANVO training step: a D update, then an E/G/pose update (separate Adam optimisers).

Data flow for a snippet ``<I_{t-1}, I_t, I_{t+1}>`` (target = centre frame)::

    I_t ──E──G──► depth (one map per scale) ─┐
    snippet ──pose net──► T_{t->s} ──────────┼─► inverse warp of each I_s ─► Î_s ──► L_g (eq. 1)
                                             │                               └──► D(Î_s) vs D(I_t) ─► L_d (eq. 4)
    D step:      minimise  BCE(D(I_t), 1) + BCE(D(Î_s.detach()), 0)       (only D's weights move)
    E/G/pose:    minimise  L_g + beta * BCE(D(Î_s), 1)                     (eq. 5, non-saturating L_d)

Both updates reuse one forward pass of the depth and pose networks.
"""
from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field

import torch
import torch.distributed as dist
import torch.nn.functional as F

from .. import losses
from ..config import Config, ConfigError, LossConfig
from ..errors import NonFiniteLossError
from ..geometry import inverse_warp_fused, pose_vec_to_mat

__all__ = ["Optimisers", "make_optimisers", "learning_rates", "forward_snippet", "train_step", "split_snippet",
           "reconstructed_targets", "discriminator_inputs", "check_gan_config"]


@dataclass
class Optimisers:
    """The two Adam optimisers of the adversarial game, plus fp16 GradScalers when used."""

    gen: torch.optim.Optimizer                 # E, G (depth net) and the pose regressor
    disc: torch.optim.Optimizer | None         # D (None when the GAN term is off)
    scalers: dict = field(default_factory=dict)  # {"gen": GradScaler, "disc": GradScaler} for amp="fp16"


def make_optimisers(models: dict, cfg: Config) -> Optimisers:
    t = cfg.train
    if not t.pose_lr_scale > 0:
        raise ConfigError(f"train.pose_lr_scale must be > 0, got {t.pose_lr_scale}")
    if t.pose_lr_scale == 1.0:  # one group, as every checkpoint before the option was written with
        gen_params = list(models["depth"].parameters()) + list(models["pose"].parameters())
    else:  # the pose net's own group; "lr_scale" keeps the ratio through the decay schedule (_set_lr)
        gen_params = [{"params": list(models["depth"].parameters())},
                      {"params": list(models["pose"].parameters()), "lr": t.lr * t.pose_lr_scale,
                       "lr_scale": t.pose_lr_scale}]
    gen = torch.optim.Adam(gen_params, lr=t.lr, betas=(t.adam_beta1, t.adam_beta2), weight_decay=t.weight_decay)
    disc = None
    if cfg.loss.gan:
        _check_disc_variant(models["disc"], cfg.loss)
        disc = torch.optim.Adam(models["disc"].parameters(), lr=t.lr_disc, betas=(t.adam_beta1, t.adam_beta2),
                                weight_decay=t.weight_decay)
    scalers = {}
    if t.amp == "fp16":
        device_type = next(models["depth"].parameters()).device.type
        scalers = {"gen": torch.amp.GradScaler(device_type), "disc": torch.amp.GradScaler(device_type)}
    return Optimisers(gen=gen, disc=disc, scalers=scalers)


def _check_disc_variant(disc, lc: LossConfig) -> None:
    """The GAN settings must make sense and D must have been built for them (``build_models(cfg)``, i.e.
    :func:`ganvo_lite.models.discriminator.build_discriminator`): a conditional D reads 6 channels, and
    D is spectrally normalised exactly when ``loss.disc_spectral_norm`` says so."""
    check_gan_config(lc)
    disc = getattr(disc, "module", disc)  # DDP-wrapped or plain
    want = 6 if lc.disc_condition == "source" else 3
    have = getattr(disc, "in_channels", 3)
    if have != want:
        raise ValueError(f"loss.disc_condition={lc.disc_condition!r} needs a D with {want} input channels, the "
                         f"models hold one with {have}: build the networks with models.build_models(cfg)")
    have_sn = bool(getattr(disc, "spectral_norm", False))
    if have_sn != bool(lc.disc_spectral_norm):
        raise ValueError(f"loss.disc_spectral_norm={lc.disc_spectral_norm!r} but the models hold a D "
                         f"{'with' if have_sn else 'without'} spectral normalisation: build the networks with "
                         "models.build_models(cfg)")


def lr_factor(train_cfg, step: int) -> float:
    """The share of the starting lr in use at ``step`` (0-based count of steps done), from ``train_cfg``'s
    ``lr_schedule`` (:class:`ganvo_lite.config.TrainConfig`).

    "step": ``lr_decay ** (step // every)`` with ``every = lr_decay_every``, or
    ``max(1, round(lr_decay_every_fraction * max_steps))`` when that fraction is set (constant when neither
    is); "cosine": ``r + (1 - r) * (1 + cos(pi * min(step, max_steps) / max_steps)) / 2`` with
    ``r = lr_final_ratio``. A function of the step alone, so a resumed run continues the same curve.

    >>> from ganvo_lite.config import TrainConfig
    >>> t = TrainConfig(max_steps=1000, lr_decay_every_fraction=0.4)
    >>> [lr_factor(t, s) for s in (0, 399, 400, 800, 999)]
    [1.0, 1.0, 0.5, 0.25, 0.25]
    """
    if train_cfg.lr_schedule == "cosine":
        total = max(1, train_cfg.max_steps)
        r = train_cfg.lr_final_ratio
        return r + (1.0 - r) * 0.5 * (1.0 + math.cos(math.pi * min(step, total) / total))
    if train_cfg.lr_decay_every_fraction > 0:
        every = max(1, round(train_cfg.lr_decay_every_fraction * train_cfg.max_steps))
    else:
        every = train_cfg.lr_decay_every
    return train_cfg.lr_decay ** (step // every) if every > 0 else 1.0


def learning_rates(cfg: Config, step: int) -> tuple[float, float]:
    """(E/G/pose lr, D lr) at ``step``: the configured values times :func:`lr_factor`."""
    factor = lr_factor(cfg.train, step)
    return cfg.train.lr * factor, cfg.train.lr_disc * factor


def _set_lr(opt: torch.optim.Optimizer | None, lr: float) -> None:
    if opt is not None:
        for group in opt.param_groups:
            group["lr"] = lr * group.get("lr_scale", 1.0)


def set_train_mode(models: dict, train_cfg) -> None:
    """Put every network in training mode, except the batch-norm layers of the networks named in
    ``train_cfg.frozen_bn`` (:class:`ganvo_lite.config.TrainConfig`): those stay in eval mode, so they
    normalise with their running statistics and do not update them (their weights still train)."""
    for name, net in models.items():
        net.train()
        if name in train_cfg.frozen_bn:
            for module in net.modules():
                if isinstance(module, torch.nn.modules.batchnorm._BatchNorm):
                    module.eval()


def split_snippet(imgs: torch.Tensor):
    """``(B,N,3,H,W)`` -> target ``(B,3,H,W)`` (centre frame) and the sources in temporal order."""
    if imgs.ndim != 5 or imgs.shape[2] != 3:
        raise ValueError(f"imgs must be (B,N,3,H,W), got shape {tuple(imgs.shape)}")
    c = imgs.shape[1] // 2
    return imgs[:, c], [imgs[:, i] for i in range(imgs.shape[1]) if i != c]


def autocast_context(device: torch.device, amp: str):
    """``torch.autocast`` for bf16/fp16, a no-op for ``amp="none"``."""
    if amp == "none":
        return contextlib.nullcontext()
    dtype = {"bf16": torch.bfloat16, "fp16": torch.float16}[amp]
    return torch.autocast(device_type=device.type, dtype=dtype)


def forward_snippet(models: dict, batch: dict, cfg: Config, amp: str = "none") -> dict:
    """Depth, pose, warps and L_g for one batch (no optimiser involved).

    batch: ``imgs (B,N,3,H,W)``, ``K (B,3,3)``. Returns a dict with ``target (B,3,H,W)``, ``depths``
    (list of ``(B,1,h,w)``), ``pose (B,N-1,6)``, ``warped``/``valid`` (full-res, scale 0, one per source),
    ``sources`` (the unwarped sources, ``(B,3,H,W)`` each), ``l_g`` (scalar, averaged over scales when
    ``cfg.loss.multiscale``), ``l_smooth`` and ``l_step`` (:func:`losses.step_length_consistency`; 0 when its
    weight is 0).
    """
    imgs, K = batch["imgs"], batch["K"]
    target, sources = split_snippet(imgs)
    device = imgs.device
    with autocast_context(device, amp):
        depths = models["depth"](target)
        pose = models["pose"](imgs)  # (B,N-1,6) T_tgt_to_src
    if isinstance(depths, torch.Tensor):
        depths = [depths]
    # geometry and losses in float32: grid sampling and projections are precision-sensitive
    depths = [d.float() for d in depths]
    pose = pose.float()
    if not cfg.loss.multiscale:
        depths = depths[:1]
    T = [pose_vec_to_mat(pose[:, i]) for i in range(pose.shape[1])]  # each (B,4,4)
    H, W = target.shape[-2:]
    lc = cfg.loss
    l_g = target.new_zeros(())
    warped0 = valid0 = None
    for s, depth in enumerate(depths):
        if depth.shape[-2:] != (H, W):  # monodepth2: upsample depth, reproject at full resolution
            depth = F.interpolate(depth, size=(H, W), mode="bilinear", align_corners=False)
        pairs = [inverse_warp_fused(src, depth, T[i], K) for i, src in enumerate(sources)]  # the fast, tested-equal warp
        warped, valid = [p[0] for p in pairs], [p[1] for p in pairs]
        l_g = l_g + losses.view_reconstruction_loss(
            target, warped, valid, sources=sources, ssim_weight=lc.ssim_weight,
            min_reprojection=lc.min_reprojection, automask=lc.automask)
        if s == 0:
            warped0, valid0 = warped, valid
    l_g = l_g / len(depths)
    l_smooth = target.new_zeros(())
    if lc.smoothness_weight > 0:
        for s, depth in enumerate(depths):  # weight 1/2^s: coarse scales cover more pixels per value
            l_smooth = l_smooth + losses.smoothness_loss(depth, target) / 2 ** s
    l_step = (losses.step_length_consistency(T, imgs.shape[1] // 2) if lc.step_consistency_weight > 0
              else target.new_zeros(()))
    return {"target": target, "sources": sources, "depths": depths, "pose": pose, "warped": warped0,
            "valid": valid0, "l_g": l_g, "l_smooth": l_smooth, "l_step": l_step}


def reconstructed_targets(out: dict) -> torch.Tensor:
    """D's "fake" images ``(B*(N-1),3,H,W)``: each warped source, with the target filled in where the
    projection left the source image (otherwise D would win by spotting the black out-of-view borders
    instead of judging the geometry)."""
    return torch.cat(_filled_fakes(out), 0)


def _filled_fakes(out: dict) -> list[torch.Tensor]:
    """Each warped source ``(B,3,H,W)`` with the target pasted into its out-of-view pixels."""
    target = out["target"]
    return [w * v + target * (1 - v) for w, v in zip(out["warped"], out["valid"])]


def check_gan_config(lc: LossConfig) -> None:
    """Raise ``ValueError`` naming the field when a GAN setting of ``cfg.loss`` has no meaning."""
    choices = {"beta_rule": ("running", "frozen"), "disc_input": ("filled", "masked"),
               "disc_condition": ("none", "source")}
    for name, allowed in choices.items():
        if getattr(lc, name) not in allowed:
            raise ValueError(f"loss.{name} must be one of {allowed}, got {getattr(lc, name)!r}")
    for name in ("disc_downsample", "disc_every"):
        if int(getattr(lc, name)) < 1:
            raise ValueError(f"loss.{name} must be >= 1, got {getattr(lc, name)!r}")
    if lc.beta_rule == "frozen" and lc.beta == "auto" and lc.beta_measure_steps < 1:
        raise ValueError(f"loss.beta_measure_steps must be >= 1 for beta_rule='frozen', got {lc.beta_measure_steps}")
    if lc.r1_weight < 0:
        raise ValueError(f"loss.r1_weight must be >= 0, got {lc.r1_weight}")


def discriminator_inputs(out: dict, lc: LossConfig):
    """D's inputs for the variant in ``lc``: ``(real (M,C,h,w), fake (B*(N-1),C,h,w), mask)``.

    * ``disc_input="filled"`` (the paper's set-up here): fake = warped source with the target pasted into
      its out-of-view pixels, real = the target (``M = B``; the same image for every source); mask None.
    * ``"masked"``: out-of-view pixels are zeroed in the fake *and* in its real partner (``M = B*(N-1)``)
      and ``mask (M,1,h,w)`` is the valid mask, which weighs D's patch judgements
      (:func:`ganvo_lite.losses.patch_weights`): what lies out of view neither reaches D nor counts.
    * ``disc_condition="source"``: every image is stacked with the source it came from (``C = 6``),
      pairs (source, target) vs (source, reconstruction).
    * ``disc_downsample=f > 1``: everything is average-pooled by ``f`` (``h, w = H // f, W // f``).
    """
    target, warped, valid, sources = out["target"], out["warped"], out["valid"], out["sources"]
    mask = None
    if lc.disc_input == "masked":
        fakes = [w * v for w, v in zip(warped, valid)]
        reals = [target * v for v in valid]
        mask = torch.cat(valid, 0).float()
    else:
        fakes = _filled_fakes(out)
        reals = [target] * len(fakes)
    if lc.disc_condition == "source":
        fakes = [torch.cat([s, f], 1) for s, f in zip(sources, fakes)]
        reals = [torch.cat([s, r], 1) for s, r in zip(sources, reals)]
    elif lc.disc_input != "masked":
        reals = reals[:1]  # one copy of the target is enough: the copies are identical
    real, fake = torch.cat(reals, 0), torch.cat(fakes, 0)
    if lc.disc_downsample > 1:
        f = lc.disc_downsample
        real, fake = F.avg_pool2d(real, f), F.avg_pool2d(fake, f)
        mask = None if mask is None else F.avg_pool2d(mask, f)
    return real, fake, mask


def _check_finite(step: int, values: dict, where: str, distributed: bool) -> None:
    bad = {k: float(v.detach()) for k, v in values.items() if not torch.isfinite(v.detach()).all()}
    flag = torch.tensor([1.0 if bad else 0.0])
    if distributed:  # every rank must stop together, or the others hang in the next all-reduce
        if dist.get_backend() == "nccl":
            flag = flag.cuda()
        dist.all_reduce(flag)
    if flag.item() > 0:
        detail = ", ".join(f"{k}={v}" for k, v in bad.items()) or "on another rank"
        raise NonFiniteLossError(f"non-finite loss at step {step} ({where}): {detail}; "
                                 "stopped before the update, the last checkpoint is unchanged")


def _backward_step(loss, params, opt, scaler, clip):
    if scaler is not None:
        scaler.scale(loss).backward()
        if clip > 0:
            scaler.unscale_(opt)
            torch.nn.utils.clip_grad_norm_(params, clip)
        scaler.step(opt)
        scaler.update()
    else:
        loss.backward()
        if clip > 0:
            torch.nn.utils.clip_grad_norm_(params, clip)
        opt.step()


def _beta(lc: LossConfig, beta_est: losses.BetaEstimator, step: int, l_g: float, l_adv: float) -> float:
    """This step's weight of L_d: a fixed number, the running ratio, or the paper's frozen ratio (0 while
    its expectations are being measured, the first ``beta_measure_steps`` GAN steps)."""
    if lc.beta != "auto":
        return float(lc.beta)
    if lc.beta_rule == "running":
        return lc.beta_scale * beta_est.update(l_g, l_adv)
    if step < lc.gan_start_step + lc.beta_measure_steps:
        beta_est.measure(l_g, l_adv)
        return 0.0
    return lc.beta_scale * beta_est.freeze()


def train_step(models: dict, opts: Optimisers, batch: dict, cfg: Config, beta_est: losses.BetaEstimator,
               step: int, distributed: bool = False) -> dict[str, float]:
    """One optimisation step; returns the logged values as floats.

    ``models`` may hold DDP-wrapped networks. Raises :class:`NonFiniteLossError` *before* any weight
    changes when a loss is NaN/inf. ``step`` is the index of this step (0-based), used for
    ``gan_start_step`` and in messages.
    """
    lc, tc = cfg.loss, cfg.train
    device = batch["imgs"].device
    use_gan = lc.gan and step >= lc.gan_start_step
    lr_gen, lr_disc = learning_rates(cfg, step)
    _set_lr(opts.gen, lr_gen)
    _set_lr(opts.disc, lr_disc)
    set_train_mode(models, tc)
    out = forward_snippet(models, batch, cfg, tc.amp)
    log = {"l_g": out["l_g"]}
    # --- D update (eq. 4, D maximises V): real target vs detached reconstruction ---
    if use_gan:
        real, fake, mask = discriminator_inputs(out, lc)
        update_disc = (step - lc.gan_start_step) % lc.disc_every == 0
        real_in = real.detach().requires_grad_(update_disc and lc.r1_weight > 0)
        with autocast_context(device, tc.amp), torch.set_grad_enabled(update_disc):
            d_real = models["disc"](real_in)
            d_fake = models["disc"](fake.detach())
        log.update(losses.discriminator_diagnostics(d_real, d_fake))
        weight = None if mask is None else losses.patch_weights(mask, d_fake.shape[-2:])  # (M,1,h,w)
        if update_disc:
            l_disc = losses.discriminator_loss(d_real.float(), d_fake.float(), weight, weight)
            if lc.r1_weight > 0:
                l_disc = l_disc + losses.r1_penalty(d_real.float(), real_in, lc.r1_weight)
            _check_finite(step, {"l_disc": l_disc, "l_g": out["l_g"]}, "discriminator step", distributed)
            opts.disc.zero_grad(set_to_none=True)
            _backward_step(l_disc, models["disc"].parameters(), opts.disc, opts.scalers.get("disc"), tc.grad_clip)
            log["l_disc"] = l_disc
    # --- E/G/pose update (eq. 5): L_g + beta * non-saturating adversarial term ---
    total = out["l_g"] + lc.smoothness_weight * out["l_smooth"] + lc.step_consistency_weight * out["l_step"]
    if use_gan:
        disc = getattr(models["disc"], "module", models["disc"])  # plain module: no DDP sync for D here
        for p in disc.parameters():  # D is a fixed critic in this half of the step
            p.requires_grad_(False)
        try:
            with autocast_context(device, tc.amp):
                if lc.feature_matching:
                    _, fake_feats = disc(fake, return_features=True)
                    with torch.no_grad():  # paired: the target once per source, in the order of fake
                        _, real_feats = disc(real.repeat(fake.shape[0] // real.shape[0], 1, 1, 1),
                                             return_features=True)
                    l_adv = losses.feature_matching_loss([f.float() for f in real_feats],
                                                         [f.float() for f in fake_feats])
                else:
                    l_adv = losses.generator_adversarial_loss(disc(fake).float(), weight)
        finally:
            for p in disc.parameters():
                p.requires_grad_(True)
        beta = _beta(lc, beta_est, step, out["l_g"].item(), l_adv.item())
        if beta > 0:
            total = losses.final_loss(total, l_adv, beta)  # eq. 5
        log["l_adv"] = l_adv
        log["beta"] = torch.tensor(beta)
    log["loss"] = total
    _check_finite(step, {"loss": total}, "generator step", distributed)
    opts.gen.zero_grad(set_to_none=True)
    gen_params = [p for g in opts.gen.param_groups for p in g["params"]]
    _backward_step(total, gen_params, opts.gen, opts.scalers.get("gen"), tc.grad_clip)
    with torch.no_grad():
        log["depth_spread"] = losses.log_depth_spread(out["depths"][0])
        log["trans"] = out["pose"][..., :3].norm(dim=-1).mean()
    return {k: float(v.detach()) for k, v in log.items()}
