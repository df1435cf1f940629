"""Exceptions with messages that name the offending file and what is wrong with it."""
from __future__ import annotations

import os


class DataFormatError(ValueError):
    """A data file is missing, unreadable or malformed.

    The message always starts with the path, e.g. ``.../calib.txt: line 3 'P2:' has 11 numbers, expected 12``.
    """

    def __init__(self, path: str | os.PathLike, problem: str):
        self.path = os.fspath(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class CheckpointError(ValueError):
    """A checkpoint cannot be used: unreadable, from another architecture/preset, or inconsistent."""

    def __init__(self, path: str | os.PathLike, problem: str):
        self.path = os.fspath(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class NonFiniteLossError(RuntimeError):
    """Training produced a NaN or inf loss; the last good checkpoint is left untouched."""
