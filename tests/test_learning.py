"""The mini preset learns depth and ego-motion: trained from scratch on the miniature dataset, evaluated on
the held-out sequences (test drives 09/10, never seen in training).

Budget: a fixed number of steps on two torch threads (deterministic on a given CPU and thread count), about
2 minutes on an idle 2-core machine. In the README's parallel test run (``pytest -n 2``: two workers, each
capped at one thread by ``GANVO_MAX_THREADS``) it runs on ONE thread, about 3 minutes beside the other worker's
tests: then it is the committed checkpoint's run ("train" below). Both thread counts are in the table.

What this preset reaches is a distribution, not a number: training is chaotic, so a different seed, thread
count or floating-point rounding anywhere lands elsewhere. Measured with this preset on the miniature dataset
mini-4 (09/10 = 820/760-frame routes), 1000 steps, 1 thread unless noted (2026-12-17). The preset trains with
the GAN term on (masked D, beta = 0.02 x running E[L_g]/E[L_d] from step 300), separate pose output
scales (rotation 0.1, forward/vertical translation 0.01, sideways translation 0.0005) and half its training
snippets mirrored left-right (``data.hflip``).
"train" = ``python -m ganvo_lite train --preset mini --max-steps 1000 --set train.threads=1`` (the committed
checkpoint); "ablation" = the runs of ``data/results/ablation.json`` (variant ``hflip_side_5e-4``, made with
``research/ablation.py``: its seed-0 run is the "train" run to the last digit); "demo" = ``python -m ganvo_lite
demo`` (the same preset and steps on 2 threads: exactly this test's run):

=====================  =======  ========  =========  ====================  =======================
run                    abs_rel  yaw corr  yaw ratio  5-frame ATE (pooled)  worst heading drift (%)
=====================  =======  ========  =========  ====================  =======================
train = ablation, s 0  0.213    0.928     0.729      0.0308 (0.78x prior)  12
ablation, seed 1       0.219    0.921     0.774      0.0331 (0.84x)        7
ablation, seed 2       0.226    0.909     0.730      0.0338 (0.86x)        17
ablation, seed 3       0.223    0.930     0.621      0.0383 (0.97x)        18
ablation, seed 4       0.212    0.930     0.782      0.0358 (0.91x)        6
ablation, seed 5       0.218    0.919     0.657      0.0375 (0.95x)        25
seed 0, 1 thr., ATEN   0.221    0.929     0.781      0.0319 (0.81x)        11
demo, seed 0, 2 thr.   0.222    0.915     0.846      0.0326 (0.83x)        16
demo, seed 0, 2, ATEN  0.204    0.902     0.819      0.0343 (0.87x)        12
=====================  =======  ========  =========  ====================  =======================

(ATEN: ``ATEN_CPU_CAPABILITY=default``, torch's portable kernels, as another CPU may run it. Constant depth
abs_rel 0.489; straight constant-speed ATE 0.0393; untrained pose net ATE 1.12 (seed 0; seed 1: 1.27; with
one translation scale 1.27-1.32). With one translation scale (the previous preset) eight runs gave ATE
0.89-1.05x the prior, two of them above it; before the mirrored snippets 1.1-1.8x. Before the mirrored
snippets a portable-kernel seed-0 run reached abs_rel 0.280, which is why the depth bound is 0.30.)

The pose is meant to have a yaw correlation >= 0.8 and an ATE below the constant-speed prior: every run above
meets both. This test asserts what every run met, with a margin that the spread of the runs above (seeds,
thread counts, portable kernels: what another CPU's rounding can also move a run to) does not reach:

* depth abs_rel (Garg crop, cap 80 m, median-scaled) <= 0.30 and <= 0.62x the constant-median-depth
  baseline (measured 0.204-0.226, <= 0.47x); no depth collapse (held-out log-depth spread above the
  collapse threshold);
* pose: pooled per-frame yaw correlation >= 0.8 (measured 0.902-0.930); yaw-spread ratio (predicted / true)
  >= 0.45 (0.62-0.85; one output scale gave 0.23-0.47); the worse route's worst heading drift <= 40 % of its
  total turning (6-25 %); 5-frame ATE (3-frame windows chained) at most half that of the untrained net and
  at most 1.1x the straight constant-speed prior's (measured 0.78-0.97x, mean 0.87x, standard deviation
  0.06 over the nine runs: the bound is 13 % above the worst run and 3.6 standard deviations above the mean).
  Below the prior itself is what the runs reach, but with a 3 % margin on seed 3 another CPU's rounding
  could land a healthy run above it. The looser ATE bound still fails a net that has not learnt the motion
  (untrained: ~28x the prior; the preset before the mirrored snippets: 1.1-1.8x), and the yaw correlation
  bound (0.8 against 0.902-0.930 measured) is the check of the turning itself.
"""
import math

import pytest

from ganvo_lite.config import Config
from ganvo_lite.runtime import configure_torch
from ganvo_lite.training import Trainer
from ganvo_lite.training.data import build_val_sets
from ganvo_lite.training.validation import baselines, validate

#: optimiser steps of the test run (mini preset, 64x208, batch 4): ~0.12 s each on 2 threads
STEPS = 1000

ABS_REL_MAX = 0.30      #: held-out abs_rel (measured 0.204-0.226; 0.280 once with portable kernels, older preset)
ABS_REL_RATIO_MAX = 0.62  #: abs_rel / the constant-median-depth baseline's (measured 0.42-0.47)
YAW_CORR_MIN = 0.8      #: pooled per-frame yaw correlation (measured 0.902-0.930)
YAW_RATIO_MIN = 0.45    #: predicted / true yaw spread (measured 0.62-0.85; one output scale: 0.23-0.47)
ATE_PRIOR_MAX = 1.1     #: 5-frame ATE / straight constant-speed prior's (measured 0.78-0.97, mean 0.87)
HEADING_DRIFT_MAX = 40.0  #: worst heading drift, % of the route's turning, worse route (measured 6-25)


@pytest.mark.slow
def test_mini_preset_learns_depth_and_pose(tmp_path, mini_root):
    cfg = Config.preset("mini")
    cfg.data.root = str(mini_root)
    cfg.train.threads = 2          # pinned (1 under GANVO_MAX_THREADS=1): see the module docstring
    cfg.train.val_every = 0        # validate once, at the end of fit()
    cfg.train.ckpt_every = STEPS
    configure_torch(cfg.train.threads)   # as `train` does: the Trainer sets no process-wide state
    val_sets = build_val_sets(cfg)
    trainer = Trainer(cfg, tmp_path, val_sets=val_sets, quiet=True)
    untrained = validate(trainer.models, val_sets, cfg, trainer.device)
    base = baselines(val_sets, cfg.data.ate_length)
    metrics = trainer.fit(max_steps=STEPS)
    constant = base["constant_depth"]["abs_rel"]
    prior = base["constant_speed"]
    names = [seq["name"] for seq in val_sets["pose"]]
    report = (f"abs_rel {metrics['abs_rel']:.3f} (constant depth {constant:.3f}), log-depth spread "
              f"{metrics['val_spread']:.2f}; yaw corr {metrics['yaw_corr']:.3f}, yaw ratio "
              f"{metrics['yaw_ratio']:.3f}; ATE {metrics['ate']:.4f} (untrained {untrained['ate']:.4f}, "
              f"constant speed {prior['ate']:.4f}); " + ", ".join(
                  f"ATE {n} {metrics[f'ate_{n}']:.4f} (constant speed {prior[f'ate_{n}']:.4f}), heading drift "
                  f"{metrics[f'heading_drift_pct_{n}']:.0f} %" for n in names))
    print(report)
    assert metrics["abs_rel"] <= ABS_REL_MAX, report
    assert metrics["abs_rel"] <= ABS_REL_RATIO_MAX * constant, report
    assert metrics["val_spread"] > cfg.train.collapse_spread, report
    assert math.isfinite(metrics["yaw_corr"]) and metrics["yaw_corr"] >= YAW_CORR_MIN, report
    assert metrics["yaw_ratio"] >= YAW_RATIO_MIN, report
    assert metrics["ate"] <= 0.5 * untrained["ate"], report
    assert metrics["ate"] <= ATE_PRIOR_MAX * prior["ate"], report
    assert metrics["heading_drift_pct_max"] <= HEADING_DRIFT_MAX, report
