"""Benchmark harness behind ``python -m ganvo_lite bench``.

Each section is a module ``ganvo_lite.benchmarks.<name>`` with ``run(ctx: BenchContext) -> list[dict]``;
every row carries ``section``, ``name`` and either timing fields from :func:`time_call` or plain values
(``value`` + ``unit``). Timings are medians over repeats, never single runs.
"""
from __future__ import annotations

import statistics
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

if TYPE_CHECKING:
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
        # imported here: ``bench --help`` imports this package for SECTIONS and must not load torch
        import torch

        torch.cuda.synchronize(device)


def time_once(fn: Callable[[], object], device: torch.device) -> float:
    """Wall time of one ``fn()`` in milliseconds (the device synchronised before the clock stops)."""
    t0 = time.perf_counter()
    fn()
    _sync(device)
    return (time.perf_counter() - t0) * 1e3


def timing_stats(times: list[float]) -> dict:
    """The timing fields of a row: median / min / max of ``times`` (ms) and their number."""
    return {"median_ms": statistics.median(times), "min_ms": min(times), "max_ms": max(times),
            "repeats": len(times)}


def time_call(fn: Callable[[], object], ctx: BenchContext, repeats: int | None = None) -> dict:
    """Median / min / max wall time of ``fn()`` in milliseconds over ``repeats`` runs after warm-up."""
    repeats = ctx.repeats if repeats is None else repeats
    for _ in range(ctx.warmup):
        fn()
    _sync(ctx.device)
    return timing_stats([time_once(fn, ctx.device) for _ in range(repeats)])


def format_table(rows: list[dict]) -> str:
    """Rows as an aligned text table: section, name, median/min/max ms or value + unit.

    Every column is as wide as its longest cell (header included), so no cell overflows into the next.
    """
    header = ["section", "name", "median", "min", "max", "unit"]
    cells = [header]
    for r in rows:
        if "median_ms" in r:
            cells.append([r["section"], r["name"], f"{r['median_ms']:.2f}", f"{r['min_ms']:.2f}",
                          f"{r['max_ms']:.2f}", "ms"])
        else:
            value = r["value"]
            text = f"{value:.4g}" if isinstance(value, float) else str(value)
            cells.append([r["section"], r["name"], text, "", "", r.get("unit", "")])
    widths = [max(len(c[i]) for c in cells) for i in range(len(header))]
    left = {0, 1, 5}  # text columns; numbers are right-aligned
    return "\n".join("  ".join(c.ljust(w) if i in left else c.rjust(w) for i, (c, w) in enumerate(zip(row, widths)))
                     .rstrip() for row in cells)
