"""Command line: ``python -m ganvo_lite <command> [options]`` (``--help`` on each command).

Each command lives in ``ganvo_lite/commands/<name>.py`` and provides ``add_arguments(parser)`` and
``run(args) -> int``. Only the chosen command's module is imported, and command modules import torch
inside ``run``, so ``--help`` stays fast.

Errors of the project's own (:data:`ganvo_lite.errors.USER_ERRORS`: a bad data file or checkpoint, a bad
setting, a diverged or collapsed run, a missing input) are printed as one line ``error: ...`` and exit
with status 1; ``--debug`` (or ``GANVO_DEBUG=1``) shows the full traceback instead. Ctrl-C exits with
status 130 (``train`` and ``demo`` first save a checkpoint and print the ``--resume`` command).
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys

from .errors import USER_ERRORS

#: command name -> (module, one-line description)
COMMANDS = {
    "demo": ("ganvo_lite.commands.demo", "train + evaluate on the miniature dataset, print metrics, write figures"),
    "make-mini": ("ganvo_lite.commands.make_mini", "render the miniature KITTI-layout dataset"),
    "prepare": ("ganvo_lite.commands.prepare", "prepare KITTI raw / KITTI odometry / Cityscapes for training"),
    "train": ("ganvo_lite.commands.train", "train GANVO (presets mini / kitti)"),
    "evaluate": ("ganvo_lite.commands.evaluate", "evaluate a checkpoint: depth (Eigen protocol) or pose (ATE)"),
    "evaluate-trajectory": ("ganvo_lite.commands.evaluate_trajectory",
                            "evaluate a trajectory file against ground truth: t_err, r_err, ATE, RPE"),
    "infer": ("ganvo_lite.commands.infer", "predict depth maps and the trajectory for a folder of images"),
    "bench": ("ganvo_lite.commands.bench", "benchmark warp, networks, training and data loading"),
}

#: exit status after Ctrl-C (128 + SIGINT, the shell's convention)
EXIT_INTERRUPTED = 130

DEBUG_HELP = "show the full traceback of an error (also: GANVO_DEBUG=1)"


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m ganvo_lite",
        description="ganvo_lite: unsupervised monocular depth and visual odometry with GANs (GANVO).",
    )
    parser.add_argument("--debug", action="store_true", help=DEBUG_HELP)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        # also after the command (`train ... --debug`); SUPPRESS keeps the top-level value otherwise
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=DEBUG_HELP)
        if name == command:  # only the chosen command's module is imported
            importlib.import_module(module).add_arguments(p)
    return parser


def debug_requested(argv: list[str]) -> bool:
    return "--debug" in argv or os.environ.get("GANVO_DEBUG", "") not in ("", "0")


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    command = command if command in COMMANDS else None
    debug = debug_requested(argv)
    try:
        args = build_parser(command).parse_args(argv)
        args.argv = argv  # for the exact `--resume` command a command prints after Ctrl-C
        return int(importlib.import_module(COMMANDS[args.command][0]).run(args) or 0)
    except USER_ERRORS as exc:
        if debug:
            raise
        print(f"error: {one_line(exc)} (--debug for the traceback)", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        if debug:
            raise
        print("\ninterrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def one_line(exc: BaseException) -> str:
    """The exception's message on one line (``FileNotFoundError`` gets its file name added)."""
    if isinstance(exc, FileNotFoundError) and exc.filename is not None and str(exc.filename) not in str(exc.strerror):
        text = f"{exc.filename}: {exc.strerror or 'not found'}"
    else:
        text = str(exc) or type(exc).__name__
    return " ".join(text.split())


if __name__ == "__main__":
    sys.exit(main())
