"""gan_probe on tiny inputs: candidates built as stated, judgements equal a direct call of D."""
from __future__ import annotations

import pytest
import torch

from ganvo_lite import gan_probe, set_seed
from ganvo_lite.config import Config
from ganvo_lite.models import build_models
from ganvo_lite.models.discriminator import build_discriminator

H, W = 32, 64


def _batch():
    g = torch.Generator().manual_seed(0)
    K = torch.tensor([[50.0, 0, W / 2], [0, 50.0, H / 2], [0, 0, 1]]).expand(2, 3, 3).clone()
    return {"imgs": torch.rand(2, 3, 3, H, W, generator=g), "K": K, "depth": torch.full((2, 1, H, W), 10.0),
            "poses": torch.eye(4).expand(2, 3, 4, 4).clone()}   # a camera standing still


def test_probe_candidates_and_judgements():
    cfg = Config.preset("mini")
    cfg.loss.disc_input, cfg.loss.disc_condition = "filled", "none"   # the paper's D: judges images as they are
    set_seed(0)
    models = build_models(cfg.model)
    disc = models["disc"].eval()
    batch = _batch()
    res = gan_probe.probe_discriminator(disc, models, [batch], cfg)
    assert set(res) == set(gan_probe.CANDIDATES)
    assert all(0.0 < v < 1.0 for v in res.values())
    target, sources = batch["imgs"][:, 1], [batch["imgs"][:, 0], batch["imgs"][:, 2]]
    with torch.no_grad():
        assert res["real_target"] == pytest.approx(torch.sigmoid(disc(target)).mean().item(), rel=1e-6)
        assert res["unwarped_source"] == pytest.approx(torch.sigmoid(disc(torch.cat(sources))).mean().item(), rel=1e-6)
        blurred = torch.nn.functional.avg_pool2d(torch.nn.functional.pad(target, (1, 1, 1, 1), mode="reflect"), 3, 1)
        assert res["blurred_target"] == pytest.approx(torch.sigmoid(disc(torch.cat([blurred, blurred]))).mean().item(),
                                                      rel=1e-6)
    # ground truth of a static camera: the warp is the identity, so it is the unwarped source
    assert res["ground_truth_warp"] == pytest.approx(res["unwarped_source"], abs=1e-4)


def test_train_probe_discriminator_moves_a_fresh_d():
    cfg = Config.preset("mini")
    set_seed(0)
    models = build_models(cfg.model)
    set_seed(0)   # the probe D's initial weights: train_probe_discriminator seeds and builds the same way
    before = build_discriminator(cfg.model, cfg.loss).state_dict()
    d = gan_probe.train_probe_discriminator(models, [_batch()], cfg, steps=2, seed=0)
    assert not d.training
    params = {n for n, _ in d.named_parameters()}
    assert all(k in before for k in params)
    assert any(not torch.equal(before[k], d.state_dict()[k]) for k in params)
    with pytest.raises(ValueError, match="empty"):
        gan_probe.train_probe_discriminator(models, [], cfg, steps=1)
