"""The miniature dataset: procedurally rendered KITTI-like drives written in the real KITTI layouts.

``ensure_mini()`` renders it on first use (deterministic from its seed; ~100 s of CPU, two worker
processes) into ``ganvo_lite.paths.mini_root()`` and returns that folder; later calls return at once.
The same readers that load real KITTI (:mod:`ganvo_lite.data.kitti`, :mod:`ganvo_lite.data.odometry`)
load it. ``ensure_mini(variant="hard")`` renders the harder variant (:class:`Effects`) into
``data/mini_hard``: same layouts and trajectories, with exposure changes, vignetting, sensor noise,
moving cars and specular patches.

Layout under the root (see ``data/README.md``)::

    raw/<date>/calib_cam_to_cam.txt, calib_velo_to_cam.txt, calib_imu_to_velo.txt
    raw/<date>/<date>_drive_<NNNN>_sync/image_02/data/<10 digits>.png      128 x 416 RGB
                                       /image_02/timestamps.txt
                                       /velodyne_points/data/<10 digits>.bin  float32 x, y, z, reflectance
                                       /oxts/data/<10 digits>.txt, oxts/timestamps.txt
                                       /proj_depth/groundtruth/image_02/<10 digits>.png  uint16 m*256, 0 = sky/>80 m
    odometry/sequences/<NN>/image_2/<6 digits>.png, calib.txt, times.txt    (NN = 09, 10: the test drives)
    odometry/poses/<NN>.txt
    splits/eigen_train_files.txt, eigen_val_files.txt, eigen_test_files.txt, README.txt
    MANIFEST.json   written last: the completion marker

The scenes and the renderer live in :mod:`ganvo_lite.data.synthetic_scene`.
"""
from __future__ import annotations

import concurrent.futures as cf
import contextlib
import hashlib
import json
import math
import os
import selectors
import shutil
import subprocess
import sys
import tempfile
import time
import traceback
import uuid
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .. import paths
from ..fileio import atomic_write, write_png
from . import kitti, odometry, splits
from .rotation import rpy_to_matrix
from .synthetic_scene import make_movers, make_scene, plan_drive, render_view

__all__ = [
    "GENERATOR_VERSION", "DEFAULT_SEED", "IMAGE_HW", "MAX_DEPTH", "DriveSpec", "DRIVES", "DATE_CALIB",
    "intrinsics", "write_date_calib", "drive_scene", "render_drive", "render_mini", "ensure_mini", "read_manifest",
    "lidar_scan", "Effects", "EFFECTS_VERSION", "VARIANTS", "variant_root", "depth_frames", "DEPTH_TEST_STRIDE", "trajectory_stats",
    "exposure_gains", "vignetting", "add_sensor_noise",
]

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
    """Switches of the harder miniature variant (issue 12.4). Each one breaks, on purpose, one thing the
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
#: test drives are long routes (~0.9-1 km each, see ``synthetic_scene.plan_drive``), so that the KITTI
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
_ALT0 = 115.0
#: Every this many frames of a test drive (from frame 4) is a depth test frame: listed in
#: ``eigen_test_files.txt``, with a depth PNG and a LiDAR scan (other test frames have neither).
DEPTH_TEST_STRIDE = 8
_DEPTH_TEST_FIRST = 4
# 32 rings 0.53 deg apart inside camera 2's vertical field of view (~2 image rows apart at 128 rows, so
# they show as rings, as KITTI's do at full resolution), 0.4 deg azimuth steps across its width
_LIDAR_ELEVATIONS_DEG = np.linspace(2.0, -14.5, 32)
_LIDAR_AZIMUTHS_DEG = np.arange(-40.0, 40.0 + 1e-9, 0.4)
_LIDAR_RANGE = 120.0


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


def lidar_scan(depth: np.ndarray, luma: np.ndarray, K: np.ndarray, T_velo_to_cam2: np.ndarray) -> np.ndarray:
    """A sparse LiDAR-like scan ``(M, 4) float32`` (x, y, z in the velodyne frame, reflectance).

    32 rings (+2 to -14.5 deg) x 0.4-degree azimuth steps inside camera 2's field of view. Each LiDAR direction is mapped to
    the nearest camera-2 pixel centre and the point is that pixel's rendered surface point (exact: the
    depth at pixel centres is exact), so projecting the scan back with ``P_rect_02`` lands on pixel
    centres. (The Eigen ``velodyne_to_depth`` then shifts by one pixel, its MATLAB legacy.) Sky and
    points beyond 120 m give no return. Reflectance: the rendered luminance, a stand-in.
    """
    H, W = depth.shape
    R, t = T_velo_to_cam2[:3, :3], T_velo_to_cam2[:3, 3]
    e, a = np.meshgrid(np.deg2rad(_LIDAR_ELEVATIONS_DEG), np.deg2rad(_LIDAR_AZIMUTHS_DEG), indexing="ij")
    dirs_v = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1).reshape(-1, 3)
    dirs_c = dirs_v @ R.T
    ahead = dirs_c[:, 2] > 0.05
    dirs_c = dirs_c[ahead]
    col = np.round(K[0, 0] * dirs_c[:, 0] / dirs_c[:, 2] + K[0, 2]).astype(np.int64)
    row = np.round(K[1, 1] * dirs_c[:, 1] / dirs_c[:, 2] + K[1, 2]).astype(np.int64)
    inside = (col >= 0) & (col < W) & (row >= 0) & (row < H)
    col, row = col[inside], row[inside]
    _, first = np.unique(row * W + col, return_index=True)  # one return per pixel, kept in scan order
    keep = np.sort(first)
    col, row = col[keep], row[keep]
    z = depth[row, col].astype(np.float64)
    ok = np.isfinite(z) & (z <= _LIDAR_RANGE)
    col, row, z = col[ok], row[ok], z[ok]
    p_cam = np.stack([(col - K[0, 2]) / K[0, 0] * z, (row - K[1, 2]) / K[1, 1] * z, z], axis=1)
    p_velo = (p_cam - t) @ R  # inverse of p_cam = R p_velo + t
    return np.concatenate([p_velo, luma[row, col, None]], axis=1).astype(np.float32)


def _effects_rng(seed: int, spec: "DriveSpec", stream: int, frame: int | None = None) -> np.random.Generator:
    """Random numbers of the harder variant's effects, independent of the layout's stream."""
    words = [int(seed), int(spec.date.replace("_", "")), int(spec.drive), 0x6A5D, int(stream)]
    return np.random.default_rng(np.random.SeedSequence(words + ([] if frame is None else [int(frame)])))


def exposure_gains(rng: np.random.Generator, n: int) -> np.ndarray:
    """Per-frame gains ``(n,)`` of an auto-exposure, in the log domain: frame-to-frame flicker (std
    0.025), two slow sinusoids (periods 25-90 frames) and a step every ~40 frames that decays over ~6
    frames (a shadow, the sun behind a building); clipped to 0.7-1.4."""
    t = np.arange(n, dtype=np.float64)
    g = 0.025 * rng.standard_normal(n)
    for _ in range(2):
        g += rng.uniform(0.05, 0.1) * np.sin(2 * np.pi * t / rng.uniform(25, 90) + rng.uniform(0, 2 * np.pi))
    for start in np.nonzero(rng.random(n) < 1 / 40)[0]:
        g += rng.choice([-1.0, 1.0]) * rng.uniform(0.08, 0.2) * np.where(t >= start, np.exp(-(t - start) / 6.0), 0)
    return np.clip(np.exp(g), 0.7, 1.4)


def vignetting(K: np.ndarray, H: int, W: int, strength: float = 0.38) -> np.ndarray:
    """Lens fall-off ``(H, W)``: ``1 - strength * r^2 * (0.7 + 0.3 r^2)`` with ``r`` the distance from the
    principal point over the distance to the farthest corner (1 at the centre, ``1 - strength`` there)."""
    xn = (np.arange(W) - K[0, 2])
    yn = (np.arange(H) - K[1, 2])
    r2 = (xn[None, :] ** 2 + yn[:, None] ** 2)
    r2 = r2 / r2.max()
    return (1.0 - strength * r2 * (0.7 + 0.3 * r2)).astype(np.float32)


def add_sensor_noise(rng: np.random.Generator, rgb: np.ndarray, read: float = 1.5 / 255,
                     shot: float = 2.1e-4) -> np.ndarray:
    """``rgb (H, W, 3)`` float in [0, 1] plus Gaussian noise of variance ``read^2 + shot * value``
    (read and shot noise; std ~2.5/255 at 0.5), independent per pixel and channel."""
    sigma = np.sqrt(read ** 2 + shot * np.clip(rgb, 0.0, None))
    return rgb + sigma * rng.standard_normal(rgb.shape).astype(np.float32)


def _yaw_change(T_w_cam: np.ndarray) -> np.ndarray:
    """Heading ``(N,)`` (radians, unwrapped) of the camera's optical axis projected on the ground
    (world z up: positive = counter-clockwise = a left turn)."""
    z_axis = T_w_cam[:, :3, 2]
    return np.unwrap(np.arctan2(z_axis[:, 1], z_axis[:, 0]))


def trajectory_stats(T_w_cam: np.ndarray) -> dict:
    """Statistics of a camera trajectory ``(N,4,4)`` (camera-to-world, world z up), rounded for the manifest.

    ``left_turn_deg`` / ``right_turn_deg``: the largest heading gain / loss from any frame to any later
    one (the biggest turn each way; heading counter-clockwise from above, so left is positive);
    ``yaw_step_std_deg``: spread of the per-frame heading change; ``step_*``: metres per frame.
    """
    yaw = _yaw_change(T_w_cam)
    steps = np.linalg.norm(np.diff(T_w_cam[:, :3, 3], axis=0), axis=1)
    left = np.rad2deg(np.max(yaw - np.minimum.accumulate(yaw)))
    right = np.rad2deg(np.min(yaw - np.maximum.accumulate(yaw)))
    dyaw = np.rad2deg(np.diff(yaw))
    r = lambda x, n=1: round(float(x), n)
    return {
        "path_length_m": r(steps.sum(), 2),
        "step_min_m": r(steps.min(), 3),
        "step_max_m": r(steps.max(), 3),
        "step_mean_m": r(steps.mean(), 3),
        "total_yaw_deg": r(np.rad2deg(yaw[-1] - yaw[0])),
        "max_abs_yaw_change_deg": r(np.rad2deg(np.abs(yaw - yaw[0]).max())),
        "left_turn_deg": r(left),
        "right_turn_deg": r(right),
        "yaw_step_std_deg": r(dyaw.std(), 2),
        "yaw_step_max_deg": r(np.abs(dyaw).max(), 2),
    }


def render_drive(out_root: str | os.PathLike, spec: DriveSpec, seed: int = DEFAULT_SEED,
                 on_frame=None, effects="clean") -> dict:
    """Render one drive into ``out_root/raw/<date>/<folder>`` (the date's calibration must exist).

    ``on_frame``: optional callable, called with no arguments after each rendered frame (progress).
    ``effects``: an :class:`Effects` or a variant name (``"clean"``, ``"hard"``).
    Returns a summary dict: ``name``, ``T_w_cam2 (N,4,4)`` (list), ``times``, and statistics.
    """
    fx = Effects.of(effects)
    out_root = Path(out_root)
    date_dir = out_root / "raw" / spec.date
    drive_dir = date_dir / spec.folder
    H, W = IMAGE_HW
    K = kitti.read_calib_cam_to_cam(date_dir / "calib_cam_to_cam.txt")["P_rect_02"][:, :3]
    T_velo_to_cam2 = kitti.transform_velo_to_cam2(date_dir)
    T_imu_to_cam2 = kitti.transform_imu_to_cam2(date_dir)

    plan, scene = drive_scene(spec, seed)
    n = spec.n_frames
    movers = make_movers(_effects_rng(seed, spec, 1), plan, scene.road) if fx.moving_cars else []
    gains = exposure_gains(_effects_rng(seed, spec, 2), n) if fx.exposure else np.ones(n)
    falloff = vignetting(K, H, W)[..., None] if fx.vignetting else None
    moving_share = []

    frames = [f"{i:010d}" for i in range(n)]
    t0 = 13 * 3600 + 2 * 60 + 20.0 + 41.0 * (spec.drive % 50)  # seconds after midnight
    times = t0 + np.arange(n) / FRAME_RATE
    date_dash = spec.date.replace("_", "-")
    valid_share = []
    with_depth = set(depth_frames(spec))
    # Files are written by two threads while the next frame renders: the writers fsync every file
    # (atomic_write), which would otherwise leave the CPU idle; encoding PNGs also releases the GIL.
    with cf.ThreadPoolExecutor(max_workers=2) as writer:
        jobs = []
        for i, frame in enumerate(frames):
            out = render_view(scene, K, plan.T_w_cam[i], H, W, specular=fx.specular,
                              movers=[b for m in movers for b in m.boxes(plan.path, i)])
            if fx.exposure or fx.vignetting or fx.noise:
                # the camera's response: exposure gain, lens fall-off, then sensor noise, then 8 bits
                img = out["rgb_linear"] * np.float32(gains[i])
                if falloff is not None:
                    img = img * falloff
                if fx.noise:
                    img = add_sensor_noise(_effects_rng(seed, spec, 3, i), img)
                out["rgb"] = np.clip(np.round(img * 255.0), 0, 255).astype(np.uint8)
            moving_share.append(float(out["moving"].mean()))
            depth = out["depth"]
            gt = np.where(depth <= MAX_DEPTH, depth, np.float32(0.0))
            valid_share.append(float((gt > 0).mean()))
            jobs.append(writer.submit(write_png, drive_dir / "image_02" / "data" / f"{frame}.png", out["rgb"]))
            if i in with_depth:
                scan = lidar_scan(depth, out["luma"], K, T_velo_to_cam2)
                jobs += [
                    writer.submit(kitti.write_depth_png,
                                  drive_dir / "proj_depth" / "groundtruth" / "image_02" / f"{frame}.png", gt),
                    writer.submit(kitti.write_velodyne, drive_dir / "velodyne_points" / "data" / f"{frame}.bin",
                                  scan),
                ]
            if on_frame is not None:
                on_frame()
        kitti.write_timestamps(drive_dir / "image_02" / "timestamps.txt", times, date=date_dash)
        kitti.write_timestamps(drive_dir / "velodyne_points" / "timestamps.txt", times - 0.0004, date=date_dash)

        lat0, lon0 = DATE_CALIB[spec.date]["latlon"]
        T_w_imu0 = plan.T_w_cam[0] @ T_imu_to_cam2
        yaw0 = math.atan2(T_w_imu0[1, 0], T_w_imu0[0, 0])
        oxts = kitti.poses_to_oxts(plan.T_w_cam, T_imu_to_cam2, lat0 + 1e-4 * spec.drive, lon0, _ALT0,
                                   times=times - t0, yaw0=yaw0)
        jobs.append(writer.submit(kitti.write_oxts, drive_dir / "oxts", oxts, times, frames=frames, date=date_dash))
        for job in jobs:
            job.result()  # re-raise any write error

    return {
        "name": spec.name,
        "T_w_cam2": plan.T_w_cam.tolist(),
        "times": times.tolist(),
        "stats": {
            "frames": n,
            **trajectory_stats(plan.T_w_cam),
            "turns_deg": [round(float(np.rad2deg(a)), 1) for _, a, _ in plan.turns],
            "boxes": len(scene.boxes),
            "valid_depth_share": round(float(np.mean(valid_share)), 3),
            "depth_frames": len(with_depth),
            **({"moving_cars": len(movers), "moving_pixel_share": round(float(np.mean(moving_share)), 4)}
               if fx.moving_cars else {}),
            **({"exposure_gain_min": round(float(gains.min()), 3), "exposure_gain_max": round(float(gains.max()), 3)}
               if fx.exposure else {}),
        },
    }


def _render_task(args, on_frame=None):
    """Render one drive (``(out_root, spec as dict, seed, effects as dict)``) and time it."""
    out_root, spec_dict, seed, effects = args
    start = time.perf_counter()
    result = render_drive(out_root, DriveSpec(**spec_dict), seed, on_frame=on_frame, effects=Effects(**effects))
    result["seconds"] = time.perf_counter() - start
    return result


_RESULT = "GANVO_MINI_RESULT "
_FRAME = "GANVO_MINI_FRAME\n"  # a worker's progress line: one more frame rendered
_WORKER_CODE = "from ganvo_lite.data.synthetic import _worker_loop; _worker_loop()"


def _worker_loop() -> None:
    """A render worker process: reads one JSON task per line on stdin, answers one result line.

    Workers are plain ``python -c`` subprocesses rather than multiprocessing children: they never
    re-import the caller's script (spawn does, which breaks scripts without a ``__main__`` guard) and
    never inherit a forked copy of a process that runs torch threads.
    """
    import cv2  # only the worker processes write PNGs; the parent need not load OpenCV

    cv2.setNumThreads(1)  # the worker processes provide the parallelism
    results = os.fdopen(os.dup(sys.stdout.fileno()), "w")
    sys.stdout = sys.stderr  # anything else printed must not mix with the result lines
    def frame_done():
        results.write(_FRAME)
        results.flush()

    for line in sys.stdin:
        task = json.loads(line)
        try:
            reply = {"ok": True, "result": _render_task((task["root"], task["spec"], task["seed"], task["effects"]),
                                                        frame_done if task.get("progress") else None)}
        except Exception:  # reported to the parent, which raises
            reply = {"ok": False, "error": traceback.format_exc()}
        results.write(_RESULT + json.dumps(reply) + "\n")
        results.flush()


def _render_in_workers(root: Path, tasks, seed: int, workers: int, verbose: bool, on_frame=None,
                       effects: Effects = Effects()) -> dict:
    """Render ``tasks`` (DriveSpecs, longest first) in ``workers`` subprocesses -> {name: result}.

    ``on_frame``: called (no arguments) whenever a worker reports a rendered frame."""

    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    package_parent = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = package_parent + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    queue = list(tasks)
    results = {}
    procs = []
    sel = selectors.DefaultSelector()

    def send(proc) -> bool:
        if not queue:
            proc.stdin.close()
            return False
        spec = queue.pop(0)
        proc.stdin.write(json.dumps({"root": str(root), "spec": asdict(spec), "seed": int(seed),
                                     "effects": asdict(effects), "progress": on_frame is not None}) + "\n")
        proc.stdin.flush()
        return True

    try:
        for _ in range(min(workers, len(queue))):
            proc = subprocess.Popen([sys.executable, "-c", _WORKER_CODE], stdin=subprocess.PIPE,
                                    stdout=subprocess.PIPE, env=env, text=True)
            procs.append(proc)
            send(proc)
            sel.register(proc.stdout, selectors.EVENT_READ, proc)
        busy = len(procs)
        while busy:
            for key, _ in sel.select():
                proc = key.data
                line = key.fileobj.readline()
                if not line:
                    raise RuntimeError(f"render worker {proc.pid} exited unexpectedly (code {proc.wait()})")
                if line == _FRAME:
                    if on_frame is not None:
                        on_frame()
                    continue
                if not line.startswith(_RESULT):
                    continue
                reply = json.loads(line[len(_RESULT):])
                if not reply["ok"]:
                    raise RuntimeError("rendering a drive failed in a worker process:\n" + reply["error"])
                res = reply["result"]
                results[res["name"]] = res
                if verbose:
                    _say(f"  {res['name']}: {res['stats']['frames']} frames in {res['seconds']:.1f} s")
                if not send(proc):
                    sel.unregister(key.fileobj)
                    busy -= 1
        for proc in procs:
            proc.wait()
    finally:
        sel.close()
        for proc in procs:
            if proc.poll() is None:
                proc.kill()  # only after an error: our own workers
                proc.wait()
            proc.stdout.close()
    return results


def _split_entries(spec: DriveSpec) -> list:
    """Split entries (Eigen lines ``<date>/<folder> <10-digit frame> l``): every frame with two
    neighbours of a train/val drive, the depth test frames (:func:`depth_frames`) of a test drive."""
    frames = depth_frames(spec) if spec.split == "test" else range(1, spec.n_frames - 1)
    return [splits.SplitEntry(spec.name, f"{i:010d}", "l") for i in frames]


_SPLITS_README = """Split files of the ganvo_lite miniature dataset (Eigen-style lines: <date>/<drive folder> <frame> l).

eigen_train_files.txt  every frame with both neighbours of the {n_train} train drives (static frames included;
                       the snippet dataset drops them by speed)
eigen_val_files.txt    the separate validation drive(s): {val}
eigen_test_files.txt   every {stride}th frame (the ones with ground-truth depth and a LiDAR scan) of the held-out
                       test drives {test} (never in train/val); all their frames are also KITTI odometry
                       sequences {seqs} under odometry/ with ground-truth poses.
"""


def render_mini(root: str | os.PathLike, seed: int = DEFAULT_SEED, workers: int | None = None,
                drives=DRIVES, verbose: bool = False, progress=False, variant="clean") -> dict:
    """Render the whole miniature dataset into ``root`` (created; should be empty) -> the manifest dict.

    ``workers``: render processes, one drive per task (default ``$GANVO_MINI_WORKERS`` or min(2, cpus));
    1 renders in this process. ``progress``: see :func:`ensure_mini`. ``variant``: ``"clean"``,
    ``"hard"``, or an :class:`Effects` / dict of switches.
    Deterministic: the bytes depend only on ``seed``, the variant and :data:`GENERATOR_VERSION`, not on
    ``workers``.
    """
    root = Path(root)
    effects = Effects.of(variant)
    start = time.perf_counter()
    raw = root / "raw"
    for date in sorted({d.date for d in drives}):
        write_date_calib(raw, date)
    if workers is None:
        workers = int(os.environ.get("GANVO_MINI_WORKERS", min(2, os.cpu_count() or 1)))
    tasks = sorted(drives, key=lambda d: -d.n_frames)  # longest first: better load balance
    results = {}
    on_frame, close = _progress_reporter(progress, sum(d.n_frames for d in drives))
    try:
        if workers <= 1:
            for spec in tasks:
                results[spec.name] = _render_task((str(root), asdict(spec), seed, asdict(effects)), on_frame)
                if verbose:
                    _say(f"  {spec.name}: {spec.n_frames} frames in {results[spec.name]['seconds']:.1f} s")
        else:
            results = _render_in_workers(root, tasks, seed, workers, verbose, on_frame, effects)
    finally:
        close()

    # --- odometry layout for the test drives ---
    odo = root / "odometry"
    for spec in drives:
        if spec.odometry is None:
            continue
        res = results[spec.name]
        date_dir = raw / spec.date
        seq_dir = odo / "sequences" / spec.odometry
        (seq_dir / "image_2").mkdir(parents=True, exist_ok=True)
        for i in range(spec.n_frames):
            src = date_dir / spec.folder / "image_02" / "data" / f"{i:010d}.png"
            dst = seq_dir / "image_2" / f"{i:06d}.png"
            try:
                os.link(src, dst)  # same bytes, no extra disk
            except OSError:
                shutil.copyfile(src, dst)
        cam = kitti.read_calib_cam_to_cam(date_dir / "calib_cam_to_cam.txt")
        T_velo_to_cam0 = kitti.read_calib_velo_to_cam(date_dir / "calib_velo_to_cam.txt")
        K = cam["P_rect_02"][:, :3]
        odometry.write_odometry_calib(seq_dir / "calib.txt", odometry.odometry_projections(K), T_velo_to_cam0)
        times = np.asarray(res["times"])
        odometry.write_times(seq_dir / "times.txt", times - times[0])
        # KITTI odometry poses are camera 0's, relative to its first frame: T0_i = B^-1 T2rel_i B with
        # B = T_cam0_to_cam2 (OdometrySequence.poses(camera=2) turns them back into camera-2 poses)
        T2 = np.asarray(res["T_w_cam2"])
        B = kitti.transform_cam0_to_cam2(cam)
        rel = np.linalg.inv(T2[0]) @ T2
        odometry.write_poses(odo / "poses" / f"{spec.odometry}.txt", np.linalg.inv(B) @ rel @ B)

    # --- splits ---
    by_split = {s: [d for d in drives if d.split == s] for s in ("train", "val", "test")}
    split_dir = root / "splits"
    for split, specs in by_split.items():
        splits.write_split(split_dir / f"eigen_{split}_files.txt", [e for d in specs for e in _split_entries(d)])
    with atomic_write(split_dir / "README.txt", "w") as f:
        f.write(_SPLITS_README.format(n_train=len(by_split["train"]),
                                      val=", ".join(d.name for d in by_split["val"]) or "none",
                                      test=", ".join(d.name for d in by_split["test"]),
                                      seqs=", ".join(d.odometry for d in by_split["test"] if d.odometry),
                                      stride=DEPTH_TEST_STRIDE))

    manifest = {
        "generator": "ganvo_lite.data.synthetic",
        "generator_version": GENERATOR_VERSION,
        "seed": int(seed),
        "variant": effects.name,
        "effects": asdict(effects),
        **({"effects_version": EFFECTS_VERSION} if effects.any else {}),
        "image_hw": list(IMAGE_HW),
        "frame_rate_hz": FRAME_RATE,
        "max_depth_m": MAX_DEPTH,
        "drives": [dict(name=d.name, date=d.date, drive=d.drive, split=d.split, frames=d.n_frames,
                        odometry_sequence=d.odometry, **{k: v for k, v in results[d.name]["stats"].items()
                                                         if k != "frames"}) for d in drives],
        "train_drives": [d.name for d in by_split["train"]],
        "val_drives": [d.name for d in by_split["val"]],
        "test_drives": [d.name for d in by_split["test"]],
        "odometry_sequences": {d.odometry: d.name for d in drives if d.odometry},
        "splits": {s: f"splits/eigen_{s}_files.txt" for s in by_split},
        "frames": {s: int(sum(d.n_frames for d in specs)) for s, specs in by_split.items()},
        "depth_test_frames": int(sum(len(depth_frames(d)) for d in by_split["test"])),
    }
    with atomic_write(root / "MANIFEST.json", "w") as f:  # last: marks the folder complete
        json.dump(manifest, f, indent=1)
        f.write("\n")
    if verbose:
        _say(f"rendered {sum(d.n_frames for d in drives)} frames of {len(drives)} drives in "
             f"{time.perf_counter() - start:.1f} s with {workers} worker(s) -> {root}")
    return manifest


def _say(text: str) -> None:
    """A verbose line; through tqdm.write so that it does not tear a progress bar on the same terminal."""
    try:  # tqdm only where a bar or a verbose line is shown
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        print(text, flush=True)
        return
    tqdm.write(text)


def _progress_reporter(progress, total: int):
    """``(on_frame, close)`` for ``progress`` (see :func:`ensure_mini`) and ``total`` frames.

    ``on_frame()`` is called once per rendered frame (``None``: no reporting at all)."""
    if progress is None:
        progress = bool(getattr(sys.stderr, "isatty", lambda: False)())
    if callable(progress):
        done = [0]

        def call():
            done[0] += 1
            progress(done[0], total)

        return call, lambda: None
    if not progress:
        return None, lambda: None
    from tqdm import tqdm  # only when a bar is shown

    # TQDM_DISABLE is read here, not only when tqdm is imported, so that it can be changed at run time
    disable = os.environ.get("TQDM_DISABLE", "") not in ("", "0", "false", "False")
    bar = tqdm(total=total, desc="rendering the miniature dataset", unit="frame", file=sys.stderr,
               dynamic_ncols=True, disable=disable)
    return (lambda: bar.update(1)), bar.close


def read_manifest(root: str | os.PathLike) -> dict | None:
    """The ``MANIFEST.json`` of ``root`` as a dict, or ``None`` if missing or unreadable."""
    path = Path(root) / "MANIFEST.json"
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _is_current(root: Path, seed: int | None, effects: Effects = Effects()) -> bool:
    m = read_manifest(root)
    return (bool(m) and m.get("generator_version") == GENERATOR_VERSION and (seed is None or m.get("seed") == seed)
            and m.get("effects") == asdict(effects)
            and (not effects.any or m.get("effects_version") == EFFECTS_VERSION))


def variant_root(variant="clean") -> Path:
    """Default folder of a variant: :func:`ganvo_lite.paths.mini_root` for the clean one, a sibling
    ``<name>_<variant>`` (``data/mini_hard``, ``data/mini_custom``) for the others."""
    effects = Effects.of(variant)
    base = paths.mini_root()
    return base if not effects.any else base.parent / f"{base.name}_{effects.name}"


def _remove_orphans(root: Path) -> None:
    """Delete temporary render folders (``.<name>.tmp-<pid>-*``, ``.<name>.old-<pid>-*``) left by dead
    processes (killed mid-render). Only called while holding the render lock; POSIX only (there
    ``os.kill(pid, 0)`` merely probes, on Windows it would terminate)."""
    if os.name != "posix":
        return
    for p in root.parent.glob(f".{root.name}.*-*-*"):
        parts = p.name[len(root.name) + 2:].split("-")
        if len(parts) != 3 or parts[0] not in ("tmp", "old") or not parts[1].isdigit():
            continue
        try:
            os.kill(int(parts[1]), 0)  # signal 0: only checks that the process exists
        except ProcessLookupError:
            shutil.rmtree(p, ignore_errors=True)
        except (PermissionError, OSError):
            pass  # alive (another user's) or not checkable: leave it


@contextlib.contextmanager
def _render_lock(root: Path):
    """An exclusive advisory lock (a file in the system temp folder named after ``root``) while rendering, so that concurrent processes (test
    workers, notebooks) wait for one render instead of each rendering a copy. Released automatically if
    the holder dies. Where ``fcntl`` is missing (Windows) there is no lock; the atomic ``os.replace``
    still keeps the folder consistent and the loser of a race discards its copy."""
    try:  # POSIX only (there is no lock on Windows, see above)
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    key = hashlib.sha1(str(root.resolve()).encode()).hexdigest()[:16]
    with open(Path(tempfile.gettempdir()) / f"ganvo_lite_mini_{key}.lock", "a+") as f:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)


def ensure_mini(root: str | os.PathLike | None = None, seed: int | None = None, *, force: bool = False,
                workers: int | None = None, verbose: bool = False, drives=DRIVES, progress=None,
                variant="clean") -> Path:
    """Return the root of the miniature dataset, rendering it first if needed.

    Args:
        root: target folder (default :func:`variant_root` of ``variant``: ``data/mini`` for the clean
            dataset, ``data/mini_hard`` for the harder one).
        seed: ``None`` accepts any complete dataset of the current :data:`GENERATOR_VERSION`; an int
            also requires that seed (rendering with it if needed; ``None`` renders :data:`DEFAULT_SEED`).
        force: re-render even if a current dataset is there.
        workers: render processes (see :func:`render_mini`); ``drives``: the drive list (tests use tiny ones).
        progress: while rendering, ``True`` shows a tqdm bar on stderr (one step per frame; silenced by
            ``TQDM_DISABLE=1``), ``False`` nothing, a callable is called as ``progress(frames_done,
            frames_total)`` after every frame; ``None`` (default): a bar only when stderr is a terminal.
            Nothing is reported when the dataset is already there.
        variant: ``"clean"`` (default), ``"hard"`` (every :class:`Effects` switch on), or an
            :class:`Effects` / dict of switches. A folder rendered with other switches is re-rendered.

    The dataset is rendered into a temporary sibling folder and moved into place with ``os.replace``,
    so readers never see half a dataset. Concurrent callers wait on a lock file (in the system temp
    folder) and then find the dataset ready; without the lock (Windows) the loser of a race
    discards its copy.
    """
    effects = Effects.of(variant)
    root = Path(root) if root is not None else variant_root(effects)
    if not force and _is_current(root, seed, effects):
        return root
    root.parent.mkdir(parents=True, exist_ok=True)
    with _render_lock(root):
        # whoever held the lock before us may have rendered it meanwhile
        if not force and _is_current(root, seed, effects):
            return root
        _remove_orphans(root)
        tmp = root.parent / f".{root.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        try:
            render_mini(tmp, DEFAULT_SEED if seed is None else seed, workers=workers, drives=drives, verbose=verbose,
                        progress=progress, variant=effects)
            if root.exists() and (force or not _is_current(root, seed, effects)):
                # move the stale (old version, other seed or incomplete) folder aside, then delete it
                trash = root.parent / f".{root.name}.old-{os.getpid()}-{uuid.uuid4().hex[:8]}"
                with contextlib.suppress(FileNotFoundError):
                    os.replace(root, trash)
                    shutil.rmtree(trash, ignore_errors=True)
            try:
                os.replace(tmp, root)
            except OSError:
                if not _is_current(root, seed, effects):  # not a lost race (lock-less platform): a real error
                    raise
        finally:
            shutil.rmtree(tmp, ignore_errors=True)  # the loser of a race, or a failed render
    return root
