"""Bad input: every reader raises DataFormatError whose message names the file and the problem."""
import json
import re

import cv2
import numpy as np
import pytest

from ganvo_lite.data import cityscapes, kitti, odometry, splits
from ganvo_lite.data.dataset import SnippetDataset
from ganvo_lite.errors import DataFormatError

GOOD_CAM = {
    "K_02": "50 0 30 0 40 10 0 0 1",
    "S_rect_02": "60 20",
    "R_rect_00": "1 0 0 0 1 0 0 0 1",
    "P_rect_02": "50 0 30 0 0 40 10 0 0 0 1 0",
}
NAME = "2011_09_26/2011_09_26_drive_0001_sync"


def raises_naming(path, problem):
    """pytest.raises for DataFormatError whose message starts with ``path`` and contains ``problem``."""
    return pytest.raises(DataFormatError, match=re.escape(str(path)) + ".*" + problem)


def _cam_file(path, **override):
    entries = {**GOOD_CAM, **override}
    path.write_text("calib_time: 09-Jan-2012 13:57:47\n" +
                    "".join(f"{k}: {v}\n" for k, v in entries.items() if v is not None))
    return path


def _make_drive(root, n=4, sizes=None):
    date = root / "2011_09_26"
    d = date / "2011_09_26_drive_0001_sync" / "image_02" / "data"
    d.mkdir(parents=True)
    _cam_file(date / "calib_cam_to_cam.txt")
    for i in range(n):
        H, W = sizes[i] if sizes else (20, 60)
        cv2.imwrite(str(d / f"{i:010d}.png"), np.full((H, W, 3), 100, np.uint8))
    return d


# --- calibration ------------------------------------------------------------------------------------
def test_calib_missing_key(tmp_path):
    p = _cam_file(tmp_path / "calib_cam_to_cam.txt", P_rect_02=None)
    with raises_naming(p, "missing key 'P_rect_02'"):
        kitti.read_calib_cam_to_cam(p)


def test_calib_wrong_count(tmp_path):
    p = _cam_file(tmp_path / "calib_cam_to_cam.txt", P_rect_02="50 0 30 0 0 40 10 0 0 0 1")
    with raises_naming(p, "'P_rect_02' has 11 numbers, expected 12"):
        kitti.read_calib_cam_to_cam(p)


def test_calib_non_numeric(tmp_path):
    p = _cam_file(tmp_path / "calib_cam_to_cam.txt", R_rect_00="1 0 0 0 one 0 0 0 1")
    with raises_naming(p, "line 4 'R_rect_00:': value 'one' is not a number"):
        kitti.read_calib_cam_to_cam(p)
    p = _cam_file(tmp_path / "calib_cam_to_cam.txt", K_02="unknown")
    with raises_naming(p, "'K_02' is not numeric"):
        kitti.read_calib_cam_to_cam(p)
    p = _cam_file(tmp_path / "calib_cam_to_cam.txt", S_rect_02="nan 20")
    with raises_naming(p, "'S_rect_02' contains NaN"):
        kitti.read_calib_cam_to_cam(p)


def test_calib_malformed_line_and_missing_file(tmp_path):
    p = tmp_path / "calib_velo_to_cam.txt"
    p.write_text("R 1 0 0 0 1 0 0 0 1\nT: 0 0 0\n")
    with raises_naming(p, "line 1 is not of the form 'key: numbers'"):
        kitti.read_calib_velo_to_cam(p)
    p.write_text("R: 1 0 0 0 1 0 0 0 1\n")
    with raises_naming(p, "missing key 'T'"):
        kitti.read_calib_velo_to_cam(p)
    with raises_naming(tmp_path / "calib_imu_to_velo.txt", "file not found"):
        kitti.read_calib_imu_to_velo(tmp_path / "calib_imu_to_velo.txt")


def test_odometry_calib_errors(tmp_path):
    P = "1 0 0 0 0 1 0 0 0 0 1 0"
    p = tmp_path / "calib.txt"
    p.write_text(f"P0: {P}\nP1: {P}\nP2: {P}\nP3: {P}\n")
    with raises_naming(p, "missing key 'Tr'"):
        odometry.read_odometry_calib(p)
    p.write_text(f"P0: {P}\nP1: {P}\nP2: 1 0 0 0 0 1 0 0 0 0 1\nP3: {P}\nTr: {P}\n")
    with raises_naming(p, "'P2' has 11 numbers, expected 12"):
        odometry.read_odometry_calib(p)


# --- poses, times, OXTS, LiDAR --------------------------------------------------------------------
def test_poses_nan_and_column_count(tmp_path):
    p = tmp_path / "00.txt"
    p.write_text("1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 nan 0 1 0 0 0 0 1 0\n")
    with raises_naming(p, "line 2 contains NaN or inf"):
        odometry.read_poses(p)
    p.write_text("1 0 0 0 0 1 0 0 0 0 1 0\n\n1 0 0 0 0 1 0 0 0 0 1\n")
    with raises_naming(p, "line 3 has 11 columns, expected 12"):
        odometry.read_poses(p)
    p.write_text("1 0 0 0 0 1 0 0 0 0 1 x\n")
    with raises_naming(p, "line 1 has a non-numeric value"):
        odometry.read_poses(p)
    p.write_text("")
    with raises_naming(p, "no poses"):
        odometry.read_poses(p)


def test_times_and_timestamps_errors(tmp_path):
    p = tmp_path / "times.txt"
    p.write_text("0.0\nabc\n")
    with raises_naming(p, "line 2 is not a number"):
        odometry.read_times(p)
    p = tmp_path / "timestamps.txt"
    p.write_text("2011-09-26 13:02:25.964389445\n13:02:26\n")
    with raises_naming(p, "line 2 is not 'YYYY-MM-DD"):
        kitti.read_timestamps(p)


def test_oxts_wrong_count_and_non_numeric(tmp_path):
    p = tmp_path / "0000000000.txt"
    p.write_text(" ".join(["0"] * 29))
    with raises_naming(p, "has 29 numbers, expected 30"):
        kitti.read_oxts_file(p)
    p.write_text(" ".join(["0"] * 29 + ["x"]))
    with raises_naming(p, "value 'x' is not a number"):
        kitti.read_oxts_file(p)


def test_velodyne_bad_size(tmp_path):
    p = tmp_path / "0000000000.bin"
    np.zeros(5, np.float32).tofile(p)
    with raises_naming(p, "not a multiple of 4"):
        kitti.read_velodyne(p)


# --- images ----------------------------------------------------------------------------------------
def test_corrupt_png(tmp_path):
    d = _make_drive(tmp_path / "raw")
    bad = d / "0000000002.png"
    bad.write_bytes(b"\x89PNG garbage, not an image")
    ds = SnippetDataset.from_kitti_raw(tmp_path / "raw", [NAME], size=(10, 30))
    with raises_naming(bad, "not a readable PNG"):
        ds[0]
    depth = tmp_path / "depth.png"
    depth.write_bytes(np.random.default_rng(0).integers(0, 256, 100, dtype=np.uint8).tobytes())
    with raises_naming(depth, "not a readable PNG"):
        kitti.read_depth_png(depth)


def test_depth_png_wrong_dtype(tmp_path):
    p = tmp_path / "d.png"
    cv2.imwrite(str(p), np.zeros((4, 5), np.uint8))
    with raises_naming(p, "expected a uint16 image, found uint8"):
        kitti.read_depth_png(p)


def test_frame_of_wrong_size(tmp_path):
    d = _make_drive(tmp_path / "raw", sizes=[(20, 60), (20, 60), (20, 60), (21, 60)])
    ds = SnippetDataset.from_kitti_raw(tmp_path / "raw", [NAME], size=(10, 30))
    ds[0]  # frames 0-2 are fine
    with raises_naming(d / "0000000003.png", "frame is 60x21 \\(WxH\\) but the sequence's first frame is 60x20"):
        ds[1]


def test_sequence_shorter_than_snippet(tmp_path):
    _make_drive(tmp_path / "raw", n=2)
    drive = tmp_path / "raw" / NAME
    with raises_naming(drive, "sequence has 2 frames, shorter than the snippet length 3"):
        SnippetDataset.from_kitti_raw(tmp_path / "raw", [NAME], snippet_length=3)
    seq = tmp_path / "odo" / "sequences" / "03"
    (seq / "image_2").mkdir(parents=True)
    for i in range(4):
        cv2.imwrite(str(seq / "image_2" / f"{i:06d}.png"), np.zeros((4, 6, 3), np.uint8))
    with raises_naming(seq, "sequence has 4 frames, shorter than the snippet length 5"):
        SnippetDataset.from_kitti_odometry(tmp_path / "odo", ["03"], snippet_length=5)


# --- splits and roots ------------------------------------------------------------------------------
def test_split_line_naming_missing_frame(tmp_path):
    _make_drive(tmp_path / "raw")
    split = tmp_path / "eigen_train_files.txt"
    split.write_text(f"{NAME} 0000000001 l\n{NAME} 0000000009 l\n")
    with raises_naming(split, "line 2 .*0000000009.*frame not found"):
        splits.read_split(split, root=tmp_path / "raw")
    with raises_naming(split, "line 2 .*frame not found"):
        SnippetDataset.from_kitti_raw(tmp_path / "raw", split)


def test_malformed_split_line(tmp_path):
    split = tmp_path / "s.txt"
    split.write_text(f"{NAME} 0000000001 l\n{NAME} 0000000002 left\n")
    with raises_naming(split, "line 2 .*side 'left' is not 'l' or 'r'"):
        splits.read_split(split)
    split.write_text("just_a_word\n")
    with raises_naming(split, "line 1 .*expected"):
        splits.read_split(split)


def test_non_existent_root(tmp_path):
    missing = tmp_path / "nowhere"
    with raises_naming(missing, "KITTI raw root folder not found"):
        SnippetDataset.from_kitti_raw(missing, [NAME])
    with raises_naming(missing, "KITTI raw root folder not found"):
        kitti.RawDrive(missing, "2011_09_26", 1)
    with raises_naming(missing, "KITTI odometry root folder not found"):
        SnippetDataset.from_kitti_odometry(missing, ["09"])
    with raises_naming(missing, "Cityscapes root folder not found"):
        cityscapes.list_frames(missing, "train")
    with raises_naming(missing, "KITTI raw root folder not found"):
        splits.read_split(_touch(tmp_path / "s.txt", f"{NAME} 1 l\n"), root=missing)
    with raises_naming(tmp_path / "no_split.txt", "split file not found"):
        splits.read_split(tmp_path / "no_split.txt")


def _touch(path, text):
    path.write_text(text)
    return path


def test_camera_json_errors(tmp_path):
    p = tmp_path / "aachen_000000_000019_camera.json"
    p.write_text(json.dumps({"intrinsic": {"fx": 1.0, "fy": 1.0, "u0": 1.0}}))
    with raises_naming(p, "missing key 'intrinsic.v0'"):
        cityscapes.read_camera_json(p)
    p.write_text(json.dumps({"intrinsic": {"fx": "big", "fy": 1.0, "u0": 1.0, "v0": 1.0}}))
    with raises_naming(p, "'intrinsic.fx' is not a finite number"):
        cityscapes.read_camera_json(p)
    p.write_text("{not json")
    with raises_naming(p, "not valid JSON"):
        cityscapes.read_camera_json(p)
