"""Tests of ganvo_lite.viz: colour maps by hand, figure contents, no global pyplot state."""
import numpy as np
import pytest
import torch
from matplotlib import colormaps
from matplotlib.figure import Figure

from ganvo_lite import evaluation as ev
from ganvo_lite import viz


def test_colorize_depth_values_and_invalid_pixels():
    depth = np.array([[0.5, 1.0], [2.0, 0.0]])  # inverse depth 2, 1, 0.5, (invalid)
    rgb = viz.colorize_depth(depth, vmax_disp=2.0)
    assert rgb.shape == (2, 2, 3) and rgb.dtype == np.uint8
    cm = colormaps["magma"]
    # disparity / vmax = 1, 0.5, 0.25 -> colour map entries (rounded to uint8)
    for (i, j), x in {(0, 0): 1.0, (0, 1): 0.5, (1, 0): 0.25}.items():
        np.testing.assert_array_equal(rgb[i, j], np.round(np.array(cm(x)[:3]) * 255).astype(np.uint8))
    np.testing.assert_array_equal(rgb[1, 1], [0, 0, 0])


def test_colorize_depth_default_range_and_torch():
    depth = torch.linspace(1.0, 50.0, 200).reshape(1, 10, 20)
    rgb = viz.colorize_depth(depth)
    assert rgb.shape == (10, 20, 3)
    # near is brighter than far with magma
    assert int(rgb[0, 0].sum()) > int(rgb[-1, -1].sum())
    # the 95th percentile of inverse depth and everything nearer saturate at the top colour
    top = np.round(np.array(colormaps["magma"](1.0)[:3]) * 255).astype(np.uint8)
    np.testing.assert_array_equal(rgb[0, 0], top)
    with pytest.raises(ValueError, match="depth must be an"):
        viz.colorize_depth(np.ones((2, 3, 4)))


def test_plot_trajectories_draws_xz_plane():
    gt = ev.constant_velocity_baseline(10)
    gt[:, 0, 3] = np.linspace(0, 3, 10)
    pred = gt[:, :3, 3] * [1.0, 5.0, 0.5]  # positions form
    fig = viz.plot_trajectories(gt, {"ours": pred}, title="seq 09")
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    lines = ax.get_lines()
    np.testing.assert_allclose(lines[0].get_xdata(), gt[:, 0, 3])
    np.testing.assert_allclose(lines[0].get_ydata(), gt[:, 2, 3])
    np.testing.assert_allclose(lines[-1].get_ydata(), 0.5 * gt[:, 2, 3])
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "z [m]"
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["ground truth", "ours"]


def test_depth_grid_layout_and_colorbars():
    imgs = [torch.rand(3, 16, 48) for _ in range(2)]
    preds = [np.full((8, 24), 5.0), np.full((8, 24), 9.0)]
    gts = [np.full((16, 48), 6.0), np.zeros((16, 48))]
    fig = viz.depth_grid(imgs, preds, gts, titles=["a", "b"])
    panels = [ax for ax in fig.axes if ax.get_images()]
    assert len(panels) == 2 * 3                      # image / prediction / truth per row
    assert len(fig.axes) == 2 * 3 + 2 * 2            # + one colour bar per depth panel
    assert [ax.get_title() for ax in panels[:3]] == ["image", "predicted depth [m] (median-scaled)",
                                                      "ground-truth depth [m]"]
    # shown as the evaluation sees it: 5 m everywhere times median(gt)/median(pred) = 6/5
    np.testing.assert_allclose(panels[1].get_images()[0].get_array(), 6.0)
    # row 1 has no valid truth: the raw prediction is shown
    np.testing.assert_allclose(panels[4].get_images()[0].get_array(), 9.0)
    # prediction and truth of a row share the colour range: row 0 from the truth (6 m)
    assert panels[1].get_images()[0].get_clim() == pytest.approx((0.0, 6.0))
    assert panels[2].get_images()[0].get_clim() == pytest.approx((0.0, 6.0))
    # no ground truth in row 1: the cap is the range, and invalid truth is masked
    assert panels[4].get_images()[0].get_clim() == pytest.approx((0.0, 80.0))
    assert np.ma.getmaskarray(panels[5].get_images()[0].get_array()).all()
    assert panels[0].get_ylabel() == "a"
    fig2 = viz.depth_grid(imgs[:1], preds[:1])
    assert len([ax for ax in fig2.axes if ax.get_images()]) == 2
    assert fig2.axes[1].get_title() == "predicted depth [m]"
    with pytest.raises(ValueError, match="same length"):
        viz.depth_grid(imgs, preds[:1])


def test_error_map_shows_abs_rel():
    gt = np.array([[1.0, 2.0], [4.0, 0.0]])
    pred = np.array([[0.5, 1.0], [1.5, 7.0]])  # abs rel per pixel after scaling by 2: 0, 0, 1/4
    fig = viz.error_map(gt, pred, crop=None)
    ax = fig.axes[0]
    shown = ax.get_images()[0].get_array()
    np.testing.assert_allclose(shown.filled(-1), [[0, 0], [0.25, -1]])
    assert ax.get_title() == "abs rel error (mean 0.083)"  # 1/12, equals evaluate_depth's abs_rel


def test_library_does_not_touch_pyplot_figures():
    import matplotlib.pyplot as plt

    before = plt.get_fignums()
    viz.plot_trajectories(ev.constant_velocity_baseline(3))
    assert plt.get_fignums() == before


def test_course_style_is_readable_and_depth_image_has_a_metre_colour_bar():
    import matplotlib.pyplot as plt

    old = dict(plt.rcParams)
    try:
        viz.use_course_style()
        assert plt.rcParams["figure.dpi"] >= 100 and plt.rcParams["font.size"] >= 10
    finally:
        plt.rcParams.update(old)
    fig = Figure(dpi=viz.FIG_DPI)
    ax = fig.add_subplot()
    d = np.array([[1.0, 2.0], [0.0, 4.0]])
    im = viz.depth_image(ax, d, vmax=5.0)
    assert im.get_cmap().name.startswith(viz.DEPTH_CMAP) and im.get_clim() == (0.0, 5.0)
    assert bool(im.get_array().mask[1, 0]) and not im.get_array().mask[0, 0]   # no depth: masked (white)
    assert fig.axes[-1].get_ylabel() == "depth [m]"
    im_e = viz.error_image(fig.add_subplot(), np.array([[0.1, np.nan]]), vmax=0.3)
    assert im_e.get_cmap().name.startswith(viz.ERROR_CMAP) and bool(im_e.get_array().mask[0, 1])


def test_learning_curves_figure_draws_each_run_against_the_step():
    # two runs, steps given out of order and as strings (as the JSON stores them); pose panels show the
    # mean of routes 09 and 10, computed here by hand
    def entry(abs_rel, t09, t10):
        return {"abs_rel": abs_rel, "a1": 1 - abs_rel, "09": {"t_err": t09}, "10": {"t_err": t10}}
    runs = {"A": {"2000": entry(0.2, 10.0, 30.0), "1000": entry(0.3, 40.0, 60.0)},
            "B": {"1000": entry(0.25, 5.0, 7.0)}}
    panels = [("abs_rel", "abs_rel", 0.15), ("t_err", "t_err", None, True)]
    fig = viz.learning_curves_figure(runs, panels=panels)
    ax_depth, ax_pose = fig.axes[0], fig.axes[1]
    a, b = ax_depth.get_lines()[:2]
    assert list(a.get_xdata()) == [1000, 2000] and list(a.get_ydata()) == [0.3, 0.2]
    assert list(b.get_xdata()) == [1000] and list(b.get_ydata()) == [0.25]
    assert ax_depth.get_lines()[2].get_ydata()[0] == 0.15          # the dashed target
    assert list(ax_pose.get_lines()[0].get_ydata()) == [50.0, 20.0]
    assert len(ax_pose.get_lines()) == 2                             # no target line when None
    assert ax_depth.get_yscale() == "linear" and ax_pose.get_yscale() == "log"
    assert not fig.axes[2].get_visible()                             # the unused third panel
    with pytest.raises(ValueError, match="empty"):
        viz.learning_curves_figure({})
