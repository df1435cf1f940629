"""The inverse warp on real files: the miniature dataset's held-out (test) raw drives.

Warping a source frame into the target with the ground-truth depth of the target
(``proj_depth/groundtruth``) and the ground-truth relative pose must reproduce the target far
better than the identity pose does: mean L1 over the pixels valid under the ground-truth warp
that have a depth measurement (sky = 0 is excluded) at least 3x lower, on every test drive.

Relative pose from camera-to-world poses: ``T_tgt_to_src = inv(T_w_src) @ T_w_tgt``.
"""
from __future__ import annotations

import numpy as np
import pytest
import torch

from ganvo_lite import geometry
from ganvo_lite.data import kitti, splits
from ganvo_lite.fileio import read_png

TARGETS_PER_DRIVE = 6     # evenly spaced target frames per drive (each warped from both neighbours)
MIN_RATIO = 3.0


def _test_drives(mini_root):
    entries = splits.read_split(mini_root / "splits" / "eigen_test_files.txt")
    return splits.drives_of(entries)


def _image(drive, i) -> torch.Tensor:
    return torch.from_numpy(read_png(drive.image_path(i))).permute(2, 0, 1).float().div(255.0)[None]


def _errors_on_drive(drive) -> dict:
    """Mean L1 per valid pixel, with the ground-truth pose and with the identity pose, over a few targets."""
    poses = torch.from_numpy(drive.poses())                      # (N, 4, 4) camera-2-to-world
    K = torch.from_numpy(drive.K()).float()[None]
    n = len(drive.frames)
    candidates = [i for i in range(1, n - 1) if drive.depth_path(i).is_file()]
    assert candidates, f"{drive}: no target frame with a ground-truth depth PNG and two neighbours"
    picks = [candidates[j] for j in np.linspace(0, len(candidates) - 1, min(TARGETS_PER_DRIVE, len(candidates)))
             .round().astype(int)]
    sums = {"gt": 0.0, "identity": 0.0}
    count = 0
    for t in sorted(set(picks)):
        depth = torch.from_numpy(drive.depth(t))[None, None].float()   # (1, 1, H, W), 0 = no measurement
        tgt = _image(drive, t)
        assert depth.shape[-2:] == tgt.shape[-2:], f"{drive.depth_path(t)}: depth size differs from the image"
        for s in (t - 1, t + 1):
            src = _image(drive, s)
            T_tgt_to_src = (torch.linalg.inv(poses[s]) @ poses[t]).float()[None]
            warped, valid = geometry.inverse_warp(src, depth, T_tgt_to_src, K)
            mask = (valid * (depth > 0)).expand_as(tgt).bool()           # sky and unmeasured pixels out
            assert mask.float().mean() > 0.3, f"{drive} frame {t} <- {s}: only {mask.float().mean():.2f} valid"
            identity, _ = geometry.inverse_warp(src, depth, torch.eye(4)[None], K)
            sums["gt"] += (warped - tgt).abs()[mask].sum().item()
            sums["identity"] += (identity - tgt).abs()[mask].sum().item()
            count += int(mask.sum())
    return {k: v / count for k, v in sums.items()}


def test_mini_has_test_drives(mini_root):
    drives = _test_drives(mini_root)
    assert len(drives) >= 1


def test_ground_truth_warp_beats_identity_on_every_test_drive(mini_root):
    raw = mini_root / "raw"
    results = {}
    for name in _test_drives(mini_root):
        date, folder = name.split("/")
        results[name] = _errors_on_drive(kitti.RawDrive(raw, date, folder))
    for name, err in results.items():
        ratio = err["identity"] / err["gt"]
        assert ratio >= MIN_RATIO, (f"{name}: L1 with gt pose {err['gt']:.4f}, identity {err['identity']:.4f}, "
                                    f"ratio {ratio:.2f} < {MIN_RATIO}; all drives: {results}")


@pytest.mark.parametrize("wrong", ["inverted", "zero_translation"])
def test_wrong_poses_are_worse_than_ground_truth(mini_root, wrong):
    """The warp is sensitive to the pose: an inverted relative pose, or one without its translation, does worse."""
    name = _test_drives(mini_root)[0]
    date, folder = name.split("/")
    drive = kitti.RawDrive(mini_root / "raw", date, folder)
    poses = torch.from_numpy(drive.poses())
    K = torch.from_numpy(drive.K()).float()[None]
    t = next(i for i in range(len(drive.frames) // 2, len(drive.frames) - 1) if drive.depth_path(i).is_file())
    depth = torch.from_numpy(drive.depth(t))[None, None].float()
    tgt, src = _image(drive, t), _image(drive, t + 1)
    T_gt = (torch.linalg.inv(poses[t + 1]) @ poses[t]).float()[None]
    T_bad = geometry.invert_pose(T_gt) if wrong == "inverted" else T_gt.clone()
    if wrong == "zero_translation":
        T_bad[:, :3, 3] = 0.0
    errs = []
    for T in (T_gt, T_bad):
        warped, valid = geometry.inverse_warp(src, depth, T, K)
        mask = (valid * (depth > 0)).expand_as(tgt).bool()
        errs.append((warped - tgt).abs()[mask].mean().item())
    assert errs[1] > 1.5 * errs[0], f"{name} frame {t}: gt {errs[0]:.4f} vs {wrong} {errs[1]:.4f}"


def test_long_test_drives_have_depth_targets_along_the_whole_route(mini_root):
    """The depth test frames of the ~1 km test drives cover the route (every DEPTH_TEST_STRIDE-th frame)."""
    for name in _test_drives(mini_root):
        date, folder = name.split("/")
        drive = kitti.RawDrive(mini_root / "raw", date, folder)
        with_depth = [i for i in range(len(drive.frames)) if drive.depth_path(i).is_file()]
        assert len(drive.frames) >= 700 and len(with_depth) >= 80
        assert with_depth[0] < 10 and with_depth[-1] > len(drive.frames) - 10


@pytest.fixture(scope="module")
def clean_and_hard(tmp_path_factory):
    """A 12-frame drive (every frame with depth) rendered clean and as the harder variant."""
    from ganvo_lite import mini

    spec = mini.DriveSpec("2011_09_30", 95, "train", 12)
    base = tmp_path_factory.mktemp("warp_variants")
    drives = {}
    for variant in ("clean", "hard"):
        mini.render_mini(base / variant, seed=11, workers=1, drives=(spec,), variant=variant)
        drives[variant] = kitti.RawDrive(base / variant / "raw", spec.date, spec.drive)
    return drives


def test_hard_variant_makes_the_ground_truth_warp_imperfect(clean_and_hard):
    """On the harder variant the ground-truth warp no longer reproduces the target (exposure, noise,
    vignetting, moving cars, specular patches), yet it still beats the identity pose."""
    clean = _errors_on_drive(clean_and_hard["clean"])
    hard = _errors_on_drive(clean_and_hard["hard"])
    assert clean["identity"] / clean["gt"] >= MIN_RATIO, clean
    assert hard["gt"] > 1.5 * clean["gt"], (clean, hard)
    assert hard["identity"] / hard["gt"] >= 1.5, hard
