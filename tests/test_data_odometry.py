"""KITTI odometry readers against hand-written files."""
from pathlib import Path

import cv2
import numpy as np
import pytest

from ganvo_lite.data import kitti, odometry
from ganvo_lite.data.dataset import SnippetDataset
from ganvo_lite.errors import DataFormatError

# sequence 00's calib.txt (as published), written by hand
CALIB = """P0: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 0.000000000000e+00 0.000000000000e+00 7.188560000000e+02 1.852157000000e+02 0.000000000000e+00 0.000000000000e+00 0.000000000000e+00 1.000000000000e+00 0.000000000000e+00
P1: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 -3.861448000000e+02 0.000000000000e+00 7.188560000000e+02 1.852157000000e+02 0.000000000000e+00 0.000000000000e+00 0.000000000000e+00 1.000000000000e+00 0.000000000000e+00
P2: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 4.538225000000e+01 0.000000000000e+00 7.188560000000e+02 1.852157000000e+02 -1.130887000000e-01 0.000000000000e+00 0.000000000000e+00 1.000000000000e+00 3.779761000000e-03
P3: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 -3.372877000000e+02 0.000000000000e+00 7.188560000000e+02 1.852157000000e+02 2.369057000000e+00 0.000000000000e+00 0.000000000000e+00 1.000000000000e+00 4.915215000000e-03
Tr: 4.276802385584e-04 -9.999672484946e-01 -8.084491683471e-03 -1.198459927713e-02 -7.210626507497e-03 8.081198471645e-03 -9.999413164504e-01 -5.403984729748e-02 9.999738645903e-01 4.859485810390e-04 -7.206933692422e-03 -2.921968648686e-01
"""

POSES = """1.000000e+00 9.043680e-12 2.326809e-11 5.551115e-17 9.043683e-12 1.000000e+00 2.392370e-10 3.330669e-16 2.326810e-11 2.392370e-10 9.999999e-01 -4.440892e-16
9.999978e-01 5.272628e-04 -2.066935e-03 -4.690294e-02 -5.296506e-04 9.999992e-01 -1.154865e-03 -2.839928e-02 2.066324e-03 1.155958e-03 9.999971e-01 8.586941e-01
"""


def test_read_odometry_calib_hand_file(tmp_path):
    p = tmp_path / "calib.txt"
    p.write_text(CALIB)
    c = odometry.read_odometry_calib(p)
    assert set(c) == {"P0", "P1", "P2", "P3", "Tr"}
    assert c["P2"].shape == (3, 4) and c["P2"][0, 3] == 45.38225 and c["P2"][2, 3] == 0.003779761
    assert c["P1"][0, 3] == -386.1448
    assert c["Tr"].shape == (4, 4) and c["Tr"][0, 1] == -0.9999672484946 and c["Tr"][2, 3] == -0.2921968648686
    np.testing.assert_array_equal(c["Tr"][3], [0, 0, 0, 1])
    # also reachable as data.kitti.read_odometry_calib (the raw reader module re-exports it)
    assert kitti.read_odometry_calib is odometry.read_odometry_calib


def test_read_poses_hand_file(tmp_path):
    p = tmp_path / "00.txt"
    p.write_text(POSES + "\n")  # a trailing blank line is fine
    T = odometry.read_poses(p)
    assert T.shape == (2, 4, 4)
    assert T[1, 0, 3] == -0.04690294 and T[1, 2, 3] == 0.8586941 and T[1, 1, 0] == -0.0005296506
    np.testing.assert_array_equal(T[:, 3], [[0, 0, 0, 1]] * 2)


def test_write_poses_and_calib_text(tmp_path):
    T = np.tile(np.eye(4), (2, 1, 1))
    T[1, :3, 3] = [0.5, -0.25, 2.0]
    odometry.write_poses(tmp_path / "p.txt", T)
    lines = (tmp_path / "p.txt").read_text().splitlines()
    assert len(lines) == 2 and [float(v) for v in lines[1].split()] == [1, 0, 0, 0.5, 0, 1, 0, -0.25, 0, 0, 1, 2.0]
    K = np.array([[100.0, 0, 50], [0, 100, 20], [0, 0, 1]])
    odometry.write_odometry_calib(tmp_path / "calib.txt", odometry.odometry_projections(K, baseline_2=0.06), np.eye(4))
    text = (tmp_path / "calib.txt").read_text().splitlines()
    assert [ln.split(":")[0] for ln in text] == ["P0", "P1", "P2", "P3", "Tr"]
    assert [float(v) for v in text[2].split()[1:]] == pytest.approx([100, 0, 50, 6.0, 0, 100, 20, 0, 0, 0, 1, 0])
    assert [float(v) for v in text[1].split()[1:]][3] == pytest.approx(-54.0)


def test_times_hand_file(tmp_path):
    p = tmp_path / "times.txt"
    p.write_text("0.000000e+00\n1.036224e-01\n2.072448e-01\n")
    np.testing.assert_array_equal(odometry.read_times(p), [0.0, 0.1036224, 0.2072448])
    odometry.write_times(tmp_path / "t.txt", [0.0, 0.5])
    assert (tmp_path / "t.txt").read_text() == "0.000000000e+00\n5.000000000e-01\n"


def _make_sequence(root, n=3, baseline_px=50.0):
    seq = root / "sequences" / "04"
    (seq / "image_2").mkdir(parents=True)
    for i in range(n):
        cv2.imwrite(str(seq / "image_2" / f"{i:06d}.png"), np.full((20, 60, 3), i, np.uint8))
    # P2 = K [I | (0.5, 0, 0)] with fx = 100: p4 = (50, 0, 0)
    P = "100 0 30 0 0 100 10 0 0 0 1 0"
    P2 = f"100 0 30 {baseline_px} 0 100 10 0 0 0 1 0"
    (seq / "calib.txt").write_text(f"P0: {P}\nP1: {P}\nP2: {P2}\nP3: {P}\nTr: 1 0 0 0 0 1 0 0 0 0 1 0\n")
    (seq / "times.txt").write_text("".join(f"{0.1 * i:e}\n" for i in range(n)))
    (root / "poses").mkdir()
    # frame 1: rotation of 90 degrees about y, t = (0, 0, 1); frame 2: pure translation
    lines = ["1 0 0 0 0 1 0 0 0 0 1 0", "0 0 1 0 0 1 0 0 -1 0 0 1", "1 0 0 0 0 1 0 0 0 0 1 2"]
    (root / "poses" / "04.txt").write_text("\n".join(lines[:n]) + "\n")


def test_odometry_sequence(tmp_path):
    _make_sequence(tmp_path)
    s = odometry.OdometrySequence(tmp_path, 4)
    assert s.name == "04" and s.frames == ["000000", "000001", "000002"] and s.image_size == (20, 60)
    np.testing.assert_array_equal(s.K(), [[100, 0, 30], [0, 100, 10], [0, 0, 1]])
    assert s.image_path(1) == tmp_path / "sequences" / "04" / "image_2" / "000001.png"
    np.testing.assert_allclose(s.times(), [0, 0.1, 0.2])
    p0 = s.poses()
    assert p0[1, 0, 2] == 1 and p0[2, 2, 3] == 2
    # camera 2 sits at b = K^-1 p4 = (0.5, 0, 0); B T B^-1 = [R | t + b - R b]
    p2 = s.poses(camera=2)
    np.testing.assert_allclose(p2[0], np.eye(4), atol=1e-12)
    np.testing.assert_allclose(p2[1][:3, 3], [0.5, 0, 1.5], atol=1e-12)  # (0,0,1) + (0.5,0,0) - (0,0,-0.5)
    np.testing.assert_allclose(p2[2][:3, 3], [0, 0, 2], atol=1e-12)  # pure translation is unchanged


# ----------------------------------------------------------------------------------------------------
# grey camera 0 (the official data_odometry_gray layout)
# ----------------------------------------------------------------------------------------------------
def _write_grey_sequence(root, seq="07", n=6, with_tr=False):
    """sequences/<seq>/image_0/<6 digits>.png (single-channel), calib.txt, times.txt, poses/<seq>.txt."""
    rng = np.random.default_rng(3)
    d = root / "sequences" / seq
    (d / "image_0").mkdir(parents=True)
    frames = []
    for i in range(n):
        img = rng.integers(0, 256, (10, 24), dtype=np.uint8)   # H x W, one channel
        assert cv2.imwrite(str(d / "image_0" / f"{i:06d}.png"), img)
        frames.append(img)
    lines = CALIB.splitlines()
    (d / "calib.txt").write_text("\n".join(lines if with_tr else lines[:4]) + "\n")
    (d / "times.txt").write_text("".join(f"{0.1 * i:e}\n" for i in range(n)))
    poses = "".join(f"1 0 0 {0.1 * i} 0 1 0 0 0 0 1 {0.9 * i}\n" for i in range(n))  # forward 0.9 m/frame
    (root / "poses").mkdir()
    (root / "poses" / f"{seq}.txt").write_text(poses)
    return frames


def test_grey_camera_0_sequence_reads_as_three_channels(tmp_path):
    frames = _write_grey_sequence(tmp_path)
    s = odometry.OdometrySequence(tmp_path, 7, camera=0)
    assert s.grey and len(s) == 6 and s.frames[0] == "000000" and s.image_size == (10, 24)
    img = s.image(2)
    assert img.shape == (10, 24, 3) and img.dtype == np.uint8
    for c in range(3):
        np.testing.assert_array_equal(img[..., c], frames[2])
    # K from P0 (sequence 00's published numbers), not P2
    np.testing.assert_array_equal(s.K(), [[718.856, 0, 607.1928], [0, 718.856, 185.2157], [0, 0, 1]])
    assert "Tr" not in s.calib()                        # this calib.txt has no Tr line: still readable
    np.testing.assert_array_equal(s.T_cam0_to_cam(), np.eye(4))
    P = s.poses(camera=0)
    assert P.shape == (6, 4, 4) and P[5, 2, 3] == 4.5 and P[5, 0, 3] == 0.5
    assert s.times().shape == (6,)
    # camera 2 is not there; a grey camera on a colour PNG and a colour camera on a grey PNG are errors
    with pytest.raises(DataFormatError, match="image_2"):
        odometry.OdometrySequence(tmp_path, 7)
    colour = tmp_path / "sequences" / "07" / "image_0" / "000003.png"
    cv2.imwrite(str(colour), np.zeros((10, 24, 3), np.uint8))
    with pytest.raises(DataFormatError, match="single-channel"):
        s.image(3)
    with pytest.raises(ValueError, match="camera"):
        odometry.OdometrySequence(tmp_path, 7, camera=5)


def test_grey_sequence_snippets_and_strict_tr(tmp_path):
    frames = _write_grey_sequence(tmp_path)
    ds = SnippetDataset.from_kitti_odometry(tmp_path, ["07"], snippet_length=3, size=(10, 24), camera=0)
    item = ds[0]
    assert item["imgs"].shape == (3, 3, 10, 24) and item["name"] == "07 000001"
    for c in range(3):   # no resizing at (10, 24): the grey values / 255 in every channel
        np.testing.assert_allclose(item["imgs"][1, c].numpy(), frames[1] / 255.0, atol=1e-7)
    assert float(item["poses"][2, 2, 3]) == pytest.approx(1.8)   # camera-0 poses of frames 0..2
    # the strict reader (default) still demands Tr
    with pytest.raises(DataFormatError, match="Tr"):
        odometry.read_odometry_calib(tmp_path / "sequences" / "07" / "calib.txt")


REAL_07 = Path(__file__).resolve().parents[2] / "shared" / "real" / "kitti_odometry_07_160"


@pytest.mark.skipif(not REAL_07.is_dir(), reason=f"real KITTI sample not present at {REAL_07} "
                    "(its full-size frames are not part of the repository; data/real/ holds a 64x208 copy)")
def test_real_kitti_odometry_07_grey_sample_loads():
    s = odometry.OdometrySequence(REAL_07, 7, camera=0)
    assert len(s) == 160 and s.image_size == (370, 1226)
    img = s.image(0)
    assert img.shape == (370, 1226, 3) and (img[..., 0] == img[..., 2]).all()
    K = s.K()
    assert K[0, 0] == pytest.approx(707.0912) and K[1, 2] == pytest.approx(183.1104)
    P, t = s.poses(camera=0), s.times()
    assert P.shape == (160, 4, 4) and t.shape == (160,)
    np.testing.assert_allclose(P[0], np.eye(4), atol=1e-5)
    assert np.all(np.diff(t) > 0)
    steps = np.linalg.norm(np.diff(P[:, :3, 3], axis=0), axis=1)
    assert 0.2 < np.median(steps) < 1.5            # a car at 10 Hz
