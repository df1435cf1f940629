"""Losses against hand computations: L_g (eq. 1), L_d (eq. 4), beta (IV-E) and the optional extras."""
import math

import pytest
import torch

from ganvo_lite import losses


def _bce(logit: float, label: float) -> float:
    p = 1 / (1 + math.exp(-logit))
    return -(label * math.log(p) + (1 - label) * math.log(1 - p))


# ---------------------------------------------------------------- L_g
def test_view_reconstruction_zero_for_identical_images():
    img = torch.rand(2, 3, 5, 7)
    valid = torch.ones(2, 1, 5, 7)
    assert losses.view_reconstruction_loss(img, [img.clone(), img.clone()], [valid, valid]).item() == 0.0


def test_view_reconstruction_hand_value_and_mask():
    target = torch.zeros(1, 3, 2, 2)
    w1 = torch.tensor([[[0.3, 0.6], [0.9, 0.0]]]).expand(3, 2, 2)[None].clone()   # same on all channels
    w2 = torch.zeros(1, 3, 2, 2)
    w2[0, 0] = 0.6                                                                   # channel mean 0.2
    v1 = torch.tensor([[[[1.0, 1.0], [0.0, 1.0]]]])   # pixel (1,0) invalid: its 0.9 is ignored
    v2 = torch.ones(1, 1, 2, 2)
    # source 1: (0.3 + 0.6 + 0.0) / 3 valid pixels = 0.3; source 2: 0.2 everywhere -> 0.2; sum = 0.5
    got = losses.view_reconstruction_loss(target, [w1, w2], [v1, v2])
    assert got.item() == pytest.approx(0.5, abs=1e-6)
    w1_changed = w1.clone()
    w1_changed[..., 1, 0] = 123.0  # an invalid pixel can hold anything
    assert losses.view_reconstruction_loss(target, [w1_changed, w2], [v1, v2]).item() == pytest.approx(0.5, abs=1e-6)


def test_view_reconstruction_all_invalid_is_zero_not_nan():
    t, w = torch.rand(1, 3, 4, 4), torch.rand(1, 3, 4, 4)
    got = losses.view_reconstruction_loss(t, [w], [torch.zeros(1, 1, 4, 4)])
    assert got.item() == 0.0


def test_min_reprojection_takes_per_pixel_minimum_over_valid_sources():
    target = torch.zeros(1, 3, 1, 3)
    w1 = torch.tensor([0.1, 0.8, 0.5]).view(1, 1, 1, 3).expand(1, 3, 1, 3)
    w2 = torch.tensor([0.4, 0.2, 0.05]).view(1, 1, 1, 3).expand(1, 3, 1, 3)
    v1 = torch.ones(1, 1, 1, 3)
    v2 = torch.tensor([1.0, 1.0, 0.0]).view(1, 1, 1, 3)   # source 2's 0.05 is out of view
    got = losses.view_reconstruction_loss(target, [w1, w2], [v1, v2], min_reprojection=True)
    assert got.item() == pytest.approx((0.1 + 0.2 + 0.5) / 3, abs=1e-6)


def test_automask_drops_pixels_explained_without_motion():
    target = torch.zeros(1, 3, 1, 2)
    source = torch.tensor([0.0, 0.9]).view(1, 1, 1, 2).expand(1, 3, 1, 2)   # pixel 0 already matches
    warped = torch.tensor([0.3, 0.1]).view(1, 1, 1, 2).expand(1, 3, 1, 2)
    v = torch.ones(1, 1, 1, 2)
    got = losses.view_reconstruction_loss(target, [warped], [v], sources=[source], automask=True)
    assert got.item() == pytest.approx(0.1, abs=1e-6)   # only pixel 1 (0.1 < 0.9) is kept
    with pytest.raises(ValueError, match="automask"):
        losses.view_reconstruction_loss(target, [warped], [v], automask=True)


def test_ssim_term_zero_for_identical_and_mixes_with_l1():
    x = torch.rand(2, 3, 6, 8)
    assert losses.ssim_dissimilarity(x, x).abs().max().item() < 1e-6
    y = torch.rand(2, 3, 6, 8)
    a = 0.85
    mixed = losses.photometric_error(x, y, ssim_weight=a)
    ref = (1 - a) * (x - y).abs().mean(1, keepdim=True) + a * losses.ssim_dissimilarity(x, y)
    assert torch.allclose(mixed, ref)


def test_ssim_constant_images_hand_value():
    # constant patches: var = cov = 0, so SSIM = (2 mx my + C1) / (mx^2 + my^2 + C1)
    x = torch.full((1, 1, 4, 4), 0.2, dtype=torch.float64)   # float64: E[x^2] - E[x]^2 cancels exactly enough
    y = torch.full((1, 1, 4, 4), 0.6, dtype=torch.float64)
    c1 = 0.01 ** 2
    ssim = (2 * 0.2 * 0.6 + c1) / (0.2 ** 2 + 0.6 ** 2 + c1)
    got = losses.ssim_dissimilarity(x, y)
    assert torch.allclose(got, torch.full_like(got, (1 - ssim) / 2), atol=1e-8)


def test_view_reconstruction_gradient_reaches_warped_image():
    target = torch.rand(1, 3, 4, 4, dtype=torch.float64)
    warped = (target + 0.3).requires_grad_(True)   # away from the |.| kink
    valid = torch.ones(1, 1, 4, 4, dtype=torch.float64)
    assert torch.autograd.gradcheck(lambda w: losses.view_reconstruction_loss(target, [w], [valid]), (warped,))


def test_shape_errors_name_the_argument():
    with pytest.raises(ValueError, match="warped"):
        losses.photometric_error(torch.rand(1, 3, 4, 4), torch.rand(1, 3, 4, 5))
    with pytest.raises(ValueError, match="valid"):
        losses.view_reconstruction_loss(torch.rand(1, 3, 4, 4), [torch.rand(1, 3, 4, 4)], [torch.ones(1, 1, 4, 5)])


# ---------------------------------------------------------------- L_d and beta
def test_discriminator_loss_matches_hand_bce():
    real = torch.tensor([2.0, -0.5])
    fake = torch.tensor([-1.0, 0.7])
    want = (_bce(2.0, 1) + _bce(-0.5, 1)) / 2 + (_bce(-1.0, 0) + _bce(0.7, 0)) / 2
    assert losses.discriminator_loss(real, fake).item() == pytest.approx(want, rel=1e-6)
    # at D's indifference point (logit 0 everywhere) -V = 2 log 2
    z = torch.zeros(3)
    assert losses.discriminator_loss(z, z).item() == pytest.approx(2 * math.log(2), rel=1e-6)


def test_generator_loss_is_non_saturating():
    fake = torch.tensor([-3.0, 1.0])
    want = (-math.log(1 / (1 + math.exp(3.0))) - math.log(1 / (1 + math.exp(-1.0)))) / 2
    assert losses.generator_adversarial_loss(fake).item() == pytest.approx(want, rel=1e-6)
    # gradient stays large where D confidently rejects the fake (the point of the non-saturating form)
    x = torch.tensor([-6.0], requires_grad=True)
    losses.generator_adversarial_loss(x).backward()
    assert x.grad.item() == pytest.approx(-(1 - 1 / (1 + math.exp(6.0))), rel=1e-6)


def test_beta_estimator_running_ratio():
    est = losses.BetaEstimator(momentum=0.5)
    assert est.value == 0.0
    assert est.update(0.2, 0.8) == pytest.approx(0.25)
    # means: g = 0.5*0.2 + 0.5*0.4 = 0.3; d = 0.5*0.8 + 0.5*0.4 = 0.6
    assert est.update(0.4, 0.4) == pytest.approx(0.5)
    restored = losses.BetaEstimator()
    restored.load_state_dict(est.state_dict())
    assert restored.value == pytest.approx(0.5) and restored.momentum == 0.5
    with pytest.raises(ValueError, match="momentum"):
        losses.BetaEstimator(momentum=1.0)


def test_beta_estimator_frozen_rule_is_the_plain_mean_ratio_and_stays_fixed():
    est = losses.BetaEstimator(momentum=0.9)
    for g, d in ((0.3, 0.6), (0.1, 1.0), (0.2, 0.8)):
        est.measure(g, d)
    assert est.value == 0.0                        # nothing frozen and no running mean yet
    # E[L_g] = 0.6 / 3 = 0.2, E[L_d] = 2.4 / 3 = 0.8 -> 0.25
    assert est.freeze() == pytest.approx(0.25)
    est.measure(5.0, 0.1)
    assert est.update(5.0, 0.1) == pytest.approx(0.25) and est.value == pytest.approx(0.25)
    assert est.freeze() == pytest.approx(0.25)     # idempotent
    restored = losses.BetaEstimator()
    restored.load_state_dict(est.state_dict())
    assert restored.value == pytest.approx(0.25)
    with pytest.raises(ValueError, match="measured"):
        losses.BetaEstimator().freeze()


def test_beta_estimator_reads_checkpoints_without_the_frozen_fields():
    est = losses.BetaEstimator()
    est.load_state_dict({"momentum": 0.9, "mean_g": 0.2, "mean_d": 0.4})
    assert est.value == pytest.approx(0.5) and est.frozen is None


def test_r1_penalty_equals_hand_gradient_norm():
    # D(x) = sum_c w_c x_c per pixel (a 1x1 convolution): grad of the summed logits wrt x is w_c at every
    # pixel, so ||grad||^2 = H * W * sum_c w_c^2 for every image
    w = torch.tensor([0.5, -1.0, 2.0])
    conv = torch.nn.Conv2d(3, 1, 1, bias=False)
    with torch.no_grad():
        conv.weight.copy_(w.view(1, 3, 1, 1))
    x = torch.rand(2, 3, 4, 5).requires_grad_(True)
    got = losses.r1_penalty(conv(x), x, weight=10.0)
    assert got.item() == pytest.approx(0.5 * 10.0 * 4 * 5 * (0.25 + 1.0 + 4.0), rel=1e-6)
    got.backward()   # create_graph: the penalty trains D's weights (d/dw_c = weight * H * W * w_c)
    assert torch.allclose(conv.weight.grad.view(3), 10.0 * 20 * w)
    with pytest.raises(ValueError, match="require grad"):
        losses.r1_penalty(conv(x.detach()), x.detach(), 1.0)


def test_feature_matching_hand_value():
    real = [torch.zeros(1, 2, 2, 2), torch.ones(1, 1, 1, 1)]
    fake = [torch.full((1, 2, 2, 2), 0.5, requires_grad=True), torch.full((1, 1, 1, 1), 3.0, requires_grad=True)]
    got = losses.feature_matching_loss(real, fake)
    assert got.item() == pytest.approx((0.5 + 2.0) / 2)
    got.backward()
    assert torch.allclose(fake[0].grad, torch.full((1, 2, 2, 2), 0.5 / 8))
    with pytest.raises(ValueError, match="stage"):
        losses.feature_matching_loss(real, fake[:1])


def test_discriminator_diagnostics_hand_values():
    real = torch.tensor([2.0, -1.0, 3.0, 0.5])    # 3 of 4 judged real
    fake = torch.tensor([-2.0, 1.0])               # 1 of 2 judged fake
    d = losses.discriminator_diagnostics(real, fake)
    sig = lambda v: 1 / (1 + math.exp(-v))
    d_real = (sig(2) + sig(-1) + sig(3) + sig(0.5)) / 4
    d_fake = (sig(-2) + sig(1)) / 2
    assert d["d_acc_real"].item() == pytest.approx(0.75) and d["d_acc_fake"].item() == pytest.approx(0.5)
    assert d["d_real"].item() == pytest.approx(d_real, rel=1e-6)
    assert d["d_gap"].item() == pytest.approx(d_real - d_fake, rel=1e-5)


def test_final_loss_is_eq5():
    assert losses.final_loss(torch.tensor(0.3), torch.tensor(0.7), 0.5).item() == pytest.approx(0.65)


# ---------------------------------------------------------------- smoothness and the collapse detector
def test_smoothness_zero_for_constant_depth_and_scale_invariant():
    img = torch.rand(1, 3, 6, 6)
    assert losses.smoothness_loss(torch.full((1, 1, 6, 6), 7.0), img).item() == 0.0
    d = torch.rand(1, 1, 6, 6) + 1
    assert losses.smoothness_loss(d, img).item() == pytest.approx(losses.smoothness_loss(3 * d, img).item(), rel=1e-5)


def test_smoothness_hand_value_on_flat_image():
    img = torch.zeros(1, 3, 1, 3)   # no edges: weights exp(0) = 1
    depth = torch.tensor([1.0, 0.5, 0.25]).view(1, 1, 1, 3)   # disparity 1, 2, 4; mean 7/3
    disp = torch.tensor([1.0, 2.0, 4.0]) / (7 / 3)
    want = ((disp[1] - disp[0]).abs() + (disp[2] - disp[1]).abs()) / 2   # x term; no y neighbours
    assert losses.smoothness_loss(depth, img).item() == pytest.approx(want.item(), rel=1e-5)


def test_log_depth_spread_hand_value():
    depth = torch.tensor([1.0, math.e, 1.0, math.e]).view(1, 1, 2, 2)
    # logs 0, 1, 0, 1: unbiased std = sqrt(1/3)
    assert losses.log_depth_spread(depth).item() == pytest.approx(math.sqrt(1 / 3), rel=1e-6)
    assert losses.log_depth_spread(torch.full((2, 1, 3, 3), 5.0)).item() == pytest.approx(0.0, abs=1e-6)


def _motion(R: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
    """T_tgt_to_src (4, 4) of a source camera at centre ``c`` (target coordinates) with rotation ``R``
    (source-to-target): x_src = R^T (x_tgt - c)."""
    T = torch.eye(4)
    T[:3, :3], T[:3, 3] = R.T, -R.T @ c
    return T


def test_step_length_consistency_by_hand():
    """Frames at z = -1, 0 (target), +2 along the axis: steps 1 and 2, so |2 - 1| / mean(1, 2) = 2/3;
    evenly spaced frames give 0, whatever the rotations and the overall scale."""
    I3 = torch.eye(3)
    T = [_motion(I3, torch.tensor([0.0, 0, -1]))[None], _motion(I3, torch.tensor([0.0, 0, 2]))[None]]
    assert losses.step_length_consistency(T, 1).item() == pytest.approx(2 / 3, rel=1e-6)
    a = 0.3
    Ry = torch.tensor([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    even = [_motion(Ry.T, torch.tensor([-0.5, 0, -5.0]))[None], _motion(Ry, torch.tensor([0.5, 0, 5.0]))[None]]
    assert losses.step_length_consistency(even, 1).item() == pytest.approx(0.0, abs=1e-6)
    # 5 frames, target in the middle, centres at z = -3, -1, 0, 1, 4: steps 2, 1, 1, 3 -> (1 + 0 + 2) / 3 / 1.75
    T5 = [_motion(I3, torch.tensor([0.0, 0, z]))[None] for z in (-3.0, -1.0, 1.0, 4.0)]
    assert losses.step_length_consistency(T5, 2).item() == pytest.approx(1.0 / 1.75, rel=1e-6)
    # scale-free: no gradient along "every translation larger" (it must not pull the steps to zero)
    P = [t.clone().requires_grad_(True) for t in T]
    losses.step_length_consistency(P, 1).backward()
    radial = sum(float((p.grad[0, :3, 3] * p.detach()[0, :3, 3]).sum()) for p in P)
    assert abs(radial) < 1e-6 and any(float(p.grad.abs().sum()) > 0.1 for p in P)
    with pytest.raises(ValueError, match="2 sources"):
        losses.step_length_consistency(T[:1], 1)
