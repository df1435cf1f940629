"""GANVO's objective: view reconstruction L_g (eq. 1), adversarial L_d (eq. 4), and L_final (eq. 5).

Paper notation (section IV):

* eq. 1   ``L_g = sum_s sum_p | I_t(p) - Î_s(p) |`` — the target frame against every source frame warped
  into the target view (:func:`ganvo_lite.geometry.inverse_warp`, eq. 2-3).
* eq. 4   ``L_d = min_G max_D  E_I[log D(I)] + E_z[log(1 - D(G(z)))]`` — here ``D`` is shown the real
  target ``I_t`` against the reconstructed target ``Î_s`` (the "fake" produced through the generator's
  depth and the pose net's motion).
* eq. 5   ``L_final = L_g + beta * L_d`` with beta "the ratio between the expected values of L_g and L_d
  at the end of the training" (:class:`BetaEstimator`: the paper's frozen ratio, or a running one).

Normalisation of eq. 1 used here (the paper's plain sums depend on image size and are not comparable
across resolutions): for each source ``s`` the absolute error is averaged over colour channels and over
the *valid* pixels (those whose projection lands inside the source image), then the per-source means are
**summed** over sources, as in SfMLearner. So ``L_g`` of a 3-frame snippet is about twice the mean
per-pixel error, and a mask of zeros contributes nothing (``0 / max(count, 1)``).

Optional extras, all off by default (:class:`ganvo_lite.config.LossConfig`): an SSIM term mixed into the
photometric error, edge-aware smoothness of the mean-normalised disparity, the per-pixel minimum over
sources, auto-masking of pixels that look better unwarped (static camera / objects moving with it), and a
step-length consistency term on the pose (:func:`step_length_consistency`; not in the paper, a pose ablation).
"""
from __future__ import annotations

import math
from typing import Sequence

import torch
import torch.nn.functional as F

from .models.checks import check_bchw

__all__ = [
    "ssim_dissimilarity",
    "photometric_error",
    "view_reconstruction_loss",
    "smoothness_loss",
    "step_length_consistency",
    "discriminator_loss",
    "generator_adversarial_loss",
    "patch_weights",
    "BetaEstimator",
    "r1_penalty",
    "feature_matching_loss",
    "discriminator_diagnostics",
    "final_loss",
    "log_depth_spread",
]


def ssim_dissimilarity(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Per-pixel ``(1 - SSIM(x, y)) / 2`` over 3x3 windows, averaged over channels.

    x, y: ``(B,C,H,W)`` in [0,1]  ->  ``(B,1,H,W)`` in [0,1]. Window statistics use a 3x3 box filter on a
    reflection-padded image (so the output keeps the input size); constants C1 = 0.01², C2 = 0.03² are the
    usual ones for a dynamic range of 1.
    """
    check_bchw(x, "x")
    if y.shape != x.shape:
        raise ValueError(f"y must have the shape of x {tuple(x.shape)}, got {tuple(y.shape)}")
    c1, c2 = 0.01 ** 2, 0.03 ** 2
    x = F.pad(x, (1, 1, 1, 1), mode="reflect")
    y = F.pad(y, (1, 1, 1, 1), mode="reflect")
    mu_x, mu_y = F.avg_pool2d(x, 3, 1), F.avg_pool2d(y, 3, 1)
    var_x = F.avg_pool2d(x * x, 3, 1) - mu_x ** 2
    var_y = F.avg_pool2d(y * y, 3, 1) - mu_y ** 2
    cov = F.avg_pool2d(x * y, 3, 1) - mu_x * mu_y
    ssim = ((2 * mu_x * mu_y + c1) * (2 * cov + c2)) / ((mu_x ** 2 + mu_y ** 2 + c1) * (var_x + var_y + c2))
    return ((1 - ssim) / 2).clamp(0, 1).mean(1, keepdim=True)


def photometric_error(target: torch.Tensor, warped: torch.Tensor, ssim_weight: float = 0.0) -> torch.Tensor:
    """Per-pixel photometric error ``(B,1,H,W)``: channel-mean L1, optionally mixed with SSIM.

    ``err = (1 - a) * |I_t - Î_s| + a * (1 - SSIM) / 2`` with ``a = ssim_weight`` (0 = the paper's pure L1;
    monodepth2 uses 0.85).
    """
    check_bchw(target, "target")
    if warped.shape != target.shape:
        raise ValueError(f"warped must have the shape of target {tuple(target.shape)}, got {tuple(warped.shape)}")
    l1 = (target - warped).abs().mean(1, keepdim=True)  # (B,1,H,W)
    if ssim_weight == 0:
        return l1
    return (1 - ssim_weight) * l1 + ssim_weight * ssim_dissimilarity(target, warped)


def view_reconstruction_loss(
    target: torch.Tensor,
    warped: Sequence[torch.Tensor],
    valid: Sequence[torch.Tensor],
    sources: Sequence[torch.Tensor] | None = None,
    ssim_weight: float = 0.0,
    min_reprojection: bool = False,
    automask: bool = False,
) -> torch.Tensor:
    """L_g of eq. 1 for one scale: a scalar.

    Args:
        target: ``(B,3,H,W)`` the target frame ``I_t``.
        warped: one ``(B,3,H,W)`` per source, ``Î_s`` (source resampled into the target view).
        valid: one ``(B,1,H,W)`` 0/1 mask per source (projection inside the source image).
        sources: the unwarped source frames ``(B,3,H,W)``; needed only for ``automask``.
        ssim_weight: share of the SSIM term in the photometric error (0 = pure L1, the paper).
        min_reprojection: take the per-pixel minimum error over sources (monodepth2) instead of the sum
            over sources; the result is then a mean over pixels valid in at least one source.
        automask: ignore pixels whose error against the *unwarped* source is already lower than against
            the warped one (a camera standing still, objects moving with the camera).

    Default path (both switches off): ``sum_s  sum_p valid_s(p) err_s(p) / max(sum_p valid_s(p), 1)``.
    """
    if len(warped) == 0 or len(warped) != len(valid):
        raise ValueError(f"warped and valid must be non-empty lists of equal length, got {len(warped)} and {len(valid)}")
    if automask and (sources is None or len(sources) != len(warped)):
        raise ValueError("automask needs the unwarped sources, one per warped image")
    errors = [photometric_error(target, w, ssim_weight) for w in warped]  # each (B,1,H,W)
    masks = [v.to(target.dtype) for v in valid]
    for i, m in enumerate(masks):
        if m.shape != errors[i].shape:
            raise ValueError(f"valid[{i}] must be (B,1,H,W) = {tuple(errors[i].shape)}, got {tuple(m.shape)}")

    if automask:
        # identity error: how well the source explains the target with no motion at all
        identity = torch.stack([photometric_error(target, s, ssim_weight) for s in sources]).min(0).values
        best = torch.stack([torch.where(m > 0, e, torch.full_like(e, math.inf)) for e, m in zip(errors, masks)])
        keep = (best.min(0).values < identity).to(target.dtype)  # (B,1,H,W)
        masks = [m * keep for m in masks]

    if not min_reprojection:
        total = target.new_zeros(())
        for e, m in zip(errors, masks):
            total = total + (e * m).sum() / m.sum().clamp(min=1)
        return total

    # per-pixel minimum over sources; invalid projections must not win the minimum
    big = torch.finfo(target.dtype).max
    stacked = torch.stack([torch.where(m > 0, e, torch.full_like(e, big)) for e, m in zip(errors, masks)])
    best, _ = stacked.min(0)  # (B,1,H,W)
    any_valid = (torch.stack(masks).amax(0) > 0).to(target.dtype)
    best = torch.where(any_valid > 0, best, torch.zeros_like(best))
    return (best * any_valid).sum() / any_valid.sum().clamp(min=1)


def smoothness_loss(depth: torch.Tensor, image: torch.Tensor) -> torch.Tensor:
    """Edge-aware smoothness of the mean-normalised disparity (Godard et al.): a scalar.

    depth ``(B,1,h,w)``; image ``(B,3,H,W)`` (resized to ``(h,w)`` if needed). Disparity ``1/depth`` is
    divided by its per-image mean so the term cannot be lowered by shrinking the scale; its gradients are
    down-weighted by ``exp(-|image gradient|)`` so depth may jump where the image has edges.
    """
    check_bchw(depth, "depth")
    if image.shape[-2:] != depth.shape[-2:]:
        image = F.interpolate(image, size=depth.shape[-2:], mode="area")
    disp = 1.0 / depth.clamp(min=1e-6)
    disp = disp / disp.mean((2, 3), keepdim=True).clamp(min=1e-6)
    dx = (disp[..., :, 1:] - disp[..., :, :-1]).abs()
    dy = (disp[..., 1:, :] - disp[..., :-1, :]).abs()
    ix = (image[..., :, 1:] - image[..., :, :-1]).abs().mean(1, keepdim=True)
    iy = (image[..., 1:, :] - image[..., :-1, :]).abs().mean(1, keepdim=True)
    total = depth.new_zeros(())
    for d, i in ((dx, ix), (dy, iy)):
        if d.numel():  # a 1-pixel-high or -wide map has no neighbours along that axis
            total = total + (d * torch.exp(-i)).mean()
    return total


def step_length_consistency(T_tgt_to_src: Sequence[torch.Tensor], target_index: int) -> torch.Tensor:
    """How unevenly the pose net spaces a snippet's frames: a scalar (a motion prior, not in the paper).

    The camera centre of source k in the target's coordinates is ``c_k = -R_k^T t_k`` (``T_k = [R_k | t_k]``
    maps target coordinates to source k's), the target's is 0; with the frames in temporal order the steps
    are ``s_i = |c_{i+1} - c_i|``. Returns ``mean_i |s_{i+1} - s_i| / mean(s)`` over the batch, gradients
    through both: scale-free (monocular translation has no unit), so it cannot be lowered by shrinking every
    step (with the mean detached it could, and measured, it did: the translation collapsed to zero motion).
    A car's speed changes by a few % between frames, so the true value is small.

    Args:
        T_tgt_to_src: N-1 ``(B, 4, 4)`` transforms, sources in temporal order (the target left out).
        target_index: position of the target among the N frames (N // 2).
    """
    if len(T_tgt_to_src) < 2:
        raise ValueError(f"need at least 2 sources (3 frames) for two steps, got {len(T_tgt_to_src)}")
    centres = [-(T[:, :3, :3].transpose(1, 2) @ T[:, :3, 3:])[..., 0] for T in T_tgt_to_src]  # (B, 3) each
    centres.insert(target_index, torch.zeros_like(centres[0]))
    c = torch.stack(centres, dim=1)  # (B, N, 3)
    steps = (c[:, 1:] - c[:, :-1]).norm(dim=-1)  # (B, N-1)
    return (steps[:, 1:] - steps[:, :-1]).abs().mean() / steps.mean().clamp(min=1e-8)


def _bce_mean(logits: torch.Tensor, label: float, weight: torch.Tensor | None) -> torch.Tensor:
    """BCE-with-logits against a constant label; mean over logits, or weighted mean ``sum(w l) / sum(w)``."""
    target = torch.full_like(logits, label)
    if weight is None:
        return F.binary_cross_entropy_with_logits(logits, target)
    per = F.binary_cross_entropy_with_logits(logits, target, reduction="none")
    return (per * weight).sum() / weight.sum().clamp(min=1e-6)


def discriminator_loss(real_logits: torch.Tensor, fake_logits: torch.Tensor,
                       real_weight: torch.Tensor | None = None, fake_weight: torch.Tensor | None = None) -> torch.Tensor:
    """D's side of eq. 4, as a loss to minimise: ``-(E[log D(I)] + E[log(1 - D(Î))])``.

    ``real_logits`` are D's logits on real targets, ``fake_logits`` on reconstructions (computed from
    *detached* reconstructions in the D step, so this loss never moves depth or pose). With
    ``D = sigmoid(logit)`` this is ``BCE(real, 1) + BCE(fake, 0)``, each averaged over all logits
    (D may be a PatchGAN returning a ``(B,1,h,w)`` map: every patch is one judgement). Optional weights
    of the logits' shape (e.g. :func:`patch_weights`) turn each average into a weighted one.
    """
    return _bce_mean(real_logits, 1.0, real_weight) + _bce_mean(fake_logits, 0.0, fake_weight)


def generator_adversarial_loss(fake_logits: torch.Tensor, weight: torch.Tensor | None = None) -> torch.Tensor:
    """The generator's side of eq. 4 in its non-saturating form: ``-E[log D(Î)] = BCE(fake, 1)``.

    Minimising ``log(1 - D(Î))`` (the literal eq. 4) has vanishing gradients exactly when D wins
    (D(Î) -> 0), which is early in training; ``-log D(Î)`` has the same fixed point and strong gradients
    there (Goodfellow et al. 2014, section 3). ``weight`` as in :func:`discriminator_loss`.
    """
    return _bce_mean(fake_logits, 1.0, weight)


def patch_weights(valid: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """Share of valid pixels under each of D's patch logits: ``valid (M,1,H,W)`` 0/1 -> ``(M,1,h,w)``.

    An adaptive average over the ``(h, w)`` grid of D's output (each logit's stride cell), so a patch that
    lies wholly out of view weighs 0 in the masked D losses and a half-valid one 0.5.
    """
    check_bchw(valid, "valid", channels=1)
    return F.adaptive_avg_pool2d(valid.float(), size)


class BetaEstimator:
    """beta = E[L_g] / E[L_d] (paper section IV-E), by one of two rules (``LossConfig.beta_rule``).

    * **running** (``update``): exponential moving averages with the given ``momentum``
      (``m_new = momentum * m + (1 - momentum) * x``; the first update sets the means), re-estimated every
      step. With ``momentum=0`` it is the last step's ratio; with momentum close to 1 it approximates the
      ratio over roughly the last ``1/(1-momentum)`` steps.
    * **frozen** (``measure`` then ``freeze``): the paper's literal reading — beta is *one number*, "the
      ratio between the expected values of L_g and L_d". The expectations are plain means over a measuring
      phase (``measure`` adds one step's values), after which ``freeze`` fixes beta for the rest of the run;
      later ``update``/``measure`` calls do not change it.

    ``value`` is the frozen ratio once frozen, else the running one (0 before anything was seen: no
    adversarial weight until L_d has been observed). ``state_dict``/``load_state_dict`` make it resumable
    (checkpoints written before the frozen rule existed load as running estimators).
    """

    def __init__(self, momentum: float = 0.99, eps: float = 1e-8):
        if not 0.0 <= momentum < 1.0:
            raise ValueError(f"momentum must be in [0, 1), got {momentum}")
        self.momentum = momentum
        self.eps = eps
        self.mean_g: float | None = None   # running (EMA) means
        self.mean_d: float | None = None
        self.sum_g = 0.0                   # measuring phase of the frozen rule: plain sums and count
        self.sum_d = 0.0
        self.count = 0
        self.frozen: float | None = None

    def update(self, l_g: float, l_d: float) -> float:
        """Fold one step into the running means; returns :attr:`value`."""
        if self.frozen is not None:
            return self.frozen
        l_g, l_d = float(l_g), float(l_d)
        if self.mean_g is None:
            self.mean_g, self.mean_d = l_g, l_d
        else:
            m = self.momentum
            self.mean_g = m * self.mean_g + (1 - m) * l_g
            self.mean_d = m * self.mean_d + (1 - m) * l_d
        return self.value

    def measure(self, l_g: float, l_d: float) -> None:
        """Add one step of the measuring phase (frozen rule); ignored once frozen."""
        if self.frozen is None:
            self.sum_g += float(l_g)
            self.sum_d += float(l_d)
            self.count += 1

    def freeze(self) -> float:
        """Fix beta = mean(L_g) / mean(L_d) over the measured steps (idempotent); returns it."""
        if self.frozen is None:
            if self.count == 0:
                raise ValueError("BetaEstimator.freeze: no step was measured (beta_measure_steps must be > 0)")
            self.frozen = self.sum_g / max(self.sum_d, self.eps)
        return self.frozen

    @property
    def value(self) -> float:
        """Current beta (see the class docstring)."""
        if self.frozen is not None:
            return self.frozen
        if self.mean_g is None:
            return 0.0
        return self.mean_g / max(self.mean_d, self.eps)

    def state_dict(self) -> dict:
        return {"momentum": self.momentum, "mean_g": self.mean_g, "mean_d": self.mean_d,
                "sum_g": self.sum_g, "sum_d": self.sum_d, "count": self.count, "frozen": self.frozen}

    def load_state_dict(self, state: dict) -> None:
        self.momentum = float(state["momentum"])
        self.mean_g = None if state["mean_g"] is None else float(state["mean_g"])
        self.mean_d = None if state["mean_d"] is None else float(state["mean_d"])
        self.sum_g = float(state.get("sum_g", 0.0))
        self.sum_d = float(state.get("sum_d", 0.0))
        self.count = int(state.get("count", 0))
        self.frozen = None if state.get("frozen") is None else float(state["frozen"])


def r1_penalty(real_logits: torch.Tensor, real: torch.Tensor, weight: float) -> torch.Tensor:
    """R1 regulariser of D (Mescheder et al. 2018): ``weight / 2 * E_x ||grad_x sum(D(x))||^2`` on real inputs.

    ``real (B,C,H,W)``: D's real inputs, with ``requires_grad``; ``real_logits = D(real)`` (a patch map is
    summed per image: the gradient of the image's total judgement). The graph is kept (``create_graph``)
    so the penalty trains D. Penalising D's slope at the real data keeps it from becoming so sharp that
    its gradient on the generator points anywhere but towards the data.
    """
    check_bchw(real, "real")
    if not real.requires_grad:
        raise ValueError("r1_penalty: real must require grad (D's logits must be computed from it)")
    (grad,) = torch.autograd.grad(real_logits.sum(), real, create_graph=True)
    return 0.5 * weight * grad.pow(2).flatten(1).sum(1).mean()


def feature_matching_loss(real_feats: Sequence[torch.Tensor], fake_feats: Sequence[torch.Tensor]) -> torch.Tensor:
    """Generator term that matches D's features instead of fooling its output (Salimans et al. 2016; the
    paired, per-image L1 form of pix2pixHD since every reconstruction has its own real target):
    mean over D's stages of ``mean |f_i(fake) - f_i(real)|``, real features detached (a target, not moved)."""
    if len(real_feats) == 0 or len(real_feats) != len(fake_feats):
        raise ValueError(f"need one real and one fake feature map per stage, got {len(real_feats)} and {len(fake_feats)}")
    total = fake_feats[0].new_zeros(())
    for r, f in zip(real_feats, fake_feats):
        if r.shape != f.shape:
            raise ValueError(f"real and fake features differ in shape: {tuple(r.shape)} vs {tuple(f.shape)}")
        total = total + (f - r.detach()).abs().mean()
    return total / len(real_feats)


def discriminator_diagnostics(real_logits: torch.Tensor, fake_logits: torch.Tensor) -> dict[str, torch.Tensor]:
    """Who is winning the game, per step: D's accuracy on real (``logit > 0``) and on fake (``logit < 0``)
    patches, the mean ``D(real)``, ``D(fake)`` (sigmoid) and their gap ``D(real) - D(fake)`` (0 = D cannot
    tell them apart, 1 = D is certain). Scalars, no gradient."""
    with torch.no_grad():
        real_logits, fake_logits = real_logits.float(), fake_logits.float()
        d_real, d_fake = torch.sigmoid(real_logits).mean(), torch.sigmoid(fake_logits).mean()
        return {"d_real": d_real, "d_fake": d_fake, "d_gap": d_real - d_fake,
                "d_acc_real": (real_logits > 0).float().mean(), "d_acc_fake": (fake_logits < 0).float().mean()}


def final_loss(l_g: torch.Tensor, l_d: torch.Tensor, beta: float) -> torch.Tensor:
    """eq. 5: ``L_final = L_g + beta * L_d`` (``l_d`` = the generator's adversarial loss)."""
    return l_g + beta * l_d


def log_depth_spread(depth: torch.Tensor) -> torch.Tensor:
    """Collapse detector: per-image standard deviation of ``log(depth)``, averaged over the batch.

    depth ``(B,1,H,W)`` -> scalar. A healthy road scene spans ~2-80 m (spread ~0.4-1.2); the failure mode
    of unsupervised depth is a constant depth map (spread -> 0) with the translation shrinking with it.
    """
    check_bchw(depth, "depth")
    return depth.clamp(min=1e-6).log().flatten(1).std(1).mean()
