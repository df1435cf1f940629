"""``python -m ganvo_lite make-mini``: render the miniature KITTI-layout dataset (deterministic)."""
from __future__ import annotations

import argparse
import time
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--root", type=Path, default=None,
                   help="target folder (default: $GANVO_MINI_ROOT or <repo>/data/mini)")
    p.add_argument("--seed", type=int, default=None,
                   help="random seed of the layouts and trajectories (default 2019; an existing dataset "
                        "made with another seed is re-rendered only when --seed is given)")
    p.add_argument("--force", action="store_true", help="re-render even if a complete, current dataset exists")
    p.add_argument("--workers", type=int, default=None,
                   help="render processes (default: $GANVO_MINI_WORKERS or min(2, CPUs))")


def run(args: argparse.Namespace) -> int:
    from ..data import synthetic

    start = time.perf_counter()
    root = synthetic.ensure_mini(args.root, seed=args.seed, force=args.force, workers=args.workers, verbose=True)
    manifest = synthetic.read_manifest(root)
    frames = manifest["frames"]
    print(f"{root}: {len(manifest['drives'])} drives ({frames['train']} train, {frames['val']} val, "
          f"{frames['test']} test frames), seed {manifest['seed']}, generator {manifest['generator_version']} "
          f"[{time.perf_counter() - start:.1f} s]")
    return 0
