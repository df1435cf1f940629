"""The kitti preset (the paper's configuration, GAN on) learns depth on the miniature data: a short run.

The kitti preset trained 300 steps on the miniature data at 128x416 is meant to improve steadily
(held-out abs_rel at steps 100 / 200 / 300 decreasing, final <= 0.35); this test runs a short version of
it. The full run is the coordinator's (2026-12-16, ``Config.preset("kitti")`` unchanged: 128x416, batch
8, lr 5e-4, GAN from step 100; 1 torch thread), held-out abs_rel at steps 100 / 200 / 300 against 0.489 for a
constant depth::

    seed 0    0.423  0.320  0.307
    seed 1    0.477  0.349  0.344
    seed 2    0.427  0.312  0.246

(~6.5 minutes each on one busy core; with the earlier lr 2e-4: 0.475 / 0.374 / 0.302 and 0.470 / 0.419 /
0.376 for seeds 0 / 1, with 1e-3: 0.466 / 0.318 / 0.326 for seed 1). This test is the short version: the
preset as ``Config.preset("kitti")`` defines it (its networks, lr 5e-4, Adam, and its GAN: masked D input,
beta = 0.02 x the running E[L_g]/E[L_d], D on half-resolution images updated every 2nd step), on ONE torch
thread (deterministic on a given CPU), with four changes:

* ``data.height/width`` 64x208 instead of 128x416 (a quarter of the pixels; the networks are the same);
* batch 4 instead of 8;
* 240 steps, and ``loss.gan_start_step`` 25 instead of 100, so D trains and L_d is in the loss for 215 of
  them, the whole stretch in which depth leaves the constant start;
* validation on all 197 held-out depth frames at steps 80 / 160 / 240, depth only.

Why not 128x416: a 128x416 step costs ~0.73 s and depth leaves the constant start only after ~100 steps, so
the full-size run needs its 300 steps (~4 minutes), too long for the suite. At 64x208 a step costs ~0.30 s.
Measured (2026-12-16, this test's configuration with the preset's lr 5e-4, 1 thread, held-out abs_rel on
197 frames; constant depth 0.489; validation does not change a run, so runs validated every 20 steps are the
runs this test makes)::

    step                      60     80    100    120    140    160    180    200    220    240   final/const
    seed 0                 0.486  0.500  0.404  0.409  0.431  0.341  0.311  0.319  0.337  0.291      0.60
    seed 1                 0.480  0.485  0.451  0.429  0.390  0.395  0.364  0.390  0.345  0.316      0.65
    seed 2                 0.485  0.484  0.457  0.410  0.339  0.409  0.358  0.323  0.310  0.324      0.66
    seed 0, ATEN default   0.476  0.535  0.410  0.410  0.439  0.361  0.339  0.304  0.318  0.300      0.61

(ATEN default: ``ATEN_CPU_CAPABILITY=default``, torch's portable kernels, as another CPU may run it.)
Between points 20-40 steps apart abs_rel is not monotone (seed 2: 0.339 at 140, 0.409 at 160; seed 0: 0.311
at 180, 0.337 at 220), which is why the points are 80 steps apart; at 80 / 160 / 240 the smallest measured
decrease is 0.050. With the earlier lr 2e-4 the same configuration ended at 0.364-0.375 (0.74-0.77x
constant) and the smallest decrease was 0.041; fewer steps did not work there (at 70 / 140 / 210 seed 1 gave
0.476 / 0.474 / 0.404), and batch 2 (300 steps, seed 0) was noisier.

Cost: 240 steps x 0.28-0.31 s (process CPU time per step, measured on the busy shared machine, about the
wall time on one quiet core) + 3 validations x ~1.1 s + ~2 s to build the validation set and the trainer:
~75 s.

What fails it: the paper-literal GAN at the same size, batch and steps (``loss.disc_input=filled``,
``loss.beta_scale=1.0``, ``loss.gan_start_step=0``, ``loss.disc_downsample=1``, ``loss.disc_every=1``;
seed 0, lr 2e-4): abs_rel 0.481 / 0.828 / 0.715 at steps 80 / 160 / 240 (up, then 1.46x constant depth; it
peaked at 1.083 at step 180; 0.53 s a step). A GAN that never switches on fails the activity checks below
(no ``l_adv``, D unchanged).

Asserted: abs_rel decreases from each validation to the next and ends at most :data:`FINAL_RATIO_MAX`
x the constant-depth baseline's (measured 0.60-0.66 in the four runs above); D really trained: from step
``GAN_START + 1`` on every logged step has a finite positive adversarial term, beta > 0 and D's
accuracies, every 2nd step a D loss, and D's weights moved.
"""

import math

import pytest
import torch

from ganvo_lite.config import Config
from ganvo_lite.runtime import configure_torch
from ganvo_lite.training import Trainer
from ganvo_lite.training.data import build_depth_val_set
from ganvo_lite.training.validation import baselines

SIZE = (64, 208)        #: data.height, data.width (the preset: 128x416)
STEPS = 240
BATCH = 4               #: the preset: 8
GAN_START = 25          #: D and L_d from this step on (the preset: 100)
VAL_EVERY = 80          #: validations at steps 80, 160, 240
FINAL_RATIO_MAX = 0.75  #: final abs_rel / constant-depth abs_rel (measured 0.60-0.66)


@pytest.mark.slow
def test_kitti_preset_learns_steadily_with_the_gan_on(tmp_path, mini_root):
    cfg = Config.preset("kitti")
    cfg.data.root = str(mini_root)
    cfg.data.cache_frames = True          # decoded frames kept in memory: same items, less time
    cfg.data.height, cfg.data.width = SIZE
    cfg.data.val_max_frames = 0           # all 197 held-out frames: less noise, ~1.1 s a validation
    cfg.train.batch_size = BATCH
    cfg.train.threads = 1                 # pinned: see the module docstring
    cfg.train.log_every = 1
    cfg.train.val_every = VAL_EVERY
    cfg.train.ckpt_every = STEPS
    cfg.loss.gan_start_step = GAN_START
    # the preset's GAN, as the module docstring lists it
    assert cfg.loss.gan and cfg.loss.disc_input == "masked" and cfg.loss.beta == "auto"
    assert (cfg.loss.beta_rule, cfg.loss.beta_scale) == ("running", 0.02)
    assert (cfg.loss.disc_downsample, cfg.loss.disc_every) == (2, 2)
    configure_torch(cfg.train.threads)    # as `train` does: the Trainer sets no process-wide state
    val_sets = {"depth": build_depth_val_set(cfg)}
    constant = baselines(val_sets)["constant_depth"]["abs_rel"]
    trainer = Trainer(cfg, tmp_path, val_sets=val_sets, quiet=True)
    disc_before = {k: v.clone() for k, v in trainer.models["disc"].state_dict().items()}
    trainer.fit(max_steps=STEPS)

    with open(tmp_path / "val.csv") as f:
        header, *lines = f.read().splitlines()
    cols = header.split(",")
    vals = [dict(zip(cols, ln.split(","))) for ln in lines]
    steps = [int(v["step"]) for v in vals]
    abs_rel = [float(v["abs_rel"]) for v in vals]
    report = f"abs_rel at steps {steps}: {[round(a, 3) for a in abs_rel]} (constant depth {constant:.3f})"
    assert steps == list(range(VAL_EVERY, STEPS + 1, VAL_EVERY)), report
    assert all(b < a for a, b in zip(abs_rel, abs_rel[1:])), f"not decreasing: {report}"
    assert abs_rel[-1] <= FINAL_RATIO_MAX * constant, report

    # the GAN was on: steps are 1-based in the log, the GAN's first step is index GAN_START (logged as +1)
    rows = trainer.history
    assert [r["step"] for r in rows] == list(range(1, STEPS + 1))
    assert all("l_adv" not in r for r in rows[:GAN_START])
    gan_rows = rows[GAN_START:]
    for r in gan_rows:
        assert math.isfinite(r["l_adv"]) and r["l_adv"] > 0 and r["beta"] > 0, r
        assert 0 <= r["d_acc_real"] <= 1 and 0 <= r["d_acc_fake"] <= 1, r
    assert [("l_disc" in r) for r in gan_rows] == [i % cfg.loss.disc_every == 0 for i in range(len(gan_rows))]
    assert sum(r["d_acc_real"] + r["d_acc_fake"] for r in gan_rows) > 0
    disc_after = trainer.models["disc"].state_dict()
    assert any(not torch.equal(disc_before[k], disc_after[k]) for k in disc_before), "D never changed"
