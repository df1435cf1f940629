"""The D variant a run's config names (``loss.disc_condition``, ``loss.disc_spectral_norm``) is the D that
every public path builds: ``build_models(cfg)``, the trainer (``python -m ganvo_lite train --set ...``),
``--resume`` and ``load_models``; weights of one D variant under the config of another are refused.

Tiny runs (mini networks, 32x96, batch 2, one thread, the GAN from step 2), in this process through the
command line's ``main`` (no interpreter start-ups). What a variant is, is checked against its definition:
a conditional D's first convolution reads 6 channels; a spectrally normalised convolution's effective
weight has largest singular value 1 (computed here with ``torch.linalg.matrix_norm``).
"""
from __future__ import annotations

import csv
import math

import pytest
import torch
from torch import nn
from torch.nn.utils import parametrize

from ganvo_lite import set_seed
from ganvo_lite.config import Config
from ganvo_lite.errors import CheckpointError
from ganvo_lite.models import ModelConfig, build_models
from ganvo_lite.models.discriminator import Discriminator
from ganvo_lite.training import load_checkpoint, load_models, save_checkpoint

#: a tiny run of the command line: D trains and L_d is in the generator's loss from step 2. A constant lr:
#: the test stops a run with a smaller --max-steps and resumes it with the full one, and the preset's schedule
#: is relative to max_steps (a run resumed with another length continues on the new length's curve)
TINY = ["data.height=32", "data.width=96", "train.batch_size=2", "train.val_every=0", "train.log_every=1",
        "train.threads=1", "loss.gan=true", "loss.gan_start_step=2", "train.lr_decay_every_fraction=0"]
VARIANTS = {"conditional": ["loss.disc_condition=source"], "spectral_norm": ["loss.disc_spectral_norm=true"]}
STEPS = 6


def _convs(disc) -> list[nn.Conv2d]:
    return [m for m in disc.modules() if isinstance(m, nn.Conv2d)]


def _check_variant(disc, name: str) -> None:
    """``disc`` is the ``name`` variant, by definition (not by the attributes the code sets)."""
    convs = _convs(disc)
    assert len(convs) == 5  # four strided stages + the output conv (mini widths 16-32-64-128)
    assert convs[0].weight.shape[1] == (6 if name == "conditional" else 3)
    sn = [parametrize.is_parametrized(c, "weight") for c in convs]
    assert sn == [name == "spectral_norm"] * 5
    if name == "spectral_norm":
        for c in convs:  # the weight a convolution uses, as a (C_out, C_in*k*k) matrix, has sigma_max 1
            sigma = torch.linalg.matrix_norm(c.weight.detach().flatten(1), ord=2).item()
            assert sigma == pytest.approx(1.0, abs=0.05), sigma


def _run(main, root, out, steps, variant, resume=False, extra=()):
    argv = ["train", "--preset", "mini", "--data", str(root), "--out", str(out), "--max-steps", str(steps),
            "--ckpt-every", "1000", "--quiet"]
    for s in [*TINY, *VARIANTS[variant], *extra]:
        argv += ["--set", s]
    return main(argv + (["--resume"] if resume else []))


def test_build_models_takes_the_run_config():
    cfg = Config.preset("mini")
    for name in ("plain", "conditional", "spectral_norm"):
        c = Config.preset("mini")
        c.loss.disc_condition = "source" if name == "conditional" else "none"
        c.loss.disc_spectral_norm = name == "spectral_norm"
        for disc in (build_models(c)["disc"], build_models(c.model, c.loss)["disc"],
                     build_models(cfg, c.loss)["disc"]):     # an explicit loss config wins over cfg.loss
            _check_variant(disc, name)
    # the ModelConfig and preset-name forms keep building the paper's D ...
    for nets in (build_models(cfg.model), build_models("mini"), build_models(ModelConfig.preset("mini"))):
        _check_variant(nets["disc"], "plain")
    # ... and for the paper's D the run config gives the very weights the plain class gives (same RNG draws)
    set_seed(3)
    a = build_models(cfg)
    set_seed(3)
    b = {"depth": None, "disc": None, "pose": None}
    from ganvo_lite.models import DepthNet, PoseRegressor

    b["depth"], b["disc"], b["pose"] = DepthNet(cfg.model), Discriminator(cfg.model), PoseRegressor(cfg.model)
    for k in a:
        sa, sb = a[k].state_dict(), b[k].state_dict()
        assert sa.keys() == sb.keys() and all(torch.equal(sa[n], sb[n]) for n in sa), k
    with pytest.raises(ValueError, match="Config, a ModelConfig or a preset name"):
        build_models(3)


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_cli_trains_resumes_exactly_and_load_models_rebuilds_the_variant(tmp_path, mini_root, variant, capsys):
    from ganvo_lite.__main__ import main

    ref, run = tmp_path / "ref", tmp_path / "run"
    assert _run(main, mini_root, ref, STEPS, variant) == 0
    assert _run(main, mini_root, run, 3, variant) == 0
    # resuming without the variant's --set would build another D: refused, naming the file and the field
    field = VARIANTS[variant][0].split("=")[0]
    argv = ["train", "--preset", "mini", "--data", str(mini_root), "--out", str(run), "--max-steps", str(STEPS),
            "--quiet", "--resume"] + [a for s in TINY for a in ("--set", s)]
    capsys.readouterr()
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "checkpoint.pt" in err and f"trained with {field}=" in err, err
    assert load_checkpoint(run / "checkpoint.pt")["step"] == 3
    assert _run(main, mini_root, run, STEPS, variant, resume=True) == 0

    a, b = load_checkpoint(ref / "checkpoint.pt"), load_checkpoint(run / "checkpoint.pt")
    assert a["step"] == b["step"] == STEPS
    for name in ("depth", "disc", "pose"):
        sa, sb = a["models"][name], b["models"][name]
        assert sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa), name
    assert a["beta"] == b["beta"]
    # the GAN was really on: D's loss and the adversarial term are logged, finite and non-zero from step 3
    with open(ref / "log.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["step"]) for r in rows] == list(range(1, STEPS + 1))
    for r in rows[2:]:
        for key in ("l_adv", "l_disc", "d_real", "d_fake"):
            assert r[key] and math.isfinite(float(r[key])) and float(r[key]) > 0, (key, r)
    # load_models rebuilds this D from the stored config, with the trained weights
    models, cfg = load_models(ref / "checkpoint.pt")
    _check_variant(models["disc"], variant)
    stored = a["models"]["disc"]
    assert all(torch.equal(v, stored[k]) for k, v in models["disc"].state_dict().items())
    assert (cfg.loss.disc_condition, cfg.loss.disc_spectral_norm) == \
        (("source", False) if variant == "conditional" else ("none", True))


def test_resume_with_another_d_variant_is_refused(tmp_path, mini_root):
    from ganvo_lite.training import Trainer

    cfg = Config.preset("mini").apply_overrides(TINY)
    cfg.data.root = str(mini_root)
    torch.set_num_threads(1)
    Trainer(cfg, tmp_path, val_sets={}, quiet=True).fit(max_steps=1)
    other = Config.preset("mini").apply_overrides(TINY + ["loss.disc_condition=source"])
    other.data.root = str(mini_root)
    with pytest.raises(CheckpointError, match=r"checkpoint\.pt.*loss\.disc_condition='none'.*'source'"):
        Trainer(other, tmp_path, val_sets={}, quiet=True).resume()


@pytest.mark.parametrize("stored, claimed, what", [
    ("conditional", "plain", r"disc network has another architecture: features\.0\.weight is \(16, 6, 4, 4\) in "
                             r"the file, \(16, 3, 4, 4\)"),
    ("plain", "conditional", r"disc network has another architecture: features\.0\.weight is \(16, 3, 4, 4\)"),
    ("spectral_norm", "plain", r"disc network has another architecture: missing keys \['features\.0\.weight'"),
    ("plain", "spectral_norm", r"disc network has another architecture: missing keys "
                               r"\['features\.0\.parametrizations"),
])
def test_load_models_refuses_the_weights_of_another_d_variant(tmp_path, stored, claimed, what):
    """A checkpoint whose D weights are of one variant and whose config names another (a hand-edited
    config, or a file put together from two runs) is refused before any weight is copied."""

    def cfg_of(name):
        c = Config.preset("mini")
        c.loss.disc_condition = "source" if name == "conditional" else "none"
        c.loss.disc_spectral_norm = name == "spectral_norm"
        return c

    models = build_models(cfg_of(stored))
    path = tmp_path / f"{stored}_as_{claimed}.pt"
    save_checkpoint(path, {"format": "ganvo_lite.checkpoint/1", "config": cfg_of(claimed).to_dict(),
                           "models": {k: m.state_dict() for k, m in models.items()}})
    with pytest.raises(CheckpointError, match=rf"{path.name}.*{what}"):
        load_models(path)
