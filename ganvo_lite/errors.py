"""The project's own exceptions: messages name the offending file (or setting) and what is wrong with it.

The command line (``ganvo_lite.__main__``) prints any of :data:`USER_ERRORS` as one line and exits with
status 1; ``--debug`` or ``GANVO_DEBUG=1`` shows the traceback instead.
"""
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


class ConfigError(ValueError):
    """A configuration key or value that cannot be used (``--set``, a ``config.json``, a preset name)."""


class DepthCollapseError(RuntimeError):
    """The depth map became (nearly) constant: log-depth spread stayed below the threshold."""


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C during ``Trainer.fit``: the run stopped after a whole step and saved ``checkpoint``.

    A ``KeyboardInterrupt``, so code that does not know it still sees an interrupt.
    """

    def __init__(self, step: int, checkpoint):
        self.step = step
        self.checkpoint = None if checkpoint is None else os.fspath(checkpoint)
        super().__init__(f"interrupted at step {step}; checkpoint {self.checkpoint}")


#: errors caused by input, settings or the data's training dynamics, not by a bug: one line at the CLI
USER_ERRORS = (DataFormatError, CheckpointError, ConfigError, NonFiniteLossError, DepthCollapseError,
               FileNotFoundError)
