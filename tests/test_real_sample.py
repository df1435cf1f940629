"""The real KITTI frames committed with the repository (``data/real/``): layouts, intrinsics, poses, prepare.

These run on a plain clone (no ``../shared``). The full-size originals, when present, are checked against
the committed copy in ``tests/test_real_kitti.py``.
"""
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from ganvo_lite import prepare as prep
from ganvo_lite.__main__ import main
from ganvo_lite.data.kitti import RawDrive
from ganvo_lite.data.odometry import OdometrySequence
from ganvo_lite.data.sequence import read_rgb

REPO = Path(__file__).resolve().parents[1]
ODOM = REPO / "data" / "real" / "kitti_odometry_07"
RAW = REPO / "data" / "real" / "kitti_raw_2011_09_26"
H, W = 64, 208
# KITTI 07's P0 at 1226x370 (calib.txt of the odometry benchmark): fx = fy = 707.0912, cx 601.8873, cy 183.1104;
# at 208x64: fx, cx * 208/1226; fy, cy * 64/370 (hand-computed)
K_07_64x208 = np.array([[707.0912 * 208 / 1226, 0, 601.8873 * 208 / 1226],
                        [0, 707.0912 * 64 / 370, 183.1104 * 64 / 370], [0, 0, 1]])
# 2011_09_26 P_rect_02 at 1242x375: 721.5377, 609.5593, 172.854 -> at 208x64
K_RAW_64x208 = np.array([[721.5377 * 208 / 1242, 0, 609.5593 * 208 / 1242],
                         [0, 721.5377 * 64 / 375, 172.854 * 64 / 375], [0, 0, 1]])


def test_committed_odometry_07_sample_layout_K_and_poses():
    s = OdometrySequence(ODOM, "07", camera=0)
    assert s.grey and len(s) == 160 and s.frames[0] == "000000" and s.frames[-1] == "000159"
    assert s.image_size == (H, W)
    png = cv2.imread(str(s.image_path(0)), cv2.IMREAD_UNCHANGED)
    assert png.shape == (H, W) and png.dtype == np.uint8            # stored grey, one channel
    img = s.image(0)
    assert img.shape == (H, W, 3) and all(np.array_equal(img[..., c], png) for c in range(3))
    np.testing.assert_allclose(s.K(), K_07_64x208, rtol=1e-9)
    # camera 2 sits ~6 cm from camera 0 in the scaled P2 too (the baseline does not scale: K^-1 p4)
    assert s.T_cam0_to_cam(2)[0, 3] == pytest.approx(0.06, abs=0.01)
    P = s.poses(camera=0)
    assert P.shape == (160, 4, 4)
    np.testing.assert_allclose(P[0], np.eye(4), atol=1e-6)
    R = P[:, :3, :3]
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-5)
    steps = np.linalg.norm(np.diff(P[:, :3, 3], axis=0), axis=1)
    assert 0.2 < np.median(steps) < 1.5 and np.all(np.diff(s.times()) > 0)


def test_committed_raw_sample_layout_and_K():
    d = RawDrive(RAW, "2011_09_26", "9001")
    assert len(d) == 91 and d.image_size == (H, W)
    img = read_rgb(d.image_path(0))
    assert img.shape == (H, W, 3) and not np.array_equal(img[..., 0], img[..., 2])   # colour
    np.testing.assert_allclose(d.K(), K_RAW_64x208, rtol=1e-6)


def test_prepare_the_committed_real_frames(tmp_path):
    """`prepare kitti-odometry` finds the grey layout by itself; at the stored size the frames are unchanged."""
    out = tmp_path / "o07"
    assert main(["prepare", "kitti-odometry", "--root", str(ODOM), "--out", str(out), "--height", str(H),
                 "--width", str(W), "--quiet"]) == 0
    manifest = prep.read_prepared_manifest(out)
    assert manifest["camera"] == {"07": 0} and manifest["size"] == [H, W]
    done = json.loads((out / "07" / ".done.json").read_text())
    assert done["frames"][0] == "000003" and len(done["frames"]) == 157   # the car stands still over 0-2
    assert len(prep.read_list(out / "train.txt")) == 155
    np.testing.assert_allclose(prep.read_cam(out / "07" / "cam.txt"), K_07_64x208, rtol=1e-7)
    src = cv2.imread(str(ODOM / "sequences" / "07" / "image_0" / "000050.png"), cv2.IMREAD_UNCHANGED)
    got = cv2.imread(str(out / "07" / "000050.png"))
    assert all(np.array_equal(got[..., c], src) for c in range(3))
    full = OdometrySequence(ODOM, "07", camera=0).poses(camera=0)
    kept = [int(f) for f in done["frames"]]
    np.testing.assert_allclose(prep.PreparedSnippetDataset(out, "train")[0]["poses"].double().numpy(),
                               full[kept[0]:kept[0] + 3], atol=1e-6)
    out_raw = tmp_path / "raw"
    assert main(["prepare", "kitti-raw", "--root", str(RAW), "--out", str(out_raw), "--height", str(H),
                 "--width", str(W), "--quiet"]) == 0
    assert len(prep.read_list(out_raw / "train.txt")) == 89
