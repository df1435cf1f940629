"""Prepare KITTI raw, KITTI odometry and Cityscapes for training: resize once, drop static frames, write lists.

``python -m ganvo_lite prepare kitti-raw|kitti-odometry|cityscapes --root IN --out OUT`` (see
:mod:`ganvo_lite.commands.prepare`) calls :func:`prepare_kitti_raw`, :func:`prepare_kitti_odometry` or
:func:`prepare_cityscapes`. Decoding a 1242x375 PNG and resizing it costs more than a training step's data
needs, so the frames are resized to the network size once, here, and training reads the small PNGs
(:class:`ganvo_lite.data.prepared.PreparedSnippetDataset`, also importable from here).

Where each idea lives::

    prepare/units.py           options, summary, one source sequence -> one folder, lists and manifest
                               (PrepareRun: the preamble and the end the three preparers share)
    prepare/kitti_raw.py       prepare_kitti_raw, the Eigen test ground truth, the test-drive lists
    prepare/kitti_odometry.py  prepare_kitti_odometry
    prepare/cityscapes.py      prepare_cityscapes
    data/prepared.py           reading the result: read_prepared_manifest, read_list, read_cam, PreparedSnippetDataset

Prepared layout (format ``ganvo_lite.prepared`` version 1) under ``OUT``::

    OUT/prepared.json                 manifest: dataset, size (H, W), snippet length, options, folders per list,
                                      excluded drives and why, counts; written last (the run is complete)
    OUT/train.txt, OUT/val.txt        snippet centres, one per line: "<folder> <frame id>"
    OUT/<folder>/<frame id>.png       the kept frames, RGB uint8 at H x W (default 128 x 416), original ids
    OUT/<folder>/cam.txt              3 lines of 3 numbers: K of the camera at H x W (after crop and resize):
                                      camera 2, or camera 0 for the grey odometry download (image_0)
    OUT/<folder>/poses.txt            (when the source has poses) one line per kept frame, 12 numbers =
                                      row-major 3x4 [R|t] camera-to-world of that camera (KITTI poses format)
    OUT/<folder>/.done.json           per-folder marker, written last and atomically: the kept frame ids
                                      in order, how many static frames were dropped, the options used
    OUT/eigen_test/test_files.txt     (kitti-raw with --test-split) the test frames, Eigen style, in order
    OUT/eigen_test/depth/<drive>_<frame>.npz   their velodyne ground truth at the original image size,
                                      key "depth": (H0, W0) float32 metres, 0 = no LiDAR point
                                      (:func:`ganvo_lite.data.kitti.velodyne_to_depth`, the published protocol)

Grey odometry frames (``image_0``) are written as RGB PNGs with the grey value in all three channels, so
every prepared folder reads the same way; the manifest's ``"camera"`` says which camera each odometry folder
came from.

Folders: KITTI raw ``<date>_drive_<NNNN>_sync_02`` (SfMLearner's name: drive + camera), KITTI odometry
``<NN>``, Cityscapes ``<city>_<seq>_<first frame>`` (one 30-frame run). A snippet of N frames centred on
``frame`` is that frame and its N//2 kept neighbours on each side in ``.done.json``'s order; with static
frames removed, neighbours are the nearest *moving* frames, as in SfMLearner's preparation.

Processing per folder: read (:func:`ganvo_lite.fileio.read_png`) -> every frame must have the size of the
first -> Cityscapes: crop the bottom :data:`ganvo_lite.data.cityscapes.HOOD_FRACTION` (the hood; K unchanged)
-> resize to H x W with :func:`ganvo_lite.data.dataset.resize_with_intrinsics` (fx, cx * W/W0; fy, cy * H/H0)
-> static test -> write. Static frames: with a speed (KITTI raw: OXTS; odometry 00-10: ground-truth poses
over ``times.txt``) a frame slower than ``min_speed`` m/s is static; without one (Cityscapes, odometry
11-21, raw drives lacking OXTS) a frame whose mean absolute grey change to the last kept frame is below
``min_image_change`` (0..1 scale) is static; a static-frames file (SfMLearner's ``static_frames.txt``)
adds frames by name.

Resuming: a folder with a ``.done.json`` made with the same options is skipped; a folder without one
(interrupted) is cleared of its frames and redone; the lists and the manifest are rewritten at the end of
every run. Excluded from train/val: the drives of the ``--test-split`` file, or without one the 28 Eigen
test drives (:data:`EIGEN_TEST_DRIVES`, what real KITTI's ``eigen/test_files.txt`` names); by default
also the raw drives of odometry 09/10 (:data:`POSE_TEST_DRIVES`), so one prepared set serves both
benchmarks.
"""
from __future__ import annotations

from ..data.prepared import (DONE_NAME, FORMAT_VERSION, MANIFEST_NAME, PREPARED_FORMAT, PreparedSnippetDataset,
                             is_prepared, read_cam, read_list, read_prepared_manifest)
from . import units
from .cityscapes import prepare_cityscapes
from .kitti_odometry import ODOMETRY_TEST_SEQUENCES, parse_sequences, prepare_kitti_odometry
from .kitti_raw import (EIGEN_TEST_DRIVES, POSE_TEST_DRIVES, export_eigen_gt, load_eigen_gt, prepare_kitti_raw,
                        raw_folder_name)
from .units import PrepareOptions, PrepareSummary, write_cam

__all__ = [
    "PREPARED_FORMAT", "FORMAT_VERSION", "MANIFEST_NAME", "DONE_NAME", "EIGEN_TEST_DRIVES", "POSE_TEST_DRIVES",
    "ODOMETRY_TEST_SEQUENCES", "PrepareOptions", "PrepareSummary", "prepare_kitti_raw", "prepare_kitti_odometry",
    "prepare_cityscapes", "export_eigen_gt", "load_eigen_gt", "read_prepared_manifest", "is_prepared", "read_cam",
    "read_list", "write_cam", "raw_folder_name", "parse_sequences", "PreparedSnippetDataset", "units",
]
