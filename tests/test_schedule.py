"""The learning-rate schedules (relative to the run's length) and the checkpoints kept for learning curves.

Expected values are written out by hand from the schedules' definitions, not computed by the code under test.
"""
import math

import pytest
import torch

from ganvo_lite import set_seed
from ganvo_lite.config import Config, TrainConfig
from ganvo_lite.models import ModelConfig
from ganvo_lite.models.depth import DepthNet, upconv_bn_relu
from ganvo_lite.training.step import learning_rates, lr_factor


def test_step_decay_by_fraction_of_the_run():
    t = TrainConfig(max_steps=1000, lr_decay_every_fraction=0.4)
    assert [lr_factor(t, s) for s in (0, 399, 400, 799, 800, 999, 1000)] == [1, 1, .5, .5, .25, .25, .25]
    t = TrainConfig(max_steps=20000, lr_decay_every_fraction=0.4)  # the same curve stretched 20x
    assert [lr_factor(t, s) for s in (7999, 8000, 15999, 16000)] == [1, .5, .5, .25]


def test_absolute_decay_and_constant():
    assert lr_factor(TrainConfig(max_steps=5000, lr_decay_every=400, lr_decay=0.1), 1200) == pytest.approx(1e-3)
    assert lr_factor(TrainConfig(max_steps=5000), 4999) == 1.0  # neither set: constant


def test_cosine_schedule_hand_values():
    t = TrainConfig(max_steps=100, lr_schedule="cosine", lr_final_ratio=0.1)
    assert lr_factor(t, 0) == pytest.approx(1.0)
    assert lr_factor(t, 50) == pytest.approx(0.1 + 0.9 * 0.5)          # cos(pi/2) = 0
    assert lr_factor(t, 25) == pytest.approx(0.1 + 0.9 * 0.5 * (1 + math.sqrt(0.5)))
    assert lr_factor(t, 100) == pytest.approx(0.1)
    assert lr_factor(t, 150) == pytest.approx(0.1)                       # past the end: stays at the floor


@pytest.mark.parametrize("steps", [1000, 4000])
def test_mini_preset_scales_with_max_steps(steps):
    """At 1000 steps the mini preset is the former fixed 'halve every 400'; at 4000 'every 1600'."""
    cfg = Config.preset("mini")
    cfg.train.max_steps = steps
    every = steps * 2 // 5
    for s in range(0, steps, 50):
        lr, lr_d = learning_rates(cfg, s)
        assert lr == pytest.approx(1e-3 * 0.5 ** (s // every))
        assert lr_d == pytest.approx(cfg.train.lr_disc * 0.5 ** (s // every))


def test_schedule_fields_parse_from_the_command_line():
    cfg = Config.preset("mini").apply_overrides(["train.lr_schedule=cosine", "train.lr_final_ratio=0.05"])
    assert cfg.train.lr_schedule == "cosine" and cfg.train.lr_final_ratio == 0.05


@pytest.mark.parametrize("mode", ["transposed", "nearest", "bilinear"])
def test_generator_upsampling_modes_keep_the_shapes(mode):
    cfg = ModelConfig.preset("mini").replace(gen_upsample=mode)
    net = DepthNet(cfg).eval()
    with torch.no_grad():
        depths = net(torch.rand(2, 3, 64, 208))
    assert [tuple(d.shape) for d in depths] == [(2, 1, 64, 208), (2, 1, 32, 104), (2, 1, 16, 52), (2, 1, 8, 26)]
    assert all(bool(((d >= cfg.min_depth) & (d <= cfg.max_depth)).all()) for d in depths)


def test_resize_convolution_has_no_checkerboard_but_transposed_can():
    """A constant input map: a resize-conv layer gives a constant interior (one kernel for every pixel); a
    transposed 4x4 convolution gives even and odd pixels different kernel taps, so with random weights its
    interior alternates with period 2."""
    set_seed(0)
    x = torch.ones(1, 4, 8, 8)
    for mode in ("nearest", "bilinear"):
        layer = upconv_bn_relu(4, 3, mode)[1].eval()           # the 3x3 convolution after the resize
        y = layer(upconv_bn_relu(4, 3, mode)[0](x))[..., 2:-2, 2:-2]
        assert torch.allclose(y, y[..., :1, :1].expand_as(y), atol=1e-6), mode
    conv_t = upconv_bn_relu(4, 3, "transposed")[0]
    y = conv_t(x)[..., 2:-2, 2:-2]                              # (1, 3, 12, 12)
    even, odd = y[..., 0::2, 0::2], y[..., 1::2, 1::2]
    assert torch.allclose(even, even[..., :1, :1].expand_as(even), atol=1e-6)  # periodic ...
    assert (even[..., 0, 0] - odd[..., 0, 0]).abs().max() > 1e-3                # ... with period 2


def test_unknown_upsampling_mode_is_refused():
    with pytest.raises(ValueError, match="gen_upsample"):
        ModelConfig.preset("mini").replace(gen_upsample="pixelshuffle")


def test_keep_every_writes_step_checkpoints(tmp_path, mini_root):
    from ganvo_lite.training import Trainer, load_checkpoint
    from ganvo_lite.training.data import build_train_set

    from test_training import tiny_config

    cfg = tiny_config(mini_root, keep_every=2, ckpt_every=3)
    trainer = Trainer(cfg, tmp_path, train_set=build_train_set(cfg), val_sets={}, quiet=True)
    trainer.fit(max_steps=5)
    kept = sorted(p.name for p in tmp_path.glob("checkpoint_*.pt"))
    assert kept == ["checkpoint_0000002.pt", "checkpoint_0000004.pt"]
    assert load_checkpoint(tmp_path / kept[0])["step"] == 2
    assert load_checkpoint(tmp_path / "checkpoint.pt")["step"] == 5


def test_frozen_bn_keeps_that_nets_statistics_and_trains_its_weights(tmp_path, mini_root):
    """``train.frozen_bn=depth``: after training steps the depth net's BN running statistics are exactly the
    starting ones while its weights moved; the pose net's statistics moved (it is not frozen)."""
    from torch.nn.modules.batchnorm import _BatchNorm

    from ganvo_lite.training import Trainer
    from ganvo_lite.training.data import build_train_set

    from test_training import tiny_config

    cfg = tiny_config(mini_root)
    cfg.apply_overrides(["train.frozen_bn=depth"])
    assert cfg.train.frozen_bn == ("depth",)
    trainer = Trainer(cfg, tmp_path, train_set=build_train_set(cfg), val_sets={}, quiet=True)

    def stats(net):
        return [torch.cat([m.running_mean, m.running_var]).clone() for m in net.modules() if isinstance(m, _BatchNorm)]

    def weights(net):
        return [p.detach().clone() for p in net.parameters()]

    d_stats, p_stats, d_w = stats(trainer.models["depth"]), stats(trainer.models["pose"]), weights(trainer.models["depth"])
    trainer.fit(max_steps=3)
    assert all(torch.equal(a, b) for a, b in zip(d_stats, stats(trainer.models["depth"])))
    assert any(not torch.equal(a, b) for a, b in zip(d_w, weights(trainer.models["depth"])))
    assert any(not torch.equal(a, b) for a, b in zip(p_stats, stats(trainer.models["pose"])))
    bn = [m for m in trainer.models["depth"].modules() if isinstance(m, _BatchNorm)]
    assert bn and not any(m.training for m in bn) and trainer.models["depth"].training


def test_frozen_bn_names_are_checked():
    from ganvo_lite.config import ConfigError

    with pytest.raises(ConfigError, match="train.frozen_bn"):
        Config.preset("mini").apply_overrides(["train.frozen_bn=encoder"])
