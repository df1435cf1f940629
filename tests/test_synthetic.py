"""The synthetic renderer and the miniature dataset.

Checks against independent computations: closed-form road depth, line-plane intersections solved
with ``np.linalg.solve``, the readers of :mod:`ganvo_lite.data.kitti` / :mod:`.odometry` on the written
files, and byte-for-byte determinism.
"""
import json
import math
import threading
from pathlib import Path

import numpy as np
import pytest

from ganvo_lite.data import kitti, odometry
from ganvo_lite.data import synthetic as syn
from ganvo_lite.data import synthetic_scene as ss
from ganvo_lite.fileio import read_png

H, W = syn.IMAGE_HW
K = np.array([[241.0, 0.0, 208.0], [0.0, 241.0, 64.0], [0.0, 0.0, 1.0]])


def _rng_bank():
    return ss.make_texture_bank(np.random.default_rng(0))


_BANK = None


def bank():
    global _BANK
    if _BANK is None:
        _BANK = _rng_bank()
    return _BANK


def level_camera(x=0.0, y=0.0, height=1.65, yaw=0.0, pitch=0.0):
    """Camera-to-world pose looking along world +x turned by ``yaw``, tilted by ``pitch`` about camera x."""
    f = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    left = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    R0 = np.stack([-left, [0.0, 0.0, -1.0], f], axis=1)  # camera x right, y down, z forward
    c, s = math.cos(pitch), math.sin(pitch)
    Rx = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    T = np.eye(4)
    T[:3, :3] = R0 @ Rx.T  # rotate the optical axis down by `pitch`
    T[:3, 3] = (x, y, height)
    return T


def ray_plane_depth(T_w_cam, K, row, col, o, e1, e2):
    """Depth (camera z) of the hit of pixel (row, col)'s ray with the plane o + a e1 + b e2, by solving
    c + lam * d = o + a e1 + b e2 for (lam, a, b) with a unit direction d, then re-expressing the point."""
    d_cam = np.linalg.inv(K) @ np.array([col, row, 1.0])
    d = T_w_cam[:3, :3] @ (d_cam / np.linalg.norm(d_cam))
    c = T_w_cam[:3, 3]
    lam, a, b = np.linalg.solve(np.stack([d, -np.asarray(e1), -np.asarray(e2)], axis=1), np.asarray(o) - c)
    p_world = c + lam * d
    p_cam = T_w_cam[:3, :3].T @ (p_world - c)
    return p_cam[2], (a, b)


# ------------------------------------------------------------------------------------------------
# geometry of the renderer
# ------------------------------------------------------------------------------------------------
def test_road_depth_closed_form_level_camera():
    scene = ss.Scene(textures=bank())
    out = ss.render_view(scene, K, level_camera(height=1.65), H, W)
    rows = np.arange(70, H)
    # a level camera at height h sees the road at row r at depth h * fy / (r - cy)
    expected = 1.65 * K[1, 1] / (rows - K[1, 2])
    np.testing.assert_allclose(out["depth"][rows, 100], expected, rtol=1e-6)
    np.testing.assert_allclose(out["depth"][rows, 300], expected, rtol=1e-6)
    assert np.all(np.isinf(out["depth"][: int(K[1, 2]) + 1]))  # at and above the horizon: sky
    assert out["rgb"].shape == (H, W, 3) and out["rgb"].dtype == np.uint8


def test_road_depth_pitched_camera_matches_line_plane_intersection():
    scene = ss.Scene(textures=bank())
    T = level_camera(x=3.0, y=-2.0, height=1.7, yaw=0.7, pitch=math.radians(3.0))
    out = ss.render_view(scene, K, T, H, W)
    for row, col in [(60, 10), (80, 208), (127, 415), (100, 33)]:
        z, _ = ray_plane_depth(T, K, row, col, (0, 0, 0), (1, 0, 0), (0, 1, 0))
        assert out["face"][row, col] == -1
        assert out["depth"][row, col] == pytest.approx(z, rel=1e-6)


def test_box_face_depth_fronto_parallel_and_silhouette():
    # a box whose -x face is 10 m ahead of a level camera looking along +x: constant depth 10
    box = ss.Box(center=(11.0, 0.0), z0=0.0, yaw=0.0, size=(2.0, 4.0, 3.0), material=ss.Materials.BRICK)
    scene = ss.Scene(textures=bank(), boxes=[box])
    T = level_camera(height=1.65)
    out = ss.render_view(scene, K, T, H, W)
    # the face spans y in [-2, 2] (camera x = -y) and z in [0, 3] (camera y = 1.65 - z) at depth 10
    col_lo, col_hi = K[0, 2] - 241.0 * 2 / 10, K[0, 2] + 241.0 * 2 / 10
    row_lo, row_hi = K[1, 2] + 241.0 * (1.65 - 3.0) / 10, K[1, 2] + 241.0 * 1.65 / 10
    inside = (slice(int(math.ceil(row_lo)) + 1, int(row_hi)), slice(int(math.ceil(col_lo)) + 1, int(col_hi)))
    np.testing.assert_allclose(out["depth"][inside], 10.0, rtol=1e-6)
    assert np.all(out["face"][inside] >= 0)
    # just outside the silhouette: road below the horizon or sky above it
    assert out["face"][40, int(col_lo) - 2] == -2 and out["face"][100, int(col_hi) + 2] == -1


def test_slanted_box_face_depth_matches_line_plane_intersection():
    box = ss.Box(center=(12.0, 1.0), z0=0.0, yaw=math.radians(30), size=(3.0, 6.0, 5.0), material=ss.Materials.PANEL)
    scene = ss.Scene(textures=bank(), boxes=[box])
    T = level_camera(height=1.65, pitch=math.radians(-2))
    out = ss.render_view(scene, K, T, H, W)
    # the -x face of the rotated box (normal -ex), origin at its (-L/2, +W/2) bottom corner
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    ex, ey = np.array([c, s, 0.0]), np.array([-s, c, 0.0])
    o = np.array([12.0, 1.0, 0.0]) - ex * 1.5 + ey * 3.0
    checked = 0
    for row, col in [(50, 200), (64, 190), (70, 215), (40, 180)]:
        z, (a, b) = ray_plane_depth(T, K, row, col, o, -ey, (0, 0, 1))
        if 0 <= a <= 6.0 and 0 <= b <= 5.0:
            assert out["depth"][row, col] == pytest.approx(z, rel=1e-6)
            checked += 1
    assert checked >= 3


def test_textures_are_world_anchored():
    """The same road point seen from two positions gets (nearly) the same colour: photometric consistency."""
    scene = ss.Scene(textures=bank())
    h, fy, cy, col = 1.65, K[1, 1], K[1, 2], int(K[0, 2])  # the centre column looks straight ahead
    view0 = ss.render_view(scene, K, level_camera(x=0.0, height=h), H, W)
    diffs = []
    for r0, r1 in [(80, 90), (90, 110), (100, 120), (75, 80)]:
        # the road point on row r0 of view 0 is on row r1 of a view moved forward by the distance change
        shift = h * fy / (r0 - cy) - h * fy / (r1 - cy)
        view1 = ss.render_view(scene, K, level_camera(x=shift, height=h), H, W)
        diffs.append(np.abs(view0["rgb"][r0, col].astype(int) - view1["rgb"][r1, col].astype(int)).max())
    # the two pixels' footprints differ (another mip level), so allow small differences
    assert max(diffs) <= 12, diffs
    assert view0["rgb"][70:].std() > 10  # and the road is textured, not flat


# ------------------------------------------------------------------------------------------------
# determinism and file writing (tiny drives)
# ------------------------------------------------------------------------------------------------
TINY = syn.DriveSpec("2011_09_26", 91, "train", 4)
TINY_TEST = syn.DriveSpec("2011_09_30", 92, "test", 6, "09")


def _render_tiny(root, seed=7):
    syn.write_date_calib(Path(root) / "raw", TINY.date)
    syn.render_drive(root, TINY, seed=seed)
    return sorted(p for p in (Path(root) / "raw").rglob("*") if p.is_file())


def test_same_seed_same_bytes(tmp_path):
    files_a = _render_tiny(tmp_path / "a")
    files_b = _render_tiny(tmp_path / "b")
    rel_a = [p.relative_to(tmp_path / "a") for p in files_a]
    assert rel_a == [p.relative_to(tmp_path / "b") for p in files_b]
    assert len(rel_a) == 3 + 4 * 4 + 3  # 3 calibration files, 4 per frame, 3 timestamp files
    for pa, pb in zip(files_a, files_b):
        assert pa.read_bytes() == pb.read_bytes(), pa
    # another seed gives another drive
    _render_tiny(tmp_path / "c", seed=8)
    img = Path("raw") / TINY.name / "image_02" / "data" / "0000000000.png"
    assert (tmp_path / "a" / img).read_bytes() != (tmp_path / "c" / img).read_bytes()


def test_worker_processes_give_the_same_bytes(tmp_path):
    """Rendering in two worker subprocesses writes exactly what rendering in-process writes."""
    drives = (TINY, TINY_TEST)
    syn.render_mini(tmp_path / "one", seed=3, workers=1, drives=drives)
    syn.render_mini(tmp_path / "two", seed=3, workers=2, drives=drives)
    files = sorted(p.relative_to(tmp_path / "one") for p in (tmp_path / "one").rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(tmp_path / "two") for p in (tmp_path / "two").rglob("*") if p.is_file())
    assert Path("MANIFEST.json") in files and Path("odometry/poses/09.txt") in files
    for rel in files:
        assert (tmp_path / "one" / rel).read_bytes() == (tmp_path / "two" / rel).read_bytes(), rel


def test_ensure_mini_renders_once_and_survives_a_race(tmp_path):
    root = tmp_path / "mini"
    drives = (TINY, TINY_TEST)
    results = []

    def job():
        results.append(syn.ensure_mini(root, workers=1, drives=drives))

    threads = [threading.Thread(target=job) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results == [root, root]
    manifest = json.loads((root / "MANIFEST.json").read_text())
    assert manifest["generator_version"] == syn.GENERATOR_VERSION
    assert [p.name for p in tmp_path.iterdir()] == ["mini"]  # the loser's copy is gone
    # a current dataset is returned untouched
    stamp = (root / "MANIFEST.json").stat().st_mtime_ns
    assert syn.ensure_mini(root, workers=1, drives=drives) == root
    assert (root / "MANIFEST.json").stat().st_mtime_ns == stamp
    # an old generator version is replaced
    manifest["generator_version"] = "old"
    (root / "MANIFEST.json").write_text(json.dumps(manifest))
    syn.ensure_mini(root, workers=1, drives=drives)
    assert syn.read_manifest(root)["generator_version"] == syn.GENERATOR_VERSION
    assert [p.name for p in tmp_path.iterdir()] == ["mini"]
    # the tiny test drive also became odometry sequence 09
    seq = odometry.OdometrySequence(root / "odometry", "09")
    assert len(seq) == 6 and seq.poses().shape == (6, 4, 4)


def test_make_mini_command_keeps_a_current_dataset(tmp_path, capsys):
    from ganvo_lite.__main__ import main

    root = syn.ensure_mini(tmp_path / "mini", workers=1, drives=(TINY,))
    stamp = (root / "MANIFEST.json").stat().st_mtime_ns
    assert main(["make-mini", "--root", str(root)]) == 0
    out = capsys.readouterr().out
    assert "1 drives (4 train, 0 val, 0 test frames)" in out
    assert (root / "MANIFEST.json").stat().st_mtime_ns == stamp  # nothing re-rendered
    with pytest.raises(SystemExit):
        main(["make-mini", "--seed", "not-a-number"])


# ------------------------------------------------------------------------------------------------
# the miniature dataset, through the readers
# ------------------------------------------------------------------------------------------------
def _drive(spec, root):
    return kitti.RawDrive(root / "raw", spec.date, spec.drive)


def test_manifest_lists_drives_and_test_drives(mini_root):
    m = syn.read_manifest(mini_root)
    assert m["generator_version"] == syn.GENERATOR_VERSION
    names = [d["name"] for d in m["drives"]]
    assert names == [d.name for d in syn.DRIVES]
    assert m["test_drives"] == ["2011_09_30/2011_09_30_drive_0033_sync", "2011_09_30/2011_09_30_drive_0034_sync"]
    assert m["odometry_sequences"] == {"09": m["test_drives"][0], "10": m["test_drives"][1]}
    assert set(m["train_drives"]).isdisjoint(m["test_drives"]) and len(m["train_drives"]) >= 8
    for d in m["drives"]:
        assert len(_drive(syn.DriveSpec(d["date"], d["drive"], d["split"], d["frames"]), mini_root)) == d["frames"]


def test_split_files_keep_test_drives_out(mini_root):
    lines = {s: (mini_root / "splits" / f"eigen_{s}_files.txt").read_text().split("\n")[:-1]
             for s in ("train", "val", "test")}
    drives = {s: {ln.split()[0] for ln in v} for s, v in lines.items()}
    assert drives["test"] == {d.name for d in syn.DRIVES if d.split == "test"}
    assert drives["train"].isdisjoint(drives["test"]) and drives["val"].isdisjoint(drives["test"])
    assert drives["train"].isdisjoint(drives["val"])
    for s, v in lines.items():
        for ln in v[:: max(1, len(v) // 25)]:
            name, frame, side = ln.split()
            assert side == "l" and len(frame) == 10
            assert (mini_root / "raw" / name / "image_02" / "data" / f"{frame}.png").is_file()


def test_images_depth_and_calibration(mini_root):
    spec = syn.DRIVES[0]
    drive = _drive(spec, mini_root)
    assert drive.image_size == (H, W)
    img = read_png(drive.image_path(5))
    assert img.shape == (H, W, 3) and img.dtype == np.uint8 and img.std() > 20
    np.testing.assert_allclose(drive.K(), syn.intrinsics(spec.date))
    depth = drive.depth(5)
    assert depth.shape == (H, W) and depth.max() <= syn.MAX_DEPTH
    assert (depth[0] == 0).any() and (depth[-1] > 0).all()  # sky at the top, road at the bottom
    # the dense ground-truth depth equals the rendered depth (to the PNG's 1/256 m quantisation)
    plan, scene = syn.drive_scene(spec)
    out = ss.render_view(scene, syn.intrinsics(spec.date), plan.T_w_cam[5], H, W)
    ref = np.where(out["depth"] <= syn.MAX_DEPTH, out["depth"], 0)
    np.testing.assert_allclose(depth, ref, atol=0.5 / 256 + 1e-6)
    np.testing.assert_array_equal(read_png(drive.image_path(5)), out["rgb"])
    # on road pixels the written depth is the ray / road-plane intersection, solved independently
    # with the camera pose recovered from the OXTS files (world = the first camera, so the road plane
    # is re-expressed through the rendered first pose)
    T_w_first = plan.T_w_cam[0]
    T = T_w_first @ drive.poses()[5]
    rows, cols = np.nonzero((out["face"] == -1) & (depth > 0))
    for j in np.linspace(0, len(rows) - 1, 7).astype(int):
        z, _ = ray_plane_depth(T, drive.K(), rows[j], cols[j], (0, 0, 0), (1, 0, 0), (0, 1, 0))
        assert depth[rows[j], cols[j]] == pytest.approx(z, abs=0.5 / 256 + 1e-4)


def test_velodyne_projects_onto_the_depth_map(mini_root):
    drive = _drive(syn.DRIVES[-1], mini_root)
    points = kitti.read_velodyne(drive.velodyne_path(20))
    assert points.dtype == np.float32 and points.shape[1] == 4 and len(points) > 1000
    assert np.all(points[:, 0] > 0)  # all in front (velodyne x forward)
    sparse = kitti.velodyne_to_depth(points, drive.calib_dir, drive.image_size)
    dense = kitti.read_depth_png(drive.depth_path(20))
    r, c = np.nonzero((sparse > 0) & (sparse <= syn.MAX_DEPTH - 1))
    # the Eigen projection puts a point that falls on pixel centre (r, c) at (r - 1, c - 1)
    ok = (r + 1 < H) & (c + 1 < W)
    np.testing.assert_allclose(sparse[r[ok], c[ok]], dense[r[ok] + 1, c[ok] + 1], atol=1.0 / 256 + 1e-3)
    assert ok.sum() > 1000


@pytest.mark.parametrize("index", [0, 11, 12])
def test_oxts_poses_equal_rendered_poses(mini_root, index):
    spec = syn.DRIVES[index]
    plan, _ = syn.drive_scene(spec)
    expected = np.linalg.inv(plan.T_w_cam[0]) @ plan.T_w_cam
    poses = _drive(spec, mini_root).poses()
    assert np.abs(poses[:, :3, 3] - expected[:, :3, 3]).max() < 1e-4
    assert np.abs(poses[:, :3, :3] - expected[:, :3, :3]).max() < 1e-6
    times = _drive(spec, mini_root).timestamps()
    np.testing.assert_allclose(np.diff(times), 0.1, atol=1e-6)


@pytest.mark.parametrize("seq", ["09", "10"])
def test_odometry_sequences(mini_root, seq):
    spec = next(d for d in syn.DRIVES if d.odometry == seq)
    s = odometry.OdometrySequence(mini_root / "odometry", seq)
    assert len(s) == spec.n_frames
    calib = odometry.read_odometry_calib(s.path / "calib.txt")
    np.testing.assert_allclose(calib["P2"][:, :3], syn.intrinsics(spec.date))
    assert calib["P2"][0, 3] == pytest.approx(0.06 * calib["P2"][0, 0])
    np.testing.assert_allclose(s.times(), np.arange(spec.n_frames) * 0.1, atol=1e-6)
    np.testing.assert_array_equal(read_png(s.image_path(7)), read_png(_drive(spec, mini_root).image_path(7)))
    # the camera-2 view of the camera-0 poses file equals the rendered camera-2 trajectory
    plan, _ = syn.drive_scene(spec)
    expected = np.linalg.inv(plan.T_w_cam[0]) @ plan.T_w_cam
    np.testing.assert_allclose(s.poses(camera=2), expected, atol=1e-6)
    np.testing.assert_allclose(s.poses()[0], np.eye(4), atol=1e-12)


@pytest.mark.parametrize("seq", ["09", "10"])
def test_held_out_sequences_turn_and_change_speed(mini_root, seq):
    poses = odometry.OdometrySequence(mini_root / "odometry", seq).poses(camera=2)
    forward = poses[:, :3, 2]  # optical axis in the first camera's frame (x right, y down, z forward)
    yaw = np.unwrap(np.arctan2(forward[:, 0], forward[:, 2]))
    assert np.rad2deg(np.abs(yaw - yaw[0]).max()) > 45
    steps = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
    assert steps.max() > 1.2 and steps.min() < 0.6  # metres per frame (10 Hz)


def test_train_drives_include_near_static_frames(mini_root):
    m = syn.read_manifest(mini_root)
    train = [d for d in m["drives"] if d["split"] == "train"]
    assert sum(d["step_min_m"] < 0.05 for d in train) >= 3
    assert any(abs(d["max_abs_yaw_change_deg"]) > 45 for d in train)
