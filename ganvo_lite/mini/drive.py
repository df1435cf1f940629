"""Rendering one drive into the KITTI raw layout: images, depth maps, LiDAR scans, timestamps and OXTS.

:func:`render_drive` plans the drive and its scene, renders every frame (:func:`render_frame`: ray cast,
camera response), and writes the files while the next frame renders (:func:`write_drive_metadata` for the
timestamps and OXTS).
"""
from __future__ import annotations

import concurrent.futures as cf
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..data import kitti
from ..fileio import write_png
from .raycast import render_view
from .scene import make_movers
from .sensor import add_sensor_noise, effects_rng, exposure_gains, lidar_scan, vignetting
from .spec import (DATE_CALIB, DEFAULT_SEED, FRAME_RATE, IMAGE_HW, MAX_DEPTH, DriveSpec, Effects, depth_frames,
                   drive_scene)

__all__ = ["trajectory_stats", "DriveCamera", "render_frame", "write_drive_metadata", "render_drive", "render_task"]


_ALT0 = 115.0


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


@dataclass
class DriveCamera:
    """What every frame of one drive is rendered with: intrinsics ``K (3, 3)`` and size ``H, W``, the LiDAR's
    pose ``T_velo_to_cam2 (4, 4)``, the harder variant's switches ``effects``, the per-frame exposure
    ``gains (n,)`` and the lens fall-off ``falloff (H, W, 1)`` (``None`` without vignetting)."""

    K: np.ndarray
    H: int
    W: int
    T_velo_to_cam2: np.ndarray
    effects: Effects
    gains: np.ndarray
    falloff: np.ndarray | None


def render_frame(scene, plan, movers, camera: DriveCamera, i: int, seed: int, spec: DriveSpec) -> dict:
    """Frame ``i`` of a drive: :func:`~ganvo_lite.mini.raycast.render_view` at ``plan.T_w_cam[i]`` with the
    moving cars at that frame, then (harder variant) the camera's response: exposure gain, lens fall-off,
    sensor noise, 8 bits. Returns render_view's dict (``rgb`` replaced by the camera's image)."""
    fx = camera.effects
    out = render_view(scene, camera.K, plan.T_w_cam[i], camera.H, camera.W, specular=fx.specular,
                      movers=[b for m in movers for b in m.boxes(plan.path, i)])
    if fx.exposure or fx.vignetting or fx.noise:
        # the camera's response: exposure gain, lens fall-off, then sensor noise, then 8 bits
        img = out["rgb_linear"] * np.float32(camera.gains[i])
        if camera.falloff is not None:
            img = img * camera.falloff
        if fx.noise:
            img = add_sensor_noise(effects_rng(seed, spec, 3, i), img)
        out["rgb"] = np.clip(np.round(img * 255.0), 0, 255).astype(np.uint8)
    return out


def write_drive_metadata(writer: cf.Executor, drive_dir: Path, spec: DriveSpec, plan, T_imu_to_cam2: np.ndarray,
                         frames: list, times: np.ndarray, t0: float) -> list:
    """Write the drive's ``timestamps.txt`` files and (on ``writer``) its OXTS records from the camera poses
    ``plan.T_w_cam (n, 4, 4)``; ``times (n,)``: seconds after midnight, ``t0`` the first. Returns the jobs."""
    date_dash = spec.date.replace("_", "-")
    kitti.write_timestamps(drive_dir / "image_02" / "timestamps.txt", times, date=date_dash)
    kitti.write_timestamps(drive_dir / "velodyne_points" / "timestamps.txt", times - 0.0004, date=date_dash)
    lat0, lon0 = DATE_CALIB[spec.date]["latlon"]
    T_w_imu0 = plan.T_w_cam[0] @ T_imu_to_cam2
    yaw0 = math.atan2(T_w_imu0[1, 0], T_w_imu0[0, 0])
    oxts = kitti.poses_to_oxts(plan.T_w_cam, T_imu_to_cam2, lat0 + 1e-4 * spec.drive, lon0, _ALT0,
                               times=times - t0, yaw0=yaw0)
    return [writer.submit(kitti.write_oxts, drive_dir / "oxts", oxts, times, frames=frames, date=date_dash)]


def render_drive(out_root: str | os.PathLike, spec: DriveSpec, seed: int = DEFAULT_SEED,
                 on_frame=None, effects="clean") -> dict:
    """Render one drive into ``out_root/raw/<date>/<folder>`` (the date's calibration must exist).

    ``on_frame``: optional callable, called with no arguments after each rendered frame (progress).
    ``effects``: an :class:`~ganvo_lite.mini.spec.Effects` or a variant name (``"clean"``, ``"hard"``).
    Returns a summary dict: ``name``, ``T_w_cam2 (N,4,4)`` (list), ``times``, and statistics.
    """
    fx = Effects.of(effects)
    date_dir = Path(out_root) / "raw" / spec.date
    drive_dir = date_dir / spec.folder
    H, W = IMAGE_HW
    K = kitti.read_calib_cam_to_cam(date_dir / "calib_cam_to_cam.txt")["P_rect_02"][:, :3]
    plan, scene = drive_scene(spec, seed)
    n = spec.n_frames
    movers = make_movers(effects_rng(seed, spec, 1), plan, scene.road) if fx.moving_cars else []
    camera = DriveCamera(K=K, H=H, W=W, T_velo_to_cam2=kitti.transform_velo_to_cam2(date_dir), effects=fx,
                         gains=exposure_gains(effects_rng(seed, spec, 2), n) if fx.exposure else np.ones(n),
                         falloff=vignetting(K, H, W)[..., None] if fx.vignetting else None)

    frames = [f"{i:010d}" for i in range(n)]
    t0 = 13 * 3600 + 2 * 60 + 20.0 + 41.0 * (spec.drive % 50)  # seconds after midnight
    times = t0 + np.arange(n) / FRAME_RATE
    valid_share, moving_share = [], []
    with_depth = set(depth_frames(spec))
    # Files are written by two threads while the next frame renders: the writers fsync every file
    # (atomic_write), which would otherwise leave the CPU idle; encoding PNGs also releases the GIL.
    with cf.ThreadPoolExecutor(max_workers=2) as writer:
        jobs = []
        for i, frame in enumerate(frames):
            out = render_frame(scene, plan, movers, camera, i, seed, spec)
            moving_share.append(float(out["moving"].mean()))
            depth = out["depth"]
            gt = np.where(depth <= MAX_DEPTH, depth, np.float32(0.0))
            valid_share.append(float((gt > 0).mean()))
            jobs.append(writer.submit(write_png, drive_dir / "image_02" / "data" / f"{frame}.png", out["rgb"]))
            if i in with_depth:
                scan = lidar_scan(depth, out["luma"], K, camera.T_velo_to_cam2)
                jobs += [
                    writer.submit(kitti.write_depth_png,
                                  drive_dir / "proj_depth" / "groundtruth" / "image_02" / f"{frame}.png", gt),
                    writer.submit(kitti.write_velodyne, drive_dir / "velodyne_points" / "data" / f"{frame}.bin",
                                  scan),
                ]
            if on_frame is not None:
                on_frame()
        jobs += write_drive_metadata(writer, drive_dir, spec, plan, kitti.transform_imu_to_cam2(date_dir), frames,
                                     times, t0)
        for job in jobs:
            job.result()  # re-raise any write error

    gains = camera.gains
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


def render_task(args, on_frame=None):
    """Render one drive (``(out_root, spec as dict, seed, effects as dict)``) and time it."""
    out_root, spec_dict, seed, effects = args
    start = time.perf_counter()
    result = render_drive(out_root, DriveSpec(**spec_dict), seed, on_frame=on_frame, effects=Effects(**effects))
    result["seconds"] = time.perf_counter() - start
    return result
