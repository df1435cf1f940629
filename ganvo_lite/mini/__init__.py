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

One job per module, from the scene to the folder::

    textures.py   material tiles and their mip pyramids (TextureBank)
    scene.py      road centre line, boxes and faces, the street layout, moving cars (Scene, make_scene)
    routes.py     drive planning: curvature and speed -> camera poses (plan_drive)
    raycast.py    the numpy ray caster: ground plane, face culling, z-buffer (render_view)
    shading.py    box, ground and sky colours, the harder variant's highlights and wet patches
    spec.py       the dataset's drives, dates, calibration, variants (Effects) and versions
    sensor.py     LiDAR scan from the rendered depth; exposure, vignetting, sensor noise
    drive.py      one drive into the KITTI raw layout (render_drive)
    workers.py    rendering drives in worker processes, progress reporting
    lock.py       the render lock and the clean-up of killed renders
    writer.py     the whole dataset: odometry layout, splits, manifest (render_mini, ensure_mini)
"""
from __future__ import annotations

from .drive import render_drive, trajectory_stats
from .raycast import camera_rays, render_view
from .routes import LONG_DRIVE_FRAMES, plan_drive
from .scene import Box, MovingCar, Path2D, RoadStyle, Scene, make_layout, make_movers, make_scene
from .sensor import add_sensor_noise, effects_rng, exposure_gains, lidar_scan, vignetting
from .shading import SPECULAR_MATERIALS
from .spec import (DATE_CALIB, DEFAULT_SEED, DEPTH_TEST_STRIDE, DRIVES, EFFECTS_VERSION, FRAME_RATE, GENERATOR_VERSION,
                   IMAGE_HW, MAX_DEPTH, VARIANTS, DriveSpec, Effects, depth_frames, drive_scene, intrinsics,
                   write_date_calib)
from .textures import TEX_SIZE, TEXELS_PER_METRE, Materials, TextureBank, make_texture_bank
from .writer import ensure_mini, read_mini_manifest, render_mini, variant_root

__all__ = [
    "GENERATOR_VERSION", "EFFECTS_VERSION", "DEFAULT_SEED", "IMAGE_HW", "MAX_DEPTH", "FRAME_RATE", "DriveSpec",
    "DRIVES",
    "DATE_CALIB", "DEPTH_TEST_STRIDE", "Effects", "VARIANTS", "intrinsics", "depth_frames", "write_date_calib",
    "drive_scene", "render_drive", "trajectory_stats", "render_mini", "ensure_mini", "read_mini_manifest",
    "variant_root", "lidar_scan", "effects_rng", "exposure_gains", "vignetting", "add_sensor_noise",
    "TEX_SIZE", "TEXELS_PER_METRE", "Materials", "TextureBank", "make_texture_bank", "Path2D", "RoadStyle", "Box",
    "Scene", "MovingCar", "make_layout", "make_movers", "make_scene", "LONG_DRIVE_FRAMES",
    "plan_drive", "camera_rays", "render_view", "SPECULAR_MATERIALS",
]
