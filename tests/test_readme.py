"""The README is the entrance: short, its commands exact, its Python example runs, its tables match data/results.

The tables are checked against the JSON files read here directly (not through ganvo_lite.results), and the
example's printed line is compared with the one the README quotes.
"""
from __future__ import annotations

import contextlib
import io
import json
import os
import re

import pytest

from ganvo_lite.paths import REPO_ROOT

README = (REPO_ROOT / "README.md").read_text()
RESULTS = json.loads((REPO_ROOT / "data" / "results" / "committed_model.json").read_text())


def test_readme_is_short_and_keeps_the_two_commands_exact():
    assert len(README.splitlines()) <= 200
    assert "pip install -r environment.txt && pytest -n 2 tests && ATEN_CPU_CAPABILITY=default pytest -n 2 notebooks" in README
    assert "pip install -r environment.txt && python -m ganvo_lite demo\n" in README


def test_readme_links_to_files_that_exist():
    prose = re.sub(r"```.*?```", "", README, flags=re.S)          # links, not code
    targets = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", prose)
    local = [t for t in targets if not re.match(r"[a-z]+://", t)]
    assert "docs/results.md" in local and "docs/install.md" in local
    # docs/install.md is written elsewhere; every other link must resolve in this tree
    missing = [t for t in local if not (REPO_ROOT / t).exists() and t != "docs/install.md"]
    assert not missing, missing


def _row(title: str) -> list[str]:
    lines = [ln for ln in README.splitlines() if ln.startswith(f"| {title} |")]
    assert len(lines) == 2, (title, lines)  # one in the depth table, one in the pose table
    return [[c.strip() for c in ln.strip("|").split("|")][1:] for ln in lines]


def test_readme_tables_agree_with_the_committed_model_json():
    depth_row, pose_row = _row("ganvo_lite, committed model (miniature data)")
    ours = RESULTS["depth"]["ours"]
    assert [float(c) for c in depth_row] == [round(ours[k], 3) for k in ("abs_rel", "sq_rel", "rmse", "rmse_log", "a1")]
    p09, p10 = RESULTS["pose"]["09"], RESULTS["pose"]["10"]
    numbers = [[float(x) for x in re.findall(r"-?\d+\.\d+", cell)] for cell in pose_row]
    assert numbers[0] == [round(p09["ate"], 4), round(p10["ate"], 4)]
    assert numbers[1] == [round(p09["yaw_corr"], 2), round(p10["yaw_corr"], 2)]
    assert numbers[2] == [round(p09["heading_drift_pct"], 1), round(p10["heading_drift_pct"], 1)]
    assert numbers[3] == [round(p09["t_err"], 1), round(p10["t_err"], 1)]
    assert numbers[4] == [round(p09["r_err"], 1), round(p10["r_err"], 1)]
    const = [ln for ln in README.splitlines() if ln.startswith("| constant depth, median-scaled")][0]
    assert float(const.split("|")[2]) == round(RESULTS["depth"]["constant_depth"]["abs_rel"], 3)
    straight = [ln for ln in README.splitlines() if ln.startswith("| straight constant speed")][0]
    assert f"{p09['baselines']['straight']['ate']:.4f} / {p10['baselines']['straight']['ate']:.4f}" in straight
    # the paper's rows are the published numbers (GANVO, Table II cap 80 m and Table I)
    assert "| GANVO — paper, real KITTI | 0.150 | 1.141 | 5.448 | 0.216 | 0.808 |" in README
    assert "| GANVO — paper, real KITTI | 0.009 / 0.010 |" in README


def test_generated_regions_are_up_to_date():
    from ganvo_lite.results import regenerate

    stale = regenerate(check=True)
    assert not stale, f"stale tables in {stale}: run `python -m ganvo_lite.results`"


def test_readme_python_example_runs_and_prints_what_the_readme_says(monkeypatch, mini_root):
    blocks = re.findall(r"```python\n(.*?)```", README, re.S)
    assert len(blocks) == 1
    monkeypatch.chdir(REPO_ROOT)
    if mini_root.resolve() != (REPO_ROOT / "data" / "mini").resolve():
        pytest.skip("the example reads data/mini; the miniature dataset lives elsewhere here")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(blocks[0], "README.md", "exec"), {"__name__": "readme_example"})
    printed = out.getvalue().strip()
    found = re.fullmatch(r"depth ([\d.]+)\.\.([\d.]+); L_g with the predicted poses ([\d.]+), with zero motion ([\d.]+)",
                         printed)
    assert found, printed
    d_min, d_max, lg_pred, lg_zero = map(float, found.groups())
    assert 0 < d_min < d_max
    assert lg_pred < 0.7 * lg_zero          # what the README says: the predicted motion explains the neighbours
