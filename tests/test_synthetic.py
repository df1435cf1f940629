"""The synthetic renderer and the miniature dataset.

Checks against independent computations: closed-form road depth, line-plane intersections solved
with ``np.linalg.solve``, the readers of :mod:`ganvo_lite.data.kitti` / :mod:`.odometry` on the written
files, and byte-for-byte determinism.
"""
import hashlib
import json
import math
import threading
from pathlib import Path

import numpy as np
import pytest

from ganvo_lite import mini
from ganvo_lite.data import kitti, odometry
from ganvo_lite.mini import scene as mini_scene
from ganvo_lite.fileio import read_png

H, W = mini.IMAGE_HW
K = np.array([[241.0, 0.0, 208.0], [0.0, 241.0, 64.0], [0.0, 0.0, 1.0]])


def _rng_bank():
    return mini.make_texture_bank(np.random.default_rng(0))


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
    scene = mini.Scene(textures=bank())
    out = mini.render_view(scene, K, level_camera(height=1.65), H, W)
    rows = np.arange(70, H)
    # a level camera at height h sees the road at row r at depth h * fy / (r - cy)
    expected = 1.65 * K[1, 1] / (rows - K[1, 2])
    np.testing.assert_allclose(out["depth"][rows, 100], expected, rtol=1e-6)
    np.testing.assert_allclose(out["depth"][rows, 300], expected, rtol=1e-6)
    assert np.all(np.isinf(out["depth"][: int(K[1, 2]) + 1]))  # at and above the horizon: sky
    assert out["rgb"].shape == (H, W, 3) and out["rgb"].dtype == np.uint8


def test_road_depth_pitched_camera_matches_line_plane_intersection():
    scene = mini.Scene(textures=bank())
    T = level_camera(x=3.0, y=-2.0, height=1.7, yaw=0.7, pitch=math.radians(3.0))
    out = mini.render_view(scene, K, T, H, W)
    for row, col in [(60, 10), (80, 208), (127, 415), (100, 33)]:
        z, _ = ray_plane_depth(T, K, row, col, (0, 0, 0), (1, 0, 0), (0, 1, 0))
        assert out["face"][row, col] == -1
        assert out["depth"][row, col] == pytest.approx(z, rel=1e-6)


def test_box_face_depth_fronto_parallel_and_silhouette():
    # a box whose -x face is 10 m ahead of a level camera looking along +x: constant depth 10
    box = mini.Box(center=(11.0, 0.0), z0=0.0, yaw=0.0, size=(2.0, 4.0, 3.0), material=mini.Materials.BRICK)
    scene = mini.Scene(textures=bank(), boxes=[box])
    T = level_camera(height=1.65)
    out = mini.render_view(scene, K, T, H, W)
    # the face spans y in [-2, 2] (camera x = -y) and z in [0, 3] (camera y = 1.65 - z) at depth 10
    col_lo, col_hi = K[0, 2] - 241.0 * 2 / 10, K[0, 2] + 241.0 * 2 / 10
    row_lo, row_hi = K[1, 2] + 241.0 * (1.65 - 3.0) / 10, K[1, 2] + 241.0 * 1.65 / 10
    inside = (slice(int(math.ceil(row_lo)) + 1, int(row_hi)), slice(int(math.ceil(col_lo)) + 1, int(col_hi)))
    np.testing.assert_allclose(out["depth"][inside], 10.0, rtol=1e-6)
    assert np.all(out["face"][inside] >= 0)
    # just outside the silhouette: road below the horizon or sky above it
    assert out["face"][40, int(col_lo) - 2] == -2 and out["face"][100, int(col_hi) + 2] == -1


def test_slanted_box_face_depth_matches_line_plane_intersection():
    box = mini.Box(center=(12.0, 1.0), z0=0.0, yaw=math.radians(30), size=(3.0, 6.0, 5.0), material=mini.Materials.PANEL)
    scene = mini.Scene(textures=bank(), boxes=[box])
    T = level_camera(height=1.65, pitch=math.radians(-2))
    out = mini.render_view(scene, K, T, H, W)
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
    scene = mini.Scene(textures=bank())
    h, fy, cy, col = 1.65, K[1, 1], K[1, 2], int(K[0, 2])  # the centre column looks straight ahead
    view0 = mini.render_view(scene, K, level_camera(x=0.0, height=h), H, W)
    diffs = []
    for r0, r1 in [(80, 90), (90, 110), (100, 120), (75, 80)]:
        # the road point on row r0 of view 0 is on row r1 of a view moved forward by the distance change
        shift = h * fy / (r0 - cy) - h * fy / (r1 - cy)
        view1 = mini.render_view(scene, K, level_camera(x=shift, height=h), H, W)
        diffs.append(np.abs(view0["rgb"][r0, col].astype(int) - view1["rgb"][r1, col].astype(int)).max())
    # the two pixels' footprints differ (another mip level), so allow small differences
    assert max(diffs) <= 12, diffs
    assert view0["rgb"][70:].std() > 10  # and the road is textured, not flat


# ------------------------------------------------------------------------------------------------
# determinism and file writing (tiny drives)
# ------------------------------------------------------------------------------------------------
TINY = mini.DriveSpec("2011_09_26", 91, "train", 4)
TINY_TEST = mini.DriveSpec("2011_09_30", 92, "test", 6, "09")


def _render_tiny(root, seed=7):
    mini.write_date_calib(Path(root) / "raw", TINY.date)
    mini.render_drive(root, TINY, seed=seed)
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
    mini.render_mini(tmp_path / "one", seed=3, workers=1, drives=drives)
    mini.render_mini(tmp_path / "two", seed=3, workers=2, drives=drives)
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
        results.append(mini.ensure_mini(root, workers=1, drives=drives))

    threads = [threading.Thread(target=job) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results == [root, root]
    manifest = json.loads((root / "MANIFEST.json").read_text())
    assert manifest["generator_version"] == mini.GENERATOR_VERSION
    assert [p.name for p in tmp_path.iterdir()] == ["mini"]  # the loser's copy is gone
    # a current dataset is returned untouched
    stamp = (root / "MANIFEST.json").stat().st_mtime_ns
    assert mini.ensure_mini(root, workers=1, drives=drives) == root
    assert (root / "MANIFEST.json").stat().st_mtime_ns == stamp
    # an old generator version is replaced
    manifest["generator_version"] = "old"
    (root / "MANIFEST.json").write_text(json.dumps(manifest))
    mini.ensure_mini(root, workers=1, drives=drives)
    assert mini.read_mini_manifest(root)["generator_version"] == mini.GENERATOR_VERSION
    assert [p.name for p in tmp_path.iterdir()] == ["mini"]
    # the tiny test drive also became odometry sequence 09
    seq = odometry.OdometrySequence(root / "odometry", "09")
    assert len(seq) == 6 and seq.poses().shape == (6, 4, 4)


def test_make_mini_command_keeps_a_current_dataset(tmp_path, capsys):
    from ganvo_lite.__main__ import main

    root = mini.ensure_mini(tmp_path / "mini", workers=1, drives=(TINY,))
    stamp = (root / "MANIFEST.json").stat().st_mtime_ns
    assert main(["make-mini", "--root", str(root)]) == 0
    out = capsys.readouterr().out
    assert "1 drives (4 train, 0 val, 0 test frames)" in out
    assert (root / "MANIFEST.json").stat().st_mtime_ns == stamp  # nothing re-rendered
    with pytest.raises(SystemExit):
        main(["make-mini", "--seed", "not-a-number"])


@pytest.mark.parametrize("workers", [1, 2])
def test_progress_callback_counts_every_frame(tmp_path, workers):
    calls = []
    mini.ensure_mini(tmp_path / "mini", workers=workers, drives=(TINY, TINY_TEST),
                     progress=lambda done, total: calls.append((done, total)))
    assert calls == [(i, 10) for i in range(1, 11)]
    calls.clear()
    mini.ensure_mini(tmp_path / "mini", workers=workers, drives=(TINY, TINY_TEST), progress=calls.append)
    assert calls == []  # already there: nothing rendered, nothing reported


def test_progress_bar_goes_to_stderr(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("TQDM_DISABLE", raising=False)
    mini.ensure_mini(tmp_path / "mini", workers=1, drives=(TINY,), progress=True)
    captured = capsys.readouterr()
    assert "rendering the miniature dataset" in captured.err and "4/4" in captured.err
    assert captured.out == ""


# ------------------------------------------------------------------------------------------------
# the harder variant: each switch, on tiny drives
# ------------------------------------------------------------------------------------------------
HARD_DRIVE = mini.DriveSpec("2011_09_30", 93, "test", 12, "09")


def _frames(root, spec):
    d = kitti.RawDrive(Path(root) / "raw", spec.date, spec.drive)
    return np.stack([read_png(d.image_path(i)).astype(np.float64) for i in range(len(d))]) / 255.0


@pytest.fixture(scope="module")
def variants(tmp_path_factory):
    """The 12-frame drive rendered clean, with each single effect, and hard (all on)."""
    base = tmp_path_factory.mktemp("variants")
    out = {}
    for name in ("clean", "exposure", "vignetting", "noise", "moving_cars", "specular", "hard"):
        fx = name if name in mini.VARIANTS else {name: True}
        root = base / name
        mini.render_mini(root, seed=5, workers=1, drives=(HARD_DRIVE,), variant=fx)
        out[name] = root
    return out


def test_variants_share_layouts_and_trajectories(variants):
    clean = mini.read_mini_manifest(variants["clean"])
    for name, root in variants.items():
        m = mini.read_mini_manifest(root)
        assert m["variant"] == (name if name in ("clean", "hard") else "custom")
        assert m["effects"] == {k: name == "hard" or k == name for k in m["effects"]}
        np.testing.assert_array_equal(odometry.read_poses(root / "odometry" / "poses" / "09.txt"),
                                      odometry.read_poses(variants["clean"] / "odometry" / "poses" / "09.txt"))
        assert m["drives"][0]["boxes"] == clean["drives"][0]["boxes"]
    # without moving cars the depth ground truth is the clean one, byte for byte
    for name in ("exposure", "vignetting", "noise", "specular"):
        for i in mini.depth_frames(HARD_DRIVE):
            rel = Path("raw") / HARD_DRIVE.name / "proj_depth" / "groundtruth" / "image_02" / f"{i:010d}.png"
            assert (variants[name] / rel).read_bytes() == (variants["clean"] / rel).read_bytes()


def test_exposure_changes_the_gain_per_frame(variants):
    clean, lit = _frames(variants["clean"], HARD_DRIVE), _frames(variants["exposure"], HARD_DRIVE)
    ok = (clean > 0.05) & (clean < 0.6)  # away from black and from saturation
    ratio = np.array([np.median(lit[i][ok[i]] / clean[i][ok[i]]) for i in range(len(clean))])
    gains = mini.exposure_gains(mini.effects_rng(5, HARD_DRIVE, 2), HARD_DRIVE.n_frames)
    np.testing.assert_allclose(ratio, gains, rtol=0.03)  # the image is the clean one times the frame's gain
    long = mini.exposure_gains(np.random.default_rng(0), 400)
    assert long.min() >= 0.7 and long.max() <= 1.4 and np.std(np.log(long)) > 0.05
    assert np.abs(np.diff(np.log(long))).max() > 0.05  # some abrupt steps, not only drift


def test_vignetting_darkens_the_corners(variants):
    clean, vig = _frames(variants["clean"], HARD_DRIVE), _frames(variants["vignetting"], HARD_DRIVE)
    corner = (slice(0, 12), slice(0, 30))
    centre = (slice(58, 70), slice(193, 223))
    r_corner = vig[:, corner[0], corner[1]].mean() / clean[:, corner[0], corner[1]].mean()
    r_centre = vig[:, centre[0], centre[1]].mean() / clean[:, centre[0], centre[1]].mean()
    assert r_centre > 0.98 and r_corner < 0.75, (r_centre, r_corner)
    falloff = mini.vignetting(mini.intrinsics(HARD_DRIVE.date), H, W)
    assert falloff.max() <= 1.0 and falloff.min() == pytest.approx(1 - 0.38, abs=1e-3)


def test_sensor_noise_has_the_expected_spread(variants):
    clean, noisy = _frames(variants["clean"], HARD_DRIVE), _frames(variants["noise"], HARD_DRIVE)
    mid = (clean > 0.3) & (clean < 0.7)
    diff = (noisy - clean)[mid]
    expected = np.sqrt((1.5 / 255) ** 2 + 2.1e-4 * clean[mid])  # read + shot noise at each pixel's value
    assert abs(diff.mean()) < 0.5 / 255
    assert diff.std() == pytest.approx(np.sqrt(np.mean(expected ** 2 + (1 / 255) ** 2 / 12)), rel=0.1)
    # new noise every frame: the difference images of two frames are uncorrelated
    d0, d1 = (noisy[0] - clean[0]).ravel(), (noisy[1] - clean[1]).ravel()
    assert abs(np.corrcoef(d0, d1)[0, 1]) < 0.05


def test_moving_cars_move_and_are_in_the_depth(variants):
    plan, scene = mini.drive_scene(HARD_DRIVE, seed=5)
    movers = mini.make_movers(mini.effects_rng(5, HARD_DRIVE, 1), plan, scene.road)
    assert len(movers) >= 1
    # over a longer drive, several cars, both kinds
    long = mini.plan_drive(np.random.default_rng(1), 400, "test")
    many = mini.make_movers(np.random.default_rng(2), long)
    assert len(many) == 10 and {m.oncoming for m in many} == {True, False}
    ahead = next(m for m in many if not m.oncoming)
    gap = ahead.s - long.frame_s
    assert np.nanmin(gap) >= 8.0 - 1e-9 and np.nanmax(gap) <= 35.0 + 1e-9  # never runs into the camera
    # the rendered frames differ from the clean ones only where the depth changed (a car is there)
    K_ = mini.intrinsics(HARD_DRIVE.date)
    seen = 0
    for i in range(HARD_DRIVE.n_frames):
        boxes = [b for m in movers for b in m.boxes(plan.path, i)]
        a = mini.render_view(scene, K_, plan.T_w_cam[i], H, W)
        b = mini.render_view(scene, K_, plan.T_w_cam[i], H, W, movers=boxes)
        changed = np.any(a["rgb"] != b["rgb"], axis=-1)
        assert not np.any(changed & ~b["moving"])
        assert np.all(b["depth"][b["moving"]] < a["depth"][b["moving"]])  # in front of the static scene
        seen += int(b["moving"].sum())
    assert seen > 0


def _look_at(cam_xy, target_xy, height=1.65):
    """Level camera at ``cam_xy`` looking at ``target_xy`` (world z up)."""
    d = np.asarray(target_xy, float) - np.asarray(cam_xy, float)
    return level_camera(x=cam_xy[0], y=cam_xy[1], height=height, yaw=math.atan2(d[1], d[0]))


def _pixel_of(T, p_world):
    p = T[:3, :3].T @ (np.asarray(p_world, float) - T[:3, 3])
    u = K @ (p / p[2])
    return int(round(u[1])), int(round(u[0]))


def test_specular_patches_are_view_dependent_and_only_there():
    panel = mini.Box(center=(14.0, 0.0), z0=0.0, yaw=0.0, size=(2.0, 6.0, 4.0), material=mini.Materials.PANEL)
    brick = mini.Box(center=(14.0, 6.0), z0=0.0, yaw=0.0, size=(2.0, 5.0, 4.0), material=mini.Materials.BRICK)
    scene = mini.Scene(textures=bank(), boxes=[panel, brick], sun=(-0.6, 0.2, 0.77))
    point = (13.0, 0.0, 1.65)  # the middle of the panel's front (-x) face
    added, plain = [], []
    for T in (_look_at((0.0, 0.0), point[:2]), _look_at((8.0, -10.0), point[:2])):  # frontal, then oblique
        a = mini.render_view(scene, K, T, H, W)
        b = mini.render_view(scene, K, T, H, W, specular=True)
        np.testing.assert_array_equal(a["depth"], b["depth"])
        mat = np.where(a["face"] >= 0, scene.face_mat[np.maximum(a["face"], 0)], -1)
        diff = np.abs(b["rgb"].astype(int) - a["rgb"].astype(int)).max(-1)
        assert np.all(diff[mat == mini.Materials.BRICK] == 0)  # Lambertian materials untouched
        assert np.all(diff[a["face"] == -2] == 0)  # the sky too
        assert diff[mat == mini.Materials.PANEL].mean() > 1
        # wet road patches: only part of the road changes
        changed = diff[a["face"] == -1] > 0
        assert 0.02 < changed.mean() < 0.6, changed.mean()
        r, c = _pixel_of(T, point)
        assert mat[r, c] == mini.Materials.PANEL
        win = (slice(r - 1, r + 2), slice(c - 1, c + 2))
        added.append((b["rgb_linear"][win] - a["rgb_linear"][win]).mean())
        plain.append(a["rgb_linear"][win].mean())
    # the same surface point: nearly the same Lambertian colour from both places, but not the same added light
    assert abs(plain[0] - plain[1]) < 0.04, plain
    assert abs(added[0] - added[1]) > 0.03, added


def test_hard_variant_is_deterministic_and_worker_independent(tmp_path, variants):
    mini.render_mini(tmp_path / "two", seed=5, workers=2, drives=(HARD_DRIVE, TINY), variant="hard")
    mini.render_mini(tmp_path / "one", seed=5, workers=1, drives=(HARD_DRIVE, TINY), variant="hard")
    rel = Path("raw") / HARD_DRIVE.name / "image_02" / "data"
    for i in (0, 5, 11):
        f = rel / f"{i:010d}.png"
        assert (tmp_path / "two" / f).read_bytes() == (tmp_path / "one" / f).read_bytes() == \
            (variants["hard"] / f).read_bytes()
        assert (tmp_path / "one" / f).read_bytes() != (variants["clean"] / f).read_bytes()


def test_ensure_mini_keeps_variants_apart(tmp_path, monkeypatch):
    monkeypatch.setenv("GANVO_MINI_ROOT", str(tmp_path / "mini"))
    assert mini.variant_root("clean") == tmp_path / "mini"
    assert mini.variant_root("hard") == tmp_path / "mini_hard"
    hard = mini.ensure_mini(workers=1, drives=(TINY,), variant="hard")
    assert hard == tmp_path / "mini_hard" and mini.read_mini_manifest(hard)["variant"] == "hard"
    # effects of another version are re-rendered; the clean dataset carries no effects version
    manifest = mini.read_mini_manifest(hard)
    assert manifest["effects_version"] == mini.EFFECTS_VERSION
    (hard / "MANIFEST.json").write_text(json.dumps(dict(manifest, effects_version=-1)))
    mini.ensure_mini(workers=1, drives=(TINY,), variant="hard")
    assert mini.read_mini_manifest(hard)["effects_version"] == mini.EFFECTS_VERSION
    clean = mini.ensure_mini(workers=1, drives=(TINY,))
    assert clean == tmp_path / "mini" and "effects_version" not in mini.read_mini_manifest(clean)
    # the same folder asked for with other switches is re-rendered with them
    root = mini.ensure_mini(hard, workers=1, drives=(TINY,), variant={"noise": True})
    assert mini.read_mini_manifest(root)["effects"]["noise"] and not mini.read_mini_manifest(root)["effects"]["specular"]
    with pytest.raises(ValueError, match="unknown"):
        mini.ensure_mini(hard, variant="harder")
    with pytest.raises(ValueError, match="unknown effect"):
        mini.Effects.of({"glare": True})


def test_make_mini_variant_options(tmp_path, capsys):
    from ganvo_lite.__main__ import main

    # (the tiny drive list is not reachable from the command line: check parsing and the manifest line)
    root = mini.ensure_mini(tmp_path / "m", workers=1, drives=(TINY,), variant={"noise": True, "vignetting": True})
    assert main(["make-mini", "--root", str(root), "--effects", "vignetting,noise"]) == 0
    assert "variant custom (vignetting, noise)" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["make-mini", "--effects", "glare"])
    with pytest.raises(SystemExit):
        main(["make-mini", "--variant", "harder"])


# ------------------------------------------------------------------------------------------------
# the miniature dataset, through the readers
# ------------------------------------------------------------------------------------------------
def _drive(spec, root):
    return kitti.RawDrive(root / "raw", spec.date, spec.drive)


def test_manifest_lists_drives_and_test_drives(mini_root):
    m = mini.read_mini_manifest(mini_root)
    assert m["generator_version"] == mini.GENERATOR_VERSION
    names = [d["name"] for d in m["drives"]]
    assert names == [d.name for d in mini.DRIVES]
    assert m["test_drives"] == ["2011_09_30/2011_09_30_drive_0033_sync", "2011_09_30/2011_09_30_drive_0034_sync"]
    assert m["odometry_sequences"] == {"09": m["test_drives"][0], "10": m["test_drives"][1]}
    assert set(m["train_drives"]).isdisjoint(m["test_drives"]) and len(m["train_drives"]) >= 8
    for d in m["drives"]:
        assert len(_drive(mini.DriveSpec(d["date"], d["drive"], d["split"], d["frames"]), mini_root)) == d["frames"]


def test_split_files_keep_test_drives_out(mini_root):
    lines = {s: (mini_root / "splits" / f"eigen_{s}_files.txt").read_text().split("\n")[:-1]
             for s in ("train", "val", "test")}
    drives = {s: {ln.split()[0] for ln in v} for s, v in lines.items()}
    assert drives["test"] == {d.name for d in mini.DRIVES if d.split == "test"}
    assert drives["train"].isdisjoint(drives["test"]) and drives["val"].isdisjoint(drives["test"])
    assert drives["train"].isdisjoint(drives["val"])
    for s, v in lines.items():
        for ln in v[:: max(1, len(v) // 25)]:
            name, frame, side = ln.split()
            assert side == "l" and len(frame) == 10
            assert (mini_root / "raw" / name / "image_02" / "data" / f"{frame}.png").is_file()


def test_images_depth_and_calibration(mini_root):
    spec = mini.DRIVES[0]
    drive = _drive(spec, mini_root)
    assert drive.image_size == (H, W)
    img = read_png(drive.image_path(5))
    assert img.shape == (H, W, 3) and img.dtype == np.uint8 and img.std() > 20
    np.testing.assert_allclose(drive.K(), mini.intrinsics(spec.date))
    depth = drive.depth(5)
    assert depth.shape == (H, W) and depth.max() <= mini.MAX_DEPTH
    assert (depth[0] == 0).any() and (depth[-1] > 0).all()  # sky at the top, road at the bottom
    # the dense ground-truth depth equals the rendered depth (to the PNG's 1/256 m quantisation)
    plan, scene = mini.drive_scene(spec)
    out = mini.render_view(scene, mini.intrinsics(spec.date), plan.T_w_cam[5], H, W)
    ref = np.where(out["depth"] <= mini.MAX_DEPTH, out["depth"], 0)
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
    frame = mini.depth_frames(mini.DRIVES[-1])[3]  # a depth test frame of a test drive (those have scans)
    drive = _drive(mini.DRIVES[-1], mini_root)
    points = kitti.read_velodyne(drive.velodyne_path(frame))
    assert points.dtype == np.float32 and points.shape[1] == 4 and len(points) > 1000
    assert np.all(points[:, 0] > 0)  # all in front (velodyne x forward)
    sparse = kitti.velodyne_to_depth(points, drive.calib_dir, drive.image_size)
    dense = kitti.read_depth_png(drive.depth_path(frame))
    r, c = np.nonzero((sparse > 0) & (sparse <= mini.MAX_DEPTH - 1))
    # the Eigen projection puts a point that falls on pixel centre (r, c) at (r - 1, c - 1)
    ok = (r + 1 < H) & (c + 1 < W)
    np.testing.assert_allclose(sparse[r[ok], c[ok]], dense[r[ok] + 1, c[ok] + 1], atol=1.0 / 256 + 1e-3)
    assert ok.sum() > 1000


@pytest.mark.parametrize("index", [0, 11, 12])
def test_oxts_poses_equal_rendered_poses(mini_root, index):
    spec = mini.DRIVES[index]
    plan, _ = mini.drive_scene(spec)
    expected = np.linalg.inv(plan.T_w_cam[0]) @ plan.T_w_cam
    poses = _drive(spec, mini_root).poses()
    assert np.abs(poses[:, :3, 3] - expected[:, :3, 3]).max() < 1e-4
    assert np.abs(poses[:, :3, :3] - expected[:, :3, :3]).max() < 1e-6
    times = _drive(spec, mini_root).timestamps()
    np.testing.assert_allclose(np.diff(times), 0.1, atol=1e-6)


@pytest.mark.parametrize("seq", ["09", "10"])
def test_odometry_sequences(mini_root, seq):
    spec = next(d for d in mini.DRIVES if d.odometry == seq)
    s = odometry.OdometrySequence(mini_root / "odometry", seq)
    assert len(s) == spec.n_frames
    calib = odometry.read_odometry_calib(s.path / "calib.txt")
    np.testing.assert_allclose(calib["P2"][:, :3], mini.intrinsics(spec.date))
    assert calib["P2"][0, 3] == pytest.approx(0.06 * calib["P2"][0, 0])
    np.testing.assert_allclose(s.times(), np.arange(spec.n_frames) * 0.1, atol=1e-6)
    np.testing.assert_array_equal(read_png(s.image_path(7)), read_png(_drive(spec, mini_root).image_path(7)))
    # the camera-2 view of the camera-0 poses file equals the rendered camera-2 trajectory
    plan, _ = mini.drive_scene(spec)
    expected = np.linalg.inv(plan.T_w_cam[0]) @ plan.T_w_cam
    np.testing.assert_allclose(s.poses(camera=2), expected, atol=1e-6)
    np.testing.assert_allclose(s.poses()[0], np.eye(4), atol=1e-12)


def _heading(poses):
    """Heading ``(N,)`` (radians, unwrapped) of the optical axis in the first camera's frame (x right,
    y down, z forward): positive = turning right."""
    forward = poses[:, :3, 2]
    return np.unwrap(np.arctan2(forward[:, 0], forward[:, 2]))


@pytest.mark.parametrize("seq", ["09", "10"])
def test_held_out_sequences_are_long_routes(mini_root, seq):
    """Long enough for the KITTI devkit's 100..800 m segments, turns both ways with an S-bend, speed
    changes with a slow stretch: a constant-speed straight prior is far off."""
    spec = next(d for d in mini.DRIVES if d.odometry == seq)
    poses = odometry.OdometrySequence(mini_root / "odometry", seq).poses(camera=2)
    n = len(poses)
    assert n == spec.n_frames and 700 <= n <= 900
    steps = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
    dist = np.r_[0.0, np.cumsum(steps)]
    assert dist[-1] >= 850.0, dist[-1]
    # the devkit's segments start every 10th frame and need a frame at least L metres further on
    starts_800 = [f for f in range(0, n, 10) if np.any(dist > dist[f] + 800.0)]
    assert len(starts_800) >= 3
    # turns both ways: the largest heading gain and loss between any two frames
    yaw = np.rad2deg(_heading(poses))
    assert np.max(yaw - np.minimum.accumulate(yaw)) > 60 and np.min(yaw - np.maximum.accumulate(yaw)) < -60
    # an S-bend: within 150 frames a turn of >= 20 deg one way, then >= 20 deg back
    def s_bend(a):
        for i in range(0, n - 150, 5):
            w = a[i:i + 150]
            j = int(np.argmax(w - np.minimum.accumulate(w)))  # the end of the largest gain in the window
            if w[j] - w[:j + 1].min() >= 20 and w[j] - w[j:].min() >= 20:
                return True
        return False
    assert s_bend(yaw) or s_bend(-yaw)
    # speeds inside KITTI's range (up to ~2.5 m/frame on highways), with a slow stretch of >= 15 frames
    assert steps.min() < 0.6 and 1.4 < steps.max() <= 2.5
    slow = np.convolve((steps < 0.75).astype(int), np.ones(15, int), mode="valid")
    assert slow.max() == 15
    # the straight constant-speed prior (the first heading, the mean step) ends hundreds of metres away
    prior = poses[0, :3, 2][None, :] * (np.arange(n) * steps.mean())[:, None]
    err = np.linalg.norm(prior - poses[:, :3, 3], axis=1)
    assert err[-1] > 200 and err.mean() > 100, (err[-1], err.mean())


def test_depth_test_split_is_a_subsample_with_ground_truth(mini_root):
    """~200 test frames with ground truth (every DEPTH_TEST_STRIDE-th), the other test frames without."""
    entries = [ln.split() for ln in (mini_root / "splits" / "eigen_test_files.txt").read_text().splitlines()]
    assert 150 <= len(entries) <= 250
    assert mini.read_mini_manifest(mini_root)["depth_test_frames"] == len(entries)
    for spec in (d for d in mini.DRIVES if d.split == "test"):
        drive = _drive(spec, mini_root)
        listed = sorted(int(f) for name, f, _ in entries if name == spec.name)
        assert listed == mini.depth_frames(spec)
        assert np.all(np.diff(listed) == mini.DEPTH_TEST_STRIDE) and listed[0] >= 1 and listed[-1] <= spec.n_frames - 2
        for i in listed[::10]:
            assert drive.depth_path(i).is_file() and drive.velodyne_path(i).is_file()
        assert not drive.has_depth(listed[0] + 1)  # not a depth frame: neither file
    train = _drive(mini.DRIVES[0], mini_root)
    assert all(train.depth_path(i).is_file() for i in range(0, len(train), 9))


def test_test_drive_frames_re_render_identically(mini_root):
    """Determinism across processes: frames of sequence 09 rendered here hash like the written files."""
    spec = next(d for d in mini.DRIVES if d.odometry == "09")
    plan, scene = mini.drive_scene(spec)
    drive = _drive(spec, mini_root)
    for i in (0, spec.n_frames // 2, spec.n_frames - 1):
        out = mini.render_view(scene, mini.intrinsics(spec.date), plan.T_w_cam[i], H, W)
        assert hashlib.sha256(out["rgb"].tobytes()).hexdigest() == \
            hashlib.sha256(read_png(drive.image_path(i)).tobytes()).hexdigest(), i


def test_coarse_cull_changes_nothing_and_bounds_the_work(monkeypatch):
    """The grouped frustum cull gives the same image as testing every face, and on a ~1 km drive a
    view tests well under half of the faces (the cost per frame does not grow with the drive)."""
    spec = next(d for d in mini.DRIVES if d.odometry == "10")
    plan, scene = mini.drive_scene(spec)
    K_ = mini.intrinsics(spec.date)
    picks = np.linspace(0, spec.n_frames - 1, 9).astype(int)
    tested = [mini.render_view(scene, K_, plan.T_w_cam[i], H, W)["faces_tested"] for i in picks]
    assert np.median(tested) < 0.5 * len(scene.face_w), (tested, len(scene.face_w))
    monkeypatch.setattr(mini_scene, "_CULL_CELL", np.inf)  # one group: every face goes to the per-face test
    one_group = mini.Scene(textures=scene.textures, boxes=scene.boxes, path=scene.path, road=scene.road,
                           sun=scene.sun, tex_offset=scene.tex_offset)
    assert len(one_group.group_faces) == 1
    for i in picks[::2]:
        a = mini.render_view(scene, K_, plan.T_w_cam[i], H, W)
        b = mini.render_view(one_group, K_, plan.T_w_cam[i], H, W)
        assert b["faces_tested"] == len(scene.face_w)
        np.testing.assert_array_equal(a["rgb"], b["rgb"])
        np.testing.assert_array_equal(a["depth"], b["depth"])


def test_train_drives_include_near_static_frames(mini_root):
    m = mini.read_mini_manifest(mini_root)
    train = [d for d in m["drives"] if d["split"] == "train"]
    assert sum(d["step_min_m"] < 0.05 for d in train) >= 3
    assert any(abs(d["max_abs_yaw_change_deg"]) > 45 for d in train)
    # turning snippets both ways in training: left and right turns of > 30 deg
    assert any(d["left_turn_deg"] > 30 for d in train) and any(d["right_turn_deg"] < -30 for d in train)


#: sha256 of files rendered by the renderer as it was before it moved into ganvo_lite.mini (recorded then):
#: TINY + TINY_TEST, seed 7, one worker. The manifest (every drive's statistics, rounded) and the text files
#: (calibration, timestamps, OXTS, odometry poses and times, splits) are compared byte for byte; the images
#: and scans are float renderings, compared only within one machine (test_same_seed_same_bytes).
RECORDED = {
    "clean": ("da065f6f36fbbbd49d1038a4caeac7228cd481d2ba6b8557ac8b1323ded33a4f",
              "e0677185fb7d06e0b60f9315315fa364ccaa079f6032a067ef9d22bba93da3c4"),
    "hard": ("c7e9dfd4a131e82875454fe61b7119cf1f61a3b5eef4c2c59cc75e3f9a3bdc15",
             "0ea7769d75fe3eb4e990c2b6e9b10c8a05d86d12de45543688dc4d57bf2cb561"),
}
#: sha256 of the full miniature dataset's MANIFEST.json (seed 2019), rendered by the renderer before the move
FULL_MANIFEST_SHA256 = "089b2fffe33488645e4bb88e53c801a7830caf062816923afe0667376c34f7ae"


def _text_files_sha256(root: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.is_file() and p.suffix in (".txt", ".json"):
            h.update(str(p.relative_to(root)).encode() + b"\0" + p.read_bytes())
    return h.hexdigest()


@pytest.mark.parametrize("variant", ["clean", "hard"])
def test_rendered_files_hash_as_recorded_before_the_move(tmp_path, variant):
    root = tmp_path / variant
    mini.render_mini(root, seed=7, workers=1, drives=(TINY, TINY_TEST), variant=variant)
    manifest_sha, text_sha = RECORDED[variant]
    assert hashlib.sha256((root / "MANIFEST.json").read_bytes()).hexdigest() == manifest_sha
    assert _text_files_sha256(root) == text_sha


def test_full_dataset_manifest_hash_as_recorded(mini_root):
    manifest = mini.read_mini_manifest(mini_root)
    assert manifest["seed"] == mini.DEFAULT_SEED, f"{mini_root} was rendered with seed {manifest['seed']}"
    assert hashlib.sha256((Path(mini_root) / "MANIFEST.json").read_bytes()).hexdigest() == FULL_MANIFEST_SHA256
