"""``python -m ganvo_lite bench``: median timings of the pieces, as a table and as JSON."""
from __future__ import annotations

import argparse
import importlib
import json
import platform
from pathlib import Path

import torch

from ..benchmarks import SECTIONS, BenchContext, format_table
from ..fileio import atomic_write


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--sections", default=",".join(SECTIONS),
                   help=f"comma-separated subset of {','.join(SECTIONS)} (default: all)")
    p.add_argument("--device", default="auto", help="cpu, cuda, or auto (cuda when available)")
    p.add_argument("--repeats", type=int, default=10, help="timed repetitions per measurement")
    p.add_argument("--threads", type=int, default=2, help="torch CPU threads (default 2, the course machines)")
    p.add_argument("--quick", action="store_true", help="small workloads (a smoke run, not for reporting)")
    p.add_argument("--json", type=Path, default=None, help="also write the rows to this JSON file")


def run(args: argparse.Namespace) -> int:
    if args.device == "auto":
        device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    else:
        device = torch.device(args.device)
    torch.set_num_threads(args.threads)
    ctx = BenchContext(device=device, repeats=args.repeats, threads=args.threads, quick=args.quick)
    names = [s.strip() for s in args.sections.split(",") if s.strip()]
    unknown = sorted(set(names) - set(SECTIONS))
    if unknown:
        raise SystemExit(f"bench: unknown section(s) {unknown}; choose from {list(SECTIONS)}")
    rows: list[dict] = []
    for name in names:
        module = importlib.import_module(f"ganvo_lite.benchmarks.{name}")
        rows.extend(dict(section=name, **row) for row in module.run(ctx))
    print(format_table(rows))
    report = {
        "device": str(device),
        "device_name": torch.cuda.get_device_name(device) if device.type == "cuda" else platform.processor(),
        "torch": torch.__version__,
        "threads": args.threads,
        "repeats": args.repeats,
        # glibc malloc thresholds fixed by the command line (ganvo_lite.runtime); False: library defaults
        "malloc_tuned": bool(getattr(args, "malloc_tuned", False)),
        "rows": rows,
    }
    text = json.dumps(report, indent=2)
    if args.json is not None:
        with atomic_write(args.json, "w") as f:
            f.write(text)
    else:
        print(text)
    return 0
