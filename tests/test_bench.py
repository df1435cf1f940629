"""Smoke test of ``python -m ganvo_lite bench --quick``: every section runs and reports well-formed rows."""
import json
import math
import os
import platform
import subprocess
import sys

from ganvo_lite.benchmarks import SECTIONS
from ganvo_lite.paths import REPO_ROOT

TIMING_KEYS = {"median_ms", "min_ms", "max_ms", "repeats"}


def _check_row(row):
    assert row["section"] in SECTIONS and isinstance(row["name"], str) and row["name"]
    if "median_ms" in row:
        assert TIMING_KEYS <= set(row)
        assert 0 <= row["min_ms"] <= row["median_ms"] <= row["max_ms"] and math.isfinite(row["max_ms"])
        assert row["repeats"] == 1
    else:
        assert {"value", "unit"} <= set(row), row
        assert isinstance(row["unit"], str) and row["unit"]
        if isinstance(row["value"], (int, float)):
            assert math.isfinite(row["value"]) and row["value"] >= 0, row


def test_bench_quick_json(tmp_path):
    out = tmp_path / "bench.json"
    env = dict(os.environ, TQDM_DISABLE="1")
    proc = subprocess.run([sys.executable, "-m", "ganvo_lite", "bench", "--quick", "--repeats", "1",
                           "--json", str(out)], cwd=REPO_ROOT, env=env, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(out.read_text())
    assert {"device", "device_name", "torch", "threads", "repeats", "malloc_tuned", "rows"} <= set(report)
    assert report["malloc_tuned"] is (sys.platform.startswith("linux") and platform.libc_ver()[0] == "glibc")
    assert report["device"] in ("cpu", "cuda") or report["device"].startswith("cuda")
    assert report["repeats"] == 1
    rows = report["rows"]
    for section in SECTIONS:
        got = [r for r in rows if r["section"] == section]
        assert got, f"section {section!r} produced no rows"
    for row in rows:
        _check_row(row)
    # the printed table has one line per row plus the header
    assert sum(1 for ln in proc.stdout.splitlines() if ln.split()[:1] and ln.split()[0] in SECTIONS) == len(rows)
    # the data section's throughput rows are in snippets/s, prepared and raw, 0 and 2 workers
    data_names = {r["name"]: r["unit"] for r in rows if r["section"] == "data"}
    for workers in (0, 2):
        assert data_names[f"PreparedSnippetDataset 128x416, workers={workers}"] == "snippets/s"
        assert data_names[f"SnippetDataset raw 375x1242 (resize), workers={workers}"] == "snippets/s"
