"""Miniature -> real on the committed real frames (``data/real/``): a short fine-tune with the documented
recipe (``data/configs/real_finetune.json``) and the committed real-fine-tuned model, on held-out frames.

Training uses KITTI odometry 07 frames 0-119 only; frames 120-159 are held out (as in
``research/real_finetune.py``, which measured the bounds below on the full budget).
"""
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from ganvo_lite import evaluation as ev
from ganvo_lite import inference
from ganvo_lite import prepare as prep
from ganvo_lite.__main__ import main
from ganvo_lite.config import Config
from ganvo_lite.data.odometry import OdometrySequence
from ganvo_lite.training import Trainer, load_models
from ganvo_lite.training.step import forward_snippet

REPO = Path(__file__).resolve().parents[1]
ODOM = REPO / "data" / "real" / "kitti_odometry_07"
MINI = REPO / "data" / "checkpoints" / "ganvo_mini.pt"
REAL = REPO / "data" / "checkpoints" / "ganvo_mini_real.pt"
RECIPE = REPO / "data" / "configs" / "real_finetune.json"
TRAIN, HELDOUT = range(0, 120), range(120, 160)
SHORT_STEPS = 40           # from the committed miniature model: held-out L_g 0.204 before, 0.178 after 40 steps


@pytest.fixture(scope="module")
def prepared(tmp_path_factory):
    """The committed 07 frames prepared at 64x208, with list files of the training and held-out centres."""
    out = tmp_path_factory.mktemp("real") / "o07"
    assert main(["prepare", "kitti-odometry", "--root", str(ODOM), "--out", str(out), "--height", "64",
                 "--width", "208", "--quiet"]) == 0
    frames = json.loads((out / "07" / ".done.json").read_text())["frames"]
    lists = {}
    for name, allowed in (("train", TRAIN), ("heldout", HELDOUT)):
        centres = [frames[i] for i in range(1, len(frames) - 1) if all(int(frames[j]) in allowed for j in (i - 1, i, i + 1))]
        lists[name] = out / f"{name}_centres.txt"
        lists[name].write_text("".join(f"07 {f}\n" for f in centres))
    assert len(prep.read_list(lists["heldout"])) == 38   # centres 121..158
    return out, lists


@torch.no_grad()
def held_out_l_g(models, cfg, dataset) -> float:
    for m in models.values():
        m.eval()
    batch = {k: torch.stack([dataset[i][k] for i in range(len(dataset))]) for k in ("imgs", "K")}
    return float(forward_snippet(models, batch, cfg)["l_g"])


def test_short_real_finetune_lowers_held_out_l_g(prepared, tmp_path):
    out, lists = prepared
    cfg = Config.from_dict(json.loads(RECIPE.read_text()))
    cfg.train.max_steps, cfg.train.threads, cfg.train.log_every = SHORT_STEPS, 1, 10
    torch.set_num_threads(1)
    heldout = prep.PreparedSnippetDataset(out, lists["heldout"], load_poses=False)
    train_set = prep.PreparedSnippetDataset(out, lists["train"], augment=True, hflip=cfg.data.hflip,
                                            max_scale=cfg.data.max_scale, seed=0, load_poses=False)
    mini, mini_cfg = load_models(MINI, "cpu")
    before = held_out_l_g(mini, mini_cfg, heldout)
    trainer = Trainer(cfg, tmp_path / "run", train_set=train_set, val_sets={}, quiet=True)
    trainer.init_from(MINI)
    trainer.fit()
    after = held_out_l_g(trainer.models, cfg, heldout)
    print(f"\nheld-out real L_g: miniature-only {before:.4f}, after {SHORT_STEPS} real steps {after:.4f}")
    assert after < before


def test_committed_real_model_pose_on_held_out_real_frames():
    seq = OdometrySequence(ODOM, "07", camera=0)
    idx = list(HELDOUT)
    frames = torch.stack([torch.from_numpy(np.ascontiguousarray(seq.image(i))).permute(2, 0, 1).float() / 255.0
                          for i in idx])
    gt = seq.poses(camera=0)[idx]
    torch.set_num_threads(1)
    models, cfg = load_models(REAL, "cpu", expect="mini")
    net = ev.snippet_poses_from_vectors(inference.predict_pose_vectors(models["pose"], frames, 3))
    m = ev.sequence_pose_measures(gt, net, False, 5)
    # the straight constant-speed prior's 5-frame ATE, by hand: every 5-frame snippet is a straight line of
    # equal steps, scaled by least squares (sequence_ate does the alignment)
    prior = ev.sequence_ate(gt, ev.constant_velocity_snippets(len(gt) - 4, 5))["mean"]
    print(f"\ncommitted real model, held-out 07 frames 120-159: yaw corr {m['yaw_corr']:.3f}, "
          f"ATE {m['ate']:.4f} = {m['ate'] / prior:.2f}x the straight prior, drift {m['heading_drift_pct']:.0f} %")
    assert m["yaw_corr"] >= YAW_CORR_BOUND
    assert m["ate"] <= ATE_RATIO_BOUND * prior


YAW_CORR_BOUND = 0.9       # the target; measured 0.967 (data/real/README.md)
ATE_RATIO_BOUND = 0.8      # the target; measured 0.67x
