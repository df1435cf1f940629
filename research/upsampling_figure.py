"""The generator's grid, seen: predicted disparity and its Laplacian on the road, for several checkpoints.

For two held-out depth frames of the miniature dataset (the two with the most road), one row per checkpoint:
the predicted disparity (median-normalised) and ``|Laplacian(disparity)| / mean disparity`` on the road
plane (``evaluation.ground_plane_mask``; black elsewhere), the per-pixel version of the road roughness in
``data/results/learning_curves.json``. The figure in docs/results.md was made with::

    python research/upsampling_figure.py docs/img/upsampling.png \\
        "transposed, GAN on=data/checkpoints/ganvo_mini.pt" \\
        "nearest + conv, GAN on=runs/long_nearest_s0/checkpoint_0020000.pt" \\
        "transposed, GAN off=runs/long_nogan_s0/checkpoint_0020000.pt"
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from ganvo_lite import evaluation, inference  # noqa: E402
from ganvo_lite.mini import ensure_mini  # noqa: E402
from ganvo_lite.training import load_models  # noqa: E402


def road_laplacian(depth: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``|L(1/depth)| / mean(1/depth)`` per inner road pixel (0 elsewhere), for the picture; the number in each
    title is ``evaluation.laplacian_roughness`` itself."""
    mask = cv2.erode(mask.astype(np.uint8), np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], np.uint8),
                     borderType=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)
    p = 1.0 / depth
    lap = np.zeros_like(p)
    lap[1:-1, 1:-1] = p[:-2, 1:-1] + p[2:, 1:-1] + p[1:-1, :-2] + p[1:-1, 2:] - 4.0 * p[1:-1, 1:-1]
    out = np.where(mask, np.abs(lap), 0.0)
    return out / p[mask].mean()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("out", type=Path)
    p.add_argument("models", nargs="+", help="LABEL=CHECKPOINT")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    root = Path(ensure_mini())
    raw = root / "raw"
    models = [m.split("=", 1) for m in args.models]
    _, cfg = load_models(models[0][1], torch.device("cpu"))
    ds = evaluation.load_depth_split(raw, root / "splits" / "eigen_test_files.txt", (cfg.data.height, cfg.data.width))
    gts = evaluation.split_ground_truth(ds, raw)
    h, w = cfg.data.height, cfg.data.width
    masks = [evaluation.ground_plane_mask(cv2.resize(g.astype(np.float32), (w, h), interpolation=cv2.INTER_NEAREST))
             for g in gts]
    picks = np.argsort([-m.mean() for m in masks])[:2]
    frames = [ds[int(i)]["imgs"][0] for i in picks]
    preds = {}
    for label, ckpt in models:
        nets, _ = load_models(ckpt, torch.device("cpu"))
        with torch.no_grad():
            preds[label] = inference.predict_depth(nets["depth"], torch.stack(frames), out_size="net")
    fig, axes = plt.subplots(1 + len(models), 2 * len(picks), figsize=(11, 1.45 * (1 + len(models))),
                             layout="constrained", squeeze=False)
    for j, (i, img) in enumerate(zip(picks, frames)):
        axes[0, 2 * j].imshow(img.permute(1, 2, 0).numpy())
        axes[0, 2 * j].set_title(ds.samples[int(i)].name.split("/")[-1], fontsize=7)
        axes[0, 2 * j + 1].imshow(masks[int(i)], cmap="gray")
        axes[0, 2 * j + 1].set_title("road plane (from the ground truth)", fontsize=7)
        for r, (label, _) in enumerate(models, start=1):
            d = preds[label][j]
            disp = np.median(d) / d
            axes[r, 2 * j].imshow(disp, cmap="magma", vmin=0, vmax=np.percentile(disp, 99))
            axes[r, 2 * j].set_title(f"{label}: disparity", fontsize=7)
            lap = road_laplacian(d, masks[int(i)])
            axes[r, 2 * j + 1].imshow(lap, cmap="gray", vmin=0, vmax=0.3)
            axes[r, 2 * j + 1].set_title(f"|Laplacian| on the road: {evaluation.laplacian_roughness(d, masks[int(i)]):.3f}",
                                         fontsize=7)
    for ax in axes.flat:
        ax.set_axis_off()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=130)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
