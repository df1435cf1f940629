"""The course's structure, read from the notebook files (no kernel): every exercise has a hint, every
solutions notebook a notebook links to exists and checks its answers, every chapter ends with a summary
that points to the next one, and the notebooks use the one check helper.

The solutions notebooks themselves are executed by nbval (``notebooks/solutions/*.ipynb`` are collected
with the other notebooks), where each answer is compared with a library function.
"""
import json
import re
from pathlib import Path

import pytest

NB_DIR = Path(__file__).resolve().parents[1] / "notebooks"
CHAPTERS = sorted(NB_DIR.glob("0[0-7]_*.ipynb"))


def _cells(path):
    return json.loads(path.read_text())["cells"]


def _source(cell):
    return "".join(cell["source"])


def test_there_are_eight_chapters():
    assert [p.name[:2] for p in CHAPTERS] == [f"{i:02d}" for i in range(8)]


@pytest.mark.parametrize("path", CHAPTERS[:7], ids=lambda p: p.name[:2])
def test_every_exercise_has_a_hint(path):
    md = [_source(c) for c in _cells(path) if c["cell_type"] == "markdown"]
    text = next(s for s in md if "## Exercises" in s).split("## Exercises", 1)[1]
    items = re.split(r"\n(?=\d+\. )", "\n" + text.split("\n## ", 1)[0])
    items = [it for it in items if re.match(r"\s*\d+\. ", it)]
    assert len(items) >= 4, f"{path.name}: {len(items)} exercises"
    for it in items:
        assert "<details><summary>Hint</summary>" in it and "</details>" in it, f"{path.name}: no hint in {it[:60]!r}"


@pytest.mark.parametrize("path", CHAPTERS, ids=lambda p: p.name[:2])
def test_solutions_links_exist_and_solutions_check_their_answers(path):
    text = "\n".join(_source(c) for c in _cells(path))
    for link in set(re.findall(r"\(solutions/(\d\d_solutions\.ipynb)\)", text)):
        sol = NB_DIR / "solutions" / link
        assert sol.is_file(), f"{path.name} links to a missing {sol}"
        code = [_source(c) for c in _cells(sol) if c["cell_type"] == "code"]
        checks = [s for s in code if "cmp(" in s or "assert " in s]
        assert len(checks) >= len(code) - 1, f"{link}: a solution cell without a check"


@pytest.mark.parametrize("path", CHAPTERS, ids=lambda p: p.name[:2])
def test_chapter_ends_with_a_summary_pointing_on(path):
    last = _source(_cells(path)[-1])
    assert last.startswith("## Summary"), f"{path.name} does not end with a summary"
    if path != CHAPTERS[-1]:
        nxt = CHAPTERS[CHAPTERS.index(path) + 1].name
        assert f"({nxt})" in last, f"{path.name}: the summary does not point to {nxt}"


@pytest.mark.parametrize("path", CHAPTERS + sorted((NB_DIR / "solutions").glob("*.ipynb")), ids=lambda p: p.stem)
def test_one_check_helper_and_one_way_to_read_the_mini_flag(path):
    code = "\n".join(_source(c) for c in _cells(path) if c["cell_type"] == "code")
    assert "def cmp(" not in code, f"{path.name} defines its own cmp (use ganvo_lite.checks.cmp)"
    assert 'environ.get("GANVO_MINI"' not in code, f"{path.name} parses GANVO_MINI (use paths.is_mini_run)"
    if "cmp(" in code:
        assert "from ganvo_lite.checks import cmp" in code
