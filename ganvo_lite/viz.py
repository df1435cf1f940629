"""Figures for depth and trajectories (matplotlib; every function returns a Figure, none calls ``show``).

One look across the course: :func:`use_course_style` (called once in every notebook's set-up cell) sets
a readable resolution and font, and the colour maps below are the only ones the course uses - depth in
metres (:data:`DEPTH_CMAP`, near = bright), errors (:data:`ERROR_CMAP`) and the trajectory styles
(:data:`TRAJECTORY_STYLE`: ground truth black, ours blue, baselines grey/orange).

- :func:`depth_image`, :func:`error_image`: one depth map in metres / one error map drawn into an Axes,
  with its colour bar.

- :func:`colorize_depth`: depth -> uint8 RGB through a colour map of inverse depth (near = bright).
- :func:`plot_trajectories`: top view (x-z plane of the camera frame) of predictions vs ground truth,
  like Fig. 3 of the GANVO paper.
- :func:`depth_grid`: rows of image / predicted depth / ground-truth depth with colour bars (Fig. 4).
- :func:`error_map`: per-pixel absolute relative error of a prediction.
- :func:`learning_curves_figure`: held-out measures of kept checkpoints against the training step
  (``data/results/learning_curves.json``), one line per run, the targets dashed.
"""
from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np
from matplotlib import colormaps
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from . import evaluation as ev
from .results import TARGETS

DEFAULT_CMAP = "magma"     #: inverse-depth colour map (monodepth2's choice: near bright, far dark)
DEPTH_CMAP = "magma_r"     #: depth in metres: the same look as DEFAULT_CMAP on inverse depth (near bright)
ERROR_CMAP = "viridis"     #: per-pixel errors (|g - p| / g, photometric |error|): dark = small
TRAJECTORY_STYLE = {       #: matplotlib styles of the trajectory roles, the same in every figure
    "ground truth": dict(color="black", ls="-", lw=2.0),
    "ours": dict(color="tab:blue", ls="--", lw=1.6),
    "baseline": dict(color="tab:gray", ls=":", lw=1.4),
    "other": dict(color="tab:orange", ls="-.", lw=1.4),
}
DISPARITY_PERCENTILE = 95  #: upper end of the colour range = this percentile of inverse depth
FIG_DPI = 100              #: readable figures; the committed PNGs stay small because the figures are small

__all__ = ["colorize_depth", "plot_trajectories", "depth_grid", "error_map", "trajectory_xz", "depth_image", "error_image",
           "learning_curves_figure", "CURVE_PANELS", "use_course_style", "DEPTH_CMAP", "ERROR_CMAP", "TRAJECTORY_STYLE"]

#: rcParams of :func:`use_course_style` (tested: dpi >= 100, titles and labels readable)
COURSE_RC = {"figure.dpi": FIG_DPI, "savefig.dpi": FIG_DPI, "font.size": 10, "axes.titlesize": 10,
             "axes.labelsize": 10, "legend.fontsize": 9, "xtick.labelsize": 9, "ytick.labelsize": 9,
             "image.cmap": DEPTH_CMAP, "figure.autolayout": False}


JPEG_QUALITY = 88  #: inline figures as JPEG: 3-5x smaller than PNG for the photo-like panels of the course


def use_course_style() -> None:
    """Set the course's figure style on pyplot (resolution, fonts, default image colour map).

    Called once in every notebook's set-up cell; figures made with :class:`matplotlib.figure.Figure`
    by this module use :data:`FIG_DPI` themselves. Inside IPython the inline figures are stored as JPEG
    (:data:`JPEG_QUALITY`) so the committed notebooks stay small; nbval does not compare images.
    """
    import matplotlib.pyplot as plt  # pyplot only where a notebook asks for its global style

    plt.rcParams.update(COURSE_RC)
    try:  # IPython and matplotlib-inline come with Jupyter; outside a kernel there is nothing to set
        from IPython import get_ipython
        from matplotlib_inline.backend_inline import set_matplotlib_formats
    except ImportError:
        return
    if get_ipython() is not None:
        set_matplotlib_formats("jpeg", pil_kwargs={"quality": JPEG_QUALITY})


def _np(x, name: str) -> np.ndarray:
    """numpy / torch / list -> float64 ndarray (torch tensors are detached and moved to the CPU)."""
    if hasattr(x, "detach"):
        x = x.detach().cpu().double().numpy()
    try:
        return np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be an array of numbers, got {type(x).__name__}") from exc


def _depth2d(depth, name: str) -> np.ndarray:
    d = _np(depth, name)
    shape = d.shape
    while d.ndim > 2 and d.shape[0] == 1:
        d = d[0]
    if d.ndim != 2:
        raise ValueError(f"{name} must be an (H, W) depth map, got shape {shape}")
    return d


def _image_rgb(img, name: str) -> np.ndarray:
    """(H, W, 3) float in [0, 1] from (3, H, W) / (H, W, 3) float or uint8."""
    a = _np(img, name) if not (isinstance(img, np.ndarray) and img.dtype == np.uint8) else img / 255.0
    if a.ndim == 4 and a.shape[0] == 1:
        a = a[0]
    if a.ndim == 3 and a.shape[0] == 3 and a.shape[2] != 3:
        a = a.transpose(1, 2, 0)
    if a.ndim != 3 or a.shape[2] != 3:
        raise ValueError(f"{name} must be (3, H, W) or (H, W, 3), got shape {a.shape}")
    return np.clip(a, 0.0, 1.0)


def colorize_depth(depth, cmap: str = DEFAULT_CMAP, vmax_disp: float | None = None) -> np.ndarray:
    """Depth map -> ``(H, W, 3)`` uint8 RGB, coloured by inverse depth (so near structure stands out).

    The colour range is ``[0, vmax_disp]`` of ``1 / depth``; by default ``vmax_disp`` is the
    95th percentile of the valid inverse depths (robust to a few very near pixels). Pixels with
    depth <= 0 or non-finite (no measurement) are black.

    Args:
        depth: ``(H, W)`` (or ``(1, H, W)``) depth in metres, numpy or torch.
    """
    d = _depth2d(depth, "depth")
    valid = np.isfinite(d) & (d > 0)
    disp = np.zeros_like(d)
    disp[valid] = 1.0 / d[valid]
    if vmax_disp is None:
        vmax_disp = float(np.percentile(disp[valid], DISPARITY_PERCENTILE)) if valid.any() else 1.0
    vmax_disp = vmax_disp if vmax_disp > 0 else 1.0
    rgb = colormaps[cmap](np.clip(disp / vmax_disp, 0.0, 1.0))[..., :3]
    rgb[~valid] = 0.0
    return (rgb * 255.0 + 0.5).astype(np.uint8)


def trajectory_xz(traj) -> np.ndarray:
    """``(M, 2)`` top-view coordinates (x, z) of ``(M, 4, 4)`` / ``(M, 3, 4)`` poses or ``(M, 3)`` positions."""
    a = _np(traj, "traj")
    if a.ndim == 3:
        if a.shape[1:] not in ((4, 4), (3, 4)):
            raise ValueError(f"traj must be (M, 4, 4) / (M, 3, 4) poses or (M, 3) positions, got shape {a.shape}")
        a = a[:, :3, 3]
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"traj must be (M, 4, 4) poses or (M, 3) positions, got shape {a.shape}")
    return a[:, [0, 2]]


def plot_trajectories(gt, preds: Mapping[str, object] | None = None, title: str | None = None,
                      ax=None, figsize=(4.5, 4.5)) -> Figure:
    """Top view of trajectories (x right, z forward of the first camera), like Fig. 3 of the paper.

    Args:
        gt: ground truth, ``(M, 4, 4)`` poses or ``(M, 3)`` positions (metres).
        preds: name -> trajectory in the same form (already aligned, e.g. ``evaluation.align_trajectory``).
        ax: draw into this Axes instead of a new figure.
    Returns:
        the Figure.
    """
    if ax is None:
        fig = Figure(figsize=figsize, dpi=FIG_DPI)
        ax = fig.add_subplot(1, 1, 1)
    else:
        fig = ax.figure
    g = trajectory_xz(gt)
    ax.plot(g[:, 0], g[:, 1], label="ground truth", **TRAJECTORY_STYLE["ground truth"])
    ax.plot(g[:1, 0], g[:1, 1], "ko", ms=5)
    n_ours = 0
    for name, traj in (preds or {}).items():
        p = trajectory_xz(traj)
        if name.startswith("ours"):
            # a second curve of our own (another alignment) keeps the blue family, drawn solid and lighter
            style = dict(TRAJECTORY_STYLE["ours"], **({} if n_ours == 0 else dict(color="tab:cyan", ls="-")))
            n_ours += 1
        else:
            style = TRAJECTORY_STYLE["baseline" if _is_baseline(name) else "other"]
        ax.plot(p[:, 0], p[:, 1], label=name, **style)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    if title:
        ax.set_title(title)
    return fig


def _is_baseline(name: str) -> bool:
    return any(w in name.lower() for w in ("straight", "constant", "zero", "baseline", "untrained"))


def depth_image(ax, depth, vmax: float | None = None, title: str | None = None, label: str = "depth [m]",
                mask_invalid: bool = True):
    """Draw an ``(H, W)`` depth map in metres into ``ax`` with a colour bar (:data:`DEPTH_CMAP`).

    Pixels without depth (0 or non-finite) are masked and drawn white, so "no measurement" (e.g. the sky
    of ground truth) is never mistaken for "far". ``vmax`` defaults to the 99th percentile of the valid
    depths. Returns the ``AxesImage``.
    """
    d = _depth2d(depth, "depth")
    valid = np.isfinite(d) & (d > 0)
    if vmax is None:
        vmax = float(np.percentile(d[valid], 99)) if valid.any() else 1.0
    cm = colormaps[DEPTH_CMAP].with_extremes(bad="white")
    data = np.ma.masked_where(~valid, d) if mask_invalid else d
    im = ax.imshow(data, cmap=cm, vmin=0.0, vmax=vmax, interpolation="nearest")
    return _panel_with_colorbar(ax, im, label, title)


def _panel_with_colorbar(ax, im, label: str, title: str | None):
    """The common finish of a map panel: a colour bar labelled ``label``, no ticks, the title."""
    ax.figure.colorbar(im, ax=ax, fraction=0.046, pad=0.02, label=label)
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title)
    return im


def error_image(ax, err, vmax: float = 0.3, title: str | None = None, label: str = "|error|"):
    """Draw an ``(H, W)`` error map into ``ax`` with a colour bar (:data:`ERROR_CMAP`, NaN = white).

    Returns the ``AxesImage``.
    """
    e = _depth2d(err, "err")
    cm = colormaps[ERROR_CMAP].with_extremes(bad="white")
    im = ax.imshow(np.ma.masked_invalid(e), cmap=cm, norm=Normalize(0.0, vmax), interpolation="nearest")
    return _panel_with_colorbar(ax, im, label, title)


def depth_grid(images: Sequence, pred_depths: Sequence, gt_depths: Sequence | None = None,
               titles: Sequence[str] | None = None, max_depth: float = ev.DEPTH_CAP,
               cmap: str = DEPTH_CMAP, width: float = 9.0, median_scaling: bool = True) -> Figure:
    """Rows of image / predicted depth / ground-truth depth with colour bars (like Fig. 4 of the paper).

    Depth panels show metres on a common scale ``[0, vmax]`` per row (vmax = 99th percentile of the
    valid ground truth, at most ``max_depth``; ``max_depth`` without ground truth) so prediction and
    truth read against the same bar; invalid ground truth (0) is masked. With ``median_scaling`` (and
    ground truth) the prediction is shown times ``median(gt) / median(pred)`` over the valid pixels, as
    the evaluation sees it; a monocular network's raw scale is arbitrary.

    Args:
        images: list of ``(3, H, W)`` / ``(H, W, 3)`` images in [0, 1] (or uint8).
        pred_depths: list of ``(H, W)`` depth maps (any size; shown as given).
        gt_depths: optional list of ``(H', W')`` ground-truth maps, 0 = no measurement.
        titles: optional row labels.
    """
    n = len(images)
    if len(pred_depths) != n or (gt_depths is not None and len(gt_depths) != n):
        raise ValueError(f"images, pred_depths and gt_depths must have the same length, got {n}, "
                         f"{len(pred_depths)}, {None if gt_depths is None else len(gt_depths)}")
    if n == 0:
        raise ValueError("images is empty")
    cols = 2 if gt_depths is None else 3
    img0 = _image_rgb(images[0], "images[0]")
    row_h = width / cols * img0.shape[0] / img0.shape[1] + 0.45
    fig = Figure(figsize=(width, row_h * n), dpi=FIG_DPI, layout="constrained")
    axes = np.asarray(fig.subplots(n, cols, squeeze=False))
    for i in range(n):
        pred = _depth2d(pred_depths[i], f"pred_depths[{i}]")
        vmax = max_depth
        panels = [("image", _image_rgb(images[i], f"images[{i}]"), None),
                  ("predicted depth [m]", np.ma.masked_invalid(pred), pred)]
        if gt_depths is not None:
            gt = _depth2d(gt_depths[i], f"gt_depths[{i}]")
            valid = gt > 0
            vmax = float(min(max_depth, np.percentile(gt[valid], 99))) if valid.any() else max_depth
            if median_scaling and valid.any():
                resized = ev.resize_depth(pred, gt.shape)
                med = np.median(resized[valid])
                if med > 0:
                    pred = pred * (np.median(gt[valid]) / med)
                    panels[1] = ("predicted depth [m] (median-scaled)", np.ma.masked_invalid(pred), pred)
            panels.append(("ground-truth depth [m]", np.ma.masked_where(~valid, gt), gt))
        for j, (name, data, raw) in enumerate(panels):
            ax = axes[i, j]
            if raw is None:
                ax.imshow(data)
            else:
                im = ax.imshow(data, cmap=cmap, vmin=0.0, vmax=vmax, interpolation="nearest")
                fig.colorbar(im, ax=ax, fraction=0.046, pad=0.02, label="m")
            ax.set_xticks([])
            ax.set_yticks([])
            if i == 0:
                ax.set_title(name, fontsize=9)
        if titles is not None:
            axes[i, 0].set_ylabel(titles[i], fontsize=8)
    return fig


def error_map(gt, pred, cap: float = ev.DEPTH_CAP, median_scaling: bool = True, crop: str | None = "garg",
              vmax: float = 0.5, title: str | None = None, figsize=(6.0, 2.4)) -> Figure:
    """Absolute relative error ``|g - p| / g`` per evaluated pixel, with a colour bar.

    Same protocol as :func:`ganvo_lite.evaluation.evaluate_depth` (resize, crop, median scaling,
    clamp); pixels that are not evaluated are left white. The title states the mean (= abs_rel).
    """
    err = ev.depth_error_image(gt, pred, cap=cap, median_scaling=median_scaling, crop=crop)
    fig = Figure(figsize=figsize, dpi=FIG_DPI, layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    cm = colormaps[ERROR_CMAP].with_extremes(bad="white")
    im = ax.imshow(np.ma.masked_invalid(err), cmap=cm, norm=Normalize(0.0, vmax), interpolation="nearest")
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.02, label="|g - p| / g")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title or f"abs rel error (mean {np.nanmean(err):.3f})", fontsize=9)
    return fig


_TARGET = {key: bound for key, *_, bound in TARGETS}  # measure -> the committed model's target
#: panels of :func:`learning_curves_figure`: (measure, title, target[, log y axis]); the targets are
#: ``results.TARGETS``; the route measures on a log axis, where an early checkpoint can be 50x the target
CURVE_PANELS = (("abs_rel", "abs_rel (lower is better)", _TARGET["abs_rel"]),
                ("a1", "a1 (higher is better)", _TARGET["a1"]),
                ("ate_over_prior", "5-frame ATE / straight prior (log)", _TARGET["ate_over_prior"], True),
                ("yaw_corr", "yaw correlation", _TARGET["yaw_corr"]),
                ("worst_drift_pct", "worst heading drift, % of turning (log)", _TARGET["worst_drift_pct"], True),
                ("t_err", "t_err, % (log)", _TARGET["t_err"], True))
#: the figure's default title
CURVES_TITLE = ("held-out measures of the kept checkpoints (dashed: the targets set for the committed model; "
                "pose: mean of routes 09 and 10)")
ROUTES = ("09", "10")  #: the held-out routes whose mean a pose panel shows


def learning_curves_figure(runs: Mapping[str, Mapping[str, Mapping]], panels: Sequence = CURVE_PANELS,
                           title: str | None = CURVES_TITLE) -> Figure:
    """Held-out measures of kept checkpoints against the step (log axis), one line per run.

    Args:
        runs: label -> ``{step (str or int): entry}`` with an entry as ``learning_curves.json`` stores it:
            depth measures at the top level (``abs_rel``, ``a1``), pose measures per route
            (``entry["09"]["t_err"]``); a pose panel shows the mean of routes 09 and 10.
        panels: (measure, title, target or None[, log y axis]) per panel, drawn on a grid of three columns.
    Returns:
        the Figure; each Axes holds one line per run (x: steps in increasing order) and the dashed target.
    """
    if not runs:
        raise ValueError("runs is empty: no learning curve to draw")
    rows = -(-len(panels) // 3)
    fig = Figure(figsize=(10, 2.6 * rows), dpi=FIG_DPI, layout="constrained")
    axes = np.asarray(fig.subplots(rows, 3, squeeze=False))
    all_steps = sorted({int(s) for steps in runs.values() for s in steps})
    for ax, (key, panel_title, target, *log_y) in zip(axes.flat, panels):
        for label, steps in runs.items():
            order = sorted(steps, key=int)
            if key in steps[order[0]]:
                y = [steps[s][key] for s in order]
            else:  # a pose measure: the mean over the routes
                y = [float(np.mean([steps[s][r][key] for r in ROUTES])) for s in order]
            ax.plot([int(s) for s in order], y, marker="o", ms=3, label=label)
        if target is not None:
            ax.axhline(target, color="0.5", ls="--", lw=1)
        ax.set_xscale("log")
        if log_y and log_y[0]:
            ax.set_yscale("log")
        ticks = [t for t in (1000, 2000, 5000, 10000, 20000, 50000) if all_steps[0] <= t <= all_steps[-1]]
        ax.set_xticks(ticks, [f"{t // 1000}k" for t in ticks])
        ax.minorticks_off()
        ax.set_title(panel_title, fontsize=10)
        ax.set_xlabel("step")
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=8, loc="upper right")
    if title:
        fig.suptitle(title, fontsize=9)
    return fig
