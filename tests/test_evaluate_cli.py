"""`python -m ganvo_lite evaluate` on an untrained checkpoint and a tiny KITTI-layout dataset.

The dataset is written here with the readers' own writers (a raw drive with annotated depth, an Eigen
split file, one odometry sequence with poses), so the test is quick and independent of the renderer.
"""
import json
import math

import numpy as np
import pytest
import torch

from ganvo_lite import evaluation as ev
from ganvo_lite.__main__ import main

H, W = 48, 160          # stored frame size (the mini preset resizes to 64x208)
DATE = "2011_09_26"
DRIVE = f"{DATE}_drive_0001_sync"
ODO_FRAMES = 14


@pytest.fixture(scope="module")
def tiny_root(tmp_path_factory):
    from ganvo_lite.data.kitti import write_calib_cam_to_cam, write_depth_png
    from ganvo_lite.data.odometry import odometry_projections, write_odometry_calib, write_poses, write_times
    from ganvo_lite.fileio import write_png

    root = tmp_path_factory.mktemp("tiny")
    rng = np.random.default_rng(0)
    K = np.array([[100.0, 0, W / 2], [0, 100.0, H / 2], [0, 0, 1]])
    write_calib_cam_to_cam(root / "raw" / DATE / "calib_cam_to_cam.txt", K, (W, H))
    drive = root / "raw" / DATE / DRIVE
    for i in range(4):
        write_png(drive / "image_02" / "data" / f"{i:010d}.png", rng.integers(0, 255, (H, W, 3), dtype=np.uint8))
        depth = np.linspace(5.0, 40.0, H)[:, None] * np.ones((1, W))
        write_depth_png(drive / "proj_depth" / "groundtruth" / "image_02" / f"{i:010d}.png", depth)
    (root / "splits").mkdir()
    (root / "splits" / "eigen_test_files.txt").write_text(f"{DATE}/{DRIVE} 0000000001 l\n{DATE}/{DRIVE} 0000000002 l\n")

    seq = root / "odometry" / "sequences" / "09"
    for i in range(ODO_FRAMES):
        write_png(seq / "image_2" / f"{i:06d}.png", rng.integers(0, 255, (H, W, 3), dtype=np.uint8))
    write_odometry_calib(seq / "calib.txt", odometry_projections(K), np.eye(4))
    write_times(seq / "times.txt", 0.1 * np.arange(ODO_FRAMES))
    step = np.eye(4)  # 1 m forward and 0.05 rad of yaw per frame: a gentle turn
    step[:3, :3] = [[math.cos(0.05), 0, math.sin(0.05)], [0, 1, 0], [-math.sin(0.05), 0, math.cos(0.05)]]
    step[2, 3] = 1.0
    poses = [np.eye(4)]
    for _ in range(ODO_FRAMES - 1):
        poses.append(poses[-1] @ step)
    poses = np.stack(poses)
    write_poses(root / "odometry" / "poses" / "09.txt", poses)
    return root


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    from ganvo_lite.config import Config
    from ganvo_lite.models import build_models
    from ganvo_lite.training import CHECKPOINT_FORMAT, save_checkpoint

    torch.manual_seed(0)
    cfg = Config.preset("mini")
    models = build_models(cfg.model)
    path = tmp_path_factory.mktemp("ckpt") / "untrained.pt"
    save_checkpoint(path, {"format": CHECKPOINT_FORMAT, "config": cfg.to_dict(), "step": 0, "epoch": 0,
                           "models": {k: m.state_dict() for k, m in models.items()}})
    return path


def test_evaluate_cli_writes_json_and_trajectories(tiny_root, checkpoint, tmp_path, capsys):
    out = tmp_path / "eval"
    rc = main(["evaluate", "--checkpoint", str(checkpoint), "--data", str(tiny_root), "--task", "all",
               "--sequences", "09", "--out", str(out), "--batch-size", "4"])
    assert rc == 0
    text = capsys.readouterr().out
    # Table II and Table I layouts, with the paper's rows labelled as another dataset
    assert "abs_rel" in text and "rmse_log" in text and "Seq.09" in text and "±" in text
    assert "GANVO (paper, KITTI)" in text and "different dataset" in text

    depth = json.loads((out / "depth_results.json").read_text())
    assert depth["num_images"] == 2 and set(ev.DEPTH_METRICS) <= set(depth["metrics"])
    assert all(np.isfinite(v) for v in depth["metrics"].values())
    assert [r["name"].split()[1] for r in depth["per_image"]] == ["0000000001", "0000000002"]
    assert 0 < depth["baselines"]["constant_median_depth"]["abs_rel"] < 1

    pose = json.loads((out / "pose_results.json").read_text())
    seq = pose["sequences"]["09"]
    assert seq["ate"]["num_snippets"] == ODO_FRAMES - 4 and np.isfinite(seq["ate"]["mean"])
    assert np.isfinite(seq["ate_direct"]["mean"]) and seq["ate_direct"]["num_snippets"] == ODO_FRAMES - 4
    # a 14 m sequence has no 100 m devkit segment: no number, a note that says why
    assert seq["odometry"] is None and "no KITTI devkit segment" in seq["odometry_lengths_note"]
    assert np.isfinite(seq["rpe"]["trans_rmse"]) and seq["yaw"]["heading_gt_deg"] == pytest.approx(13 * math.degrees(0.05))
    assert "yaw correlation per frame" in text and "n/a: 13 m < 100" in text
    assert math.isnan(seq["yaw"]["yaw_ratio"])  # a steady turn: constant per-frame yaw, spread undefined
    assert "ATE = sqrt(sum |err|^2) / N" in pose["protocol"]["ate"]
    # the ATE split by part of the motion: the full value is the chained ATE above, each part a number
    parts = seq["ate_components"]
    assert parts["ate"] == pytest.approx(seq["ate"]["mean"], rel=1e-9)
    assert all(np.isfinite(parts[k]) and parts[k] >= 0 for k in ev.ATE_COMPONENTS)
    assert "ATE by part of the motion" in text and "ours: only the step directions" in text

    gt = ev.read_kitti_trajectory(out / "trajectories" / "kitti_gt" / "09.txt")
    pred = ev.read_kitti_trajectory(out / "trajectories" / "kitti" / "09.txt")
    t, pred_tum = ev.read_tum_trajectory(out / "trajectories" / "tum" / "09.txt")
    assert gt.shape == pred.shape == (ODO_FRAMES, 4, 4)
    np.testing.assert_allclose(t, 0.1 * np.arange(ODO_FRAMES), atol=1e-9)
    np.testing.assert_allclose(pred_tum, pred, atol=1e-6)
    # the exported prediction is scale-aligned: starts at the gt's first pose
    np.testing.assert_allclose(pred[0], gt[0], atol=1e-6)
    # the exported ground truth is the sequence's camera-2 trajectory
    from ganvo_lite.data.odometry import OdometrySequence

    np.testing.assert_allclose(gt, OdometrySequence(tiny_root / "odometry", "09").poses(camera=2), atol=1e-6)
    assert (out / "figures" / "trajectory_09.png").stat().st_size > 0
    assert (out / "figures" / "depth_grid.png").stat().st_size > 0


def test_evaluate_cli_depth_only_cap50_without_scaling(tiny_root, checkpoint, tmp_path):
    out = tmp_path / "d"
    assert main(["evaluate", "--checkpoint", str(checkpoint), "--data", str(tiny_root), "--task", "depth",
                 "--cap", "50", "--no-median-scaling", "--no-figures", "--out", str(out)]) == 0
    depth = json.loads((out / "depth_results.json").read_text())
    assert depth["metrics"]["abs_rel"] > 0 and depth["scale_median"] == 1.0
    assert "not scaled" in depth["protocol"] and list(depth["paper_kitti"]) == ["GANVO cap 50m (paper, KITTI)"]
    assert not (out / "pose_results.json").exists() and not (out / "figures").exists()


def test_evaluate_cli_bad_checkpoint(tiny_root, tmp_path, capsys):
    from ganvo_lite.errors import CheckpointError

    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    # the CLI prints the project's error as one line naming the file and exits 1; --debug re-raises it
    assert main(["evaluate", "--checkpoint", str(bad), "--data", str(tiny_root), "--task", "depth"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "bad.pt" in err and "\n" not in err
    with pytest.raises(CheckpointError, match="bad.pt"):
        main(["evaluate", "--checkpoint", str(bad), "--data", str(tiny_root), "--task", "depth", "--debug"])


def test_pose_vectors_from_cached_frames_match_the_window_dataset(tiny_root, checkpoint):
    # inference reads every frame once and stacks windows itself; the result must equal running the
    # net on the dataset's own 3- and 5-frame windows (batch size 5 does not divide them: ragged end)
    from ganvo_lite import inference
    from ganvo_lite.data.dataset import SnippetDataset
    from ganvo_lite.training import load_models

    models, cfg = load_models(checkpoint)
    size = (cfg.data.height, cfg.data.width)
    frames = inference.FrameSource(SnippetDataset.from_kitti_odometry(tiny_root / "odometry", ["09"],
                                                                      snippet_length=1, size=size))
    for L in (3, 5):
        windows = SnippetDataset.from_kitti_odometry(tiny_root / "odometry", ["09"], snippet_length=L, size=size)
        ours = inference.predict_pose_vectors(models["pose"], frames, L, batch_size=5)
        with torch.no_grad():
            ref = models["pose"](torch.stack([windows[i]["imgs"] for i in range(len(windows))])).double().numpy()
        assert ours.shape == (ODO_FRAMES - L + 1, L - 1, 6)
        np.testing.assert_allclose(ours, ref, atol=1e-5)


def test_evaluate_cli_with_explicit_kitti_roots(tiny_root, checkpoint, tmp_path, monkeypatch):
    # the real-KITTI way: split file, raw root and odometry root given, no --data (and no miniature
    # dataset is rendered for it)
    import ganvo_lite.mini as mini

    monkeypatch.setattr(mini, "ensure_mini", lambda *a, **k: pytest.fail("miniature dataset requested"))
    out = tmp_path / "k"
    assert main(["evaluate", "--checkpoint", str(checkpoint), "--split", str(tiny_root / "splits" / "eigen_test_files.txt"),
                 "--raw-root", str(tiny_root / "raw"), "--odometry-root", str(tiny_root / "odometry"),
                 "--sequences", "9", "--no-figures", "--out", str(out)]) == 0
    assert json.loads((out / "depth_results.json").read_text())["num_images"] == 2
    assert list(json.loads((out / "pose_results.json").read_text())["sequences"]) == ["09"]
    assert (out / "trajectories" / "tum_gt" / "09.txt").is_file()


def test_evaluate_cli_refine_steps_adds_the_refined_rows(tiny_root, checkpoint, tmp_path, capsys):
    out = tmp_path / "eval_refined"
    assert main(["evaluate", "--checkpoint", str(checkpoint), "--data", str(tiny_root), "--task", "pose",
                 "--sequences", "09", "--out", str(out), "--refine-steps", "3", "--no-figures"]) == 0
    text = capsys.readouterr().out
    assert "photometric refinement (2x3 steps, up to 2x; not GANVO)" in text and "not part of GANVO" in text
    seq = json.loads((out / "pose_results.json").read_text())["sequences"]["09"]
    assert seq["refined"]["steps"] == 3 and seq["refined"]["scale"] == 2 and seq["refined"]["ate"]["num_snippets"] == ODO_FRAMES - 4
    assert np.isfinite(seq["refined"]["ate"]["mean"])
    assert seq["refined"]["ate_components"]["ate"] == pytest.approx(seq["refined"]["ate"]["mean"], rel=1e-9)
    assert "ours + refinement: only the rotations" in text
    # refinement moves the poses: the refined trajectory is not the net's
    net = ev.read_kitti_trajectory(out / "trajectories" / "kitti" / "09.txt")
    refined = ev.read_kitti_trajectory(out / "trajectories" / "kitti_refined" / "09.txt")
    assert refined.shape == net.shape and not np.allclose(refined, net)


@pytest.mark.parametrize("option, value", [("--refine-steps", "-1"), ("--batch-size", "0"), ("--refine-levels", "0"),
                                           ("--max-frames", "-2"), ("--cap", "0"), ("--ate-length", "1")])
def test_evaluate_cli_out_of_range_option_is_one_line(tiny_root, checkpoint, tmp_path, capsys, option, value):
    out = tmp_path / "never"
    assert main(["evaluate", "--checkpoint", str(checkpoint), "--data", str(tiny_root), "--out", str(out),
                 option, value]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"error: {option}: ") and value in err and "\n" not in err
    assert not out.exists()  # checked before anything runs
