"""``ganvo_lite.runtime.tune_cpu_allocator``: the glibc malloc thresholds the command line fixes.

Only ``bench`` applies it (no process-wide setting where it was not measured to matter).
The behaviour it exists for is checked directly, by counting minor page faults (not by timing): the
benchmark's loop of ``inverse_warp_fused`` calls (the warp training uses; batch 4, 128x416) re-faults
its multi-MB temporaries on every call under glibc's default thresholds in most processes (measured:
1271-1424 faults per call) and hardly at all once they are fixed (0.03-60 per call).
"""
import os
import platform
import subprocess
import sys

from ganvo_lite.runtime import tune_cpu_allocator

GLIBC = sys.platform.startswith("linux") and platform.libc_ver()[0] == "glibc"

PROBE = """
import resource
from ganvo_lite.runtime import tune_cpu_allocator
tuned = tune_cpu_allocator()
import torch
from ganvo_lite import geometry
torch.set_num_threads(2)
g = torch.Generator().manual_seed(0)
src = torch.rand(4, 3, 128, 416, generator=g)
depth = 1 + 79 * torch.rand(4, 1, 128, 416, generator=g)
T = geometry.pose_vec_to_mat(0.02 * torch.randn(4, 6, generator=g))
K = torch.tensor([[241.0, 0, 207.5], [0, 142.0, 63.5], [0, 0, 1]])
with torch.no_grad():
    for _ in range(5):
        geometry.inverse_warp_fused(src, depth, T, K)
    f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(30):
        geometry.inverse_warp_fused(src, depth, T, K)
print(tuned, (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0) / 30)
"""


def _probe(env_value: str) -> tuple[bool, float]:
    env = dict(os.environ, GANVO_MALLOC_TUNING=env_value)
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    tuned, per_call = out.stdout.split()
    return tuned == "True", float(per_call)


def test_tuning_is_applied_on_glibc_and_can_be_disabled(monkeypatch):
    """Tuned, the warp loop does not re-fault its temporaries (measured 0.03-60 faults per call; ~1200 is
    one call's working set). Untuned, a process falls into the re-faulting mode or not depending on its
    heap layout (measured: 1271-1424 faults per call in most processes, 21 in one of five), so the untuned
    probe cannot be required to fault: it is run to show the contrast and reported."""
    monkeypatch.setenv("GANVO_MALLOC_TUNING", "0")
    assert tune_cpu_allocator() is False
    tuned, tuned_faults = _probe("1")
    assert tuned is GLIBC
    untuned, default_faults = _probe("0")
    assert untuned is False
    if GLIBC:
        assert tuned_faults < 150, (tuned_faults, default_faults)
        print(f"minor page faults per warp call: tuned {tuned_faults:.1f}, glibc defaults {default_faults:.1f}")


def test_only_bench_tunes_malloc(monkeypatch, tmp_path):
    """Other commands leave glibc's malloc alone (for training it was measured not to matter)."""
    import ganvo_lite.runtime as runtime
    from ganvo_lite.__main__ import main

    calls = []
    monkeypatch.setattr(runtime, "tune_cpu_allocator", lambda: calls.append(1) or True)
    assert main(["train", "--out", str(tmp_path), "--resume"]) == 1   # fails after parsing: no checkpoint
    assert calls == []


def test_max_threads_caps_the_thread_count(monkeypatch):
    """``GANVO_MAX_THREADS`` caps configure_torch's threads (several jobs side by side on one machine)."""
    import pytest
    import torch

    from ganvo_lite.errors import ConfigError
    from ganvo_lite.runtime import configure_torch, max_threads

    before = torch.get_num_threads()
    try:
        monkeypatch.setenv("GANVO_MAX_THREADS", "1")
        configure_torch(threads=2)
        assert torch.get_num_threads() == 1
        configure_torch(threads=0)          # torch's default would be every core: the cap instead
        assert torch.get_num_threads() == 1
        monkeypatch.setenv("GANVO_MAX_THREADS", "3")
        configure_torch(threads=2)          # below the cap: as asked
        assert torch.get_num_threads() == 2
        monkeypatch.delenv("GANVO_MAX_THREADS")
        assert max_threads() is None
        for bad in ("0", "-2", "two"):
            monkeypatch.setenv("GANVO_MAX_THREADS", bad)
            with pytest.raises(ConfigError, match="GANVO_MAX_THREADS"):
                configure_torch(threads=2)
    finally:
        torch.set_num_threads(before)
