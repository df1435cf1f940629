"""``python -m ganvo_lite evaluate``: a checkpoint's depth (Table II) and pose (Table I) numbers.

Depth: the frames of an Eigen-style split file (default ``<data>/splits/eigen_test_files.txt``) from a
KITTI raw root (default ``<data>/raw``); ground truth from ``proj_depth/groundtruth`` when present,
else the projected velodyne scan (``--gt velodyne`` forces the scan: the published protocol).
Pose: KITTI odometry sequences (default ``09,10`` under ``<data>/odometry``), 5-frame ATE over every
snippet, plus the full trajectory (scale-aligned) with KITTI devkit errors and RPE.

Writes under ``--out``: ``depth_results.json`` / ``pose_results.json`` (all numbers, the protocol, the
baselines), ``trajectories/{kitti,kitti_unaligned,kitti_gt}/<NN>.txt`` (12 numbers a line, readable by
the KITTI devkit and evo), ``trajectories/{tum,tum_gt}/<NN>.txt`` (``t tx ty tz qx qy qz qw``) and
``figures/*.png``.

Examples::

    python -m ganvo_lite evaluate --checkpoint data/checkpoints/ganvo_mini.pt          # miniature dataset
    python -m ganvo_lite evaluate --checkpoint ckpt.pt --task depth --gt velodyne \
        --split splits/eigen_test_files.txt --raw-root /data/kitti_raw                 # real KITTI, Table II
    python -m ganvo_lite evaluate --checkpoint ckpt.pt --task pose \
        --odometry-root /data/kitti_odometry/dataset --sequences 09,10                 # real KITTI, Table I
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..fileio import atomic_write

# numpy/torch and the packages that import torch are imported inside the functions that use them:
# `evaluate --help` only builds the parser (python -m ganvo_lite imports the chosen command's module)

PAPER_NOTE = "published rows: real KITTI (a different dataset from the miniature one; compare the protocol, not the values)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--checkpoint", required=True, type=Path, help="checkpoint written by `train`")
    p.add_argument("--data", type=Path, default=None,
                   help="dataset root in the miniature layout (raw/, odometry/, splits/); default: the miniature "
                        "dataset (rendered on first use)")
    p.add_argument("--task", choices=("depth", "pose", "all"), default="all", help="what to evaluate (default: all)")
    p.add_argument("--split", type=Path, default=None,
                   help="depth: Eigen-style test split file (default <data>/splits/eigen_test_files.txt)")
    p.add_argument("--raw-root", type=Path, default=None, help="depth: KITTI raw root (default <data>/raw)")
    p.add_argument("--gt", choices=("auto", "velodyne", "png"), default="auto",
                   help="depth ground truth: annotated PNG if present else velodyne (auto), or force one")
    p.add_argument("--cap", type=float, default=None, help="depth cap in metres (default 80; 50 for Garg's rows)")
    p.add_argument("--no-median-scaling", action="store_true", help="metric depth: skip per-image median scaling")
    p.add_argument("--max-frames", type=int, default=0, help="depth: evaluate at most this many split frames (0 = all)")
    p.add_argument("--odometry-root", type=Path, default=None, help="pose: KITTI odometry root (default <data>/odometry)")
    p.add_argument("--sequences", default="09,10", help="pose: comma-separated odometry sequences (default 09,10)")
    p.add_argument("--ate-length", type=int, default=None, help="frames per ATE snippet (default 5, Table I)")
    p.add_argument("--refine-steps", type=int, default=0,
                   help="pose: also report the net's poses refined by this many Adam steps per level on the photometric "
                        "loss with the model's depth (ganvo_lite.refinement; not part of GANVO; 0 = off; 40 = the "
                        "measured setting)")
    p.add_argument("--refine-levels", type=int, default=2, help="coarse-to-fine levels of the refinement (default 2)")
    p.add_argument("--refine-scale", type=int, default=2,
                   help="pose refinement on the frames at this many times the network's input size (default 2: "
                        "finer pixels pin the sideways motion down better; 1 = the network's size, 4x cheaper)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/evaluate/<checkpoint name>)")
    p.add_argument("--device", default="auto", help="cpu, cuda, or auto")
    p.add_argument("--batch-size", type=int, default=8)
    p.add_argument("--no-figures", action="store_true", help="do not write PNG figures")


def _device(name: str) -> torch.device:
    # imported on use, not at the top: building --help must not load torch / the library
    import torch

    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def _write_json(path: Path, obj) -> None:
    with atomic_write(path, "w") as f:
        json.dump(obj, f, indent=2)
        f.write("\n")


def _save_figure(fig, path: Path) -> None:
    with atomic_write(path, "wb") as f:
        fig.savefig(f, format="png")


def _gt_depth(drive, frame: str, source: str) -> np.ndarray:
    """Ground truth of one split frame (see ``--gt``)."""
    # imported on use, not at the top: building --help must not load torch / the library
    from ..data.kitti import read_depth_png, read_velodyne, velodyne_to_depth
    from ..errors import DataFormatError

    if source == "png" or (source == "auto" and drive.depth_path(frame).is_file()):
        return read_depth_png(drive.depth_path(frame))
    velo = drive.velodyne_path(frame)
    if not velo.is_file():
        raise DataFormatError(velo, "no ground-truth depth for this split frame (velodyne scan missing)")
    return velodyne_to_depth(read_velodyne(velo), drive.calib_dir, drive.image_size, cam_to_cam=drive.calib())


def evaluate_depth_task(models, cfg, args, root: Path | None, out: Path, device) -> dict:
    # imported on use, not at the top: building --help must not load torch / the library
    import numpy as np

    from .. import evaluation as ev
    from .. import inference
    from ..data.dataset import SnippetDataset
    from ..data.kitti import RawDrive

    split = args.split or root / "splits" / "eigen_test_files.txt"
    raw_root = args.raw_root or root / "raw"
    size = (cfg.data.height, cfg.data.width)
    ds = SnippetDataset.from_kitti_raw(raw_root, split, snippet_length=1, size=size, load_depth=False,
                                       load_poses=False)
    if args.max_frames > 0 and len(ds) > args.max_frames:
        keep = np.linspace(0, len(ds) - 1, args.max_frames).round().astype(int)
        ds.samples = [ds.samples[i] for i in keep]
    drives, gts = {}, []
    for s in ds.samples:
        drive_name, frame = s.name.split()
        if drive_name not in drives:
            date, folder = drive_name.split("/")
            drives[drive_name] = RawDrive(raw_root, date, folder)
        gts.append(_gt_depth(drives[drive_name], frame, args.gt))
    preds = inference.predict_depth(models["depth"], inference.FrameSource(ds), batch_size=args.batch_size)
    median = not args.no_median_scaling
    res = ev.evaluate_depth(gts, preds, cap=args.cap, median_scaling=median)
    base = ev.evaluate_depth(gts, ev.constant_depth_baseline(gts), cap=args.cap, median_scaling=True)
    rows = {f"ours ({args.checkpoint.stem})": res, "constant median depth (baseline)": base}
    paper = {k: v for k, v in ev.PAPER_DEPTH_ROWS.items() if ("cap 50m" in k) == (args.cap == ev.DEPTH_CAP_GARG)}
    print(ev.format_depth_table(rows, title=f"Depth (Table II layout): {len(gts)} frames of {split}, "
                                            f"cap {args.cap:g} m, Garg crop, "
                                            f"{'median scaling' if median else 'no scaling (metric)'}"))
    print(ev.format_depth_table(paper, title=PAPER_NOTE))
    per_image = [dict(name=s.name, **r) for s, r in zip(ds.samples, res["per_image"])]
    result = {
        "task": "depth", "checkpoint": str(args.checkpoint), "split": str(split), "raw_root": str(raw_root),
        "gt_source": args.gt, "input_size": list(size),
        "protocol": (f"Eigen: gt valid in ({ev.MIN_DEPTH:g}, {args.cap:g}) m inside the Garg crop {ev.GARG_CROP}; "
                     "prediction resized (bilinear) to the gt size, "
                     + ("scaled per image by median(gt)/median(pred), " if median else "not scaled, ")
                     + f"clamped to [{ev.MIN_DEPTH:g}, {args.cap:g}]; metrics averaged over images"),
        "metrics": {k: res[k] for k in ev.DEPTH_METRICS},
        "num_images": res["num_images"], "scale_median": res["scale_median"], "scale_std": res["scale_std"],
        "baselines": {"constant_median_depth": {k: base[k] for k in ev.DEPTH_METRICS}},
        "paper_kitti": {k: dict(zip(ev.DEPTH_METRICS, v)) for k, v in paper.items()},
        "per_image": per_image,
    }
    _write_json(out / "depth_results.json", result)
    if not args.no_figures:
        # imported on use, not at the top: building --help must not load torch / the library
        from ..viz import depth_grid

        pick = np.linspace(0, len(ds) - 1, min(3, len(ds))).round().astype(int)
        fig = depth_grid([ds[i]["imgs"][0] for i in pick], [preds[i] for i in pick], [gts[i] for i in pick],
                         titles=[ds.samples[i].name.split("_drive_")[-1].replace("_sync", "") for i in pick], max_depth=args.cap)
        _save_figure(fig, out / "figures" / "depth_grid.png")
    return result


def evaluate_pose_task(models, cfg, args, root: Path | None, out: Path, device) -> dict:
    # imported on use, not at the top: building --help must not load torch / the library
    import numpy as np

    from .. import evaluation as ev
    from .. import inference
    from ..data.dataset import SnippetDataset
    from ..data.odometry import OdometrySequence

    if args.refine_steps < 0 or args.refine_scale < 1 or args.refine_levels < 1:
        raise ValueError(f"--refine-steps must be >= 0, --refine-scale and --refine-levels >= 1, got "
                         f"{args.refine_steps}, {args.refine_scale} and {args.refine_levels}")
    odo_root = args.odometry_root or root / "odometry"
    size = (cfg.data.height, cfg.data.width)
    L, N = int(cfg.data.snippet_length), int(args.ate_length)
    seqs = [s.strip() for s in args.sequences.split(",") if s.strip()]
    flat, flat_refined, base_rows = {}, {}, {}
    ours = f"ours ({args.checkpoint.stem})" + (f", {L}-frame windows chained" if L != N else "")
    refined_row = (f"ours + photometric refinement ({args.refine_levels}x{args.refine_steps} steps, up to "
                   f"{args.refine_scale}x; not GANVO)")
    per_seq, table = {}, {ours: {}, **({f"ours, net on {N}-frame snippets": {}} if L != N else {}),
                          **({refined_row: {}} if args.refine_steps > 0 else {}),
                          "constant speed, straight (baseline)": {}, "zero motion (baseline)": {}}
    for name in seqs:
        seq = OdometrySequence(odo_root, name)
        gt = seq.poses(camera=2)
        M = len(gt)
        frames = SnippetDataset.from_kitti_odometry(odo_root, [name], snippet_length=1, size=size, load_poses=False)
        if len(frames) != M:
            raise RuntimeError(f"sequence {seq.name}: {M} poses but {len(frames)} frames")
        source = inference.FrameSource(frames)
        vecs = inference.predict_pose_vectors(models["pose"], source, L, batch_size=args.batch_size)
        net_snippets = ev.snippet_poses_from_vectors(vecs)             # (M-L+1, L, 4, 4)
        direct = inference.predict_direct_snippets(models["pose"], source, L, N, batch_size=args.batch_size)
        m = ev.sequence_pose_measures(gt, net_snippets, direct, N)
        ate, odo, rpe = m["details"]["ate"], m["details"]["odometry"], m["details"]["rpe"]
        S = M - N + 1
        ate_cv = ev.sequence_ate(gt, ev.constant_velocity_snippets(S, N))
        ate_zero = ev.sequence_ate(gt, np.zeros((S, N, 3)))
        traj = m["details"]["trajectory"]                               # (M, 4, 4), arbitrary scale
        aligned = ev.align_trajectory(gt, traj, "scale")
        if odo is None:
            odo_cv = None
            lengths_note = (f"the ground-truth path is {m['path_m']:.1f} m long: no KITTI devkit segment "
                            f"({min(ev.ODOMETRY_LENGTHS)}..{max(ev.ODOMETRY_LENGTHS)} m) fits, so no t_err / r_err")
        else:
            odo_cv = ev.odometry_errors(gt, ev.constant_velocity_baseline(M), align="scale")
            lengths_note = "KITTI devkit lengths 100..800 m"
        flat.update({f"{k}_{seq.name}": m[k] for k in ev.POSE_MEASURES})
        for base_name, base_ate in (("constant speed, straight", ate_cv), ("zero motion", ate_zero)):
            base_rows.setdefault(base_name, {})[f"ate_{seq.name}"] = base_ate["mean"]
        times = seq.times()
        for folder, poses in (("kitti", aligned), ("kitti_unaligned", traj), ("kitti_gt", gt)):
            ev.write_kitti_trajectory(out / "trajectories" / folder / f"{seq.name}.txt", poses)
        ev.write_tum_trajectory(out / "trajectories" / "tum" / f"{seq.name}.txt", aligned, times)
        ev.write_tum_trajectory(out / "trajectories" / "tum_gt" / f"{seq.name}.txt", gt, times)
        per_seq[seq.name] = {
            "num_frames": M, "ate": ate, "ate_direct": m["details"]["ate_direct"], "yaw": m["details"]["yaw"],
            "odometry": odo, "rpe": rpe, "odometry_lengths_note": lengths_note, "path_length_m": m["path_m"],
            "baselines": {"constant_speed": {"ate": ate_cv, "odometry": odo_cv}, "zero_motion": {"ate": ate_zero}},
            "ate_components": ev.ate_components(gt, traj, N),
        }
        table[ours][seq.name] = ate
        if L != N:
            table[f"ours, net on {N}-frame snippets"][seq.name] = m["details"]["ate_direct"]
        table["constant speed, straight (baseline)"][seq.name] = ate_cv
        table["zero motion (baseline)"][seq.name] = ate_zero
        curves = {"ours (scale-aligned)": aligned}
        if args.refine_steps > 0:
            # imported on use, not at the top: building --help must not load torch / the library
            from .. import refinement

            factor = int(args.refine_scale)
            big = SnippetDataset.from_kitti_odometry(odo_root, [name], snippet_length=1,
                                                     size=(factor * size[0], factor * size[1]), load_poses=False)
            refined = refinement.refine_pose_vectors(models["depth"], inference.FrameSource(big), vecs, big[0]["K"],
                                                     steps=args.refine_steps, depth_size=size,
                                                     levels=args.refine_levels)
            mr = ev.sequence_pose_measures(gt, ev.snippet_poses_from_vectors(refined), None, N)
            flat_refined.update({f"{k}_{seq.name}": mr[k] for k in ev.POSE_MEASURES if k != "ate_direct"})
            table[refined_row][seq.name] = mr["details"]["ate"]
            per_seq[seq.name]["refined"] = {
                "steps": args.refine_steps, "levels": args.refine_levels, "scale": factor, "ate": mr["details"]["ate"], "yaw": mr["details"]["yaw"],
                "odometry": mr["details"]["odometry"], "rpe": mr["details"]["rpe"],
                "ate_components": ev.ate_components(gt, mr["details"]["trajectory"], N)}
            ref_aligned = ev.align_trajectory(gt, mr["details"]["trajectory"], "scale")
            ev.write_kitti_trajectory(out / "trajectories" / "kitti_refined" / f"{seq.name}.txt", ref_aligned)
            curves["ours + refinement (scale-aligned)"] = ref_aligned
        if not args.no_figures:
            # imported on use, not at the top: building --help must not load torch / the library
            from ..viz import plot_trajectories

            cv = ev.align_trajectory(gt, ev.constant_velocity_baseline(M), "scale")
            fig = plot_trajectories(gt, {**curves, "constant speed": cv},
                                    title=f"sequence {seq.name}")
            _save_figure(fig, out / "figures" / f"trajectory_{seq.name}.png")
    names = list(per_seq)
    print(ev.format_ate_table(table, names, title=f"ATE (Table I layout): {N}-frame snippets, mean ± std, "
                                                  f"pose net window {L} frames"))
    print(ev.format_ate_table(ev.PAPER_ATE_ROWS, names, title=PAPER_NOTE))
    print(ev.format_pose_table(flat, names, rows=base_rows,
                               title=f"Pose measures ({args.checkpoint.stem}; full trajectories chained from the "
                                     f"{L}-frame windows, t_err/r_err/RPE after one least-squares scale)"))
    if flat_refined:
        print(ev.format_pose_table(flat_refined, names,
                                   title=f"Pose measures after photometric refinement ({args.refine_levels} levels x "
                                         f"{args.refine_steps} steps, up to {args.refine_scale}x the input size) (ganvo_lite.refinement; not part of GANVO)"))
    print(_format_ate_components(per_seq, N))
    result = {
        "task": "pose", "checkpoint": str(args.checkpoint), "odometry_root": str(odo_root),
        "input_size": list(size), "pose_net_window": L, "ate_snippet_length": N,
        "protocol": {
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
        },
        "sequences": per_seq,
        "paper_kitti": {k: {s: {"mean": m, "std": sd} for s, (m, sd) in v.items()} for k, v in ev.PAPER_ATE_ROWS.items()},
    }
    _write_json(out / "pose_results.json", result)
    return result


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


def run(args: argparse.Namespace) -> int:
    # imported on use, not at the top: building --help must not load torch / the library
    from .. import evaluation as ev
    from ..training import load_models

    args.cap = ev.DEPTH_CAP if args.cap is None else args.cap
    args.ate_length = ev.ATE_SNIPPET_LENGTH if args.ate_length is None else args.ate_length

    device = _device(args.device)
    models, cfg = load_models(args.checkpoint, device)
    needs_root = ((args.task in ("depth", "all") and (args.split is None or args.raw_root is None))
                  or (args.task in ("pose", "all") and args.odometry_root is None))
    if args.data is not None:
        root = Path(args.data)
    elif needs_root:  # the miniature dataset; real KITTI users pass --split/--raw-root/--odometry-root
        # imported on use, not at the top: building --help must not load torch / the library
        from ..data.synthetic import ensure_mini

        root = Path(ensure_mini())
    else:
        root = None
    out = args.out or Path("runs") / "evaluate" / args.checkpoint.stem
    out.mkdir(parents=True, exist_ok=True)
    if args.task in ("depth", "all"):
        evaluate_depth_task(models, cfg, args, root, out, device)
    if args.task in ("pose", "all"):
        evaluate_pose_task(models, cfg, args, root, out, device)
    print(f"results written to {out}")
    return 0
