"""Every third-party module the library, the tests and the notebooks import is covered by ``environment.txt``.

A module counts as covered when its distribution is declared there or is an installed dependency of a
declared one (read from ``importlib.metadata``; no network). Import names that differ from their
distribution's name are mapped by hand (:data:`DISTRIBUTION_OF`). This is what a fresh virtual environment
(``.ci/run``) would find out the slow way: a notebook that imports an undeclared package fails there.
"""
from __future__ import annotations

import ast
import importlib.metadata as md
import json
import re
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

#: import name -> distribution name, where they differ beyond case and -/_/. spelling
DISTRIBUTION_OF = {"cv2": "opencv-python-headless", "PIL": "pillow", "yaml": "pyyaml", "sklearn": "scikit-learn",
                   "skimage": "scikit-image"}


def normalise(name: str) -> str:
    """A distribution name in its canonical form (PEP 503: lower case, runs of -_. as one -)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def code_cells(path: Path) -> list[str]:
    """The code cells of a notebook, IPython magic and shell lines (``%...``, ``!...``) blanked out."""
    cells = json.loads(path.read_text())["cells"]
    out = []
    for cell in cells:
        if cell["cell_type"] == "code":
            lines = "".join(cell["source"]).splitlines()
            out.append("\n".join("" if line.lstrip().startswith(("%", "!")) else line for line in lines))
    return out


def imported_modules(source: str) -> set[str]:
    """Top-level names of the absolute imports in ``source`` (relative imports are the package's own)."""
    names = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def declared(requirements: str) -> set[str]:
    """Distribution names of a requirements file's lines (options such as ``-e .`` and comments skipped)."""
    names = set()
    for line in requirements.splitlines():
        line = line.split("#", 1)[0].strip()
        if line and not line.startswith("-"):
            names.add(normalise(re.match(r"[A-Za-z0-9._-]+", line).group()))
    return names


def with_dependencies(names: set[str]) -> set[str]:
    """``names`` and, recursively, the installed dependencies of each (extras' requirements left out)."""
    seen, todo = set(), list(names)
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        try:
            requires = md.requires(name) or []
        except md.PackageNotFoundError:
            continue
        for req in requires:
            marker = req.split(";", 1)[1] if ";" in req else ""
            if "extra" not in marker:
                todo.append(normalise(re.match(r"[A-Za-z0-9._-]+", req).group()))
    return seen


def first_party(root: Path) -> set[str]:
    """Module names that are files of the repository itself (the package, test modules imported by tests, the
    docs' and research tools that tests put on the path)."""
    names = {"ganvo_lite"}
    for folder in (root, root / "tests", root / "docs", root / "research"):
        names.update(p.stem for p in folder.glob("*.py"))
    return names


def undeclared(sources: dict[str, str], requirements: str, own: set[str]) -> dict[str, list[str]]:
    """Third-party modules imported by ``sources`` (label -> code) that ``requirements`` does not cover:
    module -> the labels that import it."""
    covered = with_dependencies(declared(requirements))
    missing: dict[str, list[str]] = {}
    for label, code in sources.items():
        for module in imported_modules(code):
            if module in sys.stdlib_module_names or module in own:
                continue
            if normalise(DISTRIBUTION_OF.get(module, module)) not in covered:
                missing.setdefault(module, []).append(label)
    return missing


def project_sources(root: Path) -> dict[str, str]:
    """``ganvo_lite/``, ``tests/``, the root conftest and every notebook's code cells, by label."""
    files = [*sorted((root / "ganvo_lite").rglob("*.py")), *sorted((root / "tests").rglob("*.py")), root / "conftest.py"]
    sources = {str(p.relative_to(root)): p.read_text() for p in files}
    for nb in sorted((root / "notebooks").rglob("*.ipynb")):
        if ".ipynb_checkpoints" not in nb.parts:
            for i, code in enumerate(code_cells(nb)):
                sources[f"{nb.relative_to(root)} cell {i}"] = code
    return sources


def test_every_third_party_import_is_covered_by_environment_txt():
    sources = project_sources(REPO)
    assert any(label.endswith(".ipynb cell 1") for label in sources)          # the notebooks are read
    missing = undeclared(sources, (REPO / "environment.txt").read_text(), first_party(REPO))
    assert not missing, f"imported but not covered by environment.txt: {missing}"


# ---------------------------------------------------------------- the checker itself
REQUIREMENTS = "# pinned\ntorch==2.13.0\nopencv-python-headless==5.1.0.95  # cv2\n-e .\n"


def test_checker_reports_an_undeclared_import():
    sources = {"lib.py": "import os\nfrom cv2 import imread\nfrom . import sibling\n",
               "nb.ipynb cell 0": "import torch\nfrom not_a_declared_package.sub import thing\n"}
    missing = undeclared(sources, REQUIREMENTS, own=set())
    assert missing["not_a_declared_package"] == ["nb.ipynb cell 0"]
    assert "cv2" not in missing and "torch" not in missing and "os" not in missing and "sibling" not in missing
    assert undeclared({"a.py": "import not_a_declared_package"}, REQUIREMENTS, own={"not_a_declared_package"}) == {}


def test_checker_counts_installed_dependencies():
    """jinja2 is imported by nobody here but is a dependency of torch (its metadata says so)."""
    assert "jinja2" in {normalise(r.split(";")[0].split(">")[0].split("=")[0].strip()) for r in md.requires("torch")}
    assert undeclared({"a.py": "import jinja2"}, "torch==2.13.0\n", own=set()) == {}
    assert undeclared({"a.py": "import jinja2"}, "numpy==2.4.6\n", own=set()) == {"jinja2": ["a.py"]}


def test_magics_are_skipped_and_requirement_lines_parsed(tmp_path):
    nb = tmp_path / "x.ipynb"
    nb.write_text(json.dumps({"cells": [
        {"cell_type": "code", "source": ["%matplotlib inline\n", "!pip install scipy\n", "import numpy as np\n"]},
        {"cell_type": "markdown", "source": ["import scipy"]}]}))
    assert [imported_modules(c) for c in code_cells(nb)] == [{"numpy"}]
    assert declared(REQUIREMENTS) == {"torch", "opencv-python-headless"}
    assert normalise("Jupyter_Client.x") == "jupyter-client-x"
