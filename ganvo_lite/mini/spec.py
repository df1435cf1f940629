"""What the miniature dataset is: its drives, dates and calibration, the harder variant's switches, and the
versions that decide when a rendered folder is stale.
"""
from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..data import kitti
from ..data.rotation import rpy_to_matrix
from .routes import plan_drive
from .scene import make_scene

__all__ = ["GENERATOR_VERSION", "EFFECTS_VERSION", "DEFAULT_SEED", "IMAGE_HW", "MAX_DEPTH", "FRAME_RATE", "Effects",
           "VARIANTS", "DriveSpec", "DRIVES", "DATE_CALIB", "DEPTH_TEST_STRIDE", "intrinsics", "depth_frames",
           "write_date_calib", "drive_scene"]


#: Bump whenever the rendered bytes change: ``ensure_mini`` re-renders folders of another version.
GENERATOR_VERSION = "mini-4"
#: Bump whenever what the harder variant's effects (:class:`Effects`) add changes; only folders rendered
#: with some effect on are re-rendered then (the clean dataset does not depend on it).
EFFECTS_VERSION = 2
DEFAULT_SEED = 2019
IMAGE_HW = (128, 416)  # the paper's training size
MAX_DEPTH = 80.0  # ground-truth depth beyond this (and the sky) is written as 0 = no measurement
FRAME_RATE = 10.0  # Hz, as KITTI


@dataclass(frozen=True)
class Effects:
    """Switches of the harder miniature variant . Each one breaks, on purpose, one thing the
    clean dataset guarantees, so that an L1 photometric loss is no longer a perfect judge:

    - ``exposure``: a gain per frame (auto-exposure): a slow drift plus occasional steps, 0.7-1.4;
    - ``vignetting``: a fixed radial fall-off of the lens, ~0.62 of the centre in the corners;
    - ``noise``: sensor noise, shot plus read noise (std ~2.5/255 at mid-grey), new every frame;
    - ``moving_cars``: a few cars driving in both lanes (the static-scene assumption fails on them;
      their depth ground truth is the rendered depth, their poses are not in any file);
    - ``specular``: view-dependent highlights and sky reflections on car bodies, glass, metal, panel
      facades, and wet patches of road (brightness constancy fails there).

    All off is the clean dataset (the default). The layouts and trajectories do not depend on the
    switches; the effects draw their randomness from their own seed stream, deterministically.
    """

    exposure: bool = False
    vignetting: bool = False
    noise: bool = False
    moving_cars: bool = False
    specular: bool = False

    @classmethod
    def of(cls, variant) -> "Effects":
        """An :class:`Effects` from a variant name (:data:`VARIANTS`), a dict of switches, or itself."""
        if isinstance(variant, cls):
            return variant
        if isinstance(variant, dict):
            unknown = set(variant) - set(asdict(cls()))
            if unknown:
                raise ValueError(f"unknown effect switch(es) {sorted(unknown)}; known: {sorted(asdict(cls()))}")
            return cls(**variant)
        if variant not in VARIANTS:
            raise ValueError(f"unknown miniature variant {variant!r}; known: {sorted(VARIANTS)}")
        return VARIANTS[variant]

    @property
    def name(self) -> str:
        """``"clean"``, ``"hard"`` or ``"custom"`` (some switches)."""
        for name, fx in VARIANTS.items():
            if fx == self:
                return name
        return "custom"

    @property
    def any(self) -> bool:
        return any(asdict(self).values())


VARIANTS = {"clean": Effects(), "hard": Effects(True, True, True, True, True)}


@dataclass(frozen=True)
class DriveSpec:
    """One drive of the miniature dataset.

    ``split``: ``"train"``, ``"val"`` or ``"test"``; ``odometry``: the odometry sequence id (``"09"``)
    for test drives, else ``None``.
    """

    date: str
    drive: int
    split: str
    n_frames: int
    odometry: str | None = None

    @property
    def folder(self) -> str:
        return kitti.drive_folder_name(self.date, self.drive)

    @property
    def name(self) -> str:
        return f"{self.date}/{self.folder}"


#: 10 train drives (two dates, like KITTI), one separate validation drive, and the two held-out test
#: drives that also form odometry sequences 09 and 10 (as 2011_09_30 drives 0033/0034 do on KITTI). The
#: test drives are long routes (~0.9-1 km each, see ``routes.plan_drive``), so that the KITTI
#: devkit's 100..800 m segments exist; only every :data:`DEPTH_TEST_STRIDE`-th of their frames has
#: ground-truth depth and a LiDAR scan (the depth test split, ~200 frames).
DRIVES = (
    *(DriveSpec("2011_09_26", d, "train", 80) for d in (1, 3, 7, 10, 14, 17)),
    *(DriveSpec("2011_09_30", d, "train", 80) for d in (16, 18, 20, 27)),
    DriveSpec("2011_09_26", 19, "val", 60),
    DriveSpec("2011_09_30", 33, "test", 820, "09"),
    DriveSpec("2011_09_30", 34, "test", 760, "10"),
)
#: Per-date calibration: KITTI-like pinhole (fx/W ~ 0.58), LiDAR 27 cm behind and 8 cm above camera 0
#: with a slight misalignment, IMU behind/below the LiDAR (values modelled on, not copied from, KITTI).
DATE_CALIB = {
    "2011_09_26": dict(f=241.4, cx=208.3, cy=63.6, velo_t=(0.004, -0.079, -0.271),
                       velo_rpy_deg=(0.35, -0.2, 0.15), imu_t=(-0.81, 0.32, -0.80), imu_yaw_deg=0.4,
                       latlon=(49.0110, 8.4240)),
    "2011_09_30": dict(f=243.1, cx=207.6, cy=64.4, velo_t=(-0.002, -0.076, -0.268),
                       velo_rpy_deg=(-0.25, 0.3, -0.1), imu_t=(-0.80, 0.31, -0.79), imu_yaw_deg=-0.3,
                       latlon=(48.9830, 8.3940)),
}
#: Every this many frames of a test drive (from frame 4) is a depth test frame: listed in
#: ``eigen_test_files.txt``, with a depth PNG and a LiDAR scan (other test frames have neither).
DEPTH_TEST_STRIDE = 8
_DEPTH_TEST_FIRST = 4


def intrinsics(date: str) -> np.ndarray:
    """``(3,3)`` intrinsics of the rectified camera 2 for ``date`` at :data:`IMAGE_HW`."""
    cal = DATE_CALIB[date]
    return np.array([[cal["f"], 0.0, cal["cx"]], [0.0, cal["f"], cal["cy"]], [0.0, 0.0, 1.0]])


def depth_frames(spec: DriveSpec) -> list[int]:
    """Frame indices of ``spec`` that get a ground-truth depth PNG and a LiDAR scan: every frame of a
    train/val drive; every :data:`DEPTH_TEST_STRIDE`-th frame (from frame 4, each with both
    neighbours) of a test drive, which are the frames of the depth test split."""
    if spec.split != "test":
        return list(range(spec.n_frames))
    return [i for i in range(1, spec.n_frames - 1) if i >= _DEPTH_TEST_FIRST and
            (i - _DEPTH_TEST_FIRST) % DEPTH_TEST_STRIDE == 0]


def _extrinsics(date: str):
    """``(T_velo_to_cam0, T_imu_to_velo)`` for ``date`` (4x4 each)."""
    cal = DATE_CALIB[date]
    axes = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])  # velo (x fwd, y left, z up) -> cam
    T_vc = np.eye(4)
    T_vc[:3, :3] = rpy_to_matrix(*np.deg2rad(cal["velo_rpy_deg"])) @ axes
    T_vc[:3, 3] = cal["velo_t"]
    T_iv = np.eye(4)
    T_iv[:3, :3] = rpy_to_matrix(0.0, 0.0, math.radians(cal["imu_yaw_deg"]))
    T_iv[:3, 3] = cal["imu_t"]
    return T_vc, T_iv


def write_date_calib(raw_root: str | os.PathLike, date: str) -> Path:
    """Write ``raw/<date>/calib_{cam_to_cam,velo_to_cam,imu_to_velo}.txt`` -> the date folder."""
    folder = Path(raw_root) / date
    H, W = IMAGE_HW
    T_vc, T_iv = _extrinsics(date)
    kitti.write_calib_cam_to_cam(folder / "calib_cam_to_cam.txt", intrinsics(date), (W, H))
    kitti.write_calib_velo_to_cam(folder / "calib_velo_to_cam.txt", T_vc)
    kitti.write_calib_imu_to_velo(folder / "calib_imu_to_velo.txt", T_iv)
    return folder


def _drive_seed(seed: int, spec: DriveSpec) -> np.random.SeedSequence:
    return np.random.SeedSequence([int(seed), int(spec.date.replace("_", "")), int(spec.drive)])


def drive_scene(spec: DriveSpec, seed: int = DEFAULT_SEED):
    """The trajectory plan and the scene of one drive -> ``(DrivePlan, Scene)``, exactly as rendered.

    ``plan.T_w_cam`` are the camera-2-to-world poses the frames were rendered with (world: z up, the
    first camera at the origin's x, y), e.g. to check what the readers recover from the files.
    """
    rng = np.random.default_rng(_drive_seed(seed, spec))
    plan = plan_drive(rng, spec.n_frames, "test" if spec.split == "test" else "train")
    return plan, make_scene(rng, plan)
