"""Tests of ganvo_lite.widgets: every explorer's render function and compute callback, against
independent computations (hand cases) or the library function it is a layer over; and the explorer's
static fallback (shown once, with readable text in place of the widget repr)."""
import math

import numpy as np
import pytest
import torch
from matplotlib.figure import Figure

from ganvo_lite import evaluation as ev
from ganvo_lite import geometry as geo
from ganvo_lite import losses, viz
from ganvo_lite import widgets as gw
from ganvo_lite.models import disparity_to_depth, tanh_to_disparity


def _scene(W=24, H=10, shift_px=2):
    """A textured source and the target it becomes under a pure x-translation (fronto-parallel plane)."""
    g = torch.Generator().manual_seed(0)
    src = torch.rand(1, 3, H, W, generator=g, dtype=torch.float64)
    fx, Z = 20.0, 4.0
    K = torch.tensor([[[fx, 0.0, W / 2 - 0.5], [0.0, fx, H / 2 - 0.5], [0.0, 0.0, 1.0]]], dtype=torch.float64)
    t = shift_px * Z / fx                    # u_s = u_t + fx t / Z: the target is the source shifted left
    tgt = torch.zeros_like(src)
    tgt[..., :W - shift_px] = src[..., shift_px:]
    depth = torch.full((1, 1, H, W), Z, dtype=torch.float64)
    return src, tgt, depth, K, t, shift_px


def test_warp_error_is_zero_at_the_true_pose_and_counts_only_valid_pixels():
    src, tgt, depth, K, t, shift = _scene()
    res = gw.warp_error(src, tgt, depth, K, [t, 0, 0, 0, 0, 0])
    assert res["l1"] < 1e-10
    # the right-most `shift` columns have nothing to sample: NaN in the error map
    assert np.isnan(res["error"][:, -shift:]).all() and np.isfinite(res["error"][:, :-shift]).all()
    assert res["out_of_view"] == pytest.approx(shift / src.shape[-1])      # those columns: out of view
    # a wrong pose: the error equals the hand-computed mean over the counted pixels
    wrong = gw.warp_error(src, tgt, depth, K, [0, 0, 0, 0, 0, 0])
    hand = (src - tgt).abs().mean(1)[0].numpy()
    assert wrong["l1"] == pytest.approx(hand.mean(), rel=1e-12)


def test_pose_warp_figure_shows_the_error_with_a_colour_bar():
    src, tgt, depth, K, t, _ = _scene()
    fig = gw.pose_warp_figure(src, tgt, depth, K, tx=t)
    assert isinstance(fig, Figure)
    titles = [ax.get_title() for ax in fig.axes]
    assert "|error|, mean L1 0.000" in titles
    assert any(ax.get_ylabel() == "|error|" for ax in fig.axes)  # the colour bar's label


def test_explorer_shows_the_controls_then_one_figure_that_a_move_replaces(monkeypatch):
    import IPython.display
    import ipywidgets as w

    shown, updates = [], []

    class Handle:                                                          # stands in for a DisplayHandle
        def update(self, obj):
            updates.append(obj)

    def fake_display(obj, raw=False, display_id=None):
        shown.append((obj, raw, display_id))
        return Handle() if display_id else None

    monkeypatch.setattr(IPython.display, "display", fake_display)
    calls = []

    def render(a, b):
        calls.append((a, b))
        return Figure()

    sliders = {"a": w.FloatSlider(value=0.5, min=0, max=1), "b": w.IntSlider(value=2, min=0, max=5)}
    assert gw.explorer(render, sliders) is None                           # nothing for a cell to print
    (bundle, raw, _), (fig, _, display_id) = shown                         # exactly two outputs
    assert raw and bundle["text/plain"] == gw.WIDGET_TEXT                  # controls first, readable text
    assert "application/vnd.jupyter.widget-view+json" in bundle
    assert isinstance(fig, Figure) and display_id is True and calls == [(0.5, 2)]   # the start figure below
    sliders["a"].value = 0.25                                              # a move redraws in place ...
    sliders["b"].value = 4
    assert calls == [(0.5, 2), (0.25, 2), (0.25, 4)]
    assert len(shown) == 2 and len(updates) == 2                           # ... with no new output
    assert all(isinstance(f, Figure) for f in updates)
    assert len(gw.WIDGET_TEXT) <= 110


def test_explorer_updates_the_same_display_in_a_real_kernel_shell():
    # through IPython's own display machinery: the move sends update_display_data for the start figure's id
    from IPython.core.interactiveshell import InteractiveShell
    import ipywidgets as w

    shell = InteractiveShell.instance()
    sent = []
    pub = shell.display_pub
    orig = pub.publish

    def publish(data, metadata=None, source=None, *, transient=None, update=False, **kw):
        sent.append(((transient or {}).get("display_id"), update))

    pub.publish = publish
    try:
        slider = w.FloatSlider(value=0.5, min=0, max=1)
        gw.explorer(lambda a: Figure(), {"a": slider})
        slider.value = 0.75
    finally:
        pub.publish = orig
    (controls_id, _), (fig_id, first_update), (moved_id, moved_update) = sent
    assert fig_id is not None and not first_update
    assert moved_id == fig_id and moved_update                              # the same output area, updated


def test_constant_motion_trajectory_hand_cases():
    # 1 m forward per frame: z = 0, 1, 2, ...
    straight = gw.constant_motion_trajectory([0, 0, 1.0, 0, 0, 0], num_frames=5)
    np.testing.assert_allclose(straight[:, :3, 3], [[0, 0, k] for k in range(5)], atol=1e-12)
    # a constant yaw (ry) of 2 pi / N with a constant step closes a regular N-gon
    n = 12
    loop = gw.constant_motion_trajectory([0, 0, 1.0, 0, 2 * math.pi / n, 0], num_frames=n + 1)
    np.testing.assert_allclose(loop[-1], np.eye(4), atol=1e-9)
    side = np.linalg.norm(np.diff(loop[:, :3, 3], axis=0), axis=1)
    np.testing.assert_allclose(side, 1.0, atol=1e-12)
    with pytest.raises(ValueError, match="num_frames"):
        gw.constant_motion_trajectory([0] * 6, num_frames=1)


def test_pose_trajectory_figure_draws_the_integrated_path():
    fig = gw.pose_trajectory_figure(tz=1.0, ry=0.05, num_frames=20)
    line = fig.axes[0].get_lines()[0]
    xz = viz.trajectory_xz(gw.constant_motion_trajectory([0, 0, 1.0, 0, 0.05, 0], 20))
    np.testing.assert_allclose(line.get_xdata(), xz[:, 0])
    np.testing.assert_allclose(line.get_ydata(), xz[:, 1])


def test_loss_along_pose_axis_matches_the_library_loss_and_is_lowest_at_the_truth():
    src, tgt, depth, K, t, _ = _scene()
    T = geo.pose_vec_to_mat(torch.tensor([[t, 0, 0, 0, 0, 0]], dtype=torch.float64))[:, None]   # (1,1,4,4)
    offs = [-0.2, 0.0, 0.2]
    lg = gw.loss_along_pose_axis(tgt, src[:, None], depth, K, T, "tx", offs)
    for off, value in zip(offs, lg):
        T_off = geo.pose_vec_to_mat(torch.tensor([[t + off, 0, 0, 0, 0, 0]], dtype=torch.float64))
        warped, valid = geo.inverse_warp(src, depth, T_off, K)
        assert value == pytest.approx(float(losses.view_reconstruction_loss(tgt, [warped], [valid])), rel=1e-12)
    assert lg[1] < 1e-10 < lg[0] and lg[1] < lg[2]
    with pytest.raises(ValueError, match="axis must be one of"):
        gw.loss_along_pose_axis(tgt, src[:, None], depth, K, T, "yaw", offs)
    fig = gw.loss_landscape_figure(tgt, src[:, None], depth, K, T, axis="tx", span=0.2, beta=0.5, l_d=0.1, steps=5)
    curves = fig.axes[0].get_lines()
    np.testing.assert_allclose(curves[1].get_ydata() - curves[0].get_ydata(), 0.05, atol=1e-12)  # beta * L_d


def test_tanh_depth_figure_maps_the_ends_of_tanh_to_the_depth_range():
    t = torch.linspace(-1, 1, 40).reshape(1, 1, 4, 10)
    fig = gw.tanh_depth_figure(t, min_depth=0.5, max_depth=50.0)
    curve = fig.axes[0].get_lines()[0].get_ydata()
    assert curve[0] == pytest.approx(50.0, rel=1e-6) and curve[-1] == pytest.approx(0.5, rel=1e-6)
    assert any(ax.get_ylabel() == "depth [m]" for ax in fig.axes[1:])     # colour bar in metres
    # a fixed logarithmic colour scale over log_range; the title gives the median depth
    fixed = gw.tanh_depth_figure(t, min_depth=0.5, max_depth=50.0, log_range=(0.1, 100.0))
    assert fixed.axes[1].get_images()[0].get_clim() == pytest.approx((0.1, 100.0))
    depth = disparity_to_depth(tanh_to_disparity(t, 0.5, 50.0), 0.5, 50.0)
    assert fixed.axes[1].get_title() == f"depth map: median {float(depth.median()):.2f} m"
    with pytest.raises(ValueError, match="min_depth < max_depth"):
        gw.tanh_depth_figure(t, 5.0, 1.0)


def test_training_curves_figure_and_live_training_with_a_fake_trainer():
    class FakeCfg:
        class train:
            collapse_spread = 0.3

    class FakeTrainer:
        cfg = FakeCfg
        step = 0
        history = []

        def fit(self, max_steps):
            while self.step < max_steps:
                self.step += 1
                if self.step % 2 == 0:
                    self.history.append({"step": self.step, "l_g": 1.0 / self.step, "depth_spread": 0.5})

    tr = FakeTrainer()
    figs = gw.live_training(tr, steps=7, every=3)
    assert tr.step == 7 and len(figs) == 3                                 # chunks end at 3, 6, 7
    l_g = figs[-1].axes[0].get_lines()[0]
    np.testing.assert_allclose(l_g.get_xdata(), [2, 4, 6])
    np.testing.assert_allclose(l_g.get_ydata(), [0.5, 0.25, 1 / 6])
    with pytest.raises(ValueError, match="history is empty"):
        gw.training_curves_figure([])


def test_sequence_figure_draws_the_aligned_prediction():
    gt = ev.constant_velocity_baseline(10)
    gt[:, 0, 3] = np.linspace(0, 2, 10)
    pred = gt.copy()
    pred[:, :3, 3] *= 0.25                                                 # right shape, wrong scale
    fig = gw.sequence_figure(gt, pred, align="scale", name="09")
    lines = fig.axes[0].get_lines()
    labels = [ln.get_label() for ln in lines]
    ours = lines[labels.index("ours (scale)")]
    np.testing.assert_allclose(ours.get_xdata(), gt[:, 0, 3], atol=1e-9)  # scale alignment recovers it
    np.testing.assert_allclose(ours.get_ydata(), gt[:, 2, 3], atol=1e-9)
    assert fig.axes[0].get_title() == "sequence 09"
