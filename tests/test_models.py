"""Tests of ganvo_lite.models: shapes, depth range, DCGAN architecture rules, gradients, determinism, presets.

Reference values come from hand cases (the tanh -> disparity -> depth map at t = -1, 0, 1) and from walking
the module trees, never from the models' own outputs.
"""
import json
import math

import pytest
import torch
from torch import nn

from ganvo_lite.models import (DepthNet, Discriminator, ModelConfig, PoseRegressor, build_models,
                               count_parameters, disparity_to_depth, tanh_to_disparity)

SIZES = [(128, 416), (96, 320), (192, 640)]
POOLING = (nn.MaxPool1d, nn.MaxPool2d, nn.AvgPool1d, nn.AvgPool2d, nn.AdaptiveAvgPool2d, nn.AdaptiveMaxPool2d,
           nn.LPPool2d, nn.MaxUnpool2d, nn.Upsample)
CONVS = (nn.Conv2d, nn.ConvTranspose2d)


@pytest.fixture(scope="module")
def mini_models():
    torch.manual_seed(0)
    return build_models(ModelConfig.preset("mini"))


@pytest.fixture(scope="module")
def kitti_models():
    torch.manual_seed(0)
    return build_models(ModelConfig.preset("kitti"))


def leaves(module: nn.Module) -> list[nn.Module]:
    """Leaf modules in registration order (the order the blocks apply them)."""
    return [m for m in module.modules() if len(list(m.children())) == 0]


# ---------------------------------------------------------------------------------------------------- shapes
@pytest.mark.parametrize("preset", ["mini", "kitti"])
@pytest.mark.parametrize("H,W", SIZES)
def test_output_shapes(mini_models, kitti_models, preset, H, W):
    nets = mini_models if preset == "mini" else kitti_models
    depth, disc, pose = (nets[k].eval() for k in ("depth", "disc", "pose"))
    B = 2 if preset == "mini" else 1
    img = torch.rand(B, 3, H, W)
    with torch.no_grad():
        out = depth(img)
        assert [tuple(d.shape) for d in out] == [(B, 1, H // 2 ** s, W // 2 ** s) for s in range(4)]
        assert tuple(disc(img).shape) == (B, 1, H // 16, W // 16)
        for n in (3, 5):
            assert tuple(pose(torch.rand(B, n, 3, H, W)).shape) == (B, n - 1, 6)


def test_odd_sizes_and_switches():
    """Sizes that are not multiples of 2^7 (ceil at every stride) and the paper-pure switches."""
    cfg = ModelConfig.preset("mini").replace(skips=False, num_scales=1)
    net = DepthNet(cfg).eval()
    with torch.no_grad():
        out = net(torch.rand(1, 3, 37, 101))
    assert len(out) == 1 and tuple(out[0].shape) == (1, 1, 37, 101)
    # without skips G is a pure DCGAN generator: fractional-strided convolutions and one output conv
    convs = [m for m in net.generator.modules() if isinstance(m, CONVS)]
    assert sum(isinstance(m, nn.ConvTranspose2d) for m in convs) == 7 and len(convs) == 8
    net = DepthNet(ModelConfig.preset("mini")).eval()
    with torch.no_grad():
        out = net(torch.rand(1, 3, 37, 101))
    assert [tuple(d.shape[-2:]) for d in out] == [(37, 101), (19, 51), (10, 26), (5, 13)]


# ------------------------------------------------------------------------------------------ depth range
def test_tanh_to_depth_hand_cases():
    t = torch.tensor([-1.0, 0.0, 1.0])
    disp = tanh_to_disparity(t, 0.1, 100.0)
    # t=-1 -> 1/max, t=1 -> 1/min, t=0 -> midpoint (0.01 + 10) / 2
    assert torch.allclose(disp, torch.tensor([0.01, 5.005, 10.0]), rtol=1e-6)
    depth = disparity_to_depth(disp, 0.1, 100.0)
    assert torch.allclose(depth, torch.tensor([100.0, 1 / 5.005, 0.1]), rtol=1e-6)


@pytest.mark.parametrize("bias", [-50.0, 0.0, 50.0])
def test_depth_positive_and_in_range(bias):
    """Even with tanh driven into saturation (bias +-50) depth stays inside [min_depth, max_depth]."""
    cfg = ModelConfig.preset("mini")
    net = DepthNet(cfg).eval()
    with torch.no_grad():
        for head in net.generator.heads.values():
            head[0].bias.fill_(bias)
        depths, disps = net(torch.rand(2, 3, 64, 208), return_disp=True)
    for d, q in zip(depths, disps):
        assert torch.isfinite(d).all() and (d > 0).all()
        assert d.min() >= cfg.min_depth and d.max() <= cfg.max_depth
        assert q.min() >= 1 / cfg.max_depth - 1e-7 and q.max() <= 1 / cfg.min_depth + 1e-6
        assert torch.allclose(d * q, torch.ones_like(d), rtol=1e-5)  # depth = 1 / disparity
    if bias == 50.0:  # t -> 1: the nearest depth
        assert torch.allclose(depths[0], torch.full_like(depths[0], cfg.min_depth), rtol=1e-5)
    if bias == -50.0:  # t -> -1: the farthest depth
        assert torch.allclose(depths[0], torch.full_like(depths[0], cfg.max_depth), rtol=1e-5)


def test_initial_output_is_mid_range(mini_models):
    """At initialisation tanh is far from saturation: |t| small, so disparity sits mid-range."""
    net = mini_models["depth"].train()
    with torch.no_grad():
        feats = net.encoder(torch.rand(4, 3, 64, 208))
        ts = net.generator(feats, (64, 208))
    for t in ts:
        assert t.abs().max() < 0.5, float(t.abs().max())


def test_pose_starts_near_identity(mini_models):
    with torch.no_grad():
        p = mini_models["pose"].train()(torch.rand(4, 3, 3, 64, 208))
    assert p.abs().max() < 0.05


# ----------------------------------------------------------------------------------- architecture rules
def _check_conv_bn_act(net: nn.Module, act_type, output_convs: set):
    seq = leaves(net)
    n_conv = 0
    for i, m in enumerate(seq):
        assert not isinstance(m, nn.Linear), f"fully connected layer {m} in {type(net).__name__}"
        assert not isinstance(m, POOLING), f"pooling/unpooling layer {m} in {type(net).__name__}"
        if not isinstance(m, CONVS):
            continue
        n_conv += 1
        if id(m) in output_convs:
            assert i + 1 == len(seq) or not isinstance(seq[i + 1], nn.BatchNorm2d), "BN after an output conv"
            continue
        bn, act = seq[i + 1], seq[i + 2]
        assert isinstance(bn, nn.BatchNorm2d) and bn.num_features == m.out_channels, f"no BN after {m}"
        assert isinstance(act, act_type), f"{act} after {m}, expected {act_type}"
    return n_conv


def test_encoder_rules(mini_models):
    enc = mini_models["depth"].encoder
    assert _check_conv_bn_act(enc, nn.LeakyReLU, set()) >= 7
    for stage in enc.stages:  # each stage downsamples with a strided convolution, not pooling
        first = leaves(stage)[0]
        assert isinstance(first, nn.Conv2d) and first.stride == (2, 2)


def test_encoder_relu_switch():
    enc = DepthNet(ModelConfig.preset("mini").replace(enc_activation="relu")).encoder
    _check_conv_bn_act(enc, nn.ReLU, set())


def test_generator_rules(mini_models):
    gen = mini_models["depth"].generator
    heads = [m for m in gen.modules() if isinstance(m, CONVS) and m.out_channels == 1]
    assert len(heads) == 4
    _check_conv_bn_act(gen, nn.ReLU, {id(h) for h in heads})
    assert not any(isinstance(m, nn.LeakyReLU) for m in gen.modules())
    ups = [m for m in gen.modules() if isinstance(m, nn.ConvTranspose2d)]
    assert len(ups) == 7 and all(u.stride == (2, 2) for u in ups)  # fractional-strided upsampling
    seq = leaves(gen)
    for h in heads:  # every output conv is followed by tanh
        assert isinstance(seq[seq.index(h) + 1], nn.Tanh)


def test_discriminator_rules(mini_models):
    disc = mini_models["disc"]
    out = [m for m in disc.modules() if isinstance(m, nn.Conv2d) and m.out_channels == 1]
    assert len(out) == 1
    assert _check_conv_bn_act(disc, nn.LeakyReLU, {id(out[0])}) == 5
    strided = [m for m in disc.modules() if isinstance(m, nn.Conv2d) and m is not out[0]]
    assert all(m.stride == (2, 2) for m in strided)
    assert isinstance(leaves(disc)[-1], nn.Conv2d)  # logits: no sigmoid at the end


def test_pose_net_structure(mini_models):
    pose = mini_models["pose"]
    lstms = [m for m in pose.modules() if isinstance(m, nn.LSTM)]
    assert len(lstms) == 2
    assert pose.out.out_features == 6


def test_pose_temporal_none_has_no_lstm_and_no_mixing():
    """The ``pose_temporal="none"`` ablation: no LSTM, the linear layer reads the CNN feature directly, and
    each source's output depends on its own pair only (changing source 0 leaves output 1 unchanged)."""
    cfg = ModelConfig.preset("mini").replace(pose_temporal="none")
    pose = PoseRegressor(cfg).eval()
    assert not any(isinstance(m, nn.LSTM) for m in pose.modules())
    assert pose.out.in_features == cfg.pose_channels[-1] and pose.out.out_features == 6
    snip = torch.rand(2, 3, 3, 64, 208)
    changed = snip.clone()
    changed[:, 0] = torch.rand(2, 3, 64, 208)
    with torch.no_grad():
        a, b = pose(snip), pose(changed)
    assert torch.equal(a[:, 1], b[:, 1]) and not torch.allclose(a[:, 0], b[:, 0])
    with pytest.raises(ValueError, match="pose_temporal"):
        ModelConfig(pose_temporal="gru")


def test_pose_stacked_input_reads_the_whole_snippet_once():
    """The ``pose_input="stacked"`` ablation: the CNN reads the N frames concatenated in temporal order
    (3N channels, [-1, 1]) once per snippet, and its feature is the LSTMs' input at each of the N-1 steps:
    compare with the CNN and LSTMs applied by hand; other snippet lengths and the LSTM-less net are refused."""
    cfg = ModelConfig.preset("mini").replace(pose_input="stacked", pose_frames=3)
    pose = PoseRegressor(cfg).eval()
    assert pose.cnn[0].in_channels == 9
    assert pose.reads(3) and not pose.reads(5) and PoseRegressor(ModelConfig.preset("mini")).reads(5)
    snip = torch.rand(2, 3, 3, 64, 208)
    with torch.no_grad():
        feat = pose.cnn(torch.cat([snip[:, 0], snip[:, 1], snip[:, 2]], dim=1) * 2 - 1).mean(dim=(2, 3))
        h, _ = pose.lstm1(torch.stack([feat, feat], dim=1))
        h, _ = pose.lstm2(h)
        ref = pose.out(h) * pose.output_scale
        out = pose(snip)
    assert out.shape == (2, 2, 6) and torch.allclose(out, ref, rtol=1e-4, atol=1e-7)
    assert not torch.allclose(out[:, 0], out[:, 1])  # the LSTM state tells the two steps apart
    with pytest.raises(ValueError, match="exactly 3 frames"):
        pose(torch.rand(1, 5, 3, 64, 208))
    with pytest.raises(ValueError, match="pose_temporal='lstm'"):
        ModelConfig(pose_input="stacked", pose_temporal="none")
    with pytest.raises(ValueError, match="pose_input"):
        ModelConfig(pose_input="sequence")
    with pytest.raises(ValueError, match="pose_frames"):
        ModelConfig(pose_input="stacked", pose_frames=4)


def test_pose_grid_pooling_keeps_left_and_right_apart():
    """The ``pose_pool="grid"`` ablation: the last map averaged onto a 1x2 grid and flattened channel-major
    (C * 2 features). At 64x416 the map is 1x4, so cell 0 is the mean of columns 0-1 and cell 1 of
    columns 2-3: compared with those means taken by hand; the same weights run at any image size."""
    cfg = ModelConfig.preset("mini").replace(pose_pool="grid", pose_grid=(1, 2))
    pose = PoseRegressor(cfg).eval()
    C = cfg.pose_channels[-1]
    assert pose.lstm1.input_size == 2 * C
    snip = torch.rand(2, 3, 3, 64, 416)
    with torch.no_grad():
        fmap = pose.cnn(torch.cat([snip[:, 1], snip[:, 0]], dim=1) * 2 - 1)  # pair 0: (target, source 0)
        assert fmap.shape[2:] == (1, 4)
        left, right = fmap[..., :2].mean(dim=(2, 3)), fmap[..., 2:].mean(dim=(2, 3))  # (2, C) each
        ref = torch.stack([left, right], dim=2).reshape(2, 2 * C)
        feats = pose.pair_features(snip)
        assert feats.shape == (2, 2, 2 * C)
        assert torch.allclose(feats[:, 0], ref, rtol=1e-4, atol=1e-6)
        assert pose(torch.rand(1, 5, 3, 64, 208)).shape == (1, 4, 6)
    with pytest.raises(ValueError, match="pose_pool"):
        ModelConfig(pose_pool="max")
    with pytest.raises(ValueError, match="pose_grid"):
        ModelConfig(pose_pool="grid", pose_grid=(0, 2))


@pytest.mark.parametrize("temporal", ["lstm", "none"])
def test_pose_translation_and_rotation_scales(temporal):
    """Hand case: with a zero output weight and a bias of ones, the net returns exactly the scales,
    ``[pose_scale] * 3 + [pose_rot_scale] * 3`` for every source without a sideways scale, and
    ``pose_side_scale`` in the first (tx) place with one."""
    assert ModelConfig.preset("mini").pose_side_scale == 5e-4 and ModelConfig.preset("kitti").pose_side_scale is None
    cfg = ModelConfig.preset("mini").replace(pose_scale=0.02, pose_rot_scale=0.3, pose_side_scale=None,
                                             pose_temporal=temporal)
    pose = PoseRegressor(cfg).eval()
    with torch.no_grad():
        pose.out.weight.zero_()
        pose.out.bias.fill_(1.0)
        out = pose(torch.rand(1, 5, 3, 64, 208))
    want = torch.tensor([0.02] * 3 + [0.3] * 3).expand(1, 4, 6)
    assert torch.allclose(out, want, rtol=0, atol=1e-7)
    with pytest.raises(ValueError, match="pose_rot_scale"):
        ModelConfig(pose_rot_scale=0.0)
    # the sideways output alone gets pose_side_scale when it is set
    side = PoseRegressor(cfg.replace(pose_side_scale=0.004)).eval()
    side.load_state_dict(pose.state_dict())
    with torch.no_grad():
        out = side(torch.rand(1, 5, 3, 64, 208))
    assert torch.allclose(out, torch.tensor([0.004] + [0.02] * 2 + [0.3] * 3).expand(1, 4, 6), rtol=0, atol=1e-7)
    with pytest.raises(ValueError, match="pose_side_scale"):
        ModelConfig(pose_side_scale=0.0)


@pytest.mark.parametrize("changes", [{}, {"pose_temporal": "none"}, {"pose_rot_scale": 0.1, "pose_scale": 0.02},
                                     {"pose_side_scale": 0.002}, {"pose_input": "stacked"},
                                     {"pose_pool": "grid", "pose_grid": (1, 3)}])
def test_pose_variants_reload_through_load_models(tmp_path, changes):
    """Every pose variant's checkpoint rebuilds through ``load_models`` with identical outputs."""
    from ganvo_lite.config import Config
    from ganvo_lite.training.checkpoint import CHECKPOINT_FORMAT, load_models, save_checkpoint

    cfg = Config.preset("mini")
    cfg.model = cfg.model.replace(**changes)
    nets = build_models(cfg.model)
    path = tmp_path / "variant.pt"
    save_checkpoint(path, {"format": CHECKPOINT_FORMAT, "config": cfg.to_dict(),
                           "models": {k: m.state_dict() for k, m in nets.items()}})
    loaded, loaded_cfg = load_models(path, "cpu")
    assert loaded_cfg.model == cfg.model
    snip = torch.rand(1, 3, 3, 64, 208)
    with torch.no_grad():
        assert torch.equal(loaded["pose"](snip), nets["pose"].eval()(snip))


def test_config_without_new_pose_fields_keeps_the_old_network():
    """A checkpoint config written before ``pose_temporal`` / ``pose_rot_scale`` existed (no such keys)
    rebuilds the network it was trained with: two LSTMs and one scale 0.01 for all six outputs."""
    d = ModelConfig.preset("kitti").to_dict()
    for key in ("pose_temporal", "pose_rot_scale"):
        d.pop(key)
    d["pose_scale"] = 0.01
    cfg = ModelConfig.from_dict(d)
    assert cfg.pose_temporal == "lstm" and cfg.pose_rot_scale == 0.01
    assert torch.equal(PoseRegressor(cfg).output_scale, torch.full((6,), 0.01))


# ---------------------------------------------------------------------------------------- gradients
@pytest.mark.parametrize("preset", ["mini", "kitti"])
def test_backward_reaches_every_parameter(preset):
    nets = build_models(preset)
    img = torch.rand(2, 3, 64, 208)
    depths = nets["depth"].train()(img)
    loss = sum(torch.log(d).mean() for d in depths)
    loss = loss + nets["disc"].train()(img).mean() + nets["pose"].train()(torch.rand(2, 3, 3, 64, 208)).sum()
    loss.backward()
    for name, net in nets.items():
        for pname, p in net.named_parameters():
            assert p.grad is not None, f"{name}.{pname} got no gradient"
            assert torch.isfinite(p.grad).all(), f"{name}.{pname} has a non-finite gradient"
            assert p.grad.abs().sum() > 0, f"{name}.{pname} has an all-zero gradient"


# ----------------------------------------------------------------------------------------- eval mode
def test_channels_last_is_only_a_layout(mini_models):
    """The NCHW and channels-last paths compute the same function (same weights, both pair layouts)."""
    cfg = ModelConfig.preset("mini").replace(channels_last=False)
    plain = build_models(cfg)
    img, snip = torch.rand(2, 3, 64, 208), torch.rand(2, 3, 3, 64, 208)
    with torch.no_grad():
        for key, x in (("depth", img), ("disc", img), ("pose", snip)):
            plain[key].load_state_dict(mini_models[key].state_dict())
            a, b = plain[key].eval()(x), mini_models[key].eval()(x)
            a, b = (a, b) if isinstance(a, list) else ([a], [b])
            for u, v in zip(a, b):
                assert torch.allclose(u, v, rtol=1e-4, atol=1e-6), key
        assert torch.equal(plain["pose"].make_pairs(snip), mini_models["pose"].make_pairs(snip))



def test_eval_is_deterministic(mini_models):
    img, snip = torch.rand(2, 3, 64, 208), torch.rand(2, 5, 3, 64, 208)
    with torch.no_grad():
        for key, x in (("depth", img), ("disc", img), ("pose", snip)):
            net = mini_models[key].eval()
            a, b = net(x), net(x)
            a, b = (a, b) if isinstance(a, list) else ([a], [b])
            assert all(torch.equal(u, v) for u, v in zip(a, b)), key


def test_eval_batch_independent(mini_models):
    """In eval mode BN uses running statistics, so a sample's output does not depend on its batch-mates."""
    net = mini_models["depth"].eval()
    img = torch.rand(3, 3, 64, 208)
    with torch.no_grad():
        full = net(img)[0]
        one = net(img[1:2])[0]
    assert torch.allclose(full[1:2], one, rtol=1e-4, atol=1e-5)


# ------------------------------------------------------------------------------------------- pose net
def test_pose_pairs_are_target_and_sources_in_order(mini_models):
    """Pair k stacks the centre frame with the k-th other frame (temporal order): compare with the CNN
    applied to hand-built pairs."""
    pose = mini_models["pose"].eval()
    snip = torch.rand(2, 5, 3, 64, 208)
    with torch.no_grad():
        feats = pose.pair_features(snip)
        for k, src in enumerate([0, 1, 3, 4]):
            pair = torch.cat([snip[:, 2], snip[:, src]], dim=1) * 2 - 1  # (2, 6, H, W)
            ref = pose.cnn(pair).mean(dim=(2, 3))
            assert torch.allclose(feats[:, k], ref, rtol=1e-4, atol=1e-6)


def test_pose_lstm_is_causal_over_sources(mini_models):
    """The LSTMs read the sources in temporal order: changing the last source leaves earlier outputs."""
    pose = mini_models["pose"].eval()
    snip = torch.rand(1, 5, 3, 64, 208)
    changed = snip.clone()
    changed[:, 4] = 0.0  # a black last frame: a large change of that pair's features
    with torch.no_grad():
        a, b = pose(snip), pose(changed)
    assert torch.equal(a[:, :3], b[:, :3])
    assert not torch.equal(a[:, 3], b[:, 3])


def test_pose_same_weights_for_n3_and_n5(mini_models):
    """N = 3 and N = 5 run through the same parameters (no size- or N-dependent layer)."""
    pose = mini_models["pose"].eval()
    n_params = count_parameters(pose)
    with torch.no_grad():
        pose(torch.rand(1, 3, 3, 64, 208))
        pose(torch.rand(1, 5, 3, 80, 240))
    assert count_parameters(pose) == n_params


@pytest.mark.parametrize("shape", [(2, 3, 64, 208), (2, 4, 3, 64, 208), (2, 1, 3, 64, 208), (2, 3, 4, 64, 208)])
def test_pose_rejects_bad_shapes(mini_models, shape):
    with pytest.raises(ValueError, match="snippet"):
        mini_models["pose"](torch.rand(*shape))


@pytest.mark.parametrize("shape", [(3, 64, 208), (2, 1, 64, 208)])
def test_depth_and_disc_reject_bad_shapes(mini_models, shape):
    for key in ("depth", "disc"):
        with pytest.raises(ValueError, match="img"):
            mini_models[key](torch.rand(*shape))


# --------------------------------------------------------------------------------------------- config
@pytest.mark.parametrize("preset", ["mini", "kitti"])
def test_config_round_trip(preset):
    cfg = ModelConfig.preset(preset)
    d = json.loads(json.dumps(cfg.to_dict()))  # survives JSON (tuples become lists)
    assert ModelConfig.from_dict(d) == cfg
    nets = build_models(ModelConfig.from_dict(d))
    assert set(nets) == {"depth", "disc", "pose"}
    assert isinstance(nets["depth"], DepthNet) and isinstance(nets["disc"], Discriminator)
    assert isinstance(nets["pose"], PoseRegressor)


def test_config_errors():
    with pytest.raises(ValueError, match="preset"):
        ModelConfig.preset("large")
    with pytest.raises(ValueError, match="unknown field"):
        ModelConfig.from_dict({"enc_channels": [8] * 7, "width": 3})
    with pytest.raises(ValueError, match="num_scales"):
        ModelConfig(num_scales=9)
    with pytest.raises(ValueError, match="min_depth"):
        ModelConfig(min_depth=10.0, max_depth=1.0)


def test_presets_differ_in_size():
    small = {k: count_parameters(v) for k, v in build_models("mini").items()}
    large = {k: count_parameters(v) for k, v in build_models("kitti").items()}
    for k in small:
        assert small[k] < large[k]
    assert math.isclose(ModelConfig.preset("kitti").min_depth, 0.1)
    assert ModelConfig.preset("kitti").skips and ModelConfig.preset("mini").num_scales == 4


def test_outputs_float32_under_autocast(mini_models):
    """Depth and pose leave the networks in float32 even under bfloat16 autocast (the tanh -> depth map
    needs the precision near t = -1)."""
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):
        depths = mini_models["depth"].eval()(torch.rand(1, 3, 64, 208))
        pose = mini_models["pose"].eval()(torch.rand(1, 3, 3, 64, 208))
    assert all(d.dtype == torch.float32 for d in depths) and pose.dtype == torch.float32
