"""Make docs/img/committed_model.png (the README's picture) from a real run of the committed model.

    python -m ganvo_lite demo --checkpoint data/checkpoints/ganvo_mini.pt --out outputs/demo_committed
    python docs/make_readme_figure.py outputs/demo_committed

It puts two held-out frames of the demo's ``depth.png`` (image / predicted / ground-truth depth) beside its
``trajectory.png`` (route 09 from above) in one small picture.
"""
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402

run = Path(sys.argv[1] if len(sys.argv) > 1 else "outputs/demo_committed")
depth, traj = mpimg.imread(run / "depth.png"), mpimg.imread(run / "trajectory.png")
depth = depth[: depth.shape[0] // 2]  # the first two of the four frames
ratios = [depth.shape[1] / depth.shape[0], traj.shape[1] / traj.shape[0]]  # width / height of each panel
fig, axes = plt.subplots(1, 2, figsize=(10, 10 / sum(ratios)), dpi=100, gridspec_kw={"width_ratios": ratios})
for ax, img in zip(axes, (depth, traj)):
    ax.imshow(img)
    ax.axis("off")
fig.subplots_adjust(left=0, right=1, top=1, bottom=0, wspace=0.01)
out = Path(__file__).parent / "img" / "committed_model.png"
fig.savefig(out)
print("wrote", out)
