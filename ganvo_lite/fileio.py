"""The one way this package writes files atomically and reads/writes PNG images.

Every writer goes through :func:`atomic_write`: data lands in a temporary file in the destination
folder and is moved into place with ``os.replace``, so a crash never leaves a half-written file.
"""
from __future__ import annotations

import contextlib
import os
import secrets
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from .errors import DataFormatError


def _create_temporary(path: Path) -> tuple[int, str]:
    """A new, empty file beside ``path``: ``(fd, name)``.

    Created with ``os.open(..., 0o666)`` so that the kernel applies the process umask (0644 under the
    usual 022, as for any file ``open`` creates); ``tempfile.mkstemp`` would make it 0600 whatever the
    umask, and ``os.replace`` keeps that mode on the final file.
    """
    flags = os.O_RDWR | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    while True:
        tmp = os.path.join(path.parent, f".{path.name}.{secrets.token_hex(4)}.tmp")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "wb") -> Iterator:
    """Open a temporary file beside ``path``; on success it replaces ``path`` atomically.

    >>> with atomic_write("out.txt", "w") as f:  # doctest: +SKIP
    ...     f.write("hello")
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _create_temporary(path)
    try:
        with os.fdopen(fd, mode) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise


def read_png(path: str | os.PathLike, expect_dtype=np.uint8) -> np.ndarray:
    """Read a PNG. Colour images come back RGB ``(H, W, 3)``; 16-bit single-channel ones ``(H, W)``.

    Raises :class:`DataFormatError` naming the file if it is missing, not decodable, or of another dtype.
    """
    path = Path(path)
    if not path.is_file():
        raise DataFormatError(path, "file not found")
    data = np.fromfile(path, dtype=np.uint8)
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None:
        raise DataFormatError(path, "not a readable PNG image (corrupt or truncated file)")
    if img.dtype != expect_dtype:
        raise DataFormatError(path, f"expected a {np.dtype(expect_dtype).name} image, found {img.dtype.name}")
    if img.ndim == 3:
        if img.shape[2] == 4:
            img = img[:, :, :3]
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    return img


def write_png(path: str | os.PathLike, img: np.ndarray) -> None:
    """Write an RGB ``(H, W, 3)`` uint8 or a ``(H, W)`` uint8/uint16 array as PNG, atomically."""
    img = np.asarray(img)
    if img.ndim == 3:
        if img.shape[2] != 3:
            raise ValueError(f"img must be (H, W, 3) or (H, W), got {img.shape}")
        img = cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2BGR)
    elif img.ndim != 2:
        raise ValueError(f"img must be (H, W, 3) or (H, W), got {img.shape}")
    if img.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"img must be uint8 or uint16, got {img.dtype}")
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise ValueError(f"could not encode {path} as PNG")
    with atomic_write(path, "wb") as f:
        f.write(buf.tobytes())
