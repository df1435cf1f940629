"""Benchmark harness behind ``python -m ganvo_lite bench``.

Each section is a module ``ganvo_lite.benchmarks.<name>`` with ``run(ctx: BenchContext) -> list[dict]``;
every row carries ``section``, ``name`` and either timing fields from :func:`time_call` or plain values
(``value`` + ``unit``). Timings are medians over repeats, never single runs.
"""
from __future__ import annotations

import statistics
import time
from dataclasses import dataclass
from typing import Callable

import torch

#: sections in the order they are run and printed
SECTIONS = ("warp", "models", "training", "data")


@dataclass
class BenchContext:
    device: torch.device
    repeats: int = 10     # timed repetitions per measurement (median, min and max reported)
    warmup: int = 3       # untimed calls first (allocator, oneDNN kernel selection)
    threads: int = 2      # torch intra-op threads on CPU (the course machines have 2 cores)
    quick: bool = False   # smaller workloads, for the tests of the harness itself


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def time_call(fn: Callable[[], object], ctx: BenchContext, repeats: int | None = None) -> dict:
    """Median / min / max wall time of ``fn()`` in milliseconds over ``repeats`` runs after warm-up."""
    repeats = ctx.repeats if repeats is None else repeats
    for _ in range(ctx.warmup):
        fn()
    _sync(ctx.device)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        _sync(ctx.device)
        times.append((time.perf_counter() - t0) * 1e3)
    return {"median_ms": statistics.median(times), "min_ms": min(times), "max_ms": max(times),
            "repeats": repeats}


def format_table(rows: list[dict]) -> str:
    """Rows as an aligned text table: section, name, median/min/max ms or value + unit."""
    lines = [f"{'section':<9} {'name':<52} {'median':>10} {'min':>10} {'max':>10}  unit"]
    for r in rows:
        if "median_ms" in r:
            lines.append(f"{r['section']:<9} {r['name']:<52} {r['median_ms']:>10.2f} {r['min_ms']:>10.2f}"
                         f" {r['max_ms']:>10.2f}  ms")
        else:
            value = r["value"]
            text = f"{value:>10.4g}" if isinstance(value, float) else f"{value!s:>10}"
            lines.append(f"{r['section']:<9} {r['name']:<52} {text} {'':>10} {'':>10}  {r.get('unit', '')}")
    return "\n".join(lines)
