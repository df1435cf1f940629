"""The render lock and the clean-up of temporary render folders left by killed processes."""
from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import tempfile
from pathlib import Path

__all__ = ["render_lock", "remove_orphans"]


def remove_orphans(root: Path) -> None:
    """Delete temporary render folders (``.<name>.tmp-<pid>-*``, ``.<name>.old-<pid>-*``) left by dead
    processes (killed mid-render). Only called while holding the render lock; POSIX only (there
    ``os.kill(pid, 0)`` merely probes, on Windows it would terminate)."""
    if os.name != "posix":
        return
    for p in root.parent.glob(f".{root.name}.*-*-*"):
        parts = p.name[len(root.name) + 2:].split("-")
        if len(parts) != 3 or parts[0] not in ("tmp", "old") or not parts[1].isdigit():
            continue
        try:
            os.kill(int(parts[1]), 0)  # signal 0: only checks that the process exists
        except ProcessLookupError:
            shutil.rmtree(p, ignore_errors=True)
        except (PermissionError, OSError):
            pass  # alive (another user's) or not checkable: leave it


@contextlib.contextmanager
def render_lock(root: Path):
    """An exclusive advisory lock (a file in the system temp folder named after ``root``) while rendering, so that concurrent processes (test
    workers, notebooks) wait for one render instead of each rendering a copy. Released automatically if
    the holder dies. Where ``fcntl`` is missing (Windows) there is no lock; the atomic ``os.replace``
    still keeps the folder consistent and the loser of a race discards its copy."""
    try:  # POSIX only (there is no lock on Windows, see above)
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    key = hashlib.sha1(str(root.resolve()).encode()).hexdigest()[:16]
    with open(Path(tempfile.gettempdir()) / f"ganvo_lite_mini_{key}.lock", "a+") as f:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)
