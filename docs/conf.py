"""Sphinx configuration: the API reference (autodoc + autosummary, recursive) and the notebooks (myst-nb,
rendered from their committed outputs, never executed).

Build: ``python -m sphinx -W --keep-going -b html docs docs/_build/html`` (warnings are errors).
"""
import os
import re
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
sys.path.insert(0, str(ROOT))  # document this checkout's ganvo_lite, installed or not
os.environ.setdefault("TQDM_DISABLE", "1")


def copy_notebooks() -> None:
    """Copy ``notebooks/**/*.ipynb`` into ``docs/notebooks/`` (not committed): Sphinx reads sources only
    inside ``docs/``, and a copy keeps the notebooks' links to each other relative. Unchanged files are
    left alone (same size and time), so a rebuild re-reads only the notebooks that changed."""
    src, dst = ROOT / "notebooks", DOCS / "notebooks"
    wanted = {p.relative_to(src) for p in src.rglob("*.ipynb") if ".ipynb_checkpoints" not in p.parts}
    for rel in wanted:
        a, b = src / rel, dst / rel
        if not b.exists() or (a.stat().st_size, int(a.stat().st_mtime)) != (b.stat().st_size, int(b.stat().st_mtime)):
            b.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(a, b)
    for b in dst.rglob("*.ipynb"):
        if b.relative_to(dst) not in wanted:  # a notebook removed or renamed in notebooks/
            b.unlink()


copy_notebooks()

project = "ganvo_lite"
author = "ganvo_lite authors"
copyright = "2026, ganvo_lite authors"

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",     # the docstrings' Google-style "Args:" / "Returns:" sections
    "sphinx.ext.mathjax",
    "myst_nb",                 # Markdown pages and .ipynb notebooks
]

# ---------------------------------------------------------------- API reference
autosummary_generate = True          # one page per module, found recursively (api.rst): nothing to list by hand
autosummary_ignore_module_all = True   # list a package's submodules even when its __all__ does not name them
# every member a module exports (its __all__ when it has one), documented or not, in source order
autodoc_default_options = {"members": True, "undoc-members": True, "show-inheritance": True,
                           "member-order": "bysource"}
autodoc_typehints = "signature"
autodoc_preserve_defaults = True
autodoc_mock_imports = []
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
napoleon_use_ivar = True   # a dataclass's "Attributes:" as fields, not a second description of each field
napoleon_custom_sections = ["Prints"]  # checks.cmp documents what it prints
add_module_names = False
templates_path = ["_templates"]

# Cross-references to ganvo_lite must resolve (a broken one fails the build); names of other libraries
# (torch.Tensor, np.ndarray, Path, ...) are not linked: there is no network to fetch their inventories.
nitpicky = True
nitpick_ignore_regex = [(r"py:.*", r"(?!ganvo_lite\b).*")]


_ABS = re.compile(r"(?<![\\|])\|(?=\S)([^|`]*?\S)\|(?!\|)")


def escape_absolute_values(app, what, name, obj, options, lines):
    """The docstrings write absolute values and norms as ``|x|``, never reST substitutions: escape the bars
    outside inline literals (and leave table rows alone) so that reST does not look up a substitution."""
    for i, line in enumerate(lines):
        if line.lstrip().startswith(("|", "+-", "+=")):
            continue
        parts = line.split("``")
        parts[::2] = [_ABS.sub(r"\\|\1\\|", p) for p in parts[::2]]
        lines[i] = "``".join(parts)


_RAW: dict[str, list[str]] = {}


def keep_data_docs(app, what, name, obj, options, lines):
    """Before napoleon: remember a module constant's doc comment (``#: ...``)."""
    if what in ("data", "attribute"):
        _RAW[name] = list(lines)


def restore_data_docs(app, what, name, obj, options, lines):
    """After napoleon: put the doc comment back. Napoleon reads a first line ``A: B`` as "type A", but these
    comments are sentences ("... count as 'behind the camera': their projection is invalid")."""
    if what in ("data", "attribute") and name in _RAW:
        lines[:] = _RAW.pop(name)


def setup(app):
    app.connect("autodoc-process-docstring", keep_data_docs, priority=400)        # napoleon runs at 500
    app.connect("autodoc-process-docstring", restore_data_docs, priority=600)
    app.connect("autodoc-process-docstring", escape_absolute_values, priority=700)


# ---------------------------------------------------------------- notebooks and Markdown
nb_execution_mode = "off"            # show the committed outputs; the tests execute the notebooks
nb_merge_streams = True
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
exclude_patterns = ["_build", "**/.ipynb_checkpoints", "requirements.txt"]
suppress_warnings = ["mystnb.unknown_mime_type"]  # widget outputs have no static rendering

# ---------------------------------------------------------------- HTML
html_theme = "furo"
html_title = "ganvo_lite"
html_static_path = []
