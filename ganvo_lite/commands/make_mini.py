"""``python -m ganvo_lite make-mini``: render the miniature KITTI-layout dataset (deterministic).

``--variant hard`` renders the harder variant (exposure changes, vignetting, sensor noise, moving cars,
specular patches; :class:`ganvo_lite.mini.Effects`) into its own folder (default
``data/mini_hard``); ``--effects noise,vignetting`` picks single switches (default folder ``data/mini_custom``).
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from ..config import COUNT, NON_NEGATIVE

_EFFECTS = ("exposure", "vignetting", "noise", "moving_cars", "specular")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--root", type=Path, default=None,
                   help="target folder (default: $GANVO_MINI_ROOT or <repo>/data/mini; the hard variant: "
                        "the same with the suffix _hard, e.g. data/mini_hard)")
    p.add_argument("--seed", type=int, default=None,
                   help="random seed of the layouts and trajectories (default 2019; an existing dataset "
                        "made with another seed is re-rendered only when --seed is given)")
    p.add_argument("--force", action="store_true", help="re-render even if a complete, current dataset exists")
    p.add_argument("--workers", type=int, default=None,
                   help="render processes (default: $GANVO_MINI_WORKERS or min(2, CPUs))")
    p.add_argument("--variant", choices=("clean", "hard"), default="clean",
                   help="clean (default: Lambertian, static, constant exposure) or hard (every effect on)")
    p.add_argument("--effects", type=_effect_list, default=None, metavar="NAME[,NAME...]",
                   help=f"render with only these effects on (any of {', '.join(_EFFECTS)}); overrides --variant")
    p.add_argument("--no-progress", action="store_true", help="no progress bar while rendering")


def _effect_list(text: str) -> dict:
    names = [t.strip() for t in text.split(",") if t.strip()]
    unknown = [n for n in names if n not in _EFFECTS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"unknown effect(s) {unknown or text!r}; choose from {', '.join(_EFFECTS)}")
    return {n: n in names for n in _EFFECTS}


def run(args: argparse.Namespace) -> int:
    if args.seed is not None:
        NON_NEGATIVE.check("--seed", args.seed)
    if args.workers is not None:
        COUNT.check("--workers", args.workers)
    # imported on use, not at the top: building --help must not load torch / the library
    from ..mini import ensure_mini, read_mini_manifest

    start = time.perf_counter()
    variant = args.effects if args.effects is not None else args.variant
    root = ensure_mini(args.root, seed=args.seed, force=args.force, workers=args.workers, verbose=True,
                      progress=not args.no_progress, variant=variant)
    manifest = read_mini_manifest(root)
    frames = manifest["frames"]
    on = [k for k, v in manifest.get("effects", {}).items() if v]
    print(f"{root}: {len(manifest['drives'])} drives ({frames['train']} train, {frames['val']} val, "
          f"{frames['test']} test frames), seed {manifest['seed']}, generator {manifest['generator_version']}, "
          f"variant {manifest.get('variant', 'clean')}{' (' + ', '.join(on) + ')' if on else ''} "
          f"[{time.perf_counter() - start:.1f} s]")
    return 0
