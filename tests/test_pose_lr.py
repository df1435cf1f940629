"""``train.pose_lr_scale``: the pose net's Adam learning rate is the depth net's times the scale, through the
decay schedule. Checked on what Adam does (its first step moves every parameter with a non-zero gradient by
about lr: m / sqrt(v) = sign(g) at step 1), not only on the stored group values."""
from __future__ import annotations

import pytest
import torch

from ganvo_lite import losses, set_seed
from ganvo_lite.config import Config, ConfigError
from ganvo_lite.models import build_models
from ganvo_lite.training import make_optimisers, train_step

H, W = 32, 64


def _cfg(scale: float) -> Config:
    cfg = Config.preset("mini")
    cfg.loss.gan = False
    cfg.train.pose_lr_scale = scale
    return cfg


def _batch() -> dict:
    g = torch.Generator().manual_seed(0)
    K = torch.tensor([[50.0, 0, W / 2], [0, 50.0, H / 2], [0, 0, 1]])
    return {"imgs": torch.rand(2, 3, 3, H, W, generator=g), "K": K.expand(2, 3, 3).clone()}


def _median_move(before: dict, net) -> float:
    moves = [(p.detach() - before[n]).abs().flatten() for n, p in net.named_parameters()]
    moves = torch.cat(moves)
    return float(moves[moves > 0].median())


@pytest.mark.parametrize("scale", [1.0, 3.0])
def test_pose_lr_scale_sets_the_pose_nets_step(scale):
    cfg = _cfg(scale)
    set_seed(0)
    models = build_models(cfg.model)
    opts = make_optimisers(models, cfg)
    assert len(opts.gen.param_groups) == (1 if scale == 1.0 else 2)  # 1: as checkpoints of before the option
    before = {k: {n: p.detach().clone() for n, p in models[k].named_parameters()} for k in ("depth", "pose")}
    train_step(models, opts, _batch(), cfg, losses.BetaEstimator(cfg.loss.beta_momentum), step=0)
    lr = cfg.train.lr
    assert _median_move(before["depth"], models["depth"]) == pytest.approx(lr, rel=0.05)
    assert _median_move(before["pose"], models["pose"]) == pytest.approx(scale * lr, rel=0.05)
    # the decay schedule keeps the ratio: after the first decay the pose group runs at scale x the decayed lr
    step = round(cfg.train.lr_decay_every_fraction * cfg.train.max_steps)  # the mini preset's first decay
    train_step(models, opts, _batch(), cfg, losses.BetaEstimator(cfg.loss.beta_momentum), step=step)
    lrs = sorted(g["lr"] for g in opts.gen.param_groups)
    decayed = lr * cfg.train.lr_decay
    assert lrs == pytest.approx([decayed] if scale == 1.0 else [decayed, scale * decayed])


def test_pose_lr_scale_must_be_positive():
    cfg = _cfg(0.0)
    with pytest.raises(ConfigError, match="pose_lr_scale"):
        make_optimisers(build_models(cfg.model), cfg)
