"""The committed outputs of the chapters and solutions read as a learner reads them: no printed table longer
than ``MAX_ROWS`` lines or wider than ``MAX_CHARS`` characters (longer material belongs in a figure, a
collapsible ``<details>`` block or a file the cell names), and no text on stderr (progress bars are the
notebook kind or silenced; a warning is handled where it arises).

These read the saved ``.ipynb`` files only (no kernel), so they run in a fraction of a second.
"""
import json
from pathlib import Path

import pytest

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
PATHS = sorted(NOTEBOOKS.glob("*.ipynb")) + sorted((NOTEBOOKS / "solutions").glob("*.ipynb"))
MAX_ROWS = 15     #: lines of printed text one cell may show
MAX_CHARS = 110   #: characters per printed line (about the width of JupyterLab's default notebook column)
RICH = ("image/", "text/html", "text/markdown", "text/latex")   #: outputs a reader sees as more than plain text


def _text(value) -> str:
    return "".join(value) if isinstance(value, list) else value


def printed_blocks(nb: dict) -> list[tuple[int, str, str]]:
    """``(cell index, kind, text)`` of what each code cell prints as plain text.

    kind ``stdout`` / ``stderr``: the cell's stream outputs of that name joined (consecutive prints arrive as
    several outputs); kind ``plain``: an execute_result / display_data that has nothing but text to show
    (a widget's readable stand-in counts: a reader without a kernel sees that line).
    """
    blocks = []
    for i, cell in enumerate(nb.get("cells", [])):
        if cell.get("cell_type") != "code":
            continue
        streams = {}
        for out in cell.get("outputs", []):
            if out.get("output_type") == "stream":
                streams[out["name"]] = streams.get(out["name"], "") + _text(out.get("text", ""))
            elif out.get("output_type") in ("execute_result", "display_data"):
                data = out.get("data", {})
                if "text/plain" in data and not any(k.startswith(RICH) for k in data):
                    blocks.append((i, "plain", _text(data["text/plain"])))
        blocks += [(i, name, text) for name, text in streams.items()]
    return blocks


def violations(nb: dict, max_rows: int = MAX_ROWS, max_chars: int = MAX_CHARS) -> list[str]:
    """One message per printed block that is too long, too wide or on stderr."""
    found = []
    for i, kind, text in printed_blocks(nb):
        lines = text.rstrip("\n").split("\n")
        if kind == "stderr" and text.strip():
            found.append(f"cell {i}: text on stderr: {lines[0][:80]!r}")
        if len(lines) > max_rows:
            found.append(f"cell {i}: {len(lines)} printed lines (at most {max_rows})")
        wide = max(lines, key=len)
        if len(wide) > max_chars:
            found.append(f"cell {i}: a printed line of {len(wide)} characters (at most {max_chars}): {wide[:60]!r}...")
    return found


def _nb(*cells_outputs) -> dict:
    """A synthetic notebook: one code cell per list of outputs."""
    return {"cells": [{"cell_type": "code", "source": "", "outputs": outs} for outs in cells_outputs]}


def _stream(text, name="stdout"):
    return {"output_type": "stream", "name": name, "text": text}


def test_the_check_finds_long_wide_and_stderr_tables_and_passes_a_readable_one():
    row = "x" * MAX_CHARS + "\n"
    readable = _nb([_stream(row * 10), _stream(row * 5)])                      # 15 lines in two prints: fine
    assert violations(readable) == []
    too_long = _nb([_stream(row * 10), _stream(row * 6)])                      # 16 lines over two prints
    assert violations(too_long) == ["cell 0: 16 printed lines (at most 15)"]
    too_wide = _nb([], [_stream("ok\n" + "y" * (MAX_CHARS + 1) + "\n")])
    (msg,) = violations(too_wide)
    assert msg.startswith(f"cell 1: a printed line of {MAX_CHARS + 1} characters")
    bars = _nb([_stream("  5%|#         | 1/20\n", name="stderr")])
    assert violations(bars) == ["cell 0: text on stderr: '  5%|#         | 1/20'"]
    # a plain-text result counts, a figure's text/plain stand-in does not
    plain = {"output_type": "execute_result", "data": {"text/plain": ["{'a': 1}\n" * 20]}, "metadata": {}}
    figure = {"output_type": "display_data", "data": {"image/jpeg": "...", "text/plain": "<Figure>\n" * 20},
              "metadata": {}}
    html = {"output_type": "display_data", "data": {"text/html": "<details>...</details>",
                                                    "text/plain": "<IPython.core.display.HTML object>"}}
    assert [v.split(":")[0] for v in violations(_nb([plain], [figure, html]))] == ["cell 0"]


@pytest.mark.parametrize("path", PATHS, ids=[str(p.relative_to(NOTEBOOKS)) for p in PATHS])
def test_committed_outputs_print_no_long_or_wide_tables(path):
    nb = json.loads(path.read_text(encoding="utf-8"))
    assert any(c.get("outputs") for c in nb["cells"] if c["cell_type"] == "code"), "no committed outputs"
    assert violations(nb) == []


def test_every_chapter_and_solution_is_checked():
    assert len([p for p in PATHS if p.parent == NOTEBOOKS]) == 8 and len(PATHS) == 16
