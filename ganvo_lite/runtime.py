"""Process-level settings, applied where a run starts (the command line), never by constructing an object.

:func:`configure_torch` sets torch's CPU thread count and flush-denormal mode: ``train`` and ``demo``
call it with the config's ``train.threads``; tests and notebooks call it themselves when they want it.
The environment variable ``GANVO_MAX_THREADS`` caps that thread count, for running several jobs side by side
on one machine (two trainings, or the parallel test run, which sets it to each worker's share of the CPUs):
torch's threads spin while they wait for each other, so two 2-thread jobs on 2 cores run far slower than two
1-thread jobs.
:func:`tune_cpu_allocator` fixes glibc's malloc thresholds; only ``bench`` applies it (below).

CPU tensors of a few MB are allocated with glibc's ``malloc``. By default glibc gives freed memory at
the top of its heap back to the operating system once more than about twice the largest recently freed
block is free, and the next allocation of that size faults every 4 KiB page back in. A loop that
allocates and frees the same few multi-MB tensors (a benchmark, an evaluation pass) can fall into that
pattern or not, depending on the heap's layout: measured on the course machines, ``inverse_warp`` at
batch 4, 128x416 took either ~2.4 ms (0 page faults per call) or ~4.2 ms (~1200 page faults per call)
from one process to the next. Fixing glibc's two thresholds removes the second mode. This is the
no-dependency version of PyTorch's usual CPU advice (use jemalloc or tcmalloc); it is a process-wide
setting, applied only by ``bench``, where it was measured to matter; for training it was measured not to
(mini step 0.130 vs 0.131 s). Set ``GANVO_MALLOC_TUNING=0`` to leave malloc alone.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys

from .errors import ConfigError

#: glibc ``mallopt`` parameters (malloc.h)
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3

#: blocks below this come from the heap, not from a fresh mmap (glibc's own upper limit for its dynamic value)
MMAP_THRESHOLD_BYTES = 32 * 2**20
#: free memory kept at the top of the heap before any is returned to the OS
TRIM_THRESHOLD_BYTES = 256 * 2**20


def configure_torch(threads: int = 0, flush_denormal: bool = True) -> None:
    """Process-wide torch CPU settings for a run.

    Args:
        threads: torch intra-op CPU threads (``torch.set_num_threads``); 0 leaves torch's default.
            ``GANVO_MAX_THREADS`` (a positive integer), when set, caps it: ``threads`` above the cap, and
            0, give the cap.
        flush_denormal: flush subnormal floats (|x| < 1.2e-38) to zero. They appear e.g. in Adam's second
            moments of D's tiny gradients and run ~10x slower on x86 CPUs: measured 2.0 s -> 0.21 s per
            mini GAN step on 2 cores. It changes no result that matters, so the CLI always applies it.
    """
    import torch  # here, not at module level: the CLI imports this module before parsing --help

    if threads < 0:
        raise ConfigError(f"threads: {threads} is out of range; use a value >= 0 (0 = torch's default)")
    cap = max_threads()
    if cap is not None:
        threads = cap if threads == 0 else min(threads, cap)
    if threads > 0:
        torch.set_num_threads(threads)
    if flush_denormal:
        torch.set_flush_denormal(True)


def max_threads() -> int | None:
    """The thread cap from ``GANVO_MAX_THREADS``, or None when it is unset or empty.

    Raises:
        ConfigError: the value is not a positive integer.
    """
    raw = os.environ.get("GANVO_MAX_THREADS", "").strip()
    if not raw:
        return None
    try:
        cap = int(raw)
    except ValueError:
        cap = 0
    if cap < 1:
        raise ConfigError(f"GANVO_MAX_THREADS: {raw!r} is not a positive integer; unset it or give e.g. 1")
    return cap


def tune_cpu_allocator() -> bool:
    """Fix glibc's mmap / trim thresholds for this process (see the module docstring).

    Returns True when the thresholds were set; False when disabled by ``GANVO_MALLOC_TUNING=0``, or
    when the C library is not glibc (macOS, Windows, musl), where nothing is changed.
    """
    if os.environ.get("GANVO_MALLOC_TUNING", "1") == "0" or not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES) and mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES))
