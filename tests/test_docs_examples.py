"""docs/examples.md runs: every ```python block, in order in one namespace, prints its ```text block."""
from __future__ import annotations

import contextlib
import io
import re

import pytest
import torch

from ganvo_lite.paths import REPO_ROOT

PAGE = (REPO_ROOT / "docs" / "examples.md").read_text()
PAIRS = re.findall(r"```python\n(.*?)```\s*```text\n(.*?)```", PAGE, re.S)


def test_every_code_block_has_its_output():
    assert len(PAIRS) == PAGE.count("```python") >= 8


def test_examples_print_what_the_page_says(monkeypatch, mini_root):
    if mini_root.resolve() != (REPO_ROOT / "data" / "mini").resolve():
        pytest.skip("the examples read data/mini; the miniature dataset lives elsewhere here")
    monkeypatch.chdir(REPO_ROOT)
    torch.manual_seed(0)
    namespace = {"__name__": "docs_examples"}
    for i, (code, expected) in enumerate(PAIRS):
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            exec(compile(code, f"docs/examples.md block {i}", "exec"), namespace)
        assert out.getvalue().strip() == expected.strip(), f"block {i}:\n{code}"
