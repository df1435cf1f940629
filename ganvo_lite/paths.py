"""Where the course finds its data and writes its outputs."""
from __future__ import annotations

import os
from pathlib import Path

#: The repository root when ganvo_lite is installed in editable mode (the course set-up).
REPO_ROOT = Path(__file__).resolve().parents[1]


def mini_root() -> Path:
    """Root of the miniature dataset: ``$GANVO_MINI_ROOT`` if set, else ``<repo>/data/mini``."""
    return Path(os.environ.get("GANVO_MINI_ROOT", REPO_ROOT / "data" / "mini"))


def is_mini_run() -> bool:
    """True when notebooks should use their short configuration (``GANVO_MINI=1``, set by the tests)."""
    return os.environ.get("GANVO_MINI", "0") not in ("", "0", "false", "False")
