"""Where the course finds its data and writes its outputs: the environment variables, read in one place.

=========================  =================================================================================
``GANVO_MINI``             ``1``: notebooks run their short configuration (the tests set it), :func:`is_mini_run`
``GANVO_MINI_ROOT``        the miniature dataset (default in a checkout: ``<repo>/data/mini``), :func:`mini_root`
``GANVO_DATA_ROOT``        a root in the miniature layout (``raw/``, ``odometry/``, ``splits/``), :func:`data_root`
``GANVO_KITTI_RAW``        real KITTI raw (the folder holding the ``<date>`` folders), :func:`kitti_raw_root`
``GANVO_KITTI_ODOMETRY``   real KITTI odometry (holding ``sequences/`` and ``poses/``), :func:`kitti_odometry_root`
``GANVO_CITYSCAPES``       real Cityscapes (holding ``leftImg8bit_sequence/`` and ``camera/``), :func:`cityscapes_root`
=========================  =================================================================================

Without ``GANVO_KITTI_RAW`` / ``GANVO_KITTI_ODOMETRY`` the readers fall back to the miniature dataset's
copies in the same layouts (``data_root() / "raw"``, ``data_root() / "odometry"``).

Run from a checkout (the course set-up, an editable install) the miniature dataset defaults to
``<repo>/data/mini``. An installed copy (``pip install .``) has no repository next to it: there the
dataset is the one named by ``--data`` or ``GANVO_MINI_ROOT``, and :func:`mini_root` says so in one line
(``docs/install.md``).
"""
from __future__ import annotations

import os
from pathlib import Path

from .errors import ConfigError

__all__ = ["REPO_ROOT", "ENV", "in_checkout", "mini_root", "is_mini_run", "data_root", "kitti_raw_root", "kitti_odometry_root",
           "cityscapes_root"]

#: The repository root when ganvo_lite runs from a checkout (the course set-up; see :func:`in_checkout`).
REPO_ROOT = Path(__file__).resolve().parents[1]

#: The environment variables of the data locations, by role (the one place their names are spelt).
ENV = {
    "mini": "GANVO_MINI",
    "mini_root": "GANVO_MINI_ROOT",
    "data_root": "GANVO_DATA_ROOT",
    "kitti_raw": "GANVO_KITTI_RAW",
    "kitti_odometry": "GANVO_KITTI_ODOMETRY",
    "cityscapes": "GANVO_CITYSCAPES",
}


def _env_path(role: str) -> Path | None:
    value = os.environ.get(ENV[role], "")
    return Path(value) if value else None


def in_checkout() -> bool:
    """True when this ``ganvo_lite`` is the package folder of a source checkout (its parent holds the
    project's ``pyproject.toml``), False for an installed copy (site-packages holds no such file)."""
    project = REPO_ROOT / "pyproject.toml"
    return project.is_file() and 'name = "ganvo_lite"' in project.read_text(errors="replace")


def mini_root() -> Path:
    """Root of the miniature dataset: ``$GANVO_MINI_ROOT`` if set, else ``<repo>/data/mini`` in a checkout.

    Raises:
        ConfigError: neither (an installed copy without ``GANVO_MINI_ROOT``): the line says what to pass.
    """
    root = _env_path("mini_root")
    if root is not None:
        return root
    if in_checkout():
        return REPO_ROOT / "data" / "mini"
    raise ConfigError(f"{ENV['mini_root']}: not set, and this ganvo_lite is installed (no checkout next to it, "
                      f"so no default miniature dataset); pass --data ROOT (--root for make-mini) or set "
                      f"{ENV['mini_root']}=DIR (`python -m ganvo_lite make-mini --root DIR` renders one; "
                      f"see docs/install.md)")


def is_mini_run() -> bool:
    """True when notebooks should use their short configuration (``GANVO_MINI=1``, set by the tests)."""
    return os.environ.get(ENV["mini"], "0") not in ("", "0", "false", "False")


def data_root() -> Path:
    """A root in the miniature layout (``raw/``, ``odometry/``, ``splits/``): ``$GANVO_DATA_ROOT``, else
    :func:`mini_root`."""
    return _env_path("data_root") or mini_root()


def kitti_raw_root() -> Path:
    """KITTI raw root: ``$GANVO_KITTI_RAW``, else ``data_root() / "raw"`` (the miniature copy)."""
    return _env_path("kitti_raw") or data_root() / "raw"


def kitti_odometry_root() -> Path:
    """KITTI odometry root: ``$GANVO_KITTI_ODOMETRY``, else ``data_root() / "odometry"`` (the miniature copy)."""
    return _env_path("kitti_odometry") or data_root() / "odometry"


def cityscapes_root() -> Path | None:
    """Cityscapes root: ``$GANVO_CITYSCAPES``, else None (the miniature dataset has no Cityscapes copy)."""
    return _env_path("cityscapes")
