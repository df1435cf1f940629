"""The course's structure, read from the notebook files (no kernel): every exercise has a hint and a worked
solution (a "## Exercise N" section of the chapter's solutions notebook, with code and an answer), every
solutions notebook a notebook links to exists and checks its answers, every chapter ends with a summary
that points to the next one, and the notebooks use the one check helper.

The solutions notebooks themselves are executed by nbval (``notebooks/solutions/*.ipynb`` are collected
with the other notebooks), where each answer is compared with a library function or an analytic value.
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


def _exercises_text(path):
    """The chapter's "## Exercises" section (up to the next "## " heading)."""
    md = [_source(c) for c in _cells(path) if c["cell_type"] == "markdown"]
    return next(s for s in md if "## Exercises" in s).split("## Exercises", 1)[1].split("\n## ", 1)[0]


def _exercise_items(path):
    """``{number: text}`` of the numbered exercise list of a chapter."""
    items = re.split(r"\n(?=\d+\. )", "\n" + _exercises_text(path))
    return {int(it.split(".", 1)[0]): it for it in (i.strip() for i in items) if re.match(r"\d+\. ", it)}


def _solution_sections(path):
    """``{N: [cells]}`` of a solutions notebook: the cells from its "## Exercise N" heading to the next heading."""
    sections, current = {}, None
    for cell in _cells(path):
        heading = re.match(r"#{2,3} Exercise (\d+)\b", _source(cell)) if cell["cell_type"] == "markdown" else None
        if heading:
            current = int(heading.group(1))
            assert current not in sections, f"{path.name}: two sections for exercise {current}"
            sections[current] = [cell]
        elif cell["cell_type"] == "markdown" and _source(cell).startswith("#"):
            current = None                                  # another heading ends the section
        elif current is not None:
            sections[current].append(cell)
    return sections


@pytest.mark.parametrize("path", CHAPTERS, ids=lambda p: p.name[:2])
def test_every_exercise_has_a_hint(path):
    items = _exercise_items(path)
    assert len(items) >= 4, f"{path.name}: {len(items)} exercises"
    assert sorted(items) == list(range(1, len(items) + 1)), f"{path.name}: exercises numbered {sorted(items)}"
    for it in items.values():
        assert "<details><summary>Hint</summary>" in it and "</details>" in it, f"{path.name}: no hint in {it[:60]!r}"


@pytest.mark.parametrize("path", CHAPTERS, ids=lambda p: p.name[:2])
def test_every_exercise_has_a_worked_solution(path):
    link = f"solutions/{path.name[:2]}_solutions.ipynb"
    assert f"({link})" in _exercises_text(path), f"{path.name}: the exercises do not link {link}"
    sections = _solution_sections(NB_DIR / link)
    assert sorted(sections) == sorted(_exercise_items(path)), \
        f"{link}: solutions of exercises {sorted(sections)}, the chapter has {sorted(_exercise_items(path))}"
    for n, cells in sections.items():
        assert any(c["cell_type"] == "code" for c in cells), f"{link}: exercise {n} has no code"
        assert any(c["cell_type"] == "markdown" and _source(c).startswith("**Answer") for c in cells), \
            f"{link}: exercise {n} has no answer (a markdown cell starting with **Answer)"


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
