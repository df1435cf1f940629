"""The fine-tuning options of the real-frame recipe: ``data.mix_root`` (a second root's snippets in the same
stream) and ``train.average_last`` (the mean of the last kept checkpoints), and ``average_checkpoints``.

The mean is checked against hand-made checkpoints whose weights are known numbers, and the mixed set item by
item against the two datasets built on their own.
"""
from __future__ import annotations

import pytest
import torch

from ganvo_lite.config import Config
from ganvo_lite.errors import CheckpointError, ConfigError
from ganvo_lite.training.checkpoint import CHECKPOINT_FORMAT, average_checkpoints, load_checkpoint, save_checkpoint


def _ckpt(path, weight: float, count: int, step: int):
    """A minimal training-checkpoint dict: one net with a float weight, a float BN statistic, an int counter."""
    models = {"pose": {"w": torch.full((2, 3), weight), "bn.running_var": torch.tensor([weight, 2 * weight]),
                       "bn.num_batches_tracked": torch.tensor(count)}}
    return save_checkpoint(path, {"format": CHECKPOINT_FORMAT, "step": step, "models": models,
                                  "optimizers": {"pose": f"state {step}"}})


def test_average_checkpoints_is_the_mean_of_the_floats_and_keeps_the_last_rest(tmp_path):
    paths = [_ckpt(tmp_path / f"c{i}.pt", w, c, s) for i, (w, c, s) in enumerate([(1.0, 10, 50), (2.0, 20, 100),
                                                                                   (6.0, 30, 150)])]
    out = load_checkpoint(average_checkpoints(paths, tmp_path / "avg.pt"))
    sd = out["models"]["pose"]
    assert torch.equal(sd["w"], torch.full((2, 3), 3.0))                       # (1 + 2 + 6) / 3
    assert torch.equal(sd["bn.running_var"], torch.tensor([3.0, 6.0]))
    assert sd["bn.num_batches_tracked"].item() == 30 and out["step"] == 150    # the last one's
    assert out["optimizers"] == {"pose": "state 150"} and out["averaged_from"] == ["c0.pt", "c1.pt", "c2.pt"]
    with pytest.raises(CheckpointError, match="no checkpoints"):
        average_checkpoints([], tmp_path / "none.pt")
    odd = save_checkpoint(tmp_path / "odd.pt", {"format": CHECKPOINT_FORMAT, "step": 1,
                                                "models": {"pose": {"v": torch.zeros(1)}}})
    with pytest.raises(CheckpointError, match="differs"):
        average_checkpoints([paths[0], odd], tmp_path / "bad.pt")


def test_average_last_needs_kept_checkpoints():
    cfg = Config.preset("mini")
    with pytest.raises(ConfigError, match="train.keep_every"):
        cfg.apply_overrides(["train.average_last=8"])
    cfg.apply_overrides(["train.keep_every=50", "train.average_last=8"])
    assert cfg.train.average_last == 8
    with pytest.raises(ConfigError, match="train.average_last"):
        cfg.apply_overrides(["train.average_last=-1"])


def test_mix_root_pairs_every_snippet_with_one_of_the_second_root(mini_root):
    from ganvo_lite.training.data import MixedSnippets, build_train_set

    cfg = Config.preset("mini")
    cfg.data.root, cfg.data.augment = str(mini_root), False
    alone = build_train_set(cfg)
    cfg.data.mix_root = "mini"                     # the miniature dataset again: the second half is known
    mixed = build_train_set(cfg)
    assert isinstance(mixed, MixedSnippets) and len(mixed) == 2 * len(alone)
    n = len(alone)
    for i in (0, n // 2, n - 1):                   # first half: the root's own snippets, in order
        assert torch.equal(mixed[i]["imgs"], alone[i]["imgs"])
    # second half: n indices evenly spread over the mix root's n snippets -> here every snippet once
    assert torch.equal(mixed[n]["imgs"], alone[0]["imgs"]) and torch.equal(mixed[2 * n - 1]["imgs"], alone[n - 1]["imgs"])


def test_train_writes_the_mean_of_the_last_kept_checkpoints(tmp_path, mini_root, capsys):
    from ganvo_lite.__main__ import main

    out = tmp_path / "run"
    rc = main(["train", "--preset", "mini", "--data", str(mini_root), "--out", str(out), "--max-steps", "4",
               "--quiet", "--set", "train.keep_every=1", "--set", "train.average_last=2", "--set", "train.val_every=0",
               "--set", "train.threads=1", "--set", "loss.gan=False"])
    assert rc == 0, capsys.readouterr()
    assert "checkpoint_avg.pt" in capsys.readouterr().out
    avg = load_checkpoint(out / "checkpoint_avg.pt")
    a, b = (load_checkpoint(out / f"checkpoint_000000{s}.pt") for s in (3, 4))
    assert avg["averaged_from"] == ["checkpoint_0000003.pt", "checkpoint_0000004.pt"]
    for k, v in avg["models"]["pose"].items():
        if v.is_floating_point():
            torch.testing.assert_close(v, (a["models"]["pose"][k] + b["models"]["pose"][k]) / 2)
