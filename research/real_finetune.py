"""Miniature -> real: fine-tune the committed miniature model on a few real KITTI frames, and measure.

The real frames are the repository's own copy (``data/real/``, made by ``sample`` below from the
full-size originals): KITTI odometry 07 frames 0-159 (grey camera 0, with ground-truth poses) and 91
colour raw frames of one 2011-09-26 drive (no poses). Training uses 07 frames 0-119 (snippet windows
inside 0-119) and optionally raw frames 0-69; everything is measured on frames it did not train on:

* pose, 07 frames 120-159: per-frame yaw correlation, 5-frame ATE / the straight constant-speed prior's,
  worst heading drift (% of the turning) -- and the same on the training frames 0-119;
* L_g (the view-reconstruction loss, eval mode, no augmentation) on held-out 3-frame snippets: grey
  07 centres 121-158 and colour raw centres 71-89; and on the training snippets;
* depth pictures of a held-out grey frame and of a held-out colour frame (``--pictures``).

Commands (run from the repository root; ``--threads 1`` keeps to one core)::

    python research/real_finetune.py sample  --shared ../shared/real   # (re)make data/real/ from the originals
    python research/real_finetune.py sweep   --seeds 0 1               # every recipe x seed -> data/results/real_finetune.json
    python research/real_finetune.py configs                           # data/configs/real_*.json from the recipes
    python research/real_finetune.py commit                            # re-do the committed real model (one command)

``commit`` trains the chosen recipe (seed 0) from ``data/checkpoints/ganvo_mini.pt`` and exports
``data/checkpoints/ganvo_mini_real.pt``: after the miniature model is replaced by a longer-trained one,
that one command re-does the fine-tune (and ``sweep`` the table).
"""
from __future__ import annotations

import argparse
import copy
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from ganvo_lite import evaluation as ev  # noqa: E402
from ganvo_lite import inference  # noqa: E402
from ganvo_lite.config import Config  # noqa: E402

REAL = REPO / "data" / "real"
ODOM_SAMPLE = REAL / "kitti_odometry_07"          # odometry layout, grey image_0, 64x208
RAW_SAMPLE = REAL / "kitti_raw_2011_09_26"        # raw layout, colour image_02, 64x208
RAW_DRIVE = ("2011_09_26", "9001")                # the placeholder drive number of the source (see its README)
SAMPLE_SIZE = (64, 208)                           # (H, W): the mini preset's network size
MINI_CKPT = REPO / "data" / "checkpoints" / "ganvo_mini.pt"
REAL_CKPT = REPO / "data" / "checkpoints" / "ganvo_mini_real.pt"
MINI_NAME = "data/checkpoints/ganvo_mini.pt"      # how rows name the committed miniature model as their start
RESULTS = REPO / "data" / "results" / "real_finetune.json"
CONFIGS = REPO / "data" / "configs"
TRAIN_FRAMES = range(0, 120)                      # 07 frames trained on
HELDOUT_FRAMES = range(120, 160)                  # 07 frames held out
RAW_TRAIN_FRAMES = range(0, 70)                   # raw frames trained on (a recipe with raw frames)
RAW_HELDOUT_FRAMES = range(70, 91)                # raw frames held out (colour L_g)
STEPS = 200

# ------------------------------------------------------------------------------------------------------
# recipes: the mini preset plus the changes each tries (every one a Config field, so `train --config` runs it)
# ------------------------------------------------------------------------------------------------------
#: name -> (start from the miniature model?, train on raw colour frames too?, mix in rendered snippets?,
#:          --set overrides; ``train.frozen_bn=depth`` keeps the depth net's batch-norm statistics fixed)
#: depth lr 2e-6, pose lr 100x that (2e-4), constant, the depth net's batch-norm statistics fixed
_BN_FROZEN = ["train.lr=2e-6", "train.pose_lr_scale=100", "train.lr_decay_every_fraction=0", "train.frozen_bn=depth"]
RECIPES = {
    "finetune_depth_lr_1/100": (True, False, False,
                                ["train.lr=2e-6", "train.pose_lr_scale=100", "train.lr_decay_every_fraction=0"]),
    "finetune_lr2e-4": (True, False, False, ["train.lr=2e-4", "train.lr_decay_every_fraction=0"]),
    "finetune_depth_lr_1/100_bn_frozen": (True, False, False,
                                          ["train.lr=2e-6", "train.pose_lr_scale=100",
                                           "train.lr_decay_every_fraction=0", "train.frozen_bn=depth"]),
    "finetune_lr2e-4_mixed": (True, False, True, ["train.lr=2e-4", "train.lr_decay_every_fraction=0"]),
    # the same recipe with the pose lr 4x lower (5e-5)
    "finetune_depth_lr_1/400_pose_lr_5e-5_bn_frozen": (True, False, False,
                                                      ["train.lr=2e-6", "train.pose_lr_scale=25",
                                                       "train.lr_decay_every_fraction=0", "train.frozen_bn=depth"]),
    # + the raw colour frames 0-69 (no poses: self-supervision of one more drive, in colour)
    "finetune_depth_lr_1/100_bn_frozen_raw": (True, True, False, _BN_FROZEN),
    "finetune_depth_lr_1/100_bn_frozen_raw_cosine": (True, True, False, _BN_FROZEN + ["train.lr_schedule=cosine"]),
    # + as many rendered miniature snippets as real ones in the same shuffled stream
    "finetune_depth_lr_1/100_bn_frozen_mixed": (True, False, True, _BN_FROZEN),
    "finetune_depth_lr_1/100_bn_frozen_mixed_cosine": (True, False, True,
                                                       _BN_FROZEN + ["train.lr_schedule=cosine"]),
    "scratch": (False, False, False, []),
}
#: recipes whose result is the mean of the weights of the last K kept checkpoints (kept every KEEP_EVERY steps)
#: instead of the last step's: with a constant pose lr of 2e-4 on ~115 real snippets the held-out measures of
#: the last step swing from one 50-step checkpoint to the next (seed 1: yaw correlation 0.38-0.94 between
#: steps 300 and 600), so which step a run ends on decides as much as the recipe
AVERAGED = {f"finetune_depth_lr_1/100_bn_frozen{v}_avg8": 8 for v in ("", "_raw", "_mixed")}
for _name in AVERAGED:
    RECIPES[_name] = RECIPES[_name[:-len("_avg8")]]
KEEP_EVERY = 50
#: the recipe and budget of the committed real model (chosen from the sweep)
CHOSEN = "finetune_depth_lr_1/100_bn_frozen_mixed_avg8"
COMMIT_STEPS = 600
#: the recipe of data/configs/real_finetune.json: the chosen one
CONFIG_RECIPE = CHOSEN


def recipe_config(name: str, seed: int = 0, steps: int = STEPS, threads: int = 1, extra=()) -> Config:
    """``Config.preset("mini")`` plus the recipe's overrides and ``extra`` ones (no data root: the caller sets it)."""
    cfg = Config.preset("mini")
    cfg.apply_overrides(list(RECIPES[name][3]) + list(extra))
    cfg.train.seed, cfg.train.max_steps, cfg.train.threads = seed, steps, threads
    cfg.train.val_every = 0           # held-out measures are computed here, not by the trainer
    cfg.train.ckpt_every = steps
    cfg.data.cache_frames = True
    return cfg


# ------------------------------------------------------------------------------------------------------
# the committed sample
# ------------------------------------------------------------------------------------------------------
def make_sample(shared: Path) -> None:
    """Write ``data/real/`` from the full-size originals: frames resized to 64x208 with the training data's
    resize (``resize_with_intrinsics``: INTER_AREA), projection matrices scaled with them (rows 1 and 2 of
    ``P`` by W/W0 and H/H0), poses and times copied unchanged. Grey frames stay 1-channel PNGs."""
    from ganvo_lite.data.dataset import resize_with_intrinsics
    from ganvo_lite.data.odometry import OdometrySequence
    from ganvo_lite.data.calib import format_numbers, parse_calib
    from ganvo_lite.fileio import read_png, write_png

    H, W = SAMPLE_SIZE
    src = shared / "kitti_odometry_07_160"
    seq = OdometrySequence(src, "07", camera=0)
    dst = ODOM_SAMPLE / "sequences" / "07"
    if ODOM_SAMPLE.exists():
        shutil.rmtree(ODOM_SAMPLE)
    (dst / "image_0").mkdir(parents=True)
    H0, W0 = seq.image_size
    for f in seq.frames:
        img = read_png(seq.path / "image_0" / f"{f}.png")            # (370, 1226) uint8
        small, _ = resize_with_intrinsics(img[:, :, None], np.eye(3), (H, W))
        write_png(dst / "image_0" / f"{f}.png", small.reshape(H, W))
    S = np.diag([W / W0, H / H0, 1.0])
    calib = seq.calib()
    lines = [f"P{i}: " + format_numbers(S @ calib[f"P{i}"]) for i in range(4)]
    (dst / "calib.txt").write_text("\n".join(lines) + "\n")
    shutil.copy(seq.path / "times.txt", dst / "times.txt")
    (ODOM_SAMPLE / "poses").mkdir()
    shutil.copy(src / "poses" / "07.txt", ODOM_SAMPLE / "poses" / "07.txt")

    rsrc = shared / "kitti_raw_2011_09_26_91" / RAW_DRIVE[0]
    if RAW_SAMPLE.exists():
        shutil.rmtree(RAW_SAMPLE)
    rdst = RAW_SAMPLE / RAW_DRIVE[0]
    frames_dst = rdst / f"{RAW_DRIVE[0]}_drive_{RAW_DRIVE[1]}_sync" / "image_02" / "data"
    frames_dst.mkdir(parents=True)
    frames_src = rsrc / f"{RAW_DRIVE[0]}_drive_{RAW_DRIVE[1]}_sync" / "image_02" / "data"
    paths = sorted(frames_src.glob("*.png"))
    H0r, W0r = read_png(paths[0]).shape[:2]
    for p in paths:
        small, _ = resize_with_intrinsics(read_png(p), np.eye(3), (H, W))
        write_png(frames_dst / p.name, small)
    # calib_cam_to_cam.txt: the rectified sizes and projections follow the resize; the unrectified sensor
    # calibration (S_xx, K_xx, D_xx) describes the raw 1392x512 sensor and is kept as it is
    numeric, textual = parse_calib(rsrc / "calib_cam_to_cam.txt")
    Sr = np.diag([W / W0r, H / H0r, 1.0])
    out = []
    for line in (rsrc / "calib_cam_to_cam.txt").read_text().splitlines():
        key = line.partition(":")[0].strip()
        if key.startswith("S_rect_"):
            line = f"{key}: " + format_numbers([W, H])
        elif key.startswith("P_rect_"):
            line = f"{key}: " + format_numbers(Sr @ numeric[key].reshape(3, 4))
        out.append(line)
    (rdst / "calib_cam_to_cam.txt").write_text("\n".join(out) + "\n")
    for name in ("calib_velo_to_cam.txt", "calib_imu_to_velo.txt"):
        shutil.copy(rsrc / name, rdst / name)
    print(f"wrote {ODOM_SAMPLE} ({len(seq.frames)} frames) and {RAW_SAMPLE} ({len(paths)} frames) at {H}x{W}")


# ------------------------------------------------------------------------------------------------------
# prepared data and held-out sets
# ------------------------------------------------------------------------------------------------------
def prepare_real(work: Path) -> dict[str, Path]:
    """``prepare kitti-odometry`` / ``kitti-raw`` of the committed sample at 64x208 (the CLI, as a user runs
    it), plus list files of the training and held-out centres. Returns their paths."""
    H, W = SAMPLE_SIZE
    out = {"odom": work / "prep_07", "raw": work / "prep_raw"}
    for dataset, root, dst in (("kitti-odometry", ODOM_SAMPLE, out["odom"]), ("kitti-raw", RAW_SAMPLE, out["raw"])):
        if not (dst / "prepared.json").is_file():
            subprocess.run([sys.executable, "-m", "ganvo_lite", "prepare", dataset, "--root", str(root),
                            "--out", str(dst), "--height", str(H), "--width", str(W), "--quiet"], check=True,
                           cwd=REPO)
    odom_frames = json.loads((out["odom"] / "07" / ".done.json").read_text())["frames"]
    raw_folder = next(p for p in out["raw"].iterdir() if (p / ".done.json").is_file())
    raw_frames = json.loads((raw_folder / ".done.json").read_text())["frames"]

    def write(path, folder, frames, allowed):
        # centres whose 3-frame window (neighbours in the kept order) lies inside `allowed`
        keep = [frames[i] for i in range(1, len(frames) - 1)
                if all(int(frames[j]) in allowed for j in (i - 1, i, i + 1))]
        path.write_text("".join(f"{folder} {f}\n" for f in keep))
        return path

    out["odom_train"] = write(work / "odom_train.txt", "07", odom_frames, TRAIN_FRAMES)
    out["odom_heldout"] = write(work / "odom_heldout.txt", "07", odom_frames, HELDOUT_FRAMES)
    out["raw_train"] = write(work / "raw_train.txt", raw_folder.name, raw_frames, RAW_TRAIN_FRAMES)
    out["raw_heldout"] = write(work / "raw_heldout.txt", raw_folder.name, raw_frames, RAW_HELDOUT_FRAMES)
    return out


def real_sequence():
    """The committed 07 sample: ``(frames (160,3,64,208) float in [0,1], gt poses (160,4,4) camera 0)``."""
    from ganvo_lite.data.odometry import OdometrySequence

    seq = OdometrySequence(ODOM_SAMPLE, "07", camera=0)
    frames = torch.stack([torch.from_numpy(np.ascontiguousarray(seq.image(i))).permute(2, 0, 1).float() / 255.0
                          for i in range(len(seq))])
    return frames, seq.poses(camera=0)


def pose_measures(pose_net, frames: torch.Tensor, gt: np.ndarray, cfg: Config) -> dict:
    """Yaw correlation, 5-frame ATE and its ratio to the straight constant-speed prior, worst heading drift."""
    L, N = int(cfg.data.snippet_length), int(cfg.data.ate_length)
    net = ev.snippet_poses_from_vectors(inference.predict_pose_vectors(pose_net, frames, L))
    m = ev.sequence_pose_measures(gt, net, None if L == N else False, N)
    prior = ev.sequence_ate(gt, ev.constant_velocity_snippets(len(gt) - N + 1, N))["mean"]
    return {"yaw_corr": m["yaw_corr"], "ate": m["ate"], "ate_prior": prior, "ate_ratio": m["ate"] / prior,
            "heading_drift_pct": m["heading_drift_pct"], "trajectory": m["details"]["trajectory"]}


@torch.no_grad()
def mean_l_g(models: dict, dataset, cfg: Config, batch_size: int = 8) -> float:
    """Mean view-reconstruction loss L_g over ``dataset``'s snippets (eval mode: BN running statistics)."""
    from ganvo_lite.training.step import forward_snippet

    for m in models.values():
        m.eval()
    total, count = 0.0, 0
    for start in range(0, len(dataset), batch_size):
        items = [dataset[i] for i in range(start, min(start + batch_size, len(dataset)))]
        batch = {"imgs": torch.stack([it["imgs"] for it in items]), "K": torch.stack([it["K"] for it in items])}
        total += float(forward_snippet(models, batch, cfg)["l_g"]) * len(items)
        count += len(items)
    return total / count


#: frames whose depth maps are compared with the miniature model's and drawn: 07 (grey, held out), raw (colour)
PICTURE_FRAMES_07 = list(range(120, 160, 4))
PICTURE_FRAMES_RAW = list(range(70, 91, 4))


def picture_images() -> dict[str, torch.Tensor]:
    """``{"07": (10,3,64,208), "raw": (6,3,64,208)}`` held-out frames of the depth comparisons."""
    from ganvo_lite.data.sequence import read_rgb

    frames, _ = real_sequence()
    folder = RAW_SAMPLE / RAW_DRIVE[0] / f"{RAW_DRIVE[0]}_drive_{RAW_DRIVE[1]}_sync" / "image_02" / "data"
    raw = [torch.from_numpy(np.ascontiguousarray(read_rgb(folder / f"{i:010d}.png"))).permute(2, 0, 1).float() / 255
           for i in PICTURE_FRAMES_RAW]
    return {"07": frames[PICTURE_FRAMES_07], "raw": torch.stack(raw)}


def log_depth_change(depths, reference) -> float:
    """Mean |log d - log d_ref| after scaling each map by its median (the scale is unobservable): how far the
    depth maps moved from the reference's, 0 = the same shape. Not an error measure (no ground truth)."""
    out = [np.abs(np.log(d / np.median(d)) - np.log(r / np.median(r))).mean() for d, r in zip(depths, reference)]
    return float(np.mean(out))


def save_depth_strip(path: Path, depth_net, images: dict) -> None:
    """A PNG: the picture frames on top, their disparity (1/depth, each map scaled to its own range) below."""
    import cv2

    rows = []
    for key in ("07", "raw"):
        imgs = images[key]
        disp = [1.0 / d for d in inference.predict_depth(depth_net, imgs)]
        top = np.concatenate([(im.permute(1, 2, 0).numpy() * 255).astype(np.uint8) for im in imgs], axis=1)
        bottom = np.concatenate([cv2.applyColorMap(((x - x.min()) / (np.ptp(x) + 1e-9) * 255).astype(np.uint8),
                                                   cv2.COLORMAP_MAGMA)[:, :, ::-1] for x in disp], axis=1)
        rows += [top, bottom]
    width = max(r.shape[1] for r in rows)
    rows = [np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0))) for r in rows]
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), np.concatenate(rows, axis=0)[:, :, ::-1])


def measure(models: dict, cfg: Config, prep: dict[str, Path], real=None, reference_depths=None,
            images=None) -> dict:
    """Every number of the table for one set of networks (see the module docstring). With
    ``reference_depths`` (the miniature model's maps of :func:`picture_images`), also how far the depth maps
    moved from them (``depth_change_07`` grey, ``depth_change_raw`` colour)."""
    from ganvo_lite.data.prepared import PreparedSnippetDataset

    frames, gt = real if real is not None else real_sequence()
    for m in models.values():
        m.eval()
    out = {}
    for split, rng in (("heldout", HELDOUT_FRAMES), ("train", TRAIN_FRAMES)):
        idx = list(rng)
        p = pose_measures(models["pose"], frames[idx], gt[idx], cfg)
        out.update({f"{k}_{split}": float(v) for k, v in p.items() if k != "trajectory"})
    for key, root, lst in (("l_g_heldout", "odom", "odom_heldout"), ("l_g_train", "odom", "odom_train"),
                           ("l_g_raw_heldout", "raw", "raw_heldout")):
        ds = PreparedSnippetDataset(prep[root], prep[lst], snippet_length=3, augment=False, load_poses=False)
        out[key] = mean_l_g(models, ds, cfg)
    if reference_depths is not None:
        for key in ("07", "raw"):
            depths = inference.predict_depth(models["depth"], images[key])
            out[f"depth_change_{key}"] = log_depth_change(depths, reference_depths[key])
    return out


# ------------------------------------------------------------------------------------------------------
# training
# ------------------------------------------------------------------------------------------------------
def _without_mix(cfg: Config) -> Config:
    """A copy of ``cfg`` that reads the miniature dataset alone (its root and mix root cleared)."""
    out = copy.deepcopy(cfg)
    out.data.root = out.data.mix_root = ""
    return out


def train_recipe(name: str, seed: int, prep: dict[str, Path], run_dir: Path, steps: int = STEPS,
                 init: Path = MINI_CKPT, extra=()):
    """Train one recipe; returns ``(trainer, seconds)``."""
    from ganvo_lite.data.prepared import PreparedSnippetDataset
    from ganvo_lite.models import build_models
    from ganvo_lite.runtime import configure_torch
    from ganvo_lite.training import Trainer
    from ganvo_lite.training.checkpoint import average_last_kept, load_checkpoint
    from ganvo_lite.training.data import MixedSnippets, build_train_set, mix_in

    from_mini, with_raw, mixed, _ = RECIPES[name]
    cfg = recipe_config(name, seed, steps, extra=extra)
    configure_torch(cfg.train.threads, flush_denormal=True)
    d = cfg.data
    common = dict(snippet_length=d.snippet_length, augment=d.augment, hflip=d.hflip, max_scale=d.max_scale,
                  seed=seed, load_poses=False)
    parts = [PreparedSnippetDataset(prep["odom"], prep["odom_train"], **common)]
    if with_raw:
        parts.append(PreparedSnippetDataset(prep["raw"], prep["raw_train"], **common))
    real_set = parts[0] if len(parts) == 1 else MixedSnippets(parts)
    # as many rendered snippets as real ones, drawn evenly from the miniature training list (= data.mix_root)
    train_set = mix_in(real_set, build_train_set(_without_mix(cfg))) if mixed else real_set
    if run_dir.exists():
        shutil.rmtree(run_dir)
    models = build_models(cfg)
    if name in AVERAGED:
        cfg.train.keep_every = KEEP_EVERY
    trainer = Trainer(cfg, run_dir, train_set=train_set, val_sets={}, quiet=True, models=models)
    if from_mini:
        trainer.init_from(init)
    t0 = time.perf_counter()
    trainer.fit()
    if name in AVERAGED:
        state = load_checkpoint(average_last_kept(run_dir, AVERAGED[name]))
        for key, net in trainer.models.items():
            net.load_state_dict(state["models"][key])
    return trainer, time.perf_counter() - t0


def result_checkpoint(name: str, run_dir: Path) -> Path:
    """The file that holds a finished run's result: the averaged weights for :data:`AVERAGED` recipes."""
    return run_dir / ("checkpoint_avg.pt" if name in AVERAGED else "checkpoint.pt")


def load_results() -> dict:
    if RESULTS.is_file():
        return json.loads(RESULTS.read_text())
    return {"runs": []}


def save_results(results: dict) -> None:
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(results, indent=1) + "\n")


def describe() -> dict:
    return {
        "how": "python research/real_finetune.py sweep (mini preset + each recipe's overrides, 1 torch thread, "
               "600-step rows: checkpoints kept every 50 steps, held-out measures of each in heldout_every_50_steps; "
               "'_avg8' = the mean of the weights kept at steps 250-600 of the same run; "
               "batch 4, 64x208; trained on KITTI odometry 07 frames 0-119 of data/real/ (+ raw colour frames "
               "0-69 where a recipe says so; + as many rendered miniature snippets for 'mixed'); measured on 07 frames "
               "120-159 (held out) and 0-119 (trained on); L_g in eval mode without augmentation; "
               "the machine's 2 cores were shared with other jobs (seconds are not comparable)",
        "train_frames_07": [TRAIN_FRAMES.start, TRAIN_FRAMES.stop - 1],
        "heldout_frames_07": [HELDOUT_FRAMES.start, HELDOUT_FRAMES.stop - 1],
        "raw_train_frames": [RAW_TRAIN_FRAMES.start, RAW_TRAIN_FRAMES.stop - 1],
        "raw_heldout_frames": [RAW_HELDOUT_FRAMES.start, RAW_HELDOUT_FRAMES.stop - 1],
        "recipes": {k: {"from_miniature_model": v[0], "raw_frames": v[1], "rendered_mixed_in": v[2],
                        "depth_bn_statistics_frozen": any(o.startswith("train.frozen_bn=") and "depth" in o
                                                          for o in v[3]),
                        "set": v[3], "mean_of_last_kept": AVERAGED.get(k, 0),
                        "kept_every": KEEP_EVERY if k in AVERAGED else 0} for k, v in RECIPES.items()},
    }


def start_name(init: Path) -> str:
    """How a row names its starting point: the path relative to the repository when inside it (the committed
    miniature model), else ``<run folder>/<file>`` (e.g. a kept checkpoint of a longer miniature run)."""
    init = Path(init).resolve()
    try:
        return str(init.relative_to(REPO))
    except ValueError:
        return f"{init.parent.name}/{init.name}"


def sweep(recipes, seeds, steps: int, work: Path, init: Path = MINI_CKPT) -> None:
    """Every recipe x seed from ``init`` (fine-tunes; ``scratch`` ignores it); the rows name the start
    (``init``) and the miniature-only row of that start is measured as well."""
    from ganvo_lite.training import load_models

    torch.set_num_threads(1)  # one core (the training runs set the same through configure_torch)
    prep = prepare_real(work)
    real = real_sequence()
    images = picture_images()
    start = start_name(init)
    models, cfg = load_models(init, "cpu")
    reference = {k: inference.predict_depth(models["depth"], v) for k, v in images.items()}
    base = {"recipe": "miniature_only", "seed": None, "steps": 0, "init": start,
            **measure(models, cfg, prep, real, reference, images)}
    save_depth_strip(work / "pictures" / f"miniature_only_{Path(start).stem}.png", models["depth"], images)
    results = load_results()
    results.update(describe())
    results["runs"] = [r for r in results["runs"]
                       if not (r["recipe"] == "miniature_only" and r.get("init", MINI_NAME) == start)] + [base]
    save_results(results)
    print(json.dumps(base))
    for seed in seeds:
        for name in recipes:
            tag = f"{name.replace('/', '_')}_s{seed}_{steps}_{Path(start).stem}"
            trainer, secs = train_recipe(name, seed, prep, work / "runs" / tag, steps, init=init)
            row = {"recipe": name, "seed": seed, "steps": steps, "init": start if RECIPES[name][0] else None,
                   "seconds": round(secs, 1),
                   **measure(trainer.models, trainer.cfg, prep, real, reference, images)}
            save_depth_strip(work / "pictures" / f"{tag}.png", trainer.models["depth"], images)
            results = load_results()  # another sweep (other seeds) may write the same file
            results["runs"] = [r for r in results["runs"]
                               if not (r["recipe"] == name and r["seed"] == seed and r["steps"] == steps
                                       and r.get("init", MINI_NAME) == row["init"])] + [row]
            save_results(results)
            print(json.dumps(row), flush=True)


def write_configs() -> list[Path]:
    """``data/configs/real_finetune.json`` (the chosen recipe) and ``real_scratch.json`` (from scratch):
    whole configs for ``train --config FILE --data PREPARED`` (``--init-from`` for the fine-tune)."""
    CONFIGS.mkdir(parents=True, exist_ok=True)
    out = []
    for fname, recipe in (("real_finetune.json", CONFIG_RECIPE), ("real_scratch.json", "scratch")):
        cfg = recipe_config(recipe, seed=0, steps=COMMIT_STEPS if recipe == CHOSEN else STEPS, threads=1)
        cfg.data.cache_frames = True
        if recipe in AVERAGED:  # the mean of the last kept checkpoints is the result (train: checkpoint_avg.pt)
            cfg.train.keep_every, cfg.train.average_last = KEEP_EVERY, AVERAGED[recipe]
        if RECIPES[recipe][2]:  # rendered snippets mixed in: as many as the real ones
            cfg.data.mix_root = "mini"
        path = CONFIGS / fname
        path.write_text(json.dumps(cfg.to_dict(), indent=2) + "\n")
        out.append(path)
    return out


def commit(work: Path, steps: int = COMMIT_STEPS, from_run: Path | None = None, init: Path = MINI_CKPT) -> None:
    """Train the chosen recipe (seed 0) from ``init`` and export it as data/checkpoints/ganvo_mini_real.pt; with
    ``from_run``, export that run's checkpoint instead (a sweep run of the same recipe, seed, steps and start:
    the same training). The committed row names its start (``init``), which the real tables follow."""
    from ganvo_lite.training import load_models
    from ganvo_lite.training.checkpoint import export_checkpoint

    torch.set_num_threads(1)
    prep = prepare_real(work)
    if from_run is None:
        trainer, _ = train_recipe(CHOSEN, 0, prep, work / "runs" / "commit", steps, init=init)
        src = result_checkpoint(CHOSEN, work / "runs" / "commit")
    else:
        src = result_checkpoint(CHOSEN, Path(from_run))
    export_checkpoint(src, REAL_CKPT)
    models, cfg = load_models(REAL_CKPT, "cpu")  # the float16 export, as users load it
    images = picture_images()
    mini, _ = load_models(init, "cpu")
    reference = {k: inference.predict_depth(mini["depth"], v) for k, v in images.items()}
    start = start_name(init)
    row = {"recipe": CHOSEN, "seed": 0, "steps": steps, "file": str(REAL_CKPT.relative_to(REPO)), "init": start,
           "how": f"python research/real_finetune.py commit (recipe {CHOSEN!r}, seed 0, {steps} steps, from "
                  f"{start}"
                  + (f"; the mean of the weights kept at the last {AVERAGED[CHOSEN]} multiples of {KEEP_EVERY} steps"
                     if CHOSEN in AVERAGED else "") + "), exported float16; measured from the exported file",
           **measure(models, cfg, prep, None, reference, images)}
    results = load_results()
    results["committed"] = row
    save_results(results)
    print(json.dumps(row))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("sample")
    s.add_argument("--shared", type=Path, default=REPO.parent / "shared" / "real")
    w = sub.add_parser("sweep")
    w.add_argument("--recipes", nargs="*", default=list(RECIPES))
    w.add_argument("--seeds", nargs="*", type=int, default=[0, 1])
    w.add_argument("--steps", type=int, default=STEPS)
    w.add_argument("--work", type=Path, default=REPO / "runs" / "real_finetune")
    w.add_argument("--init", type=Path, default=MINI_CKPT, help="the miniature model to fine-tune (default: the "
                   "committed one); rows name it")
    sub.add_parser("configs")
    c = sub.add_parser("commit")
    c.add_argument("--work", type=Path, default=REPO / "runs" / "real_finetune")
    c.add_argument("--steps", type=int, default=COMMIT_STEPS)
    c.add_argument("--from-run", type=Path, default=None,
                   help="export this finished run of the chosen recipe (seed 0, same steps) instead of training")
    c.add_argument("--init", type=Path, default=MINI_CKPT, help="the miniature model it starts from")
    args = p.parse_args(argv)
    if args.cmd == "sample":
        make_sample(args.shared)
    elif args.cmd == "sweep":
        sweep(args.recipes, args.seeds, args.steps, args.work, args.init)
    elif args.cmd == "configs":
        for path in write_configs():
            print(f"wrote {path}")
    else:
        commit(args.work, args.steps, args.from_run, args.init)
    return 0


if __name__ == "__main__":
    sys.exit(main())
