"""Real images: the first 160 frames of KITTI odometry sequence 07 (grey camera 0), full size, when present.

The folder is not part of the repository (KITTI's licence; see its README): it is looked for at
``<repo>/../shared/real/kitti_odometry_07_160`` or where ``GANVO_REAL_KITTI07`` points, and the tests skip
with the reason when it is absent (a user's fresh clone). Nothing from it is written into the repository.
The 64x208 copy that travels with the repository (``data/real/``) is checked against it here, and on its own
in ``tests/test_real_sample.py``.

The committed model's pose is evaluated with the project's measures and the numbers are printed
(``pytest -s`` shows them); no bound is asserted -- the model was trained on the miniature synthetic
data only, so these numbers describe how far that is from real images.
"""
import math
import os
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from ganvo_lite import evaluation as ev
from ganvo_lite import inference

REPO = Path(__file__).resolve().parents[1]
ROOT = Path(os.environ.get("GANVO_REAL_KITTI07", REPO.parent / "shared" / "real" / "kitti_odometry_07_160"))
CKPT = REPO / "data" / "checkpoints" / "ganvo_mini.pt"
FRAMES = 160

pytestmark = pytest.mark.skipif(
    not (ROOT / "sequences" / "07" / "image_0").is_dir(),
    reason=f"real KITTI 07 sample not found at {ROOT} (set GANVO_REAL_KITTI07 to its folder; it is not "
           "distributed with the repository)")


@pytest.fixture(scope="module")
def seq():
    from ganvo_lite.data.odometry import OdometrySequence

    return OdometrySequence(ROOT, "07", camera=0)


def test_odometry_reader_loads_grey_camera_0(seq):
    assert seq.grey and len(seq.frames) == FRAMES
    img = seq.image(0)
    assert img.shape == (370, 1226, 3) and img.dtype == np.uint8
    assert np.array_equal(img[..., 0], img[..., 1]) and np.array_equal(img[..., 0], img[..., 2])  # grey x 3
    poses = seq.poses(camera=0)
    assert poses.shape == (FRAMES, 4, 4)
    np.testing.assert_allclose(poses[0], np.eye(4), atol=1e-6)
    R = poses[:, :3, :3]
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-5)
    K = seq.K()
    assert K.shape == (3, 3) and 600 < K[0, 0] < 800  # KITTI's ~707 px focal length at 1226x370
    assert np.all(np.diff(seq.times()) > 0)


def test_committed_model_pose_on_real_kitti_07(seq):
    from ganvo_lite.data.dataset import resize_with_intrinsics
    from ganvo_lite.training import load_models

    torch.set_num_threads(1)
    models, cfg = load_models(CKPT, "cpu")
    size = (cfg.data.height, cfg.data.width)
    K = seq.K()
    frames = []
    for i in range(FRAMES):  # grey replicated to 3 channels by the reader; the training data's resize
        img, K_small = resize_with_intrinsics(seq.image(i), K, size)
        frames.append(torch.from_numpy(np.ascontiguousarray(img)).permute(2, 0, 1).float() / 255.0)
    frames = torch.stack(frames)
    # intrinsics follow the resize (fx, cx by w/W; fy, cy by h/H) -- the pose net does not read them
    np.testing.assert_allclose(K_small[0, 0], K[0, 0] * size[1] / 1226, rtol=1e-12)
    np.testing.assert_allclose(K_small[1, 1], K[1, 1] * size[0] / 370, rtol=1e-12)
    gt = seq.poses(camera=0)
    L, N = int(cfg.data.snippet_length), int(cfg.data.ate_length)
    net = ev.snippet_poses_from_vectors(inference.predict_pose_vectors(models["pose"], frames, L))
    direct = inference.predict_snippets(models["pose"], frames, N, N) if L != N else None
    m = ev.sequence_pose_measures(gt, net, direct, N)
    S = FRAMES - N + 1
    base = {"constant speed, straight": {"ate_07": ev.sequence_ate(gt, ev.constant_velocity_snippets(S, N))["mean"]},
            "zero motion": {"ate_07": ev.sequence_ate(gt, np.zeros((S, N, 3)))["mean"]}}
    flat = {f"{k}_07": m[k] for k in ev.POSE_MEASURES}
    traj = m["details"]["trajectory"]
    full = ev.evaluate_trajectory(gt, traj, align="scale")
    step_pred = np.linalg.norm(np.diff(traj[:, :3, 3], axis=0), axis=1)
    step_gt = np.linalg.norm(np.diff(gt[:, :3, 3], axis=0), axis=1)
    print()
    print(ev.format_pose_table(flat, ["07"], rows=base,
                               title=f"committed {CKPT.name} on real KITTI 07 frames 0-{FRAMES - 1} (camera 0, grey x3, "
                                     f"{size[1]}x{size[0]})"))
    print(ev.format_trajectory_result(full, title="full trajectory, kitti-odom-eval measures (scale-aligned)"))
    print(f"step length: pred {step_pred.mean():.4f} (network units) vs gt {step_gt.mean():.3f} m; "
          f"per-frame yaw spread pred {m['details']['yaw']['yaw_std_pred_deg']:.3f} vs gt "
          f"{m['details']['yaw']['yaw_std_gt_deg']:.3f} deg")
    parts = ev.ate_components(gt, traj, N)
    print(f"{N}-frame ATE by part (only that part predicted, the rest true): " +
          ", ".join(f"{k} {v:.4f}" for k, v in parts.items()))
    assert parts["ate"] == pytest.approx(m["ate"], rel=1e-9) and all(math.isfinite(v) for v in parts.values())
    for k in ("ate", "ate_direct", "heading_gt_deg", "heading_pred_deg", "rpe_trans", "rpe_rot", "path_m"):
        assert math.isfinite(m[k]), k
    assert np.isfinite(full["ate"])


def test_prepare_the_grey_download_unchanged_command(tmp_path, capsys):
    """`prepare kitti-odometry --root <the grey sample> --out OUT`, nothing else: camera 0 found by itself,
    the default sequences reduced to the one the root has, K = P0 scaled to 416x128, camera-0 poses."""
    from ganvo_lite import prepare as prep
    from ganvo_lite.__main__ import main
    from ganvo_lite.data.odometry import read_poses

    out = tmp_path / "out"
    assert main(["prepare", "kitti-odometry", "--root", str(ROOT), "--out", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "frames written: 157, static frames removed: 3" in text and "snippet centres: train 155" in text
    assert prep.read_prepared_manifest(out)["camera"] == {"07": 0}
    K = prep.read_cam(out / "07" / "cam.txt")
    # P0 of 07: fx = fy = 707.0912, cx = 601.8873, cy = 183.1104 at 1226x370 -> 416x128 (hand-computed scales)
    np.testing.assert_allclose(K, [[707.0912 * 416 / 1226, 0, 601.8873 * 416 / 1226],
                                   [0, 707.0912 * 128 / 370, 183.1104 * 128 / 370], [0, 0, 1]], rtol=1e-7)
    poses = read_poses(out / "07" / "poses.txt")
    np.testing.assert_allclose(poses, read_poses(ROOT / "poses" / "07.txt")[3:], atol=1e-9)  # frames 3-159 kept
    img = cv2.imread(str(out / "07" / "000003.png"))
    assert img.shape == (128, 416, 3) and np.array_equal(img[..., 0], img[..., 2])


def test_committed_sample_is_the_originals_resized(seq):
    """data/real/kitti_odometry_07: each frame = the original resized to 208x64 with INTER_AREA, poses and
    times the same text, P0..P3 rows scaled by 208/1226 and 64/370."""
    from ganvo_lite.data.odometry import OdometrySequence

    small = OdometrySequence(REPO / "data" / "real" / "kitti_odometry_07", "07", camera=0)
    assert small.frames == seq.frames
    for i in (0, 77, 159):
        ref = cv2.resize(seq.image(i)[..., 0], (208, 64), interpolation=cv2.INTER_AREA)
        assert np.array_equal(small.image(i)[..., 0], ref)
    assert (small.poses_path.read_text() == seq.poses_path.read_text())
    S = np.diag([208 / 1226, 64 / 370, 1.0])
    for k in ("P0", "P1", "P2", "P3"):
        np.testing.assert_allclose(small.calib()[k], S @ seq.calib()[k], rtol=1e-11, atol=1e-9)
