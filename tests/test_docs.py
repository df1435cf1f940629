"""Product files cite no issue numbers and no design notes that are missing; the results tables and the
timing recorder behave on hand cases; the docs tools are pinned."""
from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import pytest

from ganvo_lite import results
from ganvo_lite.paths import REPO_ROOT

ISSUE_REF = re.compile(r"\bissues? #?\d+", re.I)
GENERATED_DOCS = ("docs/_build", "docs/_autosummary", "docs/notebooks")  # built or copied, not sources


def product_files(root: Path = REPO_ROOT) -> list[Path]:
    """The files a reader gets: the package, the notebooks, the README, the data READMEs and notes, the docs."""
    files = [*root.glob("ganvo_lite/**/*.py"), *root.glob("notebooks/**/*.ipynb"), root / "README.md",
             *root.glob("data/**/README.md"), *root.glob("data/results/*.json")]
    files += [p for p in root.glob("docs/**/*") if p.is_file() and p.suffix in (".md", ".py", ".rst", ".txt")
              and not any(p.relative_to(root).as_posix().startswith(g) for g in GENERATED_DOCS)]
    return [p for p in files if p.is_file() and ".ipynb_checkpoints" not in p.parts
            and "data/mini" not in p.as_posix()]


def issue_refs(text: str) -> list[str]:
    return ISSUE_REF.findall(text)


def unresolved_design_refs(path: Path, text: str, root: Path = REPO_ROOT) -> list[str]:
    """Mentions of ``design.md`` that do not name a file that exists: ``docs/design.md`` from anywhere,
    or a plain ``design.md`` from a file in ``docs/`` itself."""
    bad = []
    for m in re.finditer(r"([\w./-]*)design\.md", text):
        ref = m.group(0)
        here = path.parent if path.parent.name == "docs" else root
        if not (here / ref).is_file() and not (root / ref).is_file():
            bad.append(ref)
    return bad


def test_the_scanners_find_what_they_should():
    word = "issue"   # spelt apart so that this file does not itself cite tracker numbers
    assert issue_refs(f"all three {word} 11; see {word.title()} #12 and {word}s 3") == [
        f"{word} 11", f"{word.title()} #12", f"{word}s 3"]
    assert issue_refs("an issue tracker, 11 issues, tissue 4") == []
    docs = REPO_ROOT / "docs" / "x.md"
    code = REPO_ROOT / "ganvo_lite" / "x.py"
    assert unresolved_design_refs(code, "see design.md section 3") == ["design.md"]
    assert unresolved_design_refs(code, "see ``docs/design.md`` section 3") == []
    assert unresolved_design_refs(docs, "[notes](design.md)") == []
    assert unresolved_design_refs(code, "docs/old_design.md") == ["docs/old_design.md"]


def _offenders(check) -> list[str]:
    out = []
    for p in product_files():
        text = p.read_text(encoding="utf-8", errors="replace")
        found = check(p, text)
        if found:
            out.append(f"{p.relative_to(REPO_ROOT)}: {sorted(set(found))}")
    return out


def test_no_product_file_names_an_issue_number():
    offenders = _offenders(lambda p, text: issue_refs(text))
    assert not offenders, "say what and why instead of citing the tracker:\n" + "\n".join(offenders)


def test_every_design_note_reference_resolves():
    files = product_files() + [p for p in (REPO_ROOT / "tests").glob("*.py") if p.name != "test_docs.py"]
    offenders = [f"{p.relative_to(REPO_ROOT)}: {refs}" for p in files
                 if (refs := unresolved_design_refs(p, p.read_text(encoding="utf-8", errors="replace")))]
    assert not offenders, "\n".join(offenders)


def test_render_regions_replaces_only_marked_bodies():
    text = "a\n<!-- results:x -->\nold\nlines\n<!-- /results:x -->\nb <!-- results:y -->\n<!-- /results:y -->\n"
    out = results.render_regions(text, {"x": "NEW", "y": "| t |\n"})
    assert out == "a\n<!-- results:x -->\nNEW\n<!-- /results:x -->\nb <!-- results:y -->\n| t |\n<!-- /results:y -->\n"
    assert results.render_regions(out, {"x": "NEW", "y": "| t |"}) == out          # idempotent
    with pytest.raises(ValueError, match="unbalanced"):
        results.render_regions("<!-- results:x -->\nno end\n", {"x": "t"})
    with pytest.raises(KeyError, match="no results table"):
        results.table("nonexistent")


def test_ablation_table_means_and_sds_by_hand(tmp_path):
    runs = [dict(data="mini", variant="v", seed=s, steps=1000, abs_rel=a, a1=0.5, yaw_corr=0.9, ate=0.04,
                 heading_drift_pct_09=d9, heading_drift_pct_10=10.0)
            for s, a, d9 in ((0, 0.20, 5.0), (1, 0.24, 30.0), (2, 0.22, 20.0))]
    (tmp_path / "ablation.json").write_text(json.dumps({"labels": {"v": "a variant"}, "runs": runs}))
    row = results.table("ablation", tmp_path).splitlines()[2]
    # mean 0.22, sample sd 0.02; worst drift per run max(d9, 10) = 10, 30, 20 -> 20 ± 10
    assert row == "| mini | `v`: a variant | 0-2 | 0.220 ± 0.020 | 0.500 ± 0.000 | 0.90 ± 0.00 | 0.0400 ± 0.0000 | 20 ± 10 |"


def test_record_timings_reads_pytest_output():
    sys.path.insert(0, str(REPO_ROOT / "docs"))
    try:
        from record_timings import parse_pytest_log
    finally:
        sys.path.remove(str(REPO_ROOT / "docs"))
    log = ("============ slowest 3 durations ============\n"
           "120.50s call     tests/test_learning.py::test_learns\n"
           "75.20s call     tests/test_kitti_preset_short.py::test_short\n"
           "0.50s setup    tests/test_cli.py::test_x\n"
           "====== 526 passed, 7 skipped, 3 warnings in 343.21s (0:05:43) ======\n"
           "...\n"
           "============ 215 passed in 171.00s (0:02:51) ============\n")
    got = parse_pytest_log(log, slowest=2)
    assert got == {"tests_s": 343.2, "passed": 526, "skipped": 7, "notebooks_s": 171.0, "notebook_cells": 215,
                   "slowest": [{"test": "tests/test_learning.py::test_learns", "s": 120.5},
                               {"test": "tests/test_kitti_preset_short.py::test_short", "s": 75.2}]}


def test_results_module_examples_hold():
    import doctest

    outcome = doctest.testmod(results, optionflags=doctest.ELLIPSIS)
    assert outcome.attempted >= 3 and outcome.failed == 0


def test_docs_tools_are_pinned():
    lines = [ln.split("#")[0].strip() for ln in (REPO_ROOT / "docs" / "requirements.txt").read_text().splitlines()]
    reqs = [ln for ln in lines if ln]
    assert {r.split("==")[0].lower() for r in reqs} >= {"sphinx", "myst-nb"}
    assert all(re.fullmatch(r"[\w.-]+==[\w.]+", r) for r in reqs), reqs


def test_upsampling_table_keeps_the_steps_every_run_reached(tmp_path):
    def entry(steps):
        return {"settings": {}, "steps": {str(s): {"abs_rel": 0.1 + s / 1e5, "a1": 0.9, "road_roughness": s / 1e5,
                                                 "road_roughness_gt": 0.0006} for s in steps}}
    curves = {"runs": {"long_gan_s0": entry([1000, 3000, 5000]), "long_nearest_s0": entry([1000, 5000]),
                       "long_nogan_s0": entry([1000, 5000, 10000])}}
    (tmp_path / "learning_curves.json").write_text(json.dumps(curves))
    rows = results.table("upsampling", tmp_path).splitlines()[2:]
    # step 3000 is not a curve step, 10000 not reached by every run: two steps x three runs
    assert [r.split(" | ")[2] for r in rows] == ["1000"] * 3 + ["5000"] * 3
    assert rows[3] == "| `long_gan_s0` | transposed 4x4 (paper), GAN on | 5000 | 0.150 | 0.900 | 0.050 | 0.0006 |"
    line = results.table("upsampling-line", tmp_path)
    assert line.startswith("Step 5000, seed 0 — transposed 4x4 (paper), GAN on: road roughness 0.050, abs_rel 0.150; ")
    assert line.endswith("(ground truth: 0.0006).") and line.count("road roughness") == 3


def test_targets_table_marks_each_bound_and_needs_both_routes(tmp_path):
    def route(ate, t_err):
        return {"ate_over_prior": ate, "yaw_corr": 0.99, "worst_drift_pct": 4.0, "t_err": t_err, "r_err": 2.0}
    committed = {"abs_rel": 0.15, "a1": 0.80, "09": route(0.5, 7.0), "10": route(0.7, 8.0)}
    other = {"abs_rel": 0.2, "a1": 0.9, "09": route(0.5, 9.0), "10": route(0.5, 1.0)}
    curves = {"runs": {"long_gan_s0": {"steps": {"20000": committed}},
                       "long_gan_s1": {"steps": {"10000": other}}}}           # not at the target step: no column
    (tmp_path / "learning_curves.json").write_text(json.dumps(curves))
    rows = results.table("targets", tmp_path).splitlines()
    assert rows[0].count("|") == 4                                              # measure, target, one run
    cells = {r.split(" | ")[0].strip("| "): r.split(" | ")[2].rstrip(" |") for r in rows[2:]}
    assert cells["abs_rel"] == "0.150 (met)"                                    # the bound itself meets
    assert cells["a1"] == "0.800 (missed)"
    assert cells["5-frame ATE / straight prior"] == "0.50 / 0.70 (missed)"      # one route over the bound
    assert cells["t_err (%)"] == "7.0 / 8.0 (met)" and cells["r_err (deg/100 m)"] == "2.0 / 2.0 (met)"
    line = results.table("targets-line", tmp_path)
    assert "meets abs_rel, yaw correlation" in line and "a1 0.800 (target >= 0.82)" in line
