"""Tests of ``ganvo_lite.prepare`` on small KITTI raw / odometry / Cityscapes layouts written in tmp_path.

Expected values (intrinsics after crop/resize, kept frames, projected LiDAR depth) are computed by hand
in the tests, not by the code under test.
"""
import json
import os

import cv2
import numpy as np
import pytest
import torch

from ganvo_lite import prepare as prep
from ganvo_lite.__main__ import main
from ganvo_lite.data import kitti, odometry
from ganvo_lite.errors import ConfigError, DataFormatError
from ganvo_lite.fileio import write_png
from ganvo_lite.training import load_checkpoint

H0, W0 = 150, 500                      # source frames (downscaled to 128x416: sx = 0.832, sy = 128/150)
FX, FY, CX, CY = 200.0, 190.0, 250.5, 75.2
K_SRC = np.array([[FX, 0, CX], [0, FY, CY], [0, 0, 1.0]])
# hand-computed K at 128x416: fx, cx * 416/500 = 0.832; fy, cy * 128/150
K_128x416 = np.array([[166.4, 0, 208.416], [0, 162.13333333, 64.17066667], [0, 0, 1.0]])
N_FRAMES = 8
STATIC = (3, 4)                        # frames where the car stands still (speed 0)
KEPT = [0, 1, 2, 5, 6, 7]
# velodyne -> camera 0, KITTI-like axes (velo x forward, y left, z up -> cam x right, y down, z forward)
T_VELO_TO_CAM0 = np.array([[0, -1, 0, 0], [0, 0, -1, -0.08], [1, 0, 0, -0.27], [0, 0, 0, 1.0]])
T_IMU_TO_VELO = np.array([[1, 0, 0, -0.8], [0, 1, 0, 0.3], [0, 0, 1, -0.9], [0, 0, 0, 1.0]])
TRAIN_DRIVES = ["2011_09_26/2011_09_26_drive_0001_sync", "2011_09_26/2011_09_26_drive_0005_sync",
                "2011_09_26/2011_09_26_drive_0011_sync"]
EIGEN_DRIVE = "2011_09_26/2011_09_26_drive_0002_sync"      # one of the 28 Eigen test drives
POSE_DRIVE = "2011_09_30/2011_09_30_drive_0033_sync"       # the raw drive of odometry sequence 09


def _frame(rng):
    """A textured RGB frame (smooth blobs, so resizing keeps it distinct from its neighbours)."""
    small = rng.integers(0, 256, (15, 50, 3)).astype(np.uint8)
    return cv2.resize(small, (W0, H0), interpolation=cv2.INTER_CUBIC)


def _poses(n):
    """Camera-2-to-world: forward (z) 1 m per frame, standing still over STATIC (first pose = identity)."""
    z, out = 0.0, []
    for i in range(n):
        if i > 0 and i not in STATIC:
            z += 1.0
        T = np.eye(4)
        T[2, 3] = z
        out.append(T)
    return np.stack(out)


def _write_date(root, date):
    d = root / date
    kitti.write_calib_cam_to_cam(d / "calib_cam_to_cam.txt", K_SRC, (W0, H0), baseline_02=0.06)
    kitti.write_calib_velo_to_cam(d / "calib_velo_to_cam.txt", T_VELO_TO_CAM0)
    kitti.write_calib_imu_to_velo(d / "calib_imu_to_velo.txt", T_IMU_TO_VELO)


def _write_drive(root, name, seed):
    date = name.split("/")[0]
    path = root / name
    rng = np.random.default_rng(seed)
    for i in range(N_FRAMES):
        write_png(path / "image_02" / "data" / f"{i:010d}.png", _frame(rng))
    times = 36000.0 + 0.1 * np.arange(N_FRAMES)
    kitti.write_timestamps(path / "image_02" / "timestamps.txt", times)
    T_imu_to_cam2 = kitti.transform_imu_to_cam2(root / date)
    oxts = kitti.poses_to_oxts(_poses(N_FRAMES), T_imu_to_cam2, 49.0, 8.4, 110.0, times=times)
    speed = np.full(N_FRAMES, 10.0)
    speed[list(STATIC)] = 0.0
    oxts[:, 8:11] = 0.0
    oxts[:, 8] = speed                 # vf: the speed the static-frame test reads
    kitti.write_oxts(path / "oxts", oxts, times)
    # one LiDAR point 10 m ahead on the velodyne axis, one behind (x < 0: dropped)
    for i in range(N_FRAMES):
        kitti.write_velodyne(path / "velodyne_points" / "data" / f"{i:010d}.bin",
                             np.array([[10.0, 0.0, 0.0, 0.5], [-5.0, 0.0, 0.0, 0.5]]))


@pytest.fixture
def raw_root(tmp_path):
    root = tmp_path / "raw"
    _write_date(root, "2011_09_26")
    _write_date(root, "2011_09_30")
    for k, name in enumerate(TRAIN_DRIVES + [EIGEN_DRIVE, POSE_DRIVE]):
        _write_drive(root, name, seed=k)
    test_split = tmp_path / "test_files.txt"
    test_split.write_text(f"{EIGEN_DRIVE} 0000000002 l\n{EIGEN_DRIVE} 0000000005 l\n")
    return root, test_split


def _lines(path):
    return [ln.split() for ln in path.read_text().splitlines() if ln.strip()]


def _mtimes(folder):
    return {p.name: p.stat().st_mtime_ns for p in sorted(folder.iterdir())}


# ----------------------------------------------------------------------------------------------------
def test_kitti_raw_outputs_intrinsics_static_and_exclusions(raw_root, tmp_path):
    root, test_split = raw_root
    out = tmp_path / "out"
    s = prep.prepare_kitti_raw(root, out, "eigen", test_split=test_split, val_fraction=0.34, progress=False)

    folders = [prep.raw_folder_name(d) for d in TRAIN_DRIVES]
    assert sorted(s.written) == folders and s.skipped == []
    assert set(s.excluded) == {EIGEN_DRIVE, POSE_DRIVE}
    assert "test split" in s.excluded[EIGEN_DRIVE] and "09" in s.excluded[POSE_DRIVE]
    assert not (out / prep.raw_folder_name(EIGEN_DRIVE)).exists()
    assert not (out / prep.raw_folder_name(POSE_DRIVE)).exists()

    for folder in folders:
        d = out / folder
        np.testing.assert_allclose(prep.read_cam(d / "cam.txt"), K_128x416, rtol=1e-7, atol=1e-6)
        pngs = sorted(p.stem for p in d.glob("*.png"))
        assert pngs == [f"{i:010d}" for i in KEPT]           # static frames 3, 4 removed
        img = cv2.imread(str(d / f"{pngs[0]}.png"), cv2.IMREAD_UNCHANGED)
        assert img.shape == (128, 416, 3) and img.dtype == np.uint8
        poses = odometry.read_poses(d / "poses.txt")
        np.testing.assert_allclose(poses, _poses(N_FRAMES)[KEPT], atol=1e-6)
        record = json.loads((d / prep.DONE_NAME).read_text())
        assert record["static_removed"] == 2 and record["static_method"] == "speed"
    assert s.static_removed == 6 and s.frames_written == 18

    train, val = _lines(out / "train.txt"), _lines(out / "val.txt")
    listed = {a for a, _ in train + val}
    assert len(val) == 4 and len(train) == 8                 # 1 of 3 drives to val; 4 centres per drive
    assert listed == set(folders)
    assert not {a for a, _ in train} & {a for a, _ in val}   # whole drives, no straddling
    assert sorted(b for a, b in train if a == sorted({a for a, _ in train})[0]) == \
        [f"{i:010d}" for i in KEPT[1:-1]]                    # centres need a kept neighbour each side
    manifest = prep.read_prepared_manifest(out)
    assert manifest["size"] == [128, 416] and manifest["dataset"] == "kitti-raw"


def test_eigen_ground_truth_from_velodyne(raw_root, tmp_path):
    root, test_split = raw_root
    out = tmp_path / "out"
    s = prep.prepare_kitti_raw(root, out, "eigen", test_split=test_split, progress=False)
    assert s.gt_written == 2
    entries, depths = prep.load_eigen_gt(out)
    assert [e.frame for e in entries] == ["0000000002", "0000000005"]
    # by hand: velo (10,0,0) -> cam0 (0, -0.08, 9.73) -> cam2 (+0.06 m in x) = (0.06, -0.08, 9.73);
    # u = 200*0.06/9.73 + 250.5 = 251.733 -> column round(u) - 1 = 251; v = 190*(-0.08)/9.73 + 75.2 = 73.638
    # -> row 73; depth = z = 9.73 m. The point behind the LiDAR is dropped.
    for depth in depths:
        assert depth.shape == (H0, W0) and depth.dtype == np.float32
        assert np.count_nonzero(depth) == 1
        assert depth[73, 251] == pytest.approx(9.73, abs=1e-5)
    again = prep.prepare_kitti_raw(root, out, "eigen", test_split=test_split, progress=False)
    assert again.gt_written == 0 and again.gt_skipped == 2


def test_split_file_drops_test_drive_lines(raw_root, tmp_path):
    root, test_split = raw_root
    train_file = tmp_path / "train_files.txt"
    train_file.write_text("\n".join([
        f"{TRAIN_DRIVES[0]} 2 l", f"{TRAIN_DRIVES[0]} 2 r", f"{TRAIN_DRIVES[0]} 3 l",   # 3 is static
        f"{TRAIN_DRIVES[1]} 6 l", f"{EIGEN_DRIVE} 4 l", f"{POSE_DRIVE} 4 l"]) + "\n")
    val_file = tmp_path / "val_files.txt"
    val_file.write_text(f"{TRAIN_DRIVES[2]} 1 l\n{TRAIN_DRIVES[2]} 0 l\n")         # 0 has no left neighbour
    out = tmp_path / "out"
    s = prep.prepare_kitti_raw(root, out, train_file, val_split=val_file, test_split=test_split, progress=False)
    assert _lines(out / "train.txt") == [[prep.raw_folder_name(TRAIN_DRIVES[0]), "0000000002"],
                                         [prep.raw_folder_name(TRAIN_DRIVES[1]), "0000000006"]]
    assert _lines(out / "val.txt") == [[prep.raw_folder_name(TRAIN_DRIVES[2]), "0000000001"]]
    assert s.dropped_list_entries == 2 and set(s.excluded) == {EIGEN_DRIVE, POSE_DRIVE}


def test_keep_pose_test_drives_option(raw_root, tmp_path):
    root, _ = raw_root
    s = prep.prepare_kitti_raw(root, tmp_path / "out", "eigen", val_fraction=0.0, keep_pose_test_drives=True,
                               progress=False)
    assert prep.raw_folder_name(POSE_DRIVE) in s.written and set(s.excluded) == {EIGEN_DRIVE}
    assert "Eigen test drive" in s.excluded[EIGEN_DRIVE]        # no test split given: the built-in 28 drives
    assert EIGEN_DRIVE in prep.EIGEN_TEST_DRIVES and len(set(prep.EIGEN_TEST_DRIVES)) == 28


def test_resume_after_deleting_a_drive(raw_root, tmp_path):
    root, _ = raw_root
    out = tmp_path / "out"
    prep.prepare_kitti_raw(root, out, "eigen", progress=False)
    folders = [prep.raw_folder_name(d) for d in TRAIN_DRIVES]
    before = {f: _mtimes(out / f) for f in folders}
    for p in (out / folders[1]).iterdir():                   # outputs + marker of one drive gone
        p.unlink()
    s = prep.prepare_kitti_raw(root, out, "eigen", progress=False)
    assert s.written == [folders[1]] and sorted(s.skipped) == [folders[0], folders[2]]
    assert "skipped" in s.format()
    for f in (folders[0], folders[2]):
        assert _mtimes(out / f) == before[f]                 # untouched
    assert sorted(p.stem for p in (out / folders[1]).glob("*.png")) == [f"{i:010d}" for i in KEPT]


def test_resume_after_interruption(raw_root, tmp_path, monkeypatch):
    root, _ = raw_root
    out = tmp_path / "out"
    real_write = prep.units.write_frame
    calls = {"n": 0}

    def failing_write(path, img):
        calls["n"] += 1
        if calls["n"] == len(KEPT) + 2:                      # in the middle of the second drive
            raise KeyboardInterrupt("simulated interruption")
        real_write(path, img)

    monkeypatch.setattr(prep.units, "write_frame", failing_write)
    with pytest.raises(KeyboardInterrupt):
        prep.prepare_kitti_raw(root, out, "eigen", progress=False)
    folders = [prep.raw_folder_name(d) for d in TRAIN_DRIVES]
    assert (out / folders[0] / prep.DONE_NAME).is_file()
    assert not (out / folders[1] / prep.DONE_NAME).exists()
    assert not prep.is_prepared(out)                          # no manifest: the run did not finish
    first = _mtimes(out / folders[0])

    monkeypatch.setattr(prep.units, "write_frame", real_write)
    s = prep.prepare_kitti_raw(root, out, "eigen", progress=False)
    assert s.skipped == [folders[0]] and s.written == folders[1:]
    assert _mtimes(out / folders[0]) == first
    assert prep.is_prepared(out)
    assert sorted(p.stem for p in (out / folders[1]).glob("*.png")) == [f"{i:010d}" for i in KEPT]


def test_changed_options_redo_finished_drives(raw_root, tmp_path):
    root, _ = raw_root
    out = tmp_path / "out"
    prep.prepare_kitti_raw(root, out, "eigen", progress=False)
    s = prep.prepare_kitti_raw(root, out, "eigen", options=prep.PrepareOptions(height=64, width=208), progress=False)
    assert s.skipped == [] and len(s.written) == 3
    K = prep.read_cam(out / prep.raw_folder_name(TRAIN_DRIVES[0]) / "cam.txt")
    np.testing.assert_allclose(K[:2], K_128x416[:2] / 2, rtol=1e-7)  # half size, half the K rows


def test_bad_inputs_name_the_path(raw_root, tmp_path):
    root, _ = raw_root
    # a split naming a drive that is not there
    split = tmp_path / "bad_split.txt"
    split.write_text("2011_09_26/2011_09_26_drive_0099_sync 0000000001 l\n")
    with pytest.raises(DataFormatError) as err:
        prep.prepare_kitti_raw(root, tmp_path / "o1", split, progress=False)
    assert str(split) in str(err.value) and "drive_0099" in str(err.value)
    # an unreadable frame
    bad = root / TRAIN_DRIVES[1] / "image_02" / "data" / "0000000005.png"
    bad.write_bytes(b"not a png")
    with pytest.raises(DataFormatError) as err:
        prep.prepare_kitti_raw(root, tmp_path / "o2", "eigen", progress=False)
    assert err.value.path == str(bad)
    # missing calibration: reported before any frame is written
    os.remove(root / "2011_09_26" / "calib_cam_to_cam.txt")
    with pytest.raises(DataFormatError) as err:
        prep.prepare_kitti_raw(root, tmp_path / "o3", "eigen", progress=False)
    assert err.value.path.endswith("calib_cam_to_cam.txt")
    assert not (tmp_path / "o3").exists() or not any((tmp_path / "o3").rglob("*.png"))


def test_prepared_dataset_items(raw_root, tmp_path):
    root, _ = raw_root
    out = tmp_path / "out"
    prep.prepare_kitti_raw(root, out, "eigen", val_fraction=0.0, progress=False)
    ds = prep.PreparedSnippetDataset(out, "train", snippet_length=3)
    assert len(ds) == 12
    item = ds[0]
    assert item["imgs"].shape == (3, 3, 128, 416) and item["imgs"].dtype == torch.float32
    assert item["name"] == f"{TRAIN_DRIVES[0]} 0000000001"
    folder = out / prep.raw_folder_name(TRAIN_DRIVES[0])
    for k, frame in enumerate((0, 1, 2)):                     # the window around centre 1: frames 0, 1, 2
        bgr = cv2.imread(str(folder / f"{frame:010d}.png"))
        ref = torch.from_numpy(bgr[:, :, ::-1].copy()).permute(2, 0, 1).float() / 255.0
        assert torch.equal(item["imgs"][k], ref)
    np.testing.assert_allclose(item["K"].numpy(), K_128x416, rtol=1e-6)
    np.testing.assert_allclose(item["K_inv"].numpy() @ K_128x416, np.eye(3), atol=1e-5)
    np.testing.assert_allclose(item["poses"].numpy(), _poses(N_FRAMES)[[0, 1, 2]], atol=1e-5)
    # a window that spans the removed static frames: centre 5's neighbours are 2 and 6
    names = [ds.samples[i].name for i in range(len(ds))]
    j = names.index(f"{TRAIN_DRIVES[0]} 0000000005")
    assert [p.stem for p in ds.samples[j].image_paths] == ["0000000002", "0000000005", "0000000006"]
    # 5-frame snippets from lists made for 3: centres without 2 neighbours each side are left out
    with pytest.warns(UserWarning, match="lack 2 kept neighbours"):
        ds5 = prep.PreparedSnippetDataset(out, "train", snippet_length=5, size=(64, 208), augment=True)
    assert len(ds5) == 6 and ds5[0]["imgs"].shape == (5, 3, 64, 208)
    fx = float(ds5[0]["K"][0, 0])                              # 166.4 / 2, zoomed by the scale-crop (<= 1.15)
    assert 83.2 - 1e-3 <= fx <= 83.2 * 1.15 + 1e-3


def _write_odometry(root, seq, n=N_FRAMES, seed=0):
    rng = np.random.default_rng(seed)
    d = root / "sequences" / seq
    for i in range(n):
        write_png(d / "image_2" / f"{i:06d}.png", _frame(rng))
    odometry.write_odometry_calib(d / "calib.txt", odometry.odometry_projections(K_SRC), T_VELO_TO_CAM0)
    odometry.write_times(d / "times.txt", 0.1 * np.arange(n))
    odometry.write_poses(root / "poses" / f"{seq}.txt", _poses(n))   # camera 0 = camera 2 for pure translation


def test_kitti_odometry(tmp_path):
    root = tmp_path / "odometry"
    for k, seq in enumerate(("00", "01", "02", "09")):
        _write_odometry(root, seq, seed=k)
    out = tmp_path / "out"
    s = prep.prepare_kitti_odometry(root, out, "00-02,09", val_sequences="02", progress=False)
    assert sorted(s.written) == ["00", "01", "02"] and set(s.excluded) == {"09"}
    # static by speed from the poses: z = 0, 1, 2, 2, 2, 3, 4, 5 m, so frames 2 and 3 do not move to the
    # next frame (0 m in 0.1 s); frame 4 (same place) is kept as the one picture of the stop
    assert sorted(p.stem for p in (out / "00").glob("*.png")) == [f"{i:06d}" for i in (0, 1, 4, 5, 6, 7)]
    np.testing.assert_allclose(prep.read_cam(out / "00" / "cam.txt"), K_128x416, rtol=1e-7, atol=1e-6)
    assert {a for a, _ in _lines(out / "train.txt")} == {"00", "01"}
    assert {a for a, _ in _lines(out / "val.txt")} == {"02"}
    ds = prep.PreparedSnippetDataset(out, "val")
    assert ds[0]["name"] == "02 000001" and ds[0]["poses"].shape == (3, 4, 4)


def test_cityscapes_hood_crop_and_image_static(tmp_path):
    root = tmp_path / "cs"
    rng = np.random.default_rng(5)
    frames_dir = root / "leftImg8bit_sequence" / "train" / "aachen"
    base = [cv2.resize(rng.integers(0, 256, (20, 40, 3)).astype(np.uint8), (400, 200)) for _ in range(6)]
    base[2] = base[1].copy()                                   # the car stopped: identical frames
    base[3] = base[1].copy()
    for k, img in enumerate(base):
        write_png(frames_dir / f"aachen_000000_{10 + k:06d}_leftImg8bit.png", img)
    cam = root / "camera" / "train" / "aachen" / "aachen_000000_000019_camera.json"
    cam.parent.mkdir(parents=True)
    cam.write_text(json.dumps({"intrinsic": {"fx": 500.0, "fy": 510.0, "u0": 200.5, "v0": 100.25}}))
    out = tmp_path / "out"
    s = prep.prepare_cityscapes(root, out, "train", val_fraction=0.0, progress=False)
    folder = out / "aachen_000000_000010"
    assert s.written == [folder.name] and s.static_removed == 2
    assert sorted(p.stem for p in folder.glob("*.png")) == ["000010", "000011", "000014", "000015"]
    # hood crop keeps round(200 * 0.75) = 150 rows (K unchanged), then 150x400 -> 128x416:
    # fx, u0 * 416/400 = 1.04 -> 520, 208.52; fy, v0 * 128/150 -> 435.2, 85.54667
    expected = np.array([[520.0, 0, 208.52], [0, 435.2, 85.546667], [0, 0, 1]])
    np.testing.assert_allclose(prep.read_cam(folder / "cam.txt"), expected, rtol=1e-6)
    # the written frame is the top 150 rows resized (checked against cv2 directly)
    ref = cv2.resize(base[0][:150], (416, 128), interpolation=cv2.INTER_LINEAR)
    got = cv2.cvtColor(cv2.imread(str(folder / "000010.png")), cv2.COLOR_BGR2RGB)
    assert np.abs(got.astype(int) - ref.astype(int)).max() <= 1
    ds = prep.PreparedSnippetDataset(out, "train")
    assert [it["name"] for it in (ds[0], ds[1])] == ["aachen_000000_000011", "aachen_000000_000014"]
    # missing camera file: DataFormatError naming the expected path
    cam.unlink()
    with pytest.raises(DataFormatError, match="camera"):
        prep.prepare_cityscapes(root, tmp_path / "out2", "train", progress=False)


def test_cli_summary(tmp_path, capsys):
    root = tmp_path / "odometry"
    for k, seq in enumerate(("00", "01")):
        _write_odometry(root, seq, seed=k)
    out = tmp_path / "out"
    args = ["prepare", "kitti-odometry", "--root", str(root), "--out", str(out), "--split", "00,01",
            "--quiet", "--json", str(tmp_path / "s.json")]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "folders written: 2, skipped (already done): 0" in text
    assert main(args) == 0
    assert "folders written: 0, skipped (already done): 2" in capsys.readouterr().out
    summary = json.loads((tmp_path / "s.json").read_text())
    assert sorted(summary["skipped"]) == ["00", "01"] and summary["static_removed"] == 4


def test_prepared_dataset_refuses_unfinished(tmp_path):
    with pytest.raises(DataFormatError, match="prepared.json"):
        prep.PreparedSnippetDataset(tmp_path, "train")


def test_parallel_workers_give_the_same_output(raw_root, tmp_path):
    root, test_split = raw_root
    a, b = tmp_path / "serial", tmp_path / "threads"
    prep.prepare_kitti_raw(root, a, "eigen", test_split=test_split, progress=False)
    s = prep.prepare_kitti_raw(root, b, "eigen", test_split=test_split, progress=False,
                               options=prep.PrepareOptions(workers=3))
    assert s.written == sorted(prep.raw_folder_name(d) for d in TRAIN_DRIVES)
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file() and p.name != prep.MANIFEST_NAME)
    assert files == sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file() and p.name != prep.MANIFEST_NAME)
    for rel in files:
        assert (a / rel).read_bytes() == (b / rel).read_bytes(), rel
    # an unreadable frame in one thread stops the run with its path
    bad = root / TRAIN_DRIVES[2] / "image_02" / "data" / "0000000001.png"
    bad.write_bytes(b"\x89PNG broken")
    with pytest.raises(DataFormatError) as err:
        prep.prepare_kitti_raw(root, tmp_path / "t2", "eigen", progress=False, options=prep.PrepareOptions(workers=3))
    assert err.value.path == str(bad)


def test_train_command_reads_a_prepared_folder(raw_root, tmp_path):
    """`train --data PREPARED` trains on the prepared snippets (one train command for all data)."""
    root, _ = raw_root
    out = tmp_path / "prepared"
    prep.prepare_kitti_raw(root, out, "eigen", val_fraction=0.0, progress=False)
    run = tmp_path / "run"
    assert main(["train", "--preset", "mini", "--data", str(out), "--out", str(run), "--max-steps", "2",
                 "--val-every", "0", "--log-every", "1", "--quiet"]) == 0
    ckpt = load_checkpoint(run / "checkpoint.pt")
    assert ckpt["step"] == 2
    rows = (run / "log.csv").read_text().splitlines()
    assert len(rows) >= 3 and "nan" not in rows[-1].lower()


@pytest.mark.parametrize("dataset,expected", [("kitti-raw", "image_02/data"), ("kitti-odometry", "image_2"),
                                              ("cityscapes", "leftImg8bit_sequence")])
def test_root_without_input_frames_is_an_error(tmp_path, capsys, dataset, expected):
    """An empty (or wrong) root must not "succeed" with 0 frames written."""
    root = tmp_path / "empty_root"
    root.mkdir()
    (root / "unrelated.txt").write_text("not a dataset\n")
    call = {"kitti-raw": prep.prepare_kitti_raw, "kitti-odometry": prep.prepare_kitti_odometry,
            "cityscapes": prep.prepare_cityscapes}[dataset]
    with pytest.raises(DataFormatError) as err:
        call(root, tmp_path / "out", progress=False)
    assert err.value.path == str(root)
    assert "no input frames" in err.value.problem and expected in err.value.problem
    assert not prep.is_prepared(tmp_path / "out")
    # the command line: non-zero exit, the error on one line naming the root
    code = main(["prepare", dataset, "--root", str(root), "--out", str(tmp_path / "out_cli"), "--quiet"])
    assert code != 0
    err_lines = [ln for ln in capsys.readouterr().err.splitlines() if str(root) in ln]
    assert len(err_lines) == 1 and "no input frames" in err_lines[0]


def test_only_test_sequences_is_an_error_not_an_empty_success(tmp_path):
    root = tmp_path / "odometry"
    _write_odometry(root, "09")
    with pytest.raises(DataFormatError, match="excluded as test data.*09"):
        prep.prepare_kitti_odometry(root, tmp_path / "out", "09", progress=False)
    s = prep.prepare_kitti_odometry(root, tmp_path / "out", "09", include_test=True, progress=False)
    assert s.written == ["09"]


# ---- the grey odometry download (image_0, P0) as well as the colour one (image_2, P2) ----
K_P2 = np.array([[300.0, 0, 240.0], [0, 280.0, 70.0], [0, 0, 1.0]])   # a colour camera K unlike P0's K_SRC
# hand-computed at 128x416: fx, cx * 0.832; fy, cy * 128/150
K_P2_128x416 = np.array([[249.6, 0, 199.68], [0, 238.93333333, 59.73333333], [0, 0, 1.0]])


def _write_grey_odometry(root, seq, n=N_FRAMES, seed=0, colour_too=False):
    """A sequence with grey image_0 frames (1-channel PNGs), P0 = K_SRC [I|0], P2 = K_P2 [I|(0.06,0,0)]."""
    rng = np.random.default_rng(seed)
    d = root / "sequences" / seq
    greys = []
    for i in range(n):
        grey = cv2.cvtColor(_frame(rng), cv2.COLOR_RGB2GRAY)
        greys.append(grey)
        write_png(d / "image_0" / f"{i:06d}.png", grey)
        if colour_too:
            write_png(d / "image_2" / f"{i:06d}.png", _frame(rng))
    P = odometry.odometry_projections(K_SRC)
    P[2] = K_P2 @ np.hstack([np.eye(3), [[0.06], [0], [0]]])
    odometry.write_odometry_calib(d / "calib.txt", P, T_VELO_TO_CAM0)
    odometry.write_times(d / "times.txt", 0.1 * np.arange(n))
    odometry.write_poses(root / "poses" / f"{seq}.txt", _poses(n))
    return greys


def test_kitti_odometry_grey_layout_is_found_and_read_as_camera_0(tmp_path):
    root = tmp_path / "odometry_gray"
    greys = _write_grey_odometry(root, "07")
    out = tmp_path / "out"
    # no --split: the default sequences 00-08 that the root holds (here only 07), as with a one-sequence sample
    s = prep.prepare_kitti_odometry(root, out, progress=False)
    assert s.written == ["07"] and s.train_snippets == len(KEPT) - 2
    assert prep.read_prepared_manifest(out)["camera"] == {"07": 0}
    np.testing.assert_allclose(prep.read_cam(out / "07" / "cam.txt"), K_128x416, rtol=1e-7, atol=1e-6)  # P0's K
    # frames: the grey resize (cv2 directly, INTER_AREA when shrinking) in all three channels
    got = cv2.imread(str(out / "07" / "000000.png"), cv2.IMREAD_UNCHANGED)
    ref = cv2.resize(greys[0], (416, 128), interpolation=cv2.INTER_AREA)
    assert got.shape == (128, 416, 3) and all(np.array_equal(got[..., c], ref) for c in range(3))
    poses = odometry.read_poses(out / "07" / "poses.txt")       # camera 0's poses of the kept frames
    np.testing.assert_allclose(poses[:, 2, 3], [0, 1, 2, 3, 4, 5])
    # asked for the colour camera on a grey-only root: the error names the folders looked for
    with pytest.raises(DataFormatError, match="looked for sequences/<NN>/image_2"):
        prep.prepare_kitti_odometry(root, tmp_path / "out2", camera=2, progress=False)
    with pytest.raises(ConfigError, match="camera must be one of"):
        prep.prepare_kitti_odometry(root, tmp_path / "out3", camera=1, progress=False)


def test_kitti_odometry_camera_choice_when_both_layouts_exist(tmp_path, capsys):
    root = tmp_path / "odometry"
    _write_grey_odometry(root, "05", colour_too=True)
    out = tmp_path / "out"
    args = ["prepare", "kitti-odometry", "--root", str(root), "--out", str(out), "--split", "05", "--quiet"]
    assert main(args) == 0                                      # automatic: the colour camera first
    np.testing.assert_allclose(prep.read_cam(out / "05" / "cam.txt"), K_P2_128x416, rtol=1e-7, atol=1e-6)
    assert prep.read_prepared_manifest(out)["camera"] == {"05": 2}
    img = cv2.imread(str(out / "05" / "000000.png"))
    assert not np.array_equal(img[..., 0], img[..., 1])        # colour
    assert main(args + ["--camera", "0"]) == 0                  # switching camera redoes the folder
    assert "folders written: 1, skipped (already done): 0" in capsys.readouterr().out
    np.testing.assert_allclose(prep.read_cam(out / "05" / "cam.txt"), K_128x416, rtol=1e-7, atol=1e-6)
    img = cv2.imread(str(out / "05" / "000000.png"))
    assert np.array_equal(img[..., 0], img[..., 1]) and np.array_equal(img[..., 0], img[..., 2])
    assert main(args + ["--camera", "0"]) == 0                  # same camera again: resumed (skipped)
    assert "folders written: 0, skipped (already done): 1" in capsys.readouterr().out


@pytest.mark.parametrize("option,value", [("--snippet-length", "4"), ("--snippet-length", "0"), ("--height", "0"),
                                          ("--width", "-3"), ("--val-fraction", "1"), ("--val-fraction", "-0.1"),
                                          ("--min-speed", "-1"), ("--min-image-change", "1.5"), ("--workers", "0")])
def test_prepare_refuses_out_of_range_options(tmp_path, capsys, option, value):
    """A one-line error naming the option and its value, exit status 1, nothing written."""
    root = tmp_path / "odometry"
    root.mkdir()
    out = tmp_path / "out"
    code = main(["prepare", "kitti-odometry", "--root", str(root), "--out", str(out), "--quiet", option, value])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1 and option in err[0] and value in err[0] and err[0].startswith("error:")
    assert not out.exists()


def test_camera_option_is_for_odometry_only(tmp_path, capsys):
    code = main(["prepare", "cityscapes", "--root", str(tmp_path), "--out", str(tmp_path / "o"), "--camera", "0"])
    assert code == 1 and "--camera applies to kitti-odometry only" in capsys.readouterr().err
