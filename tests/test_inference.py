"""ganvo_lite.inference and `python -m ganvo_lite infer` on frames of the miniature dataset (the committed
checkpoint), read back with the project's own readers; and the bad inputs."""
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from ganvo_lite import evaluation as ev
from ganvo_lite import inference
from ganvo_lite.__main__ import main
from ganvo_lite.data.kitti import read_depth_png
from ganvo_lite.errors import DataFormatError
from ganvo_lite.fileio import read_png, write_png

CKPT = Path(__file__).resolve().parents[1] / "data" / "checkpoints" / "ganvo_mini.pt"
NUM = 9  # frames copied from sequence 09 (enough for 5-frame snippets, small enough to be quick)


@pytest.fixture(scope="module")
def models():
    from ganvo_lite.training import load_models

    return load_models(CKPT, "cpu")


@pytest.fixture(scope="module")
def frames_dir(mini_root, tmp_path_factory):
    src = Path(mini_root) / "odometry" / "sequences" / "09" / "image_2"
    dst = tmp_path_factory.mktemp("frames")
    for p in sorted(src.glob("*.png"))[:NUM]:
        shutil.copy(p, dst / p.name)
    return dst


def test_infer_writes_depth_pngs_and_trajectories(frames_dir, models, mini_root, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["infer", "--checkpoint", str(CKPT), "--images", str(frames_dir), "--out", str(out),
                 "--batch-size", "4"]) == 0
    names = sorted(p.name for p in frames_dir.glob("*.png"))
    assert sorted(p.name for p in (out / "depth").glob("*.png")) == names
    assert sorted(p.name for p in (out / "depth_color").glob("*.png")) == names
    # depth: KITTI convention, at the image's size, the network's metres (one quantisation step = 1/256 m)
    net, cfg = models
    img = read_png(frames_dir / names[0])
    d = read_depth_png(out / "depth" / names[0])
    assert d.shape == img.shape[:2] and d.dtype == np.float32 and (d > 0).all()
    ref = inference.predict_depth(net["depth"], inference.ImageFiles([frames_dir / names[0]]),
                                  size=(cfg.data.height, cfg.data.width))[0]
    assert np.abs(d - ref).max() <= 0.5 / 256 + 1e-6
    assert read_png(out / "depth_color" / names[0]).shape == img.shape
    # trajectory: both files, the same poses, readable by evaluate-trajectory against the ground truth
    kitti = ev.read_kitti_trajectory(out / "trajectory_kitti.txt")
    t, tum = ev.read_tum_trajectory(out / "trajectory_tum.txt")
    assert kitti.shape == (NUM, 4, 4) and np.allclose(t, np.arange(NUM))
    np.testing.assert_allclose(tum, kitti, atol=1e-6)
    np.testing.assert_allclose(kitti[0], np.eye(4), atol=1e-9)
    from ganvo_lite.data.odometry import OdometrySequence

    gt = OdometrySequence(Path(mini_root) / "odometry", "09").poses(camera=2)[:NUM]
    ev.write_kitti_trajectory(tmp_path / "gt.txt", gt)
    capsys.readouterr()
    assert main(["evaluate-trajectory", "--gt", str(tmp_path / "gt.txt"), "--pred", str(out / "trajectory_kitti.txt")]) == 0
    printed = capsys.readouterr().out
    assert "ATE (m):" in printed and "n/a" in printed  # 9 frames: no 100 m segment, said so
    r = ev.evaluate_trajectory(tmp_path / "gt.txt", out / "trajectory_kitti.txt")
    assert np.isfinite(r["ate"]) and r["num_matched"] == NUM


def test_one_inference_path(frames_dir, models, mini_root):
    """Files through ImageFiles give what the dataset gives (the resize of the training data)."""
    from ganvo_lite.data.dataset import SnippetDataset

    net, cfg = models
    size = (cfg.data.height, cfg.data.width)
    files = inference.ImageFiles(sorted(frames_dir.glob("*.png")), size=size)
    ds = SnippetDataset.from_kitti_odometry(Path(mini_root) / "odometry", ["09"], snippet_length=1, size=size,
                                            load_poses=False)
    for i in (0, NUM - 1):
        assert torch.equal(files[i], ds[i]["imgs"][0])
    traj = inference.predict_trajectory(net["pose"], files, 3, batch_size=4)
    ref = inference.predict_trajectory(net["pose"], torch.stack([ds[i]["imgs"][0] for i in range(NUM)]), 3)
    np.testing.assert_allclose(traj, ref, atol=1e-9)
    # snippets: 3-frame windows chained into 5-frame ones, or the net on 5-frame snippets directly
    chained = inference.predict_snippets(net["pose"], files, 3, 5)
    direct = inference.predict_snippets(net["pose"], files, 5, 5)
    assert chained.shape == direct.shape == (NUM - 4, 5, 4, 4)
    np.testing.assert_allclose(chained, ev.snippets_from_trajectory(traj, 5), atol=1e-9)
    # validation's cheaper estimate: every 2nd direct snippet, scored against the matching gt snippets
    np.testing.assert_allclose(inference.predict_snippets(net["pose"], files, 5, 5, stride=2), direct[::2], atol=1e-9)
    gt = ev.constant_velocity_baseline(NUM)
    assert ev.sequence_ate(gt, direct[::2], stride=2)["per_snippet"] == ev.sequence_ate(gt, direct)["per_snippet"][::2]
    # depth at the network's size or back at the input size
    d_net = inference.predict_depth(net["depth"], [files[0]], out_size="net")[0]
    big = torch.nn.functional.interpolate(files[0][None], scale_factor=2.0, mode="bilinear")[0]
    d_in = inference.predict_depth(net["depth"], [big], size=size)[0]
    assert d_net.shape == size and d_in.shape == tuple(big.shape[1:])


def test_infer_depth_only_for_fewer_than_three_frames(frames_dir, tmp_path, capsys):
    two = tmp_path / "two"
    two.mkdir()
    for p in sorted(frames_dir.glob("*.png"))[:2]:
        shutil.copy(p, two / p.name)
    out = tmp_path / "o"
    assert main(["infer", "--checkpoint", str(CKPT), "--images", str(two / "*.png"), "--out", str(out)]) == 0
    assert len(list((out / "depth").glob("*.png"))) == 2 and not (out / "trajectory_kitti.txt").exists()
    assert "needs at least 3" in capsys.readouterr().out


def test_infer_bad_inputs(frames_dir, tmp_path, capsys):
    def run(images):
        rc = main(["infer", "--checkpoint", str(CKPT), "--images", str(images), "--out", str(tmp_path / "o")])
        return rc, capsys.readouterr().err

    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "notes.txt").write_text("no images here")
    rc, err = run(empty)
    assert rc == 1 and f"{empty}: folder holds no image" in err
    rc, err = run(tmp_path / "nothing" / "*.png")
    assert rc == 1 and "no image file matches" in err
    mixed = tmp_path / "mixed"
    shutil.copytree(frames_dir, mixed)
    write_png(mixed / "000004.png", np.zeros((50, 60, 3), np.uint8))
    rc, err = run(mixed)
    assert rc == 1 and "000004.png: image is 60x50 (WxH) but the sequence's first image 000000.png is" in err
    broken = tmp_path / "broken"
    shutil.copytree(frames_dir, broken)
    (broken / "000002.png").write_bytes(b"\x89PNG truncated")
    rc, err = run(broken)
    assert rc == 1 and "000002.png: not a readable" in err
    with pytest.raises(DataFormatError, match="000002.png"):
        inference.load_frames(sorted(broken.glob("*.png")))
