"""Benchmark section ``data``: how fast snippets come off the disk, prepared vs raw.

A temporary KITTI-raw layout is written at KITTI's size (375x1242): two drives whose frames are the
miniature dataset's first drives upscaled (``--quick``: synthetic textured frames, so the section does not
need the miniature dataset). It is prepared to 128x416 (:func:`ganvo_lite.prepare.prepare_kitti_raw`, a
row in frames/s), then one DataLoader pass (batch 8, the paper's) over all snippets is timed for

- :class:`~ganvo_lite.prepare.PreparedSnippetDataset` (decode 128x416 PNGs, no resize), 0 and 2 workers,
  and with the training augmentation (scale-crop + colour jitter), 0 workers;
- :class:`~ganvo_lite.data.dataset.SnippetDataset` on the 375x1242 raw layout (decode + resize), 0 and 2 workers;
- (full runs) SnippetDataset on the miniature dataset's raw drives as they are (128x416 PNGs).

Rows are snippets/s (3-frame snippets), the median over ``ctx.repeats`` passes after one untimed pass
(worker start-up is paid once: the loaders keep their workers), and for 0 workers also the process CPU
time per snippet (ms), which a busy shared machine distorts less than the wall-clock rate. Loading runs
with one torch thread (what DataLoader workers get); the harness' thread count is restored at the end. Data loading is CPU work, so ``--device``
does not change these numbers; on a GPU machine they say whether the loader keeps up with training.
"""
from __future__ import annotations

import statistics
import tempfile
import time
import warnings
from pathlib import Path

import cv2
import numpy as np
import torch
from torch.utils.data import DataLoader

from ..data import kitti
from ..data.dataset import SnippetDataset, collate_snippets
from ..data.splits import list_drives
from ..mini import ensure_mini
from ..fileio import read_png, write_png
from ..prepare import PreparedSnippetDataset, prepare_kitti_raw
from . import BenchContext

KITTI_HW = (375, 1242)
BATCH = 8


def _synthetic_frames(n: int, rng: np.random.Generator) -> list[np.ndarray]:
    """``n`` 128x416 RGB frames: a smooth texture sliding sideways (compresses like a photo, not like noise)."""
    big = cv2.resize(rng.integers(0, 256, (40, 200, 3)).astype(np.uint8), (416 * 4, 128),
                     interpolation=cv2.INTER_CUBIC)
    return [np.ascontiguousarray(big[:, 8 * i:8 * i + 416]) for i in range(n)]


def _mini_frames(n: int, k: int) -> list[np.ndarray]:
    raw = Path(ensure_mini()) / "raw"
    drive = raw / list_drives(raw)[k]
    paths = sorted((drive / "image_02" / "data").glob("*.png"))[:n]
    return [read_png(p) for p in paths]


def write_fixture(root: Path, n_frames: int, quick: bool) -> list[str]:
    """Two 375x1242 raw drives (calibration, OXTS at 10 m/s so no frame is static) under ``root``."""
    date = "2011_09_26"
    K_small = np.array([[241.0, 0.0, 208.0], [0.0, 241.0, 64.0], [0.0, 0.0, 1.0]])
    sx, sy = KITTI_HW[1] / 416, KITTI_HW[0] / 128
    K = K_small * np.array([[sx], [sy], [1.0]])
    kitti.write_calib_cam_to_cam(root / date / "calib_cam_to_cam.txt", K, (KITTI_HW[1], KITTI_HW[0]))
    T_vc = np.array([[0, -1, 0, 0], [0, 0, -1, -0.08], [1, 0, 0, -0.27], [0, 0, 0, 1.0]])
    kitti.write_calib_velo_to_cam(root / date / "calib_velo_to_cam.txt", T_vc)
    kitti.write_calib_imu_to_velo(root / date / "calib_imu_to_velo.txt", np.eye(4))
    T_imu_to_cam2 = kitti.transform_imu_to_cam2(root / date)
    rng = np.random.default_rng(0)
    drives = []
    for k in range(2):
        name = f"{date}/{date}_drive_{k + 1:04d}_sync"
        frames = _synthetic_frames(n_frames, rng) if quick else _mini_frames(n_frames, k)
        for i, img in enumerate(frames):
            big = cv2.resize(img, (KITTI_HW[1], KITTI_HW[0]), interpolation=cv2.INTER_CUBIC)
            write_png(root / name / "image_02" / "data" / f"{i:010d}.png", big)
        n = len(frames)
        poses = np.tile(np.eye(4), (n, 1, 1))
        poses[:, 2, 3] = np.arange(n) * 1.0  # 1 m per frame = 10 m/s
        times = 36000.0 + 0.1 * np.arange(n)
        kitti.write_oxts(root / name / "oxts", kitti.poses_to_oxts(poses, T_imu_to_cam2, 49.0, 8.4, 110.0,
                                                                   times=times), times)
        kitti.write_timestamps(root / name / "image_02" / "timestamps.txt", times)
        drives.append(name)
    return drives


def _throughput(dataset, workers: int, repeats: int) -> tuple[float, float]:
    """Median snippets/s of full DataLoader passes (one untimed pass first), and the median process CPU
    time per snippet in ms (meaningful for ``workers=0`` only: workers' CPU time is not counted). CPU time
    hardly depends on what else runs on the machine, wall time does."""
    loader = DataLoader(dataset, batch_size=BATCH, shuffle=False, num_workers=workers,
                        collate_fn=collate_snippets, persistent_workers=workers > 0)
    rates, cpu = [], []
    for r in range(repeats + 1):
        t0, c0 = time.perf_counter(), time.process_time()
        n = 0
        for batch in loader:
            n += batch["imgs"].shape[0]
        if r > 0:
            rates.append(n / (time.perf_counter() - t0))
            cpu.append(1e3 * (time.process_time() - c0) / n)
    del loader
    return statistics.median(rates), statistics.median(cpu)


def _rows(name: str, dataset, workers: int, repeats: int) -> list[dict]:
    rate, cpu_ms = _throughput(dataset, workers, repeats)
    rows = [{"name": f"{name}, workers={workers}", "value": rate, "unit": "snippets/s"}]
    if workers == 0:
        rows.append({"name": f"  {name} CPU", "value": cpu_ms, "unit": "ms CPU/snippet"})
    return rows


def run(ctx: BenchContext) -> list[dict]:
    # one torch thread, as in DataLoader workers (PyTorch sets 1 there): the rows then measure the loading
    # itself, not torch's intra-op threads competing for the cores (which made workers=0 up to 4x slower
    # on a busy 2-core machine)
    torch.set_num_threads(1)
    n_frames = 8 if ctx.quick else 60
    repeats = max(1, ctx.repeats if not ctx.quick else 1)
    worker_counts = (0, 2)
    rows: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="ganvo_bench_data_") as tmp:
        tmp = Path(tmp)
        drives = write_fixture(tmp / "raw", n_frames, ctx.quick)
        t0 = time.perf_counter()
        summary = prepare_kitti_raw(tmp / "raw", tmp / "prepared", "eigen", val_fraction=0.0, progress=False)
        seconds = time.perf_counter() - t0
        rows.append({"name": f"prepare kitti-raw {KITTI_HW[0]}x{KITTI_HW[1]} -> 128x416",
                     "value": summary.frames_written / seconds, "unit": "frames/s"})
        prepared = PreparedSnippetDataset(tmp / "prepared", "train", snippet_length=3)
        for w in worker_counts:
            rows += _rows("PreparedSnippetDataset 128x416", prepared, w, repeats)
        augmented = PreparedSnippetDataset(tmp / "prepared", "train", snippet_length=3, augment=True)
        rows += _rows("PreparedSnippetDataset 128x416 + augment", augmented, 0, repeats)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            raw = SnippetDataset.from_kitti_raw(tmp / "raw", drives, snippet_length=3, size=(128, 416),
                                                load_depth=False, load_poses=False)
        for w in worker_counts:
            rows += _rows(f"SnippetDataset raw {KITTI_HW[0]}x{KITTI_HW[1]} (resize)", raw, w, repeats)
    if not ctx.quick:
        mini_raw = Path(ensure_mini()) / "raw"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mini = SnippetDataset.from_kitti_raw(mini_raw, list_drives(mini_raw)[:2], snippet_length=3,
                                                 size=(128, 416), load_depth=False, load_poses=False)
        for w in worker_counts:
            rows += _rows("SnippetDataset raw mini 128x416", mini, w, repeats)
    torch.set_num_threads(ctx.threads)  # DataLoader workers do not touch it; keep the harness setting
    return rows
