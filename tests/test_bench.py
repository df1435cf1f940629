"""Smoke test of ``python -m ganvo_lite bench --quick``: every section runs and reports well-formed rows."""
import datetime
import json
import math
import os
import platform
import socket
import subprocess
import sys

import pytest
import torch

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


def _check_columns(lines):
    """Each row's median (or value) ends where the header's "median" ends: no cell pushes the next."""
    end = lines[0].index("median") + len("median")
    for ln in lines[1:]:
        assert ln[end - 1] != " " and (len(ln) == end or ln[end] == " "), ln


def test_table_columns_fit_their_longest_cell():
    from ganvo_lite.benchmarks import format_table

    long_name = "a very long benchmark name " * 3
    rows = [{"section": "warp", "name": "short", "median_ms": 2.345, "min_ms": 2.0, "max_ms": 12345.678, "repeats": 3},
            {"section": "training", "name": long_name, "value": 123456.789, "unit": "snippets/s"},
            {"section": "models", "name": "params", "value": 12345678, "unit": "params"}]
    lines = format_table(rows).splitlines()
    assert len(lines) == 4
    _check_columns(lines)
    assert long_name in lines[2] and "12345678" in lines[3] and "12345.68" in lines[1]
    # the name column is as wide as the longest name, not wider
    assert lines[0].index("median") - lines[0].index("name") <= len(long_name) + 2 + len("median")


@pytest.mark.slow
def test_bench_quick_json(tmp_path):
    out = tmp_path / "bench.json"
    env = dict(os.environ, TQDM_DISABLE="1")
    proc = subprocess.run([sys.executable, "-m", "ganvo_lite", "bench", "--quick", "--repeats", "1",
                           "--json", str(out)], cwd=REPO_ROOT, env=env, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(out.read_text())
    assert {"device", "device_name", "torch", "threads", "repeats", "malloc_tuned", "rows", "timestamp",
            "machine", "load_average"} <= set(report)
    # when, and on what: an ISO-8601 time with its zone, the machine without its name, the load around the run
    stamp = datetime.datetime.fromisoformat(report["timestamp"])
    assert stamp.tzinfo is not None and abs((datetime.datetime.now(datetime.timezone.utc) - stamp).days) < 1
    machine = report["machine"]
    assert machine["cpu_count"] == os.cpu_count() and machine["torch"] == torch.__version__
    assert machine["torch_threads"] == report["threads"] == 2
    assert socket.gethostname() not in json.dumps(report)
    if hasattr(os, "getloadavg"):
        for when in ("start", "end"):
            load = report["load_average"][when]
            assert len(load) == 3 and all(x >= 0 for x in load), report["load_average"]
    assert report["malloc_tuned"] is (sys.platform.startswith("linux") and platform.libc_ver()[0] == "glibc")
    assert report["device"] in ("cpu", "cuda") or report["device"].startswith("cuda")
    assert report["repeats"] == 1
    rows = report["rows"]
    for section in SECTIONS:
        got = [r for r in rows if r["section"] == section]
        assert got, f"section {section!r} produced no rows"
    for row in rows:
        _check_row(row)
    # the printed table has one line per row plus the header, and its columns line up
    lines = [ln for ln in proc.stdout.splitlines() if ln.split()[:1] and ln.split()[0] in SECTIONS + ("section",)]
    assert len(lines) == len(rows) + 1
    _check_columns(lines)
    # the kitti step with the GAN on and off, side by side, and their ratio, in the rows and summed up
    gan = {r["gan_cost"]: r for r in rows if "gan_cost" in r}
    assert sorted(gan) == ["off", "on", "ratio"] and all(r["section"] == "training" for r in gan.values())
    assert "kitti" in gan["on"]["name"] and "GAN on" in gan["on"]["name"] and "GAN off" in gan["off"]["name"]
    assert TIMING_KEYS <= set(gan["on"]) and TIMING_KEYS <= set(gan["off"]) and gan["ratio"]["unit"] == "x"
    assert gan["ratio"]["value"] == pytest.approx(gan["on"]["median_ms"] / gan["off"]["median_ms"], rel=1e-2)
    assert report["gan_cost"] == {"on_ms": gan["on"]["median_ms"], "off_ms": gan["off"]["median_ms"],
                                  "ratio": gan["ratio"]["value"], "name_on": gan["on"]["name"]}
    assert sum(gan["ratio"]["name"] in ln for ln in lines) == 1
    # the data section's throughput rows are in snippets/s, prepared and raw, 0 and 2 workers
    data_names = {r["name"]: r["unit"] for r in rows if r["section"] == "data"}
    for workers in (0, 2):
        assert data_names[f"PreparedSnippetDataset 128x416, workers={workers}"] == "snippets/s"
        assert data_names[f"SnippetDataset raw 375x1242 (resize), workers={workers}"] == "snippets/s"
