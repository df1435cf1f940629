"""Interactive explorers of the notebooks: thin ipywidgets layers over tested library functions.

Each explorer has two parts:

- a **render function** (plain Python: arrays in, a :class:`matplotlib.figure.Figure` out) that calls
  the library (``geometry.inverse_warp``, ``losses.view_reconstruction_loss``, ``evaluation.align_trajectory``,
  ...) and draws the result with :mod:`ganvo_lite.viz`; these are tested as functions in
  ``tests/test_widgets.py``;
- :func:`explorer`, which shows the controls and, below them, the render function's figure at the
  controls' start values; a move redraws that same figure in place. The start figure stays in the saved
  notebook, so nbval and a code host show a useful figure without a kernel.

The explorers import ipywidgets only inside :func:`explorer` / :func:`live_training`, so the library works
without it.
"""
from __future__ import annotations

from typing import Callable, Mapping, Sequence

import numpy as np
import torch
from matplotlib.figure import Figure

from . import evaluation as ev
from . import geometry as geo
from . import losses, viz
from .models import disparity_to_depth, tanh_to_disparity

__all__ = ["explorer", "warp_error", "pose_warp_figure", "drive_frame_figure", "tanh_depth_figure",
           "constant_motion_trajectory", "pose_trajectory_figure", "loss_along_pose_axis",
           "loss_landscape_figure", "training_curves_figure", "live_output", "live_training", "sequence_figure",
           "WIDGET_TEXT"]

#: the text a saved notebook shows in place of the controls when no kernel runs them
WIDGET_TEXT = "[explorer controls: run the cell in Jupyter to move them; the figure below is at the start values]"

POSE_NAMES = ("tx", "ty", "tz", "rx", "ry", "rz")


def explorer(render: Callable[..., Figure], controls: Mapping[str, object], text: str = WIDGET_TEXT,
             per_row: int = 3) -> None:
    """Show the controls, then ``render(**start values)`` in one output that every move redraws in place.

    The figure is displayed with a display id and a move replaces it (``DisplayHandle.update``), so a
    learner sees one figure per explorer, never a stale copy; a saved notebook keeps the start figure
    (readers without a kernel, nbval) and ``text`` where the controls are.

    Args:
        render: keyword arguments = the control names, returns a Figure.
        controls: name -> ipywidgets value widget (``FloatSlider``, ``Dropdown``, ...).
        text: what the saved notebook shows where the controls are (instead of a widget repr).
        per_row: controls per row above the figure.
    Returns nothing (so a notebook cell ending with it shows no widget repr); the controls passed in stay
    live and can be observed or moved by the caller.
    """
    import ipywidgets as w  # optional dependency, needed only where a notebook shows controls
    from IPython.display import display

    def values():
        return {k: c.value for k, c in controls.items()}

    widgets = list(controls.values())
    box = w.VBox([w.HBox(widgets[i:i + per_row]) for i in range(0, len(widgets), per_row)])
    bundle = box._repr_mimebundle_()
    bundle["text/plain"] = text                       # a readable line instead of "VBox(children=..."
    display(bundle, raw=True)                         # the controls, directly above their figure
    handle = display(render(**values()), display_id=True)   # the start figure, kept in the saved notebook

    def redraw(_change=None):
        handle.update(render(**values()))             # the same output area: no second copy

    for c in widgets:
        c.observe(redraw, names="value")


# ----------------------------------------------------------------------------- 00: drive scrubber
def drive_frame_figure(drive, index: int, max_depth: float = ev.DEPTH_CAP) -> Figure:
    """Frame ``index`` of a :class:`ganvo_lite.data.kitti.RawDrive`: image, ground-truth depth, top view.

    The depth panel is ``drive.depth(index)`` in metres (white: no measurement, e.g. sky); the top view
    is ``drive.poses()`` with the current camera marked.
    """
    from .fileio import read_png  # image reader of the data layer

    n = len(drive.frames)
    if not 0 <= index < n:
        raise ValueError(f"index must be in [0, {n}), got {index}")
    fig = Figure(figsize=(10.0, 2.3), dpi=viz.FIG_DPI, layout="constrained")   # 1000 px: the notebook's width
    ax_img, ax_d, ax_t = fig.subplots(1, 3, width_ratios=[3.2, 3.8, 1.4])
    ax_img.imshow(read_png(drive.image_path(index)))
    ax_img.set_title(f"frame {index} of {n}")      # the drive's name is long: the cell prints it
    ax_img.axis("off")
    if drive.has_depth(index):
        viz.depth_image(ax_d, drive.depth(index), vmax=max_depth, title="ground-truth depth (white: none)")
    else:
        ax_d.text(0.5, 0.5, "no ground-truth depth for this frame", ha="center", va="center")
        ax_d.axis("off")
    xz = viz.trajectory_xz(drive.poses())
    ax_t.plot(xz[:, 0], xz[:, 1], **viz.TRAJECTORY_STYLE["ground truth"])
    ax_t.plot(*xz[index], "o", color="tab:red")
    ax_t.set_aspect("equal", adjustable="datalim")
    ax_t.set(xlabel="x [m]", ylabel="z [m]", title="top view (red: here)")   # no legend over the small panel
    return fig


# ----------------------------------------------------------------------------- 01: pose sliders
def warp_error(src: torch.Tensor, tgt: torch.Tensor, depth: torch.Tensor, K: torch.Tensor,
               pose_vec: Sequence[float]) -> dict:
    """Warp ``src`` into the target view with ``depth`` and a pose vector; mean L1 error against ``tgt``.

    Args:
        src, tgt: ``(1, 3, H, W)`` images; depth: ``(1, 1, H, W)`` metres of the target, 0 = no depth;
        K: ``(1, 3, 3)``; pose_vec: 6 numbers ``[tx, ty, tz, rx, ry, rz]`` of ``T_tgt_to_src`` (euler).
    Returns:
        ``{"l1": float, "error": (H, W) with NaN where not counted, "warped": (1,3,H,W), "valid": (1,1,H,W),
        "out_of_view": float}``; counted pixels are valid in the warp (:func:`ganvo_lite.geometry.inverse_warp`)
        and have depth; ``out_of_view`` is the share of the target's pixels that have depth and land outside the
        source (pixels without depth, e.g. sky, are not counted as out of view).
    """
    T = geo.pose_vec_to_mat(torch.as_tensor(pose_vec, dtype=src.dtype).reshape(1, 6))
    warped, valid = geo.inverse_warp(src, depth, T, K)
    mask = (valid > 0) & (depth > 0)
    err = (warped - tgt).abs().mean(1, keepdim=True)
    l1 = err[mask].mean().item() if mask.any() else float("nan")
    return {"l1": l1, "error": torch.where(mask, err, torch.nan)[0, 0].numpy(), "warped": warped, "valid": valid,
            "out_of_view": float(((valid == 0) & (depth > 0)).float().mean())}


def pose_warp_figure(src, tgt, depth, K, tx=0.0, ty=0.0, tz=0.0, rx=0.0, ry=0.0, rz=0.0,
                     vmax_error: float = 0.3) -> Figure:
    """Render function of notebook 01's explorer: the warped source (black: out of view) and its error map."""
    res = warp_error(src, tgt, depth, K, [tx, ty, tz, rx, ry, rz])
    fig = Figure(figsize=(10.0, 2.0), dpi=viz.FIG_DPI, layout="constrained")
    a0, a1 = fig.subplots(1, 2)
    a0.imshow((res["warped"] * res["valid"])[0].permute(1, 2, 0).clamp(0, 1).numpy())
    a0.set_title(f"source warped into the target view ({res['out_of_view']:.0%} out of view)")
    a0.axis("off")
    viz.error_image(a1, res["error"], vmax=vmax_error, title=f"|error|, mean L1 {res['l1']:.3f}")
    return fig


# ----------------------------------------------------------------------------- 02: tanh -> depth
def tanh_depth_figure(t: torch.Tensor, min_depth: float = 0.1, max_depth: float = 100.0,
                      log_range: tuple[float, float] | None = None) -> Figure:
    """G's tanh output ``t (1,1,H,W)`` mapped to depth by ``tanh_to_disparity`` / ``disparity_to_depth``.

    Left: the map ``t -> depth`` for this range (log scale) with the values of ``t`` present; right: the
    depth map in metres with its median in the title; its colour bar runs from 0 to the map's largest depth,
    or, with ``log_range=(lo, hi)``, on a fixed logarithmic scale from ``lo`` to ``hi`` metres, so that a change
    of the range shows as a change of colour while the map's structure (depth ratios) stays readable.
    """
    if not 0 < min_depth < max_depth:
        raise ValueError(f"need 0 < min_depth < max_depth, got {min_depth}, {max_depth}")
    depth = disparity_to_depth(tanh_to_disparity(t, min_depth, max_depth), min_depth, max_depth)
    fig = Figure(figsize=(10.0, 2.4), dpi=viz.FIG_DPI, layout="constrained")
    a0, a1 = fig.subplots(1, 2, width_ratios=[1, 2.4])
    grid = torch.linspace(-1, 1, 201, dtype=torch.float64)
    a0.semilogy(grid, disparity_to_depth(tanh_to_disparity(grid, min_depth, max_depth), min_depth, max_depth),
                color="k", label="depth(t)")
    lo, hi = float(t.min()), float(t.max())
    a0.axvspan(lo, hi, color="tab:blue", alpha=0.25, label="t of this map")
    a0.set(xlabel="tanh output t", ylabel="depth [m]", title=f"range [{min_depth:g}, {max_depth:g}] m")
    a0.legend(loc="upper right", fontsize=9)
    title = f"depth map: median {float(depth.median()):.2f} m"
    if log_range is None:
        viz.depth_image(a1, depth[0, 0], vmax=float(depth.max()), title=title)
    else:
        from matplotlib.colors import LogNorm  # only for the fixed logarithmic scale

        im = a1.imshow(depth[0, 0].numpy(), cmap=viz.DEPTH_CMAP, norm=LogNorm(*log_range), interpolation="nearest")
        fig.colorbar(im, ax=a1, fraction=0.046, pad=0.02, label="depth [m] (log)")
        a1.set(xticks=[], yticks=[], title=title)
    return fig


# ----------------------------------------------------------------------------- 03: pose vector -> path
def constant_motion_trajectory(pose_vec: Sequence[float], num_frames: int = 50) -> np.ndarray:
    """Camera-to-world poses ``(num_frames, 4, 4)`` of a car repeating one relative motion every frame.

    ``pose_vec`` is the pose net's output for (target = frame i+1, source = frame i), i.e. frame i+1's
    pose in frame i, chained by :func:`ganvo_lite.evaluation.integrate_relative_poses`.
    """
    if num_frames < 2:
        raise ValueError(f"num_frames must be >= 2, got {num_frames}")
    T = geo.pose_vec_to_mat(torch.as_tensor(pose_vec, dtype=torch.float64).reshape(1, 6))[0].numpy()
    return ev.integrate_relative_poses(np.repeat(T[None], num_frames - 1, axis=0))


def pose_trajectory_figure(tx=0.0, ty=0.0, tz=1.0, rx=0.0, ry=0.0, rz=0.0, num_frames: int = 50,
                           reference=None) -> Figure:
    """Render function of notebook 03's explorer: the top view of :func:`constant_motion_trajectory`."""
    traj = constant_motion_trajectory([tx, ty, tz, rx, ry, rz], num_frames)
    gt = traj if reference is None else reference
    preds = {"ours (this pose vector)": traj} if reference is not None else {}
    fig = viz.plot_trajectories(gt, preds, title=f"{num_frames} frames of [{tx:.2f} {ty:.2f} {tz:.2f} | "
                                                 f"{rx:.3f} {ry:.3f} {rz:.3f}]", figsize=(4.8, 4.2))
    if reference is None:  # only our own curve: relabel the single line
        ax = fig.axes[0]
        ax.get_lines()[0].set_label("integrated path")
        ax.legend(loc="best", fontsize=9)
    return fig


# ----------------------------------------------------------------------------- 04: loss landscape
def loss_along_pose_axis(target: torch.Tensor, sources: torch.Tensor, depth: torch.Tensor, K: torch.Tensor,
                         T_tgt_to_src: torch.Tensor, axis: str, offsets: Sequence[float]) -> np.ndarray:
    """L_g (:func:`ganvo_lite.losses.view_reconstruction_loss`) when one pose parameter moves off its value.

    Args:
        target: ``(B,3,H,W)``; sources: ``(B,S,3,H,W)``; depth: ``(B,1,H,W)`` metres; K: ``(B,3,3)``;
        T_tgt_to_src: ``(B,S,4,4)`` the poses at offset 0; axis: one of ``tx ty tz rx ry rz``;
        offsets: values added to that parameter of every source's pose vector.
    Returns:
        ``(len(offsets),)`` L_g values.
    """
    if axis not in POSE_NAMES:
        raise ValueError(f"axis must be one of {POSE_NAMES}, got {axis!r}")
    B, S = sources.shape[:2]
    vec0 = geo.pose_mat_to_vec(T_tgt_to_src.reshape(B * S, 4, 4))
    j = POSE_NAMES.index(axis)
    out = []
    with torch.no_grad():
        for off in offsets:
            vec = vec0.clone()
            vec[:, j] += off
            T = geo.pose_vec_to_mat(vec).reshape(B, S, 4, 4)
            warped, valid = zip(*(geo.inverse_warp(sources[:, s], depth, T[:, s], K) for s in range(S)))
            out.append(float(losses.view_reconstruction_loss(target, list(warped), list(valid))))
    return np.asarray(out)


def loss_landscape_figure(target, sources, depth, K, T_tgt_to_src, axis: str = "tz", span: float = 0.5,
                          beta: float = 0.0, l_d: float = 0.0, steps: int = 21) -> Figure:
    """Render function of notebook 04's explorer: L_g (and ``L_g + beta * L_d``) along one pose axis.

    ``l_d`` is the adversarial term of the generator at this point (a constant along the axis: D sees the
    reconstruction, whose change with the pose this simple view leaves out), so ``beta`` lifts the curve
    without moving its minimum - the reason beta is balanced against L_g in the first place.
    """
    offsets = np.linspace(-span, span, steps)
    lg = loss_along_pose_axis(target, sources, depth, K, T_tgt_to_src, axis, offsets)
    fig = Figure(figsize=(5.6, 3.0), dpi=viz.FIG_DPI, layout="constrained")
    ax = fig.subplots()
    ax.plot(offsets, lg, "o-", ms=3, color=viz.TRAJECTORY_STYLE["ours"]["color"], label="L_g")
    if beta > 0:
        ax.plot(offsets, lg + beta * l_d, "--", color=viz.TRAJECTORY_STYLE["other"]["color"],
                label=f"L_g + beta L_d (beta {beta:.2f})")
    ax.axvline(0.0, color="k", lw=0.8, label="ground-truth pose")
    ax.set(xlabel=f"offset added to {axis} [{'m' if axis.startswith('t') else 'rad'}]", ylabel="loss",
           title=f"loss along {axis}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=9)
    return fig


# ----------------------------------------------------------------------------- 05: live curves
def training_curves_figure(history: Sequence[Mapping], collapse_spread: float | None = None) -> Figure:
    """L_g (and the GAN terms when logged) and the log-depth spread against the step, from ``Trainer.history``."""
    if len(history) == 0:
        raise ValueError("history is empty: train a few steps first")
    steps = [r["step"] for r in history]
    fig = Figure(figsize=(10.0, 3.0), dpi=viz.FIG_DPI, layout="constrained")
    a0, a1, a2 = fig.subplots(1, 3)
    # legends below the axes: L_g falls from the top left, where a legend inside would cover it
    below = dict(loc="upper center", bbox_to_anchor=(0.5, -0.22), fontsize=9, ncols=2, frameon=False)
    a0.plot(steps, [r["l_g"] for r in history], label="L_g")
    if "l_adv" in history[-1]:
        a0.plot(steps, [r.get("l_adv", np.nan) * r.get("beta", np.nan) for r in history], label="beta * L_d (G)")
    a0.set(title="generator-side losses", xlabel="step")
    a0.legend(**below)
    if "d_real" in history[-1]:
        a1.plot(steps, [r.get("d_real", np.nan) for r in history], label="D(real)")
        a1.plot(steps, [r.get("d_fake", np.nan) for r in history], label="D(reconstructed)")
        a1.legend(**below)
    else:
        a1.text(0.5, 0.5, "GAN term off:\nno discriminator", ha="center", va="center", transform=a1.transAxes)
    a1.set(title="discriminator outputs", xlabel="step")
    a2.plot(steps, [r["depth_spread"] for r in history], label="spread")
    if collapse_spread is not None:
        a2.axhline(collapse_spread, color="tab:red", ls="--", lw=1, label="collapse guard")
    a2.set(title="log-depth spread", xlabel="step")
    a2.legend(**below)
    return fig


def live_output(text: str = "[live training curves: drawn here while the cell runs in Jupyter; "
                                 "the final curves are the figure below]"):
    """Display and return an ``ipywidgets.Output`` for :func:`live_training` (readable text without a kernel)."""
    import ipywidgets as w  # optional dependency, only for the live view
    from IPython.display import display

    out = w.Output()
    bundle = out._repr_mimebundle_()
    bundle["text/plain"] = text
    display(bundle, raw=True)
    return out


def live_training(trainer, steps: int, every: int = 10, out=None) -> list[Figure]:
    """Train ``trainer`` to step ``steps`` in chunks of ``every`` steps, redrawing the curves after each chunk.

    Bounded by steps (never by time): ``trainer.fit(max_steps=...)`` is called with step targets
    ``every, 2 every, ..., steps``. With ``out`` (an ``ipywidgets.Output``, :func:`live_output`) each
    chunk's :func:`training_curves_figure` replaces the previous one there. Returns the figures, one per chunk.
    """
    if every < 1:
        raise ValueError(f"every must be >= 1, got {every}")
    figs = []
    while trainer.step < steps:
        trainer.fit(max_steps=min(steps, trainer.step + every))
        if trainer.history:
            fig = training_curves_figure(trainer.history, trainer.cfg.train.collapse_spread)
            figs.append(fig)
            if out is not None:
                from IPython.display import display  # only with an Output to draw into

                with out:
                    out.clear_output(wait=True)
                    display(fig)
    return figs


# ----------------------------------------------------------------------------- 06: sequence viewer
def sequence_figure(gt_poses, pred_poses, align: str = "scale", name: str = "",
                    baseline: bool = True) -> Figure:
    """Top view of one held-out sequence: ground truth, our prediction aligned by ``align``
    (:func:`ganvo_lite.evaluation.align_trajectory`) and, optionally, the straight constant-speed baseline."""
    preds = {f"ours ({align})": ev.align_trajectory(gt_poses, pred_poses, align)}
    if baseline:
        preds["straight, constant speed"] = ev.align_trajectory(
            gt_poses, ev.constant_velocity_baseline(len(gt_poses)), align)
    return viz.plot_trajectories(gt_poses, preds, title=f"sequence {name}" if name else None, figsize=(4.8, 4.4))
