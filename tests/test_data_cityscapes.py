"""Cityscapes frame listing, camera files and the hood crop."""
import json

import cv2
import numpy as np
import pytest

from ganvo_lite.data import cityscapes
from ganvo_lite.data.dataset import SnippetDataset

CAMERA = {
    "extrinsic": {"baseline": 0.209313, "pitch": 0.038, "roll": 0.0, "x": 1.7, "y": 0.1, "yaw": -0.0195, "z": 1.22},
    "intrinsic": {"fx": 2262.52, "fy": 2265.3017905988554, "u0": 1096.98, "v0": 513.137},
}


def _make_city(root, frames, size=(32, 64)):
    """Frames ``(seq, frame)`` of city 'aachen' in split 'train'; pixel rows carry their row number."""
    d = root / "leftImg8bit_sequence" / "train" / "aachen"
    d.mkdir(parents=True)
    H, W = size
    img = np.repeat(np.arange(H, dtype=np.uint8)[:, None, None], W, 1).repeat(3, 2)
    for seq, fr in frames:
        cv2.imwrite(str(d / f"aachen_{seq:06d}_{fr:06d}_leftImg8bit.png"), img)
    cam = root / "camera" / "train" / "aachen"
    cam.mkdir(parents=True)
    (cam / f"aachen_{frames[0][0]:06d}_{frames[0][1] + 1:06d}_camera.json").write_text(json.dumps(CAMERA))


def test_read_camera_json_hand_file(tmp_path):
    p = tmp_path / "aachen_000000_000019_camera.json"
    p.write_text(json.dumps(CAMERA))
    K = cityscapes.read_camera_json(p)
    np.testing.assert_array_equal(K, [[2262.52, 0, 1096.98], [0, 2265.3017905988554, 513.137], [0, 0, 1]])


def test_parse_and_group_frames(tmp_path):
    assert cityscapes.parse_frame_name("aachen_000012_000019_leftImg8bit.png") == ("aachen", "000012", "000019")
    _make_city(tmp_path, [(0, 0), (0, 1), (0, 2), (0, 3), (0, 10), (0, 11), (1, 0), (1, 1), (1, 2)])
    frames = cityscapes.list_frames(tmp_path, "train")
    assert len(frames) == 9 and frames[0].name == "aachen_000000_000000"
    runs = cityscapes.list_sequences(tmp_path, "train")
    assert [len(r) for r in runs] == [4, 2, 3]  # a gap in frame numbers or a new seq starts a run
    assert runs[1][0].frame == "000010" and runs[2][0].seq == "000001"
    # frame 000000 has no camera file of its own: one of the same sequence is used
    assert cityscapes.find_camera_json(tmp_path, "train", frames[0]).name == "aachen_000000_000001_camera.json"


def test_hood_crop_keeps_intrinsics():
    img = np.arange(1024 * 4 * 3, dtype=np.int64).reshape(1024, 4, 3)
    K = np.array([[2262.52, 0, 1096.98], [0, 2265.30, 513.137], [0, 0, 1]])
    out, K2 = cityscapes.crop_hood(img, K)
    assert out.shape == (768, 4, 3)  # bottom 25 % (256 rows) removed
    np.testing.assert_array_equal(out, img[:768])
    np.testing.assert_array_equal(K2, K)  # origin stays at the top-left pixel
    assert K2 is not K


def test_cityscapes_snippets_crop_then_resize(tmp_path):
    _make_city(tmp_path, [(0, i) for i in range(5)])
    ds = SnippetDataset.from_cityscapes(tmp_path, "train", snippet_length=3, size=(12, 32))
    assert len(ds) == 3
    item = ds[0]
    assert item["imgs"].shape == (3, 3, 12, 32) and item["name"] == "aachen_000000_000001"
    # 32 rows -> 24 kept -> resized to 12: fy, v0 scale by 12/24, fx, u0 by 32/64
    np.testing.assert_allclose(item["K"].numpy(), [[2262.52 / 2, 0, 1096.98 / 2], [0, 2265.3017905988554 / 2, 513.137 / 2],
                                                   [0, 0, 1]], rtol=1e-6)
    # rows carry their index: the last output row averages input rows 22 and 23 (hood rows 24-31 gone)
    assert item["imgs"][1, 0, -1].mean().item() * 255 == pytest.approx(22.5, abs=0.6)
