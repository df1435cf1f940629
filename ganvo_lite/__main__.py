"""Command line: ``python -m ganvo_lite <command> [options]`` (``--help`` on each command).

Each command lives in ``ganvo_lite/commands/<name>.py`` and provides ``add_arguments(parser)`` and
``run(args) -> int``. Commands are imported only when used, so ``--help`` stays fast. Before a command
runs, :func:`ganvo_lite.runtime.tune_cpu_allocator` fixes glibc's malloc thresholds (``args.malloc_tuned``).
"""
from __future__ import annotations

import argparse
import importlib
import sys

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


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m ganvo_lite",
        description="ganvo_lite: unsupervised monocular depth and visual odometry with GANs (GANVO).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == command:  # only the chosen command's module is imported
            importlib.import_module(module).add_arguments(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    command = command if command in COMMANDS else None
    args = build_parser(command).parse_args(argv)
    from .runtime import tune_cpu_allocator
    args.malloc_tuned = tune_cpu_allocator()
    return int(importlib.import_module(COMMANDS[args.command][0]).run(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
