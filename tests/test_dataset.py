"""SnippetDataset on a hand-made KITTI raw drive and odometry sequence (tmp_path, exact layouts)."""
import math

import cv2
import numpy as np
import pytest
import torch

from ganvo_lite.data.dataset import (SnippetDataset, collate_snippets, photometric_jitter, read_static_frames,
                                     scale_crop, snippet_windows)

DATE, DRIVE = "2011_09_26", "2011_09_26_drive_0001_sync"
NAME = f"{DATE}/{DRIVE}"
N_FRAMES = 7
SPEEDS = [5.0, 5.0, 5.0, 0.1, 5.0, 5.0, 5.0]  # frame 3: the car stands still


def _frame_image(i, H=20, W=60):
    """Red = 10 i + 40 (identifies the frame), green = a column ramp, blue = fixed noise (texture)."""
    rng = np.random.default_rng(0)
    img = np.zeros((H, W, 3), np.uint8)
    img[..., 0] = 10 * i + 40
    img[..., 1] = np.linspace(0, 250, W, dtype=np.uint8)[None]
    img[..., 2] = rng.integers(0, 256, (H, W))
    return img


def make_raw(root):
    """A 7-frame 60x20 drive: K fx=50 fy=40 cx=30 cy=10, identity extrinsics, OXTS 0.5 m apart north,
    annotated depth = frame index + 1 metres everywhere."""
    date = root / DATE
    drive = date / DRIVE
    (drive / "image_02" / "data").mkdir(parents=True)
    (drive / "oxts" / "data").mkdir(parents=True)
    (drive / "proj_depth" / "groundtruth" / "image_02").mkdir(parents=True)
    (date / "calib_cam_to_cam.txt").write_text(
        "calib_time: 09-Jan-2012 13:57:47\nK_02: 50 0 30 0 40 10 0 0 1\nS_rect_02: 60 20\n"
        "R_rect_00: 1 0 0 0 1 0 0 0 1\nP_rect_02: 50 0 30 0 0 40 10 0 0 0 1 0\n")
    (date / "calib_velo_to_cam.txt").write_text("R: 1 0 0 0 1 0 0 0 1\nT: 0 0 0\n")
    (date / "calib_imu_to_velo.txt").write_text("R: 1 0 0 0 1 0 0 0 1\nT: 0 0 0\n")
    dlat = math.degrees(0.5 / 6378137.0)
    for i in range(N_FRAMES):
        f = f"{i:010d}"
        cv2.imwrite(str(drive / "image_02" / "data" / f"{f}.png"), cv2.cvtColor(_frame_image(i), cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(drive / "proj_depth" / "groundtruth" / "image_02" / f"{f}.png"),
                    np.full((20, 60), 256 * (i + 1), np.uint16))
        (drive / "oxts" / "data" / f"{f}.txt").write_text(
            f"{49 + i * dlat} 8.4 110 0 0 0 0 0 {SPEEDS[i]} 0 0 " + "0 " * 12 + "0.05 0.02 4 10 4 4 6\n")
    return root


@pytest.fixture
def raw_root(tmp_path):
    return make_raw(tmp_path / "raw")


def _target_of(item):
    """Frame index encoded in the red channel of the centre image (area resizing keeps the mean)."""
    n = item["imgs"].shape[0]
    return (item["imgs"][n // 2, 0].mean().item() * 255 - 40) / 10


def test_snippet_windows_hand_cases():
    assert snippet_windows(5, 3) == [[0, 1, 2], [1, 2, 3], [2, 3, 4]]
    assert snippet_windows(7, 3, keep=[1, 1, 1, 0, 1, 1, 1]) == [[0, 1, 2], [1, 2, 4], [2, 4, 5], [4, 5, 6]]
    assert snippet_windows(7, 5, keep=[1, 1, 1, 0, 1, 1, 1]) == [[0, 1, 2, 4, 5], [1, 2, 4, 5, 6]]
    assert snippet_windows(7, 3, targets=[0, 3, 6]) == [[2, 3, 4]]  # edge targets lack a neighbour
    assert snippet_windows(9, 3, stride=3) == [[0, 1, 2], [3, 4, 5], [6, 7, 8]]
    assert snippet_windows(3, 1) == [[0], [1], [2]]


@pytest.mark.parametrize("n", [3, 5])
def test_shapes_and_centre_target(raw_root, n):
    ds = SnippetDataset.from_kitti_raw(raw_root, [NAME], snippet_length=n, size=(10, 30))
    assert len(ds) == N_FRAMES - (n - 1)
    for k in range(len(ds)):
        item = ds[k]
        t = k + n // 2  # target frame index
        assert item["imgs"].shape == (n, 3, 10, 30) and item["imgs"].dtype == torch.float32
        assert 0.0 <= item["imgs"].min() and item["imgs"].max() <= 1.0
        assert item["name"] == f"{NAME} {t:010d}"
        assert _target_of(item) == pytest.approx(t, abs=1e-4)
        # sources in temporal order around the target
        reds = (item["imgs"][:, 0].mean((1, 2)) * 255 - 40) / 10
        np.testing.assert_allclose(reds.numpy(), np.arange(t - n // 2, t + n // 2 + 1), atol=1e-4)
        assert item["depth"].shape == (1, 20, 60) and torch.all(item["depth"] == t + 1)
        assert item["poses"].shape == (n, 4, 4)
    # poses: 0.5 m per frame to the north, the IMU's y axis (identity calibration)
    item = ds[0]
    np.testing.assert_allclose(item["poses"][1, :3, 3].numpy() - item["poses"][0, :3, 3].numpy(), [0, 0.5, 0], atol=1e-4)


def test_intrinsics_scaled_by_hand(raw_root):
    ds = SnippetDataset.from_kitti_raw(raw_root, [NAME], size=(10, 30))
    K = ds[0]["K"].numpy()
    # 60x20 -> 30x10: fx, cx by 30/60; fy, cy by 10/20
    np.testing.assert_allclose(K, [[25, 0, 15], [0, 20, 5], [0, 0, 1]])
    np.testing.assert_allclose(ds[0]["K_inv"].numpy() @ K, np.eye(3), atol=1e-6)
    ds = SnippetDataset.from_kitti_raw(raw_root, [NAME], size=(40, 90))  # growing: 1.5x, 2x
    np.testing.assert_allclose(ds[0]["K"].numpy(), [[75, 0, 45], [0, 80, 20], [0, 0, 1]])
    assert ds[0]["imgs"].shape == (3, 3, 40, 90)


def test_static_frames_removed_by_speed_and_by_list(raw_root):
    ds = SnippetDataset.from_kitti_raw(raw_root, [NAME], snippet_length=3, size=(10, 30), min_speed=1.0)
    # frame 3 (0.1 m/s) is gone: targets 1, 2, 4, 5; the windows skip over it
    assert [it["name"][-2:] for it in ds] == ["01", "02", "04", "05"]
    reds = [((it["imgs"][:, 0].mean((1, 2)) * 255 - 40) / 10).round().int().tolist() for it in ds]
    assert reds == [[0, 1, 2], [1, 2, 4], [2, 4, 5], [4, 5, 6]]
    by_list = SnippetDataset.from_kitti_raw(raw_root, [NAME], size=(10, 30),
                                            static_frames=[f"{DATE} {DRIVE} 0000000003"])
    assert [it["name"] for it in by_list] == [it["name"] for it in ds]
    assert len(SnippetDataset.from_kitti_raw(raw_root, [NAME], size=(10, 30), min_speed=6.0 - 1.5)) == 4
    assert read_static_frames([f"{NAME} 3", "09 12"]) == {(NAME, "0000000003"), ("09", "000012")}


def test_split_file_targets(raw_root, tmp_path):
    split = tmp_path / "train_files.txt"
    split.write_text(f"{NAME} 0000000002 l\n{NAME} 0000000004 l\n{NAME} 0000000000 l\n")
    with pytest.warns(UserWarning, match="lack"):
        ds = SnippetDataset.from_kitti_raw(raw_root, split, size=(10, 30))
    assert [it["name"] for it in ds] == [f"{NAME} 0000000002", f"{NAME} 0000000004"]
    assert [_target_of(it) for it in ds] == pytest.approx([2, 4], abs=1e-4)
    single = SnippetDataset.from_kitti_raw(raw_root, split, snippet_length=1, size=(10, 30))
    assert len(single) == 3 and single[2]["imgs"].shape == (1, 3, 10, 30)  # depth evaluation: target only


def test_augmentation_reproducible(raw_root):
    def make():
        return SnippetDataset.from_kitti_raw(raw_root, [NAME], size=(10, 30), augment=True, seed=5)

    ds = make()
    a, b = ds[2], ds[2]
    assert torch.equal(a["imgs"], b["imgs"]) and torch.equal(a["K"], b["K"])
    assert torch.equal(make()[2]["imgs"], a["imgs"])  # a fresh dataset, same seed and epoch
    ds.set_epoch(1)
    c = ds[2]
    assert not torch.equal(c["imgs"], a["imgs"])
    ds.set_epoch(0)
    assert torch.equal(ds[2]["imgs"], a["imgs"])  # resumable: the epoch alone picks the stream
    assert not torch.equal(ds[1]["imgs"][1:], a["imgs"][:2])  # neighbours get their own draws
    plain = SnippetDataset.from_kitti_raw(raw_root, [NAME], size=(10, 30))[2]
    assert not torch.equal(plain["imgs"], a["imgs"])
    # the zoom is at most 15 % and K stays consistent with it
    sx, sy = a["K"][0, 0].item() / 25, a["K"][1, 1].item() / 20
    assert 1.0 <= sx <= 1.15 + 1e-6 and abs(sx - sy) < 0.1
    np.testing.assert_allclose(a["K_inv"].numpy() @ a["K"].numpy(), np.eye(3), atol=1e-5)


def test_max_scale_zero_keeps_the_intrinsics(raw_root):
    """``max_scale=0`` (``data.max_scale``): augmented snippets keep the resized K (no zoom, no crop shift),
    and a negative zoom is refused."""
    plain = SnippetDataset.from_kitti_raw(raw_root, [NAME], size=(10, 30))[2]
    still = SnippetDataset.from_kitti_raw(raw_root, [NAME], size=(10, 30), augment=True, seed=5, max_scale=0.0)[2]
    assert torch.equal(still["K"], plain["K"])
    assert not torch.equal(still["imgs"], plain["imgs"])  # the photometric jitter still runs
    with pytest.raises(ValueError, match="max_scale"):
        SnippetDataset.from_kitti_raw(raw_root, [NAME], size=(10, 30), max_scale=-0.1)


def test_scale_crop_intrinsics_by_hand():
    img = np.zeros((10, 20, 3), np.uint8)
    K = np.array([[10.0, 0, 10], [0, 10, 5], [0, 0, 1]])
    out, K2 = scale_crop([img, img], K, 1.1, top_frac=1.0, left_frac=0.5)
    # zoom to 22x11, crop at top = 1 (all the room), left = round(0.5 * 2) = 1
    assert [o.shape for o in out] == [(10, 20, 3)] * 2
    np.testing.assert_allclose(K2, [[11, 0, 11 - 1], [0, 11, 5.5 - 1], [0, 0, 1]])


def test_photometric_jitter_hand_values():
    x = torch.full((2, 3, 4, 5), 0.5)
    # uniform grey: contrast and saturation change nothing; brightness 1.2 -> 0.6; gamma 2 -> 0.36
    np.testing.assert_allclose(photometric_jitter(x, 1.2, 1.5, 0.7, 2.0).numpy(), 0.36, atol=1e-6)
    y = torch.zeros(1, 3, 1, 2)
    y[0, :, 0, 1] = 1.0  # black and white pixels: mean grey 0.5, contrast 0.5 -> 0.25 and 0.75
    np.testing.assert_allclose(photometric_jitter(y, 1.0, 0.5, 1.0, 1.0)[0, 0, 0].numpy(), [0.25, 0.75], atol=1e-6)
    z = torch.tensor([1.0, 0.0, 0.0]).view(1, 3, 1, 1)  # pure red, grey = 0.299; saturation 0 -> grey
    np.testing.assert_allclose(photometric_jitter(z, 1.0, 1.0, 0.0, 1.0).flatten().numpy(), [0.299] * 3, atol=1e-6)


def test_collate_and_dataloader(raw_root):
    ds = SnippetDataset.from_kitti_raw(raw_root, [NAME], size=(10, 30))
    batch = next(iter(torch.utils.data.DataLoader(ds, batch_size=2, collate_fn=collate_snippets)))
    assert batch["imgs"].shape == (2, 3, 3, 10, 30) and batch["K"].shape == (2, 3, 3)
    assert batch["name"] == [f"{NAME} 0000000001", f"{NAME} 0000000002"]
    merged = collate_snippets([{"depth": torch.zeros(1, 2, 3)}, {"depth": torch.zeros(1, 3, 3)}])
    assert isinstance(merged["depth"], list)  # drives of different sizes


def make_odometry(root, n=6):
    """Sequence 05, 60x20 frames, P2 = K [I | (0.2, 0, 0)] (fx 50): translation 1 m per 0.1 s except
    frames 2 -> 3 (standing still)."""
    seq = root / "sequences" / "05"
    (seq / "image_2").mkdir(parents=True)
    for i in range(n):
        cv2.imwrite(str(seq / "image_2" / f"{i:06d}.png"), cv2.cvtColor(_frame_image(i), cv2.COLOR_RGB2BGR))
    P, P2 = "50 0 30 0 0 40 10 0 0 0 1 0", "50 0 30 10 0 40 10 0 0 0 1 0"
    (seq / "calib.txt").write_text(f"P0: {P}\nP1: {P}\nP2: {P2}\nP3: {P}\nTr: 1 0 0 0 0 1 0 0 0 0 1 0\n")
    (seq / "times.txt").write_text("".join(f"{0.1 * i:e}\n" for i in range(n)))
    z = [0, 1, 2, 2, 3, 4][:n]
    (root / "poses").mkdir()
    (root / "poses" / "05.txt").write_text("".join(f"1 0 0 0 0 1 0 0 0 0 1 {v}\n" for v in z))
    return root


def test_odometry_snippets_and_speed_threshold(tmp_path):
    root = make_odometry(tmp_path / "odometry")
    ds = SnippetDataset.from_kitti_odometry(root, ["05"], snippet_length=5, size=(10, 30))
    assert len(ds) == 2 and ds[0]["imgs"].shape == (5, 3, 10, 30) and ds[0]["name"] == "05 000002"
    np.testing.assert_allclose(ds[0]["K"].numpy(), [[25, 0, 15], [0, 20, 5], [0, 0, 1]])
    np.testing.assert_allclose(ds[0]["poses"][:, 2, 3].numpy(), [0, 1, 2, 2, 3])  # pure translations: cam 2 == cam 0
    assert "depth" not in ds[0]
    moving = SnippetDataset.from_kitti_odometry(root, 5, snippet_length=3, size=(10, 30), min_speed=5.0)
    # speeds (m/s, to the next frame): 10, 10, 0, 10, 10, 10 -> frame 2 removed
    assert [it["name"] for it in moving] == ["05 000001", "05 000003", "05 000004"]


def test_augmentation_independent_of_workers(raw_root):
    ds = SnippetDataset.from_kitti_raw(raw_root, [NAME], size=(10, 30), augment=True, seed=3)
    ds.set_epoch(2)

    def batches(workers):
        loader = torch.utils.data.DataLoader(ds, batch_size=2, num_workers=workers, collate_fn=collate_snippets)
        return [b["imgs"] for b in loader]

    assert all(torch.equal(x, y) for x, y in zip(batches(0), batches(2)))


def test_hflip_mirrors_whole_snippets_and_keeps_the_other_draws(raw_root):
    """hflip mirrors half the snippets (images, K, poses) and leaves scale-crop / jitter unchanged."""
    kw = dict(size=(10, 30), augment=True, seed=5)
    plain = SnippetDataset.from_kitti_raw(raw_root, [NAME], **kw)
    mirrored = SnippetDataset.from_kitti_raw(raw_root, [NAME], hflip=True, **kw)
    S = np.diag([-1.0, 1.0, 1.0, 1.0])
    n_flipped = n_items = 0
    for epoch in range(8):
        plain.set_epoch(epoch)
        mirrored.set_epoch(epoch)
        for i in range(len(plain)):
            a, b = plain[i], mirrored[i]
            n_items += 1
            if torch.equal(b["imgs"], a["imgs"]):
                assert torch.equal(b["K"], a["K"]) and torch.equal(b["poses"], a["poses"])
                continue
            n_flipped += 1
            # (the jitter's mean grey sums the pixels in another order: equal to float rounding)
            torch.testing.assert_close(b["imgs"], a["imgs"].flip(-1), atol=1e-6, rtol=0)
            Ka = a["K"].numpy()
            # by hand: pixel u of the mirror is pixel 29 - u of the original (W = 30)
            np.testing.assert_allclose(b["K"].numpy(), [[Ka[0, 0], 0, 29 - Ka[0, 2]], [0, Ka[1, 1], Ka[1, 2]],
                                                        [0, 0, 1]], atol=1e-5)
            np.testing.assert_allclose(b["poses"].numpy(), S @ a["poses"].numpy() @ S, atol=1e-6)
    assert 0.25 * n_items <= n_flipped <= 0.75 * n_items
    # without augment nothing is mirrored
    assert torch.equal(SnippetDataset.from_kitti_raw(raw_root, [NAME], size=(10, 30), hflip=True)[2]["imgs"],
                       SnippetDataset.from_kitti_raw(raw_root, [NAME], size=(10, 30))[2]["imgs"])
