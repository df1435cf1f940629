"""``python -m ganvo_lite bench``: median timings of the pieces, as a table and as JSON.

The JSON report says when and under what conditions the numbers were taken: an ISO-8601 timestamp,
the machine without its name (CPU count, torch threads, torch version, platform), and the 1/5/15-minute
load average at start and end (a busy machine explains a slow row). Before measuring, the command sets
torch's threads and flush-denormal mode as ``train`` does, and fixes glibc's malloc thresholds
(:func:`ganvo_lite.runtime.tune_cpu_allocator`; measured: ``inverse_warp`` 2.4 vs 4.2 ms from one
process to the next without it). Only this command tunes malloc: for training steps it was measured not
to matter (0.130 vs 0.131 s per mini step).

The ``training`` section also times the kitti preset's step with the GAN on and off, interleaved in this
process (:func:`ganvo_lite.benchmarks.training.gan_cost`); the JSON repeats those two medians and their
ratio under ``gan_cost``.
"""
from __future__ import annotations

import argparse
import datetime
import importlib
import json
import os
import platform
from pathlib import Path

from ..benchmarks import SECTIONS
from ..config import COUNT, NON_NEGATIVE, ConfigError, check_device


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--sections", default=",".join(SECTIONS),
                   help=f"comma-separated subset of {','.join(SECTIONS)} (default: all)")
    p.add_argument("--device", default="auto", help="cpu, cuda, or auto (cuda when available)")
    p.add_argument("--repeats", type=int, default=10, help="timed repetitions per measurement")
    p.add_argument("--threads", type=int, default=2, help="torch CPU threads (default 2, the course machines)")
    p.add_argument("--quick", action="store_true", help="small workloads (a smoke run, not for reporting)")
    p.add_argument("--json", type=Path, default=None, help="also write the rows to this JSON file")


def _load_average() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except (AttributeError, OSError):  # not on Windows
        return None


def machine_info() -> dict:
    """What the timings depend on, without the host name: CPUs, torch build and threads, platform."""
    # imported on use, not at the top: building --help must not load torch / the library
    import torch

    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    return {"cpu_count": os.cpu_count(), "cpus_usable": usable, "torch_threads": torch.get_num_threads(),
            "torch": torch.__version__, "python": platform.python_version(), "system": platform.system(),
            "machine": platform.machine(), "processor": platform.processor()}


def check_options(args: argparse.Namespace) -> list[str]:
    """The chosen sections; a one-line ``ConfigError`` for an option out of range or an unknown section."""
    COUNT.check("--repeats", args.repeats)
    NON_NEGATIVE.check("--threads", args.threads)
    check_device("--device", args.device)
    names = [s.strip() for s in args.sections.split(",") if s.strip()]
    unknown = sorted(set(names) - set(SECTIONS))
    if unknown or not names:
        raise ConfigError(f"--sections: unknown section(s) {unknown or args.sections!r}; choose from "
                          f"{','.join(SECTIONS)}")
    return names


def run(args: argparse.Namespace) -> int:
    names = check_options(args)
    # imported on use, not at the top: building --help must not load torch / the library
    import torch

    from ..benchmarks import BenchContext, format_table
    from ..fileio import atomic_write
    from ..runtime import configure_torch, tune_cpu_allocator

    malloc_tuned = tune_cpu_allocator()
    started = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    load_start = _load_average()
    if args.device == "auto":
        device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    else:
        device = torch.device(args.device)
    configure_torch(args.threads, flush_denormal=True)
    ctx = BenchContext(device=device, repeats=args.repeats, threads=args.threads, quick=args.quick)
    rows: list[dict] = []
    for name in names:
        module = importlib.import_module(f"ganvo_lite.benchmarks.{name}")
        rows.extend(dict(section=name, **row) for row in module.run(ctx))
    print(format_table(rows))
    report = {
        "timestamp": started,
        "finished": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "device": str(device),
        "device_name": torch.cuda.get_device_name(device) if device.type == "cuda" else platform.processor(),
        "torch": torch.__version__,
        "threads": args.threads,
        "repeats": args.repeats,
        "quick": args.quick,
        # glibc malloc thresholds fixed by this command (ganvo_lite.runtime); False: library defaults
        "malloc_tuned": malloc_tuned,
        "machine": machine_info(),
        "load_average": {"start": load_start, "end": _load_average()},  # 1, 5, 15 min
        "rows": rows,
    }
    gan = {r["gan_cost"]: r for r in rows if "gan_cost" in r}
    if gan:  # side by side in this process: the kitti step with and without the GAN (ms per step)
        report["gan_cost"] = {"on_ms": gan["on"]["median_ms"], "off_ms": gan["off"]["median_ms"],
                              "ratio": gan["ratio"]["value"], "name_on": gan["on"]["name"]}
    text = json.dumps(report, indent=2)
    if args.json is not None:
        with atomic_write(args.json, "w") as f:
            f.write(text)
    else:
        print(text)
    return 0
