"""The GAN settings of LossConfig: beta rules, warm-up, D variants; one tiny training step each.

Tiny inputs (batch 2, 3-frame snippets of 32x64 random images, the mini networks) so every step is cheap;
what a variant must do is checked against an independent statement (D's weights, the loss with changed
invalid pixels, the frozen value), never against a second run of the same code path alone.
"""
from __future__ import annotations

import math

import pytest
import torch

from ganvo_lite import losses, set_seed
from ganvo_lite.config import Config
from ganvo_lite.models import build_models
from ganvo_lite.models.discriminator import Discriminator, build_discriminator
from ganvo_lite.training import forward_snippet, make_optimisers, train_step
from ganvo_lite.training.step import discriminator_inputs

H, W = 32, 64


def _bce(logit: float, label: float) -> float:
    p = 1 / (1 + math.exp(-logit))
    return -(label * math.log(p) + (1 - label) * math.log(1 - p))


def _cfg(**loss) -> Config:
    cfg = Config.preset("mini")
    cfg.loss.gan = True
    cfg.loss.gan_start_step = 0
    cfg.loss.beta_scale = 1.0
    cfg.loss.disc_input, cfg.loss.disc_condition = "filled", "none"   # the paper's D unless a test says otherwise
    cfg.loss.disc_downsample = cfg.loss.disc_every = 1
    for k, v in loss.items():
        setattr(cfg.loss, k, v)
    return cfg


def _batch(seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    K = torch.tensor([[50.0, 0, W / 2], [0, 50.0, H / 2], [0, 0, 1]])
    return {"imgs": torch.rand(2, 3, 3, H, W, generator=g), "K": K.expand(2, 3, 3).clone()}


def _setup(cfg: Config):
    set_seed(0)
    models = build_models(cfg.model)
    models["disc"] = build_discriminator(cfg.model, cfg.loss)
    return models, make_optimisers(models, cfg), losses.BetaEstimator(cfg.loss.beta_momentum)


def _disc_state(models) -> dict:
    return {k: v.clone() for k, v in models["disc"].state_dict().items()}


VARIANTS = {
    "paper": {},
    "masked": {"disc_input": "masked"},
    "conditional": {"disc_condition": "source"},
    "feature_matching": {"feature_matching": True},
    "spectral_norm": {"disc_spectral_norm": True},
    "r1": {"r1_weight": 1.0},
    "frozen_beta": {"beta_rule": "frozen", "beta_measure_steps": 1},
    "cheap": {"disc_downsample": 2, "disc_every": 2},
}


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_each_variant_runs_a_step_with_finite_losses_and_moves_d(name):
    cfg = _cfg(**VARIANTS[name])
    models, opts, est = _setup(cfg)
    before = _disc_state(models)
    log = train_step(models, opts, _batch(), cfg, est, step=0)
    for key in ("loss", "l_g", "l_adv", "l_disc", "beta", "d_real", "d_fake", "d_gap", "d_acc_real", "d_acc_fake"):
        assert key in log and torch.isfinite(torch.tensor(log[key])), (name, key, log)
    assert 0.0 <= log["d_acc_real"] <= 1.0 and 0.0 <= log["d_acc_fake"] <= 1.0
    after = models["disc"].state_dict()
    assert any(not torch.equal(before[k], after[k]) for k in before), f"{name}: D did not change"


def test_discriminator_input_shapes_per_variant():
    cfg = _cfg()
    models, _, _ = _setup(cfg)
    out = forward_snippet(models, _batch(), cfg)
    shapes = {}
    for name, kw in (("paper", {}), ("masked", {"disc_input": "masked"}),
                     ("conditional", {"disc_condition": "source"}), ("half", {"disc_downsample": 2})):
        real, fake, mask = discriminator_inputs(out, _cfg(**kw).loss)
        shapes[name] = (tuple(real.shape), tuple(fake.shape), None if mask is None else tuple(mask.shape))
    assert shapes == {"paper": ((2, 3, H, W), (4, 3, H, W), None),
                      "masked": ((4, 3, H, W), (4, 3, H, W), (4, 1, H, W)),
                      "conditional": ((4, 6, H, W), (4, 6, H, W), None),
                      "half": ((2, 3, H // 2, W // 2), (4, 3, H // 2, W // 2), None)}


def test_masked_variant_ignores_invalid_pixels():
    """Changing the reconstruction where its projection left the source changes neither D's inputs nor
    its losses (D's and the generator's), with and without conditioning; out-of-view patches weigh 0."""
    cfg = _cfg(disc_input="masked")
    models, _, _ = _setup(cfg)
    out = forward_snippet(models, _batch(), cfg)
    valid = [torch.zeros_like(v) for v in out["valid"]]
    for v in valid:
        v[..., :, : W // 2] = 1.0     # left half valid, right half out of view
    out = dict(out, valid=valid)
    changed = dict(out, warped=[w + 5.0 * (1 - v) for w, v in zip(out["warped"], valid)])
    for lc in (cfg.loss, _cfg(disc_input="masked", disc_condition="source").loss):
        disc = build_discriminator(cfg.model, lc).eval()
        (r0, f0, m0), (r1, f1, m1) = discriminator_inputs(out, lc), discriminator_inputs(changed, lc)
        assert torch.equal(r0, r1) and torch.equal(f0, f1) and torch.equal(m0, m1)
        w = losses.patch_weights(m0, (H // 16, W // 16))
        assert torch.equal(w[..., : W // 32], torch.ones_like(w[..., : W // 32]))
        assert torch.equal(w[..., W // 32:], torch.zeros_like(w[..., W // 32:]))
        for a, b in (((r0, f0), (r1, f1)),):
            assert losses.discriminator_loss(disc(a[0]), disc(a[1]), w, w).item() == \
                losses.discriminator_loss(disc(b[0]), disc(b[1]), w, w).item()
            assert losses.generator_adversarial_loss(disc(a[1]), w).item() == \
                losses.generator_adversarial_loss(disc(b[1]), w).item()
    r0, f0, _ = discriminator_inputs(out, cfg.loss)
    assert r0[..., W // 2:].abs().max() == 0 and f0[..., W // 2:].abs().max() == 0


def test_weighted_d_losses_hand_values():
    logits = torch.tensor([[[[2.0, -1.0]]]])         # (1,1,1,2)
    w = torch.tensor([[[[1.0, 0.0]]]])               # the second patch is out of view
    assert losses.generator_adversarial_loss(logits, w).item() == pytest.approx(_bce(2.0, 1), rel=1e-6)
    want = _bce(2.0, 1) + _bce(2.0, 0)
    assert losses.discriminator_loss(logits, logits, w, w).item() == pytest.approx(want, rel=1e-6)
    half = torch.tensor([[[[1.0, 1.0, 0.0, 1.0]]]])  # (1,1,1,4) pooled to 2 patches: 1 and 0.5
    assert losses.patch_weights(half, (1, 2)).flatten().tolist() == [1.0, 0.5]


def test_warm_up_steps_leave_d_untouched_and_have_no_adversarial_term():
    cfg = _cfg(gan_start_step=2)
    models, opts, est = _setup(cfg)
    before = _disc_state(models)
    for step in (0, 1):
        log = train_step(models, opts, _batch(step), cfg, est, step=step)
        assert "l_adv" not in log and "l_disc" not in log
    after = models["disc"].state_dict()
    assert all(torch.equal(before[k], after[k]) for k in before)
    log = train_step(models, opts, _batch(2), cfg, est, step=2)
    assert "l_disc" in log
    assert any(not torch.equal(before[k], models["disc"].state_dict()[k]) for k in before)


def test_frozen_beta_is_zero_while_measuring_then_the_measured_ratio_forever():
    cfg = _cfg(beta_rule="frozen", beta_measure_steps=2, gan_start_step=1)
    models, opts, est = _setup(cfg)
    logs = [train_step(models, opts, _batch(s), cfg, est, step=s) for s in range(5)]
    assert "beta" not in logs[0]                         # warm-up: L_g only
    assert logs[1]["beta"] == 0.0 and logs[2]["beta"] == 0.0   # measuring phase
    want = (logs[1]["l_g"] + logs[2]["l_g"]) / (logs[1]["l_adv"] + logs[2]["l_adv"])
    assert logs[3]["beta"] == pytest.approx(want, rel=1e-5)
    assert logs[4]["beta"] == logs[3]["beta"]            # unchanged after the freeze step


def test_running_beta_follows_the_ema():
    cfg = _cfg(beta_rule="running", beta_momentum=0.5)
    models, opts, est = _setup(cfg)
    logs = [train_step(models, opts, _batch(s), cfg, est, step=s) for s in range(3)]
    g, d = logs[0]["l_g"], logs[0]["l_adv"]
    assert logs[0]["beta"] == pytest.approx(g / d, rel=1e-5)
    for log in logs[1:]:
        g, d = 0.5 * g + 0.5 * log["l_g"], 0.5 * d + 0.5 * log["l_adv"]
        assert log["beta"] == pytest.approx(g / d, rel=1e-5)


def test_disc_every_k_updates_d_only_every_kth_step():
    cfg = _cfg(disc_every=2)
    models, opts, est = _setup(cfg)
    train_step(models, opts, _batch(0), cfg, est, step=0)      # D step
    s1 = _disc_state(models)
    log = train_step(models, opts, _batch(1), cfg, est, step=1)  # no D step
    assert "l_disc" not in log and "l_adv" in log
    params = {n for n, _ in models["disc"].named_parameters()}
    assert all(torch.equal(s1[k], models["disc"].state_dict()[k]) for k in params)


def test_conditional_d_reads_six_channels_and_a_plain_d_is_refused():
    cfg = _cfg(disc_condition="source")
    d = build_discriminator(cfg.model, cfg.loss)
    assert d.in_channels == 6 and tuple(d(torch.rand(1, 6, H, W)).shape) == (1, 1, H // 16, W // 16)
    with pytest.raises(ValueError, match=r"\(B, 6, H, W\)"):
        d(torch.rand(1, 3, H, W))
    models = build_models(cfg.model)   # the plain 3-channel D
    with pytest.raises(ValueError, match="input channels"):
        make_optimisers(models, cfg)


def test_bad_gan_settings_are_refused_by_name():
    for field, value in (("disc_every", 0), ("disc_downsample", 0), ("r1_weight", -1.0)):
        cfg = _cfg(**{field: value})
        with pytest.raises(ValueError, match=field):
            make_optimisers(build_models(cfg.model), cfg)


def test_feature_output_shapes():
    cfg = Config.preset("mini")
    d = Discriminator(cfg.model).eval()
    logits, feats = d(torch.rand(2, 3, H, W), return_features=True)
    assert tuple(logits.shape) == (2, 1, H // 16, W // 16)
    assert [tuple(f.shape) for f in feats] == [(2, c, H // 2 ** (i + 1), W // 2 ** (i + 1))
                                               for i, c in enumerate(cfg.model.disc_channels)]
