"""The evaluation of a checkpoint: GANVO's Table II (depth) and Table I (pose), as numbers, tables and files.

:func:`evaluate_checkpoint` is the whole pipeline (``python -m ganvo_lite evaluate`` is argument parsing plus
this call). It is made of pieces that can be read and called one at a time:

- depth: :func:`load_depth_split` (the split's frames), :func:`split_ground_truth` (one ground-truth map a
  frame), :func:`evaluate_depth_task` (predict, score, baseline) -> :class:`DepthEvaluation`;
- pose: :func:`evaluate_sequence` (one odometry sequence: the net's windows, the ATE, the devkit errors,
  yaw, the baselines, optionally the photometric refinement) -> :class:`SequenceEvaluation`;
  :func:`evaluate_pose_task` (every sequence) -> :class:`PoseEvaluation`;
- tables: :func:`depth_tables`, :func:`pose_tables` (the text that ``evaluate`` prints);
- files: :func:`write_depth_files`, :func:`write_pose_files` (``depth_results.json`` /
  ``pose_results.json``, trajectories in the KITTI and TUM formats, figures).

The results (``.result``) are plain JSON-ready dicts: what ``depth_results.json`` / ``pose_results.json`` hold.
Data: a dataset root in the miniature layout (``raw/``, ``odometry/``, ``splits/``; default: the miniature
dataset, rendered on first use), or the real KITTI roots given one by one.

This module sits above the metrics of this package: it runs the networks (``ganvo_lite.inference``,
``ganvo_lite.training``), which import the metrics themselves, so it imports them where it uses them.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError, DataFormatError
from ..fileio import atomic_write
from .alignment import align_trajectory
from .baselines import constant_depth_baseline, constant_velocity_baseline, constant_velocity_snippets
from .benchmark import POSE_MEASURES, sequence_pose_measures
from .depth import DEPTH_CAP, DEPTH_CAP_GARG, DEPTH_METRICS, GARG_CROP, MIN_DEPTH, evaluate_depth
from .io import write_kitti_trajectory, write_tum_trajectory
from .pose import ODOMETRY_LENGTHS, ate_components, odometry_errors, sequence_ate
from .tables import PAPER_ATE_ROWS, PAPER_DEPTH_ROWS, format_ate_table, format_depth_table, format_pose_table
from .trajectory import ATE_SNIPPET_LENGTH, snippet_poses_from_vectors

__all__ = ["EvaluationReport", "DepthEvaluation", "SequenceEvaluation", "PoseEvaluation", "evaluate_checkpoint",
           "load_depth_split", "split_ground_truth", "gt_depth", "evaluate_depth_task", "evaluate_sequence",
           "evaluate_pose_task", "depth_tables", "pose_tables", "write_depth_files", "write_pose_files",
           "check_evaluation_options", "PAPER_NOTE", "EVALUATION_TASKS", "GT_SOURCES"]

PAPER_NOTE = "published rows: real KITTI (a different dataset from the miniature one; compare the protocol, not the values)"
EVALUATION_TASKS = ("depth", "pose", "all")
GT_SOURCES = ("auto", "velodyne", "png")  #: depth ground truth: PNG when there (auto), or force one


# --------------------------------------------------------------------------------------------- results


@dataclass
class DepthEvaluation:
    """Table II on one split: ``result`` (the ``depth_results.json`` dict) and what the figure needs.

    ``predictions`` / ``ground_truth``: one ``(H, W)`` depth map in metres per split frame, at the stored
    size (0 = no ground truth); ``names``: the split lines; ``images``: the (up to) three frames of the
    figure (first, middle, last), ``(3, h, w)`` at the network's size.
    """

    result: dict
    rows: dict = field(repr=False)   #: Table II rows: model and baseline, each an ``evaluate_depth`` dict
    images: list = field(repr=False)
    predictions: list = field(repr=False)
    ground_truth: list = field(repr=False)
    names: list = field(repr=False)
    cap: float = DEPTH_CAP
    median_scaling: bool = True
    split: str = ""


@dataclass
class SequenceEvaluation:
    """Every pose measure of one odometry sequence, and the trajectories behind them.

    ``result``: the sequence's entry of ``pose_results.json`` (``ate``, ``ate_direct``, ``yaw``,
    ``odometry``, ``rpe``, baselines, ``ate_components``, ``refined``); ``measures``: the flat
    :data:`~ganvo_lite.evaluation.benchmark.POSE_MEASURES` floats (``refined_measures`` the same after refinement, or
    ``None``). Trajectories are ``(M, 4, 4)`` camera-to-world: ``gt`` (camera 2), ``trajectory`` (the net's
    motions chained, network scale), ``aligned`` (scaled onto ``gt`` by one least-squares scale),
    ``refined_aligned`` (``None`` without refinement); ``times``: ``(M,)`` seconds.
    """

    name: str
    result: dict
    measures: dict
    refined_measures: dict | None
    gt: np.ndarray = field(repr=False)
    trajectory: np.ndarray = field(repr=False)
    aligned: np.ndarray = field(repr=False)
    refined_aligned: np.ndarray | None = field(repr=False)
    times: np.ndarray = field(repr=False)
    ate: dict = field(repr=False, default_factory=dict)          #: sequence_ate of the chained windows
    ate_direct: dict = field(repr=False, default_factory=dict)   #: ... of the net on N-frame snippets
    ate_baselines: dict = field(repr=False, default_factory=dict)  #: {"constant speed": ..., "zero motion": ...}
    refined_ate: dict | None = field(repr=False, default=None)


@dataclass
class PoseEvaluation:
    """Table I over several sequences: ``result`` (the ``pose_results.json`` dict) and each sequence's
    :class:`SequenceEvaluation` (``sequences``, in the order evaluated)."""

    result: dict
    sequences: list
    pose_window: int
    ate_length: int
    refine: dict | None = None   #: ``{"steps", "levels", "scale"}`` when the poses were refined
    model_name: str = ""         #: the checkpoint's name: the model's rows are ``ours (<model_name>)``


@dataclass
class EvaluationReport:
    """What :func:`evaluate_checkpoint` returns: the tasks run (``None`` for a task not run), the printed
    tables (``tables``, in order; ``str(report)`` joins them) and the output folder (``None``: nothing written)."""

    depth: DepthEvaluation | None
    pose: PoseEvaluation | None
    tables: list
    out: Path | None = None

    def __str__(self) -> str:
        return "\n".join(self.tables)


# --------------------------------------------------------------------------------------------- options


def check_evaluation_options(*, task: str = "all", gt: str = "auto", cap: float = DEPTH_CAP, max_frames: int = 0,
                             ate_length: int = ATE_SNIPPET_LENGTH, refine_steps: int = 0, refine_levels: int = 2,
                             refine_scale: int = 2, batch_size: int = 8, names: dict | None = None) -> None:
    """Raise :class:`~ganvo_lite.errors.ConfigError` (one line: the option, the problem, what to pass) for the
    first value out of range. ``names`` maps a keyword to the name the user typed (``{"refine_steps":
    "--refine-steps"}`` for the command line)."""
    spell = (names or {}).get

    def bad(key: str, problem: str):
        raise ConfigError(f"{spell(key, key)}: {problem}")

    if task not in EVALUATION_TASKS:
        bad("task", f"unknown task {task!r}; choose one of {', '.join(EVALUATION_TASKS)}")
    if gt not in GT_SOURCES:
        bad("gt", f"unknown ground-truth source {gt!r}; choose one of {', '.join(GT_SOURCES)}")
    if not (isinstance(cap, (int, float)) and np.isfinite(cap) and cap > MIN_DEPTH):
        bad("cap", f"must be a depth in metres above {MIN_DEPTH:g}, got {cap}; pass 80 (Table II) or 50 (Garg's rows)")
    for key, value, low, what in (("max_frames", max_frames, 0, "0 = every frame"),
                                  ("ate_length", ate_length, 2, "5 = Table I"),
                                  ("refine_steps", refine_steps, 0, "0 = no refinement, 40 = the measured setting"),
                                  ("refine_levels", refine_levels, 1, "default 2"),
                                  ("refine_scale", refine_scale, 1, "1 = the network's size, 2 = twice it"),
                                  ("batch_size", batch_size, 1, "default 8")):
        if int(value) != value or value < low:
            bad(key, f"must be a whole number >= {low}, got {value}; pass e.g. {max(low, 1)} ({what})")


# ----------------------------------------------------------------------------------------------- depth


def gt_depth(drive, frame: str, source: str = "auto") -> np.ndarray:
    """Ground truth ``(H, W)`` in metres (0 = none) of one split frame of a :class:`~ganvo_lite.data.kitti.RawDrive`.

    ``source``: ``"png"`` the annotated ``proj_depth/groundtruth`` map, ``"velodyne"`` the projected scan
    (the published protocol), ``"auto"`` the PNG when present, else the scan.
    """
    # imported on use: the readers import this package's metrics (see the module docstring)
    from ..data.kitti import read_depth_png, read_velodyne, velodyne_to_depth

    if source == "png" or (source == "auto" and drive.depth_path(frame).is_file()):
        return read_depth_png(drive.depth_path(frame))
    velo = drive.velodyne_path(frame)
    if not velo.is_file():
        raise DataFormatError(velo, "no ground-truth depth for this split frame (velodyne scan missing)")
    return velodyne_to_depth(read_velodyne(velo), drive.calib_dir, drive.image_size, cam_to_cam=drive.calib())


def load_depth_split(raw_root: str | os.PathLike, split: str | os.PathLike, size: tuple[int, int],
                     max_frames: int = 0):
    """The frames of an Eigen-style split file as a 1-frame :class:`~ganvo_lite.data.dataset.SnippetDataset`
    (images resized to ``size = (h, w)``); with ``max_frames > 0`` at most that many, evenly spread."""
    from ..data.dataset import SnippetDataset  # imported on use (see the module docstring)

    ds = SnippetDataset.from_kitti_raw(raw_root, split, snippet_length=1, size=size, load_depth=False,
                                       load_poses=False)
    if max_frames > 0 and len(ds) > max_frames:
        keep = np.linspace(0, len(ds) - 1, max_frames).round().astype(int)
        ds.samples = [ds.samples[i] for i in keep]
    return ds


def split_ground_truth(ds, raw_root: str | os.PathLike, source: str = "auto") -> list[np.ndarray]:
    """One ground-truth map ``(H, W)`` per sample of :func:`load_depth_split` (see :func:`gt_depth`)."""
    from ..data.kitti import RawDrive  # imported on use (see the module docstring)

    drives, gts = {}, []
    for s in ds.samples:
        drive_name, frame = s.name.split()
        if drive_name not in drives:
            date, folder = drive_name.split("/")
            drives[drive_name] = RawDrive(raw_root, date, folder)
        gts.append(gt_depth(drives[drive_name], frame, source))
    return gts


def evaluate_depth_task(depth_net, size: tuple[int, int], raw_root: str | os.PathLike, split: str | os.PathLike, *,
                        checkpoint: str | os.PathLike = "", gt: str = "auto", cap: float = DEPTH_CAP,
                        median_scaling: bool = True, max_frames: int = 0, batch_size: int = 8) -> DepthEvaluation:
    """Table II: the depth net on every split frame against the ground truth, and a constant-depth baseline.

    Args:
        depth_net: the checkpoint's depth network (eval mode); ``size``: its input ``(h, w)``.
        raw_root, split: KITTI raw root and the Eigen-style split file.
        checkpoint: recorded in the result; its stem names the model's row (``ours (<stem>)``).
        gt, cap, median_scaling, max_frames: the protocol (see :func:`gt_depth`, :func:`evaluate_depth`).
    """
    from .. import inference  # imported on use (see the module docstring)

    ds = load_depth_split(raw_root, split, size, max_frames)
    gts = split_ground_truth(ds, raw_root, gt)
    preds = inference.predict_depth(depth_net, inference.FrameSource(ds), batch_size=batch_size)
    res = evaluate_depth(gts, preds, cap=cap, median_scaling=median_scaling)
    base = evaluate_depth(gts, constant_depth_baseline(gts), cap=cap, median_scaling=True)
    paper = {k: v for k, v in PAPER_DEPTH_ROWS.items() if ("cap 50m" in k) == (cap == DEPTH_CAP_GARG)}
    result = {
        "task": "depth", "checkpoint": str(checkpoint), "split": str(split), "raw_root": str(raw_root),
        "gt_source": gt, "input_size": list(size),
        "protocol": (f"Eigen: gt valid in ({MIN_DEPTH:g}, {cap:g}) m inside the Garg crop {GARG_CROP}; "
                     "prediction resized (bilinear) to the gt size, "
                     + ("scaled per image by median(gt)/median(pred), " if median_scaling else "not scaled, ")
                     + f"clamped to [{MIN_DEPTH:g}, {cap:g}]; metrics averaged over images"),
        "metrics": {k: res[k] for k in DEPTH_METRICS},
        "num_images": res["num_images"], "scale_median": res["scale_median"], "scale_std": res["scale_std"],
        "baselines": {"constant_median_depth": {k: base[k] for k in DEPTH_METRICS}},
        "paper_kitti": {k: dict(zip(DEPTH_METRICS, v)) for k, v in paper.items()},
        "per_image": [dict(name=s.name, **r) for s, r in zip(ds.samples, res["per_image"])],
    }
    rows = {f"ours ({Path(checkpoint).stem})": res, "constant median depth (baseline)": base}
    return DepthEvaluation(result=result, rows=rows, images=[ds[i]["imgs"][0] for i in _figure_picks(len(ds))],
                           predictions=preds, ground_truth=gts, names=[s.name for s in ds.samples], cap=cap,
                           median_scaling=median_scaling, split=str(split))


def _figure_picks(n: int) -> np.ndarray:
    """Indices of the (up to) three frames of the depth figure: first, middle, last."""
    return np.linspace(0, n - 1, min(3, n)).round().astype(int)


def depth_tables(d: DepthEvaluation) -> list[str]:
    """The two printed Table II blocks: the model with its baseline, and the published rows of the same cap."""
    paper = {k: v for k, v in PAPER_DEPTH_ROWS.items() if ("cap 50m" in k) == (d.cap == DEPTH_CAP_GARG)}
    title = (f"Depth (Table II layout): {d.result['num_images']} frames of {d.split}, cap {d.cap:g} m, Garg crop, "
             f"{'median scaling' if d.median_scaling else 'no scaling (metric)'}")
    return [format_depth_table(d.rows, title=title), format_depth_table(paper, title=PAPER_NOTE)]


def write_depth_files(d: DepthEvaluation, out: str | os.PathLike, figures: bool = True) -> None:
    """``out/depth_results.json`` and, with ``figures``, ``out/figures/depth_grid.png`` (three frames)."""
    out = Path(out)
    _write_json(out / "depth_results.json", d.result)
    if figures:
        from ..viz import depth_grid  # imported on use: matplotlib only for figures

        pick = _figure_picks(len(d.predictions))
        fig = depth_grid(d.images, [d.predictions[i] for i in pick], [d.ground_truth[i] for i in pick],
                         titles=[d.names[i].split("_drive_")[-1].replace("_sync", "") for i in pick], max_depth=d.cap)
        _save_figure(fig, out / "figures" / "depth_grid.png")


# ------------------------------------------------------------------------------------------------ pose


def evaluate_sequence(models: dict, size: tuple[int, int], odometry_root: str | os.PathLike, name: str, *,
                      pose_window: int, ate_length: int = ATE_SNIPPET_LENGTH, batch_size: int = 8,
                      refine: dict | None = None) -> SequenceEvaluation:
    """Every pose measure of one KITTI odometry sequence.

    The pose net runs on every ``pose_window``-frame window (L, the training length); its motions are chained
    into ``ate_length``-frame snippets (N) for the ATE and into the full trajectory (KITTI devkit errors, RPE,
    yaw); the net also runs on every N-frame snippet directly (``ate_direct``, the paper's set-up). Baselines:
    a straight constant-speed drive and zero motion. With ``refine = {"steps", "levels", "scale"}`` the
    windows' poses are also refined on the photometric loss (``ganvo_lite.refinement``, not GANVO) on the frames
    at ``scale`` times ``size = (h, w)``.

    Args:
        models: the checkpoint's networks (``"depth"``, ``"pose"``), eval mode.
    """
    from .. import inference  # imported on use (see the module docstring)
    from ..data.dataset import SnippetDataset
    from ..data.odometry import OdometrySequence

    L, N = int(pose_window), int(ate_length)
    seq = OdometrySequence(odometry_root, name)
    gt = seq.poses(camera=2)                                            # (M, 4, 4)
    M = len(gt)
    frames = SnippetDataset.from_kitti_odometry(odometry_root, [name], snippet_length=1, size=size, load_poses=False)
    if len(frames) != M:
        raise DataFormatError(seq.root, f"sequence {seq.name}: {M} poses but {len(frames)} frames")
    source = inference.FrameSource(frames)
    vecs = inference.predict_pose_vectors(models["pose"], source, L, batch_size=batch_size)   # (M-L+1, L-1, 6)
    net_snippets = snippet_poses_from_vectors(vecs)                     # (M-L+1, L, 4, 4)
    direct = inference.predict_direct_snippets(models["pose"], source, L, N, batch_size=batch_size)
    m = sequence_pose_measures(gt, net_snippets, direct, N)
    details = m.pop("details")
    S = M - N + 1
    ate_cv = sequence_ate(gt, constant_velocity_snippets(S, N))
    ate_zero = sequence_ate(gt, np.zeros((S, N, 3)))
    traj = details["trajectory"]                                        # (M, 4, 4), arbitrary scale
    aligned = align_trajectory(gt, traj, "scale")
    if details["odometry"] is None:
        odo_cv = None
        lengths_note = (f"the ground-truth path is {m['path_m']:.1f} m long: no KITTI devkit segment "
                        f"({min(ODOMETRY_LENGTHS)}..{max(ODOMETRY_LENGTHS)} m) fits, so no t_err / r_err")
    else:
        odo_cv = odometry_errors(gt, constant_velocity_baseline(M), align="scale")
        lengths_note = "KITTI devkit lengths 100..800 m"
    result = {
        "num_frames": M, "ate": details["ate"], "ate_direct": details["ate_direct"], "yaw": details["yaw"],
        "odometry": details["odometry"], "rpe": details["rpe"], "odometry_lengths_note": lengths_note,
        "path_length_m": m["path_m"],
        "baselines": {"constant_speed": {"ate": ate_cv, "odometry": odo_cv}, "zero_motion": {"ate": ate_zero}},
        "ate_components": ate_components(gt, traj, N),
    }
    ev_seq = SequenceEvaluation(name=seq.name, result=result, measures=m, refined_measures=None, gt=gt,
                                trajectory=traj, aligned=aligned, refined_aligned=None, times=seq.times(),
                                ate=details["ate"], ate_direct=details["ate_direct"],
                                ate_baselines={"constant speed": ate_cv, "zero motion": ate_zero})
    if refine is not None and refine["steps"] > 0:
        _refine_sequence(ev_seq, models, vecs, odometry_root, name, size, N, refine)
    return ev_seq


def _refine_sequence(s: SequenceEvaluation, models: dict, vecs: np.ndarray, odometry_root, name: str,
                     size: tuple[int, int], N: int, refine: dict) -> None:
    """Add the photometrically refined poses' measures to ``s`` (``vecs``: the net's ``(K, L-1, 6)`` windows)."""
    from .. import inference, refinement  # imported on use (see the module docstring)
    from ..data.dataset import SnippetDataset

    factor = int(refine["scale"])
    big = SnippetDataset.from_kitti_odometry(odometry_root, [name], snippet_length=1,
                                             size=(factor * size[0], factor * size[1]), load_poses=False)
    refined = refinement.refine_pose_vectors(models["depth"], inference.FrameSource(big), vecs, big[0]["K"],
                                             steps=refine["steps"], depth_size=size, levels=refine["levels"])
    mr = sequence_pose_measures(s.gt, snippet_poses_from_vectors(refined), None, N)
    d = mr.pop("details")
    s.refined_measures = {k: v for k, v in mr.items() if k != "ate_direct"}
    s.refined_ate = d["ate"]
    s.result["refined"] = {
        "steps": refine["steps"], "levels": refine["levels"], "scale": factor, "ate": d["ate"], "yaw": d["yaw"],
        "odometry": d["odometry"], "rpe": d["rpe"], "ate_components": ate_components(s.gt, d["trajectory"], N)}
    s.refined_aligned = align_trajectory(s.gt, d["trajectory"], "scale")


def _pose_protocol(L: int, N: int) -> dict:
    """The protocol texts recorded in ``pose_results.json`` (pose window L, ATE snippet length N)."""
    return {
        "ate": (f"SfMLearner: every {N}-frame snippet relative to its first frame, prediction shifted to the "
                "first gt position and scaled by sum(gt.pred)/sum(pred^2); ATE = sqrt(sum |err|^2) / N "
                "(divided by N); mean and population std over all snippets"),
        "ate_from_net": ("the net's own 5-frame output" if L == N else
                         f"{L}-frame windows chained into {N}-frame snippets (motion j->j+1 from the window "
                         "centred on j)"),
        "ate_direct": f"the pose net run on every {N}-frame snippet directly (the paper's Table I set-up)",
        "yaw": ("per-frame yaw = atan2(R[0,2], R[2,2]) of each frame-to-frame motion (rotation about the camera's "
                "vertical y axis); Pearson correlation pred/gt, spread ratio std(pred)/std(gt), total heading "
                "= sum of per-frame yaws, error in deg and % of |gt total|"),
        "odometry": ("KITTI devkit: 100..800 m segments starting every 10 frames, t_err % of length, r_err "
                     "deg/100 m; prediction aligned by one least-squares scale on the positions (both anchored at "
                     "frame 0); null with a note when the sequence is shorter than 100 m"),
        "rpe": "1-frame relative pose error after the same scale alignment",
        "ate_components": (f"the {N}-frame ATE of the chained trajectory with only one part of every frame-to-frame "
                           "motion predicted (rotation, step direction or step length) and the two others from the "
                           "ground truth (evaluation.ate_components); 0 = that part is right"),
        "gt_camera": "camera 2 (poses/<NN>.txt re-expressed for image_2)",
        "refined": ("with --refine-steps: each window's poses moved by Adam from the net's output to lower the L1 "
                    "view-reconstruction error with the model's depth (ganvo_lite.refinement); not GANVO"),
    }


def evaluate_pose_task(models: dict, size: tuple[int, int], odometry_root: str | os.PathLike, sequences, *,
                       checkpoint: str | os.PathLike = "", pose_window: int = 3, ate_length: int = ATE_SNIPPET_LENGTH,
                       batch_size: int = 8, refine: dict | None = None) -> PoseEvaluation:
    """Table I: :func:`evaluate_sequence` on every sequence name of ``sequences`` (e.g. ``["09", "10"]``).

    ``checkpoint``: recorded in the result, its stem names the model's rows; ``refine``: ``{"steps",
    "levels", "scale"}`` or ``None`` (see :func:`evaluate_sequence`). ``result`` is the ``pose_results.json``
    dict."""
    L, N = int(pose_window), int(ate_length)
    refine = refine if refine is not None and refine["steps"] > 0 else None
    seqs = [evaluate_sequence(models, size, odometry_root, name, pose_window=L, ate_length=N, batch_size=batch_size,
                              refine=refine) for name in sequences]
    result = {
        "task": "pose", "checkpoint": str(checkpoint), "odometry_root": str(odometry_root),
        "input_size": list(size), "pose_net_window": L, "ate_snippet_length": N,
        "protocol": _pose_protocol(L, N),
        "sequences": {s.name: s.result for s in seqs},
        "paper_kitti": {k: {s: {"mean": m, "std": sd} for s, (m, sd) in v.items()} for k, v in PAPER_ATE_ROWS.items()},
    }
    return PoseEvaluation(result=result, sequences=seqs, pose_window=L, ate_length=N, refine=refine,
                          model_name=Path(checkpoint).stem)


def pose_tables(p: PoseEvaluation) -> list[str]:
    """The printed Table I blocks: ATE of the model and the baselines, the published rows, the pose measures
    (and after refinement), and the ATE by part of the motion."""
    L, N = p.pose_window, p.ate_length
    ours = f"ours ({p.model_name})" + (f", {L}-frame windows chained" if L != N else "")
    direct_row = f"ours, net on {N}-frame snippets"
    refined_row = None
    if p.refine:
        refined_row = (f"ours + photometric refinement ({p.refine['levels']}x{p.refine['steps']} steps, up to "
                       f"{p.refine['scale']}x; not GANVO)")
    table = {ours: {}, **({direct_row: {}} if L != N else {}), **({refined_row: {}} if refined_row else {}),
             "constant speed, straight (baseline)": {}, "zero motion (baseline)": {}}
    flat, flat_refined, base_rows = {}, {}, {}
    for s in p.sequences:
        flat.update({f"{k}_{s.name}": s.measures[k] for k in POSE_MEASURES})
        for base_name, key in (("constant speed, straight", "constant speed"), ("zero motion", "zero motion")):
            base_rows.setdefault(base_name, {})[f"ate_{s.name}"] = s.ate_baselines[key]["mean"]
        table[ours][s.name] = s.ate
        if L != N:
            table[direct_row][s.name] = s.ate_direct
        table["constant speed, straight (baseline)"][s.name] = s.ate_baselines["constant speed"]
        table["zero motion (baseline)"][s.name] = s.ate_baselines["zero motion"]
        if refined_row and s.refined_measures is not None:
            flat_refined.update({f"{k}_{s.name}": s.refined_measures[k] for k in POSE_MEASURES if k != "ate_direct"})
            table[refined_row][s.name] = s.refined_ate
    names = [s.name for s in p.sequences]
    out = [format_ate_table(table, names, title=f"ATE (Table I layout): {N}-frame snippets, mean ± std, "
                                                f"pose net window {L} frames"),
           format_ate_table(PAPER_ATE_ROWS, names, title=PAPER_NOTE),
           format_pose_table(flat, names, rows=base_rows,
                             title=f"Pose measures ({p.model_name}; full trajectories chained from the "
                                   f"{L}-frame windows, t_err/r_err/RPE after one least-squares scale)")]
    if flat_refined:
        out.append(format_pose_table(flat_refined, names,
                                     title=f"Pose measures after photometric refinement ({p.refine['levels']} levels x "
                                           f"{p.refine['steps']} steps, up to {p.refine['scale']}x the input size) "
                                           "(ganvo_lite.refinement; not part of GANVO)"))
    out.append(_format_ate_components(p.result["sequences"], N))
    return out


def _format_ate_components(per_seq: dict, N: int) -> str:
    """The ``ate_components`` of every sequence (and of the refined poses, when there) as a small table."""
    names = list(per_seq)
    sources = [("ours", {n: per_seq[n]["ate_components"] for n in names})]
    if all("refined" in per_seq[n] for n in names):
        sources.append(("ours + refinement", {n: per_seq[n]["refined"]["ate_components"] for n in names}))
    lines = [f"{N}-frame ATE by part of the motion (only that part predicted, the rest from the ground truth)",
             f"{'':<40}" + "".join(f"{'Seq.' + n:>10}" for n in names)]
    for label, parts in sources:
        for key, what in (("ate", "as predicted"), ("rotation", "only the rotations"),
                          ("direction", "only the step directions"), ("length", "only the step lengths")):
            lines.append(f"{label + ': ' + what:<40}" + "".join(f"{parts[n][key]:>10.4f}" for n in names))
    return "\n".join(lines) + "\n"


def write_pose_files(p: PoseEvaluation, out: str | os.PathLike, figures: bool = True) -> None:
    """``out/pose_results.json``; ``out/trajectories/{kitti,kitti_unaligned,kitti_gt}/<NN>.txt`` (12 numbers a
    line), ``trajectories/{tum,tum_gt}/<NN>.txt`` (``t tx ty tz qx qy qz qw``), ``kitti_refined`` after
    refinement; with ``figures`` ``out/figures/trajectory_<NN>.png``."""
    out = Path(out)
    for s in p.sequences:
        for folder, poses in (("kitti", s.aligned), ("kitti_unaligned", s.trajectory), ("kitti_gt", s.gt)):
            write_kitti_trajectory(out / "trajectories" / folder / f"{s.name}.txt", poses)
        write_tum_trajectory(out / "trajectories" / "tum" / f"{s.name}.txt", s.aligned, s.times)
        write_tum_trajectory(out / "trajectories" / "tum_gt" / f"{s.name}.txt", s.gt, s.times)
        curves = {"ours (scale-aligned)": s.aligned}
        if s.refined_aligned is not None:
            write_kitti_trajectory(out / "trajectories" / "kitti_refined" / f"{s.name}.txt", s.refined_aligned)
            curves["ours + refinement (scale-aligned)"] = s.refined_aligned
        if figures:
            from ..viz import plot_trajectories  # imported on use: matplotlib only for figures

            cv = align_trajectory(s.gt, constant_velocity_baseline(len(s.gt)), "scale")
            fig = plot_trajectories(s.gt, {**curves, "constant speed": cv}, title=f"sequence {s.name}")
            _save_figure(fig, out / "figures" / f"trajectory_{s.name}.png")
    _write_json(out / "pose_results.json", p.result)


# ----------------------------------------------------------------------------------------------- files


def _write_json(path: Path, obj) -> None:
    with atomic_write(path, "w") as f:
        json.dump(obj, f, indent=2)
        f.write("\n")


def _save_figure(fig, path: Path) -> None:
    with atomic_write(path, "wb") as f:
        fig.savefig(f, format="png")


# ----------------------------------------------------------------------------------------- entry point


def evaluate_checkpoint(checkpoint: str | os.PathLike, task: str = "all", data: str | os.PathLike | None = None,
                        out: str | os.PathLike | None = None, *, split: str | os.PathLike | None = None,
                        raw_root: str | os.PathLike | None = None, gt: str = "auto", cap: float = DEPTH_CAP,
                        median_scaling: bool = True, max_frames: int = 0,
                        odometry_root: str | os.PathLike | None = None, sequences=("09", "10"),
                        ate_length: int = ATE_SNIPPET_LENGTH, refine_steps: int = 0, refine_levels: int = 2,
                        refine_scale: int = 2, device: str = "auto", batch_size: int = 8,
                        figures: bool = True) -> EvaluationReport:
    """Evaluate a checkpoint written by ``train``: depth (Table II) and/or pose (Table I).

    Args:
        checkpoint: the ``.pt`` file; its stem names the model's rows (``ours (<stem>)``).
        task: ``"depth"``, ``"pose"`` or ``"all"``.
        data: dataset root in the miniature layout (``raw/``, ``odometry/``, ``splits/``); ``None``: the
            miniature dataset (rendered on first use) unless ``split`` + ``raw_root`` (depth) and
            ``odometry_root`` (pose) are all given (real KITTI).
        out: folder for the files (:func:`write_depth_files`, :func:`write_pose_files`); ``None``: nothing
            is written.
        split, raw_root: depth: Eigen-style split file (default ``<data>/splits/eigen_test_files.txt``) and
            KITTI raw root (default ``<data>/raw``); ``gt``: ``"auto"``, ``"velodyne"``, ``"png"``
            (:func:`gt_depth`); ``cap`` (80 m; 50 for Garg's rows), ``median_scaling`` (per image),
            ``max_frames`` (0 = every split frame, else evenly spread).
        odometry_root, sequences: pose: KITTI odometry root (default ``<data>/odometry``) and sequence names;
            ``ate_length``: frames per ATE snippet (5, Table I); ``refine_steps`` > 0 adds the poses refined
            on the photometric loss (``refine_levels`` coarse-to-fine levels on the frames at
            ``refine_scale`` times the input size; not GANVO).
        device: ``"cpu"``, ``"cuda"`` or ``"auto"``; ``batch_size``: frames a forward pass; ``figures``:
            PNG figures with the files.
    Returns:
        :class:`EvaluationReport` (``.depth.result`` / ``.pose.result``: the JSON dicts; ``str()``: the tables).
    Raises:
        ConfigError for an option out of range, CheckpointError / DataFormatError naming a bad file.
    """
    check_evaluation_options(task=task, gt=gt, cap=cap, max_frames=max_frames, ate_length=ate_length,
                             refine_steps=refine_steps, refine_levels=refine_levels, refine_scale=refine_scale,
                             batch_size=batch_size)
    import torch  # imported on use (see the module docstring)

    from ..training import load_models

    dev = torch.device(("cuda" if torch.cuda.is_available() else "cpu") if device == "auto" else device)
    checkpoint = Path(checkpoint)
    models, cfg = load_models(checkpoint, dev)
    root = _dataset_root(task, data, split, raw_root, odometry_root)
    size = (cfg.data.height, cfg.data.width)
    depth = pose = None
    tables = []
    if task in ("depth", "all"):
        split = Path(split) if split is not None else root / "splits" / "eigen_test_files.txt"
        depth = evaluate_depth_task(models["depth"], size, raw_root or root / "raw", split,
                                    checkpoint=checkpoint, gt=gt, cap=cap, median_scaling=median_scaling,
                                    max_frames=max_frames, batch_size=batch_size)
        tables += depth_tables(depth)
    if task in ("pose", "all"):
        refine = {"steps": int(refine_steps), "levels": int(refine_levels), "scale": int(refine_scale)}
        pose = evaluate_pose_task(models, size, odometry_root or root / "odometry", list(sequences),
                                  checkpoint=checkpoint, pose_window=int(cfg.data.snippet_length),
                                  ate_length=ate_length, batch_size=batch_size, refine=refine)
        tables += pose_tables(pose)
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        if depth is not None:
            write_depth_files(depth, out, figures)
        if pose is not None:
            write_pose_files(pose, out, figures)
    return EvaluationReport(depth=depth, pose=pose, tables=tables, out=out)


def _dataset_root(task: str, data, split, raw_root, odometry_root) -> Path | None:
    """``data``, or the miniature dataset (rendered on first use) when a task lacks one of its roots."""
    if data is not None:
        return Path(data)
    needs_root = ((task in ("depth", "all") and (split is None or raw_root is None))
                  or (task in ("pose", "all") and odometry_root is None))
    if not needs_root:
        return None
    from ..mini import ensure_mini  # imported on use: the renderer only when its dataset is needed

    return Path(ensure_mini())
