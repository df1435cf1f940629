"""KITTI raw readers against hand-written files whose numbers are known."""
import math

import cv2
import numpy as np
import pytest

from ganvo_lite.data import kitti
from ganvo_lite.data import rotation as rot

# Real values of the 2011_09_26 calibration (rounded as in the files), written by hand here.
CAM_TO_CAM = """calib_time: 09-Jan-2012 13:57:47
corner_dist: 9.950000e-02
S_02: 1.392000e+03 5.120000e+02
K_02: 9.597910e+02 0.000000e+00 6.960217e+02 0.000000e+00 9.569251e+02 2.241806e+02 0.000000e+00 0.000000e+00 1.000000e+00
D_02: -3.691481e-01 1.968681e-01 1.353473e-03 5.677587e-04 -6.770705e-02
R_02: 9.999758e-01 -5.267463e-03 -4.552439e-03 5.251945e-03 9.999804e-01 -3.413835e-03 4.570332e-03 3.389843e-03 9.999838e-01
T_02: 5.956621e-02 2.900141e-04 2.577209e-03
S_rect_02: 1.242000e+03 3.750000e+02
R_rect_00: 9.999239e-01 9.837760e-03 -7.445048e-03 -9.869795e-03 9.999421e-01 -4.278459e-03 7.402527e-03 4.351614e-03 9.999631e-01
R_rect_02: 9.998817e-01 1.511453e-02 -2.841595e-03 -1.511724e-02 9.998853e-01 -9.338510e-04 2.827154e-03 9.766976e-04 9.999955e-01
P_rect_02: 7.215377e+02 0.000000e+00 6.095593e+02 4.485728e+01 0.000000e+00 7.215377e+02 1.728540e+02 2.163791e-01 0.000000e+00 0.000000e+00 1.000000e+00 2.745884e-03
"""

VELO_TO_CAM = """calib_time: 15-Mar-2012 11:37:16
R: 7.533745e-03 -9.999714e-01 -6.166020e-04 1.480249e-02 7.280733e-04 -9.998902e-01 9.998621e-01 7.523790e-03 1.480755e-02
T: -4.069766e-03 -7.631618e-02 -2.717806e-01
delta_f: 0.000000e+00 0.000000e+00
delta_c: 0.000000e+00 0.000000e+00
"""

IMU_TO_VELO = """calib_time: 25-May-2012 16:47:16
R: 9.999976e-01 7.553071e-04 -2.035826e-03 -7.854027e-04 9.998898e-01 -1.482298e-02 2.024406e-03 1.482454e-02 9.998881e-01
T: -8.086759e-01 3.195559e-01 -7.997231e-01
"""


def test_read_calib_cam_to_cam_hand_file(tmp_path):
    p = tmp_path / "calib_cam_to_cam.txt"
    p.write_text(CAM_TO_CAM)
    c = kitti.read_calib_cam_to_cam(p)
    assert c["P_rect_02"].shape == (3, 4)
    assert c["P_rect_02"][0, 0] == 721.5377 and c["P_rect_02"][0, 3] == 44.85728
    assert c["P_rect_02"][1, 2] == 172.854 and c["P_rect_02"][2, 3] == 0.002745884
    assert c["R_rect_00"].shape == (3, 3) and c["R_rect_00"][0, 1] == 0.00983776 and c["R_rect_00"][2, 0] == 0.007402527
    assert c["K_02"].shape == (3, 3) and c["K_02"][1, 1] == 956.9251 and c["K_02"][0, 2] == 696.0217
    np.testing.assert_array_equal(c["S_rect_02"], [1242, 375])
    assert c["D_02"].shape == (5,) and c["corner_dist"][0] == 0.0995
    assert "calib_time" not in c  # textual value skipped
    generic = kitti.read_calib_file(p)
    assert generic["P_rect_02"].shape == (12,) and "calib_time" not in generic


def test_read_velo_and_imu_calib_hand_files(tmp_path):
    (tmp_path / "calib_velo_to_cam.txt").write_text(VELO_TO_CAM)
    (tmp_path / "calib_imu_to_velo.txt").write_text(IMU_TO_VELO)
    T = kitti.read_calib_velo_to_cam(tmp_path / "calib_velo_to_cam.txt")
    assert T.shape == (4, 4)
    assert T[0, 1] == -0.9999714 and T[2, 0] == 0.9998621 and T[1, 3] == -0.07631618
    np.testing.assert_array_equal(T[3], [0, 0, 0, 1])
    T = kitti.read_calib_imu_to_velo(tmp_path / "calib_imu_to_velo.txt")
    assert T[0, 3] == -0.8086759 and T[2, 3] == -0.7997231 and T[1, 2] == -0.01482298


def test_cam0_to_cam2_from_P_rect_02(tmp_path):
    p = tmp_path / "calib_cam_to_cam.txt"
    p.write_text(CAM_TO_CAM)
    T = kitti.transform_cam0_to_cam2(kitti.read_calib_cam_to_cam(p))
    # t = K^-1 p4 by hand: K upper triangular with fx = fy = 721.5377, cx = 609.5593, cy = 172.854
    tz = 0.002745884
    ty = (0.2163791 - 172.854 * tz) / 721.5377
    tx = (44.85728 - 609.5593 * tz) / 721.5377
    R_rect = np.array([9.999239e-01, 9.837760e-03, -7.445048e-03, -9.869795e-03, 9.999421e-01, -4.278459e-03,
                       7.402527e-03, 4.351614e-03, 9.999631e-01]).reshape(3, 3)
    np.testing.assert_allclose(T[:3, 3], [tx, ty, tz], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], R_rect, atol=1e-15)
    assert abs(tx - 0.0598) < 1e-3  # ~6 cm baseline, camera 2 left of camera 0


def _write_simple_calib(d, baseline=0.1):
    """fx = fy = 100, cx = 50, cy = 20, 100x40 image, P_rect_02 = K [I | (baseline, 0, 0)], R_rect = I,
    velodyne -> camera axes swap without offset (cam x = -velo y, cam y = -velo z, cam z = velo x)."""
    (d / "calib_cam_to_cam.txt").write_text(
        "calib_time: 01-Jan-2000 00:00:00\n"
        "K_02: 100 0 50 0 100 20 0 0 1\n"
        "S_rect_02: 100 40\n"
        "R_rect_00: 1 0 0 0 1 0 0 0 1\n"
        f"P_rect_02: 100 0 50 {100 * baseline} 0 100 20 0 0 0 1 0\n")
    (d / "calib_velo_to_cam.txt").write_text("R: 0 -1 0 0 0 -1 1 0 0\nT: 0 0 0\n")


def test_velodyne_projection_hand_points(tmp_path):
    _write_simple_calib(tmp_path, baseline=0.1)
    # by hand: cam = (-y_v, -z_v, x_v); u = (100 x_c + 50 z + 10) / z (P_rect_02[0,3] = fx * 0.1 = 10),
    # v = (100 y_c + 20 z) / z; pixel = (round(v) - 1, round(u) - 1); depth = z = x_velo
    pts = np.array([
        [10.0, 0.0, 0.0, 0.5],    # A cam (0, 0, 10): u = 51, v = 20          -> (19, 50) depth 10
        [5.0, -1.0, 0.5, 0.5],    # B cam (1, -0.5, 5): u = 72, v = 10        -> (9, 71) depth 5
        [10.0, -1.9, 1.0, 0.5],   # C cam (1.9, -1, 10): u = 70, v = 10       -> (9, 69) depth 10 ...
        [5.0, -0.9, 0.5, 0.5],    # D cam (0.9, -0.5, 5): u = 70, v = 10      -> (9, 69) depth 5: nearest wins
        [20.0, -3.9, 2.0, 0.5],   # E cam (3.9, -2, 20): u = 70, v = 10       -> (9, 69) depth 20 loses
        [4.0, -0.45, 0.0, 0.5],   # F cam (0.45, 0, 4): u = 63.75 -> 64       -> (19, 63) depth 4
        [8.0, -0.4, 0.0, 0.5],    # G cam (0.4, 0, 8): u = 56.25 -> 56        -> (19, 55) depth 8
        [10.0, 5.0, 0.0, 0.5],    # H cam (-5, 0, 10): u = 1 -> column 0      -> (19, 0) depth 10
        [10.0, 5.06, 0.0, 0.5],   # I u = 0.4 -> 0 -> column -1: dropped
        [10.0, 0.0, -2.04, 0.5],  # J cam (0, 2.04, 10): v = 40.4 -> 40      -> (39, 50) depth 10
        [10.0, 0.0, -2.1, 0.5],   # K v = 41 -> row 40 = H: dropped
        [10.0, -10.0, 0.0, 0.5],  # L u = 151: outside, dropped
        [-5.0, 0.0, 0.0, 0.5],    # M behind the LiDAR (x_velo < 0): dropped
    ], dtype=np.float32)
    path = tmp_path / "0000000000.bin"
    pts.tofile(path)  # written by hand, not by kitti.write_velodyne

    depth = kitti.velodyne_to_depth(kitti.read_velodyne(path), tmp_path, (40, 100))
    assert depth.shape == (40, 100) and depth.dtype == np.float32
    expected = {(19, 50): 10.0, (9, 71): 5.0, (9, 69): 5.0, (19, 63): 4.0, (19, 55): 8.0, (19, 0): 10.0,
                (39, 50): 10.0}
    for (r, c), z in expected.items():
        assert depth[r, c] == pytest.approx(z, abs=1e-5), (r, c)
    assert np.count_nonzero(depth) == len(expected)


def test_velodyne_nearest_point_wins_and_round_half_even(tmp_path):
    _write_simple_calib(tmp_path, baseline=0.0)
    pts = np.array([
        [10.0, 0.0, 0.0, 1.0],   # u = 50, v = 20 -> (19, 49), depth 10
        [20.0, 0.0, 0.0, 1.0],   # same pixel, farther: loses
        [5.0, 0.0, 0.0, 1.0],    # same pixel, nearest: wins -> 5
        [4.0, -0.5, 0.0, 1.0],   # u = 50 + 12.5 = 62.5 -> numpy rounds half to even -> 62 -> col 61
        [4.0, -0.54, 0.0, 1.0],  # u = 63.5 -> 64 -> col 63
    ], dtype=np.float32)
    depth = kitti.velodyne_to_depth(pts, tmp_path, (40, 100))
    assert depth[19, 49] == 5.0
    assert depth[19, 61] == 4.0 and depth[19, 63] == pytest.approx(4.0)
    assert np.count_nonzero(depth) == 3


def test_velodyne_reader_hand_bytes(tmp_path):
    p = tmp_path / "scan.bin"
    np.array([1.5, -2.0, 0.25, 0.75, 3, 4, 5, 0.1], dtype=np.float32).tofile(p)
    pts = kitti.read_velodyne(p)
    assert pts.dtype == np.float32 and pts.shape == (2, 4)
    np.testing.assert_array_equal(pts[0], [1.5, -2.0, 0.25, 0.75])


def test_depth_png_known_uint16(tmp_path):
    raw = np.array([[0, 256, 512], [65535, 1, 2560]], dtype=np.uint16)
    p = tmp_path / "d.png"
    cv2.imwrite(str(p), raw)
    d = kitti.read_depth_png(p)
    assert d.dtype == np.float32
    np.testing.assert_array_equal(d, [[0, 1, 2], [65535 / 256, 1 / 256, 10]])
    # writer: round(depth * 256); NaN and negative depth become 0 (no measurement)
    kitti.write_depth_png(tmp_path / "w.png", np.array([[0.0, 1.0, 2.5], [np.nan, -3.0, 10.25]]))
    back = cv2.imread(str(tmp_path / "w.png"), cv2.IMREAD_UNCHANGED)
    assert back.dtype == np.uint16
    np.testing.assert_array_equal(back, [[0, 256, 640], [0, 0, 2624]])


OXTS_LINE = ("{lat} {lon} {alt} {roll} {pitch} {yaw} 0 0 {vf} 0 0 0 0 0 0 0 0 0 0 0 0 0 0 "
             "0.05 0.02 4 10 4 4 6\n")


def test_oxts_to_pose_hand_case(tmp_path):
    lat0, lon0, yaw = 49.0, 8.4, 0.3
    R_e = 6378137.0
    lat1 = lat0 + math.degrees(1.0 / R_e)  # about 1 m north
    data = tmp_path / "oxts" / "data"
    data.mkdir(parents=True)
    (data / "0000000000.txt").write_text(OXTS_LINE.format(lat=lat0, lon=lon0, alt=100.0, roll=0, pitch=0, yaw=yaw, vf=1))
    (data / "0000000001.txt").write_text(OXTS_LINE.format(lat=lat1, lon=lon0, alt=100.5, roll=0, pitch=0, yaw=yaw, vf=1))
    oxts = kitti.read_oxts(tmp_path / "oxts")
    assert oxts.shape == (2, 30) and oxts[0, 5] == yaw and oxts[1, 26] == 10
    poses = kitti.oxts_to_poses(oxts, np.eye(4))
    # Mercator by hand: y = s R ln tan(pi (90 + lat) / 360), s = cos(lat0); x unchanged (same lon)
    s = math.cos(math.radians(lat0))
    dy = s * R_e * (math.log(math.tan(math.pi * (90 + lat1) / 360)) - math.log(math.tan(math.pi * (90 + lat0) / 360)))
    assert abs(dy - 1.0) < 1e-4
    # the world->frame-0 rotation is Rz(-yaw): north (0, dy) seen from a car heading yaw
    expected_t = [dy * math.sin(yaw), dy * math.cos(yaw), 0.5]
    np.testing.assert_allclose(poses[0], np.eye(4), atol=1e-12)
    np.testing.assert_allclose(poses[1][:3, 3], expected_t, atol=1e-7)
    np.testing.assert_allclose(poses[1][:3, :3], np.eye(3), atol=1e-12)

    # with an IMU->camera axes swap (cam x = -imu y, cam y = -imu z, cam z = imu x) the same motion
    # appears as camera translation A t
    A = np.eye(4)
    A[:3, :3] = [[0, -1, 0], [0, 0, -1], [1, 0, 0]]
    cam = kitti.oxts_to_poses(oxts, A)
    np.testing.assert_allclose(cam[1][:3, 3], [-expected_t[1], -expected_t[2], expected_t[0]], atol=1e-7)


def test_oxts_rotation_order_rz_ry_rx(tmp_path):
    # frame 0 level and heading east; frame 1 with roll, pitch, yaw: relative rotation = Rz Ry Rx
    roll, pitch, yaw = 0.1, -0.2, 0.3
    rows = np.zeros((2, 30))
    rows[:, 0], rows[:, 1] = 49.0, 8.4
    rows[1, 3:6] = roll, pitch, yaw
    c, s = math.cos, math.sin
    Rx = np.array([[1, 0, 0], [0, c(roll), -s(roll)], [0, s(roll), c(roll)]])
    Ry = np.array([[c(pitch), 0, s(pitch)], [0, 1, 0], [-s(pitch), 0, c(pitch)]])
    Rz = np.array([[c(yaw), -s(yaw), 0], [s(yaw), c(yaw), 0], [0, 0, 1]])
    poses = kitti.oxts_to_poses(rows, np.eye(4))
    np.testing.assert_allclose(poses[1][:3, :3], Rz @ Ry @ Rx, atol=1e-12)


def test_poses_to_oxts_round_trip_through_files(tmp_path):
    (tmp_path / "calib_cam_to_cam.txt").write_text(CAM_TO_CAM)
    (tmp_path / "calib_velo_to_cam.txt").write_text(VELO_TO_CAM)
    (tmp_path / "calib_imu_to_velo.txt").write_text(IMU_TO_VELO)
    A = kitti.transform_imu_to_cam2(tmp_path)
    # a curving, slightly climbing camera path (x right, y down, z forward), 10 Hz
    n = 40
    poses = np.tile(np.eye(4), (n, 1, 1))
    heading, pos = 0.0, np.zeros(3)
    for i in range(n):
        heading += 0.03 * math.sin(i / 6)
        R = np.array([[math.cos(heading), 0, math.sin(heading)], [0, 1, 0], [-math.sin(heading), 0, math.cos(heading)]])
        pos = pos + R @ np.array([0.0, -0.02, 1.2])
        poses[i, :3, :3], poses[i, :3, 3] = R, pos
    rel = np.linalg.inv(poses[0]) @ poses
    oxts = kitti.poses_to_oxts(poses, A, 49.01, 8.43, 116.4, yaw0=1.2)
    kitti.write_oxts(tmp_path / "oxts", oxts, np.arange(n) * 0.1 + 36000.0)
    back = kitti.oxts_to_poses(kitti.read_oxts(tmp_path / "oxts"), A)
    assert np.abs(back - rel).max() < 1e-6
    np.testing.assert_allclose(np.linalg.norm(oxts[5:30, 8:11], axis=1), 12.0 * np.linalg.norm([0, -0.02, 1.2]) / 1.2, rtol=2e-2)
    stamps = kitti.read_timestamps(tmp_path / "oxts" / "timestamps.txt")
    np.testing.assert_allclose(stamps, np.arange(n) * 0.1 + 36000.0, atol=1e-9)
    assert (tmp_path / "oxts" / "timestamps.txt").read_text().splitlines()[0] == "2011-09-26 10:00:00.000000000"


def test_timestamps_hand_file(tmp_path):
    p = tmp_path / "timestamps.txt"
    p.write_text("2011-09-26 13:02:25.964389445\n2011-09-26 13:02:26.068213990\n")
    t = kitti.read_timestamps(p)
    assert t[0] == pytest.approx(13 * 3600 + 2 * 60 + 25.964389445, abs=1e-9)
    assert t[1] - t[0] == pytest.approx(0.103824545, abs=1e-9)


def test_raw_drive_layout(tmp_path):
    date = tmp_path / "2011_09_26"
    drive = date / "2011_09_26_drive_0001_sync"
    (drive / "image_02" / "data").mkdir(parents=True)
    for i in range(3):
        cv2.imwrite(str(drive / "image_02" / "data" / f"{i:010d}.png"), np.full((40, 100, 3), 10 * i, np.uint8))
    _write_simple_calib(date, baseline=0.0)
    (drive / "velodyne_points" / "data").mkdir(parents=True)
    np.array([[10.0, 0, 0, 1]], np.float32).tofile(drive / "velodyne_points" / "data" / "0000000000.bin")
    (drive / "proj_depth" / "groundtruth" / "image_02").mkdir(parents=True)
    cv2.imwrite(str(drive / "proj_depth" / "groundtruth" / "image_02" / "0000000001.png"), np.full((40, 100), 768, np.uint16))

    d = kitti.RawDrive(tmp_path, "2011_09_26", 1)
    assert d.frames == ["0000000000", "0000000001", "0000000002"] and d.image_size == (40, 100)
    assert d.name == "2011_09_26/2011_09_26_drive_0001_sync"
    np.testing.assert_array_equal(d.K(), [[100, 0, 50], [0, 100, 20], [0, 0, 1]])
    assert d.image_path(2).name == "0000000002.png"
    velo = d.depth(0)  # no PNG: projected scan, one point at (19, 49)
    assert velo[19, 49] == 10.0 and np.count_nonzero(velo) == 1
    assert np.all(d.depth(1) == 3.0)  # annotated PNG wins: 768 / 256
    assert not d.has_depth(2)


def test_writers_produce_kitti_text(tmp_path):
    K = np.array([[200.0, 0, 104], [0, 190, 32], [0, 0, 1]])
    kitti.write_calib_cam_to_cam(tmp_path / "calib_cam_to_cam.txt", K, (208, 64), baseline_02=0.06)
    text = (tmp_path / "calib_cam_to_cam.txt").read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("P_rect_02:"))
    values = [float(v) for v in line.split()[1:]]
    assert values == pytest.approx([200, 0, 104, 12.0, 0, 190, 32, 0, 0, 0, 1, 0])  # fx * 0.06 = 12
    assert "S_rect_02: 2.08" in text and "calib_time:" in text
    T = np.eye(4)
    T[:3, 3] = [1, 2, 3]
    kitti.write_calib_imu_to_velo(tmp_path / "imu.txt", T)
    lines = (tmp_path / "imu.txt").read_text().splitlines()
    assert [float(v) for v in lines[2].split()[1:]] == [1, 2, 3] and lines[2].startswith("T:")
    kitti.write_velodyne(tmp_path / "v.bin", np.array([[1, 2, 3, 0.5]]))
    np.testing.assert_array_equal(np.fromfile(tmp_path / "v.bin", np.float32), [1, 2, 3, 0.5])


def test_rotation_helpers_hand_cases():
    q = math.pi / 2
    x, y, z = np.eye(3)
    np.testing.assert_allclose(rot.rz(q) @ x, y, atol=1e-15)    # right-hand rule: x -> y about z
    np.testing.assert_allclose(rot.rx(q) @ y, z, atol=1e-15)    # y -> z about x
    np.testing.assert_allclose(rot.ry(q) @ z, x, atol=1e-15)    # z -> x about y
    r, p, w = 0.1, -0.2, 0.3
    np.testing.assert_array_equal(rot.rpy_to_matrix(r, p, w), rot.rz(w) @ rot.ry(p) @ rot.rx(r))
    T = rot.rt_to_matrix(rot.rz(w), (1.0, 2.0, 3.0))
    assert T.shape == (4, 4) and T[2, 3] == 3.0 and (T[3] == [0, 0, 0, 1]).all()
    # log_so3: rotation vector of Rz(0.3) is (0, 0, 0.3); of the identity 0
    np.testing.assert_allclose(rot.log_so3(rot.rz(w)), [0, 0, w], atol=1e-12)
    np.testing.assert_allclose(rot.log_so3(np.eye(3)), 0, atol=0)
