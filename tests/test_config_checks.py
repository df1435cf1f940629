"""Config and option values are checked where they are parsed: an out-of-range number or an unknown choice in
``--set``, in a config file (``train --config``), in ``Config.from_dict`` or in a command's own options is one
line ``error: KEY: problem; what to do`` and exit status 1, before torch is imported (so nothing hangs).

The expected ranges below are written out by hand from each field's meaning (a learning rate > 0, a count of
steps >= 1, a share in [0, 1], ...), not read from ``RULES``."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ganvo_lite.__main__ import main
from ganvo_lite.config import Config, ConfigError, ModelConfig, TrainConfig

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(REPO), "TQDM_DISABLE": "1"}

#: (family, key, bad value as --set text, words the message must contain)
BAD = [
    ("lr", "train.lr", "-1", "> 0"),
    ("lr", "train.lr_disc", "0", "> 0"),
    ("lr", "train.pose_lr_scale", "-2", "> 0"),
    ("steps", "train.max_steps", "-3", ">= 1"),
    ("steps", "train.log_every", "0", ">= 1"),
    ("steps", "train.ckpt_every", "0", ">= 1"),
    ("steps", "train.lr_decay_every", "-400", ">= 0"),
    ("steps", "loss.gan_start_step", "-1", ">= 0"),
    ("threads", "train.threads", "-2", ">= 0"),
    ("threads", "train.num_workers", "-1", ">= 0"),
    ("batch sizes", "train.batch_size", "0", ">= 1"),
    ("batch sizes", "data.height", "0", ">= 1"),
    ("weights", "loss.smoothness_weight", "-0.001", ">= 0"),
    ("weights", "loss.r1_weight", "-1", ">= 0"),
    ("weights", "loss.beta", "-0.5", ">= 0"),
    ("weights", "train.weight_decay", "-1e-4", ">= 0"),
    ("probabilities", "loss.ssim_weight", "1.5", "in [0, 1]"),
    ("probabilities", "train.lr_decay_every_fraction", "-0.1", "in [0, 1]"),
    ("probabilities", "train.lr_final_ratio", "2", "in [0, 1]"),
    ("probabilities", "loss.beta_momentum", "1", "in [0, 1)"),
    ("probabilities", "train.adam_beta2", "1.0", "in [0, 1)"),
    ("probabilities", "train.lr_decay", "0", "in (0, 1]"),
    ("enums", "train.lr_schedule", "linear", "'cosine'"),
    ("enums", "model.gen_upsample", "cubic", "'bilinear'"),
    ("enums", "train.amp", "fp8", "'bf16'"),
    ("enums", "loss.disc_input", "zeroed", "'masked'"),
    ("enums", "train.device", "gpu", "cuda:N"),
]
IDS = [f"{family}:{key}" for family, key, _, _ in BAD]
#: the first case of each family (the config-file test runs a whole command per case)
ONE_PER_FAMILY = [next(b for b in BAD if b[0] == family) for family in dict.fromkeys(b[0] for b in BAD)]


def _json_value(text):
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def _one_line_error(capsys, argv) -> str:
    rc = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1, (rc, err)
    assert len(err) == 1 and err[0].startswith("error: "), err
    return err[0]


@pytest.mark.parametrize("family, key, raw, words", BAD, ids=IDS)
def test_set_refuses_out_of_range_and_unknown_choices(family, key, raw, words):
    cfg = Config.preset("mini")
    before = cfg.to_dict()
    with pytest.raises(ConfigError) as err:
        cfg.apply_overrides(["train.lr=5e-4", f"{key}={raw}"])   # a good item first: nothing may be applied
    message = str(err.value)
    assert message.startswith(f"--set {key}: ") and "\n" not in message, message
    assert words in message and "; use" in message, message   # the problem; what to do
    assert cfg.to_dict() == before


@pytest.mark.parametrize("family, key, raw, words", BAD, ids=IDS)
def test_from_dict_refuses_them(family, key, raw, words):
    d = Config.preset("mini").to_dict()
    section, name = key.split(".")
    d[section][name] = _json_value(raw)
    with pytest.raises(ConfigError) as err:
        Config.from_dict(d)
    assert str(err.value).startswith(f"{key}: ") and words in str(err.value), str(err.value)


@pytest.mark.parametrize("family, key, raw, words", ONE_PER_FAMILY, ids=[b[0] for b in ONE_PER_FAMILY])
def test_config_file_with_a_bad_value_is_one_line(capsys, tmp_path, family, key, raw, words):
    d = Config.preset("mini").to_dict()
    section, name = key.split(".")
    d[section][name] = _json_value(raw)
    path = tmp_path / "config.json"
    path.write_text(json.dumps(d))
    line = _one_line_error(capsys, ["train", "--config", str(path), "--out", str(tmp_path / "run")])
    assert line.startswith(f"error: {path}: {key}: ") and words in line, line
    assert not (tmp_path / "run").exists()


def test_config_file_that_is_not_json_or_has_a_wrong_type(capsys, tmp_path):
    path = tmp_path / "config.json"
    path.write_text("{not json")
    line = _one_line_error(capsys, ["train", "--config", str(path), "--out", str(tmp_path / "run")])
    assert str(path) in line and "JSON" in line
    d = Config.preset("mini").to_dict()
    d["train"]["max_steps"] = "many"
    path.write_text(json.dumps(d))
    line = _one_line_error(capsys, ["train", "--config", str(path), "--out", str(tmp_path / "run")])
    assert "train.max_steps: 'many' (str) is not an int" in line, line


def test_set_on_the_command_line_is_one_line(capsys, tmp_path):
    line = _one_line_error(capsys, ["train", "--out", str(tmp_path), "--set", "train.lr=-1"])
    assert line.startswith("error: --set train.lr: -1.0 is out of range; use a value > 0"), line


def test_boundary_values_are_accepted():
    """Each range's closed end and the '0 = off' settings pass: the checks refuse only what cannot work."""
    cfg = Config.preset("mini").apply_overrides([
        "train.threads=0", "train.lr_decay_every_fraction=1", "train.lr_final_ratio=0", "loss.ssim_weight=1",
        "loss.beta_momentum=0", "loss.beta=0", "loss.beta=auto", "train.lr_decay=1", "train.val_every=0",
        "train.max_steps=1", "train.device=cuda:1", "train.lr_schedule=cosine", "model.gen_upsample=nearest",
        "data.snippet_length=5"])
    assert cfg.train.lr_decay_every_fraction == 1.0 and cfg.loss.beta == "auto" and cfg.data.snippet_length == 5


def test_fields_checked_together():
    with pytest.raises(ConfigError, match=r"^--set data\.snippet_length: 4 is even; use an odd number"):
        Config.preset("mini").apply_overrides(["data.snippet_length=4"])
    with pytest.raises(ConfigError, match="model.min_depth"):
        ModelConfig(min_depth=10.0, max_depth=1.0)


def test_presets_and_the_committed_checkpoint_pass_the_checks():
    import torch

    for name in ("mini", "kitti"):
        assert Config.preset(name).validate().preset_name == name
    state = torch.load(REPO / "data" / "checkpoints" / "ganvo_mini.pt", map_location="cpu", weights_only=True)
    cfg = Config.from_dict(state["config"])
    assert cfg.model == ModelConfig.from_dict(state["config"]["model"])


def test_validate_after_a_change_by_hand():
    cfg = Config.preset("mini")
    cfg.train.batch_size = 0
    with pytest.raises(ConfigError, match=r"^train\.batch_size: 0 is out of range; use a value >= 1$"):
        cfg.validate()
    with pytest.raises(ConfigError, match=r"^train\.lr: -1\.0 is out of range"):
        TrainConfig(lr=-1)


# ---------------------------------------------------------------- the commands' own options, in a real process
#: runs the CLI and then reports whether torch was imported (a bad option must stop before torch loads)
PROBE = """
import sys
from ganvo_lite.__main__ import main
rc = main(sys.argv[1:])
print("TORCH", "torch" in sys.modules)
sys.exit(rc)
"""

OPTIONS = [
    (["train", "--out", "{tmp}/run", "--max-steps", "-3"], "--max-steps", ">= 1"),
    (["train", "--out", "{tmp}/run", "--batch-size", "0"], "--batch-size", ">= 1"),
    (["train", "--out", "{tmp}/run", "--lr", "-1"], "--lr", "> 0"),
    (["train", "--out", "{tmp}/run", "--threads", "-2"], "--threads", ">= 0"),
    (["train", "--out", "{tmp}/run", "--log-every", "0"], "--log-every", ">= 1"),
    (["train", "--out", "{tmp}/run", "--device", "gpu"], "--device", "cuda:N"),
    (["train", "--out", "{tmp}/run", "--set", "train.threads=-2"], "--set train.threads", ">= 0"),
    (["infer", "--checkpoint", "{tmp}/c.pt", "--images", "{tmp}", "--batch-size", "0"], "--batch-size", ">= 1"),
    (["infer", "--checkpoint", "{tmp}/c.pt", "--images", "{tmp}", "--fps", "-25"], "--fps", ">= 0"),
    (["make-mini", "--root", "{tmp}/mini", "--workers", "0"], "--workers", ">= 1"),
    (["make-mini", "--root", "{tmp}/mini", "--seed", "-1"], "--seed", ">= 0"),
    (["bench", "--repeats", "0"], "--repeats", ">= 1"),
    (["bench", "--threads", "-1"], "--threads", ">= 0"),
    (["bench", "--sections", "warp,nope"], "--sections", "'nope'"),
]


@pytest.mark.parametrize("argv, key, words", OPTIONS, ids=[" ".join(a[:1] + a[-2:]) for a, _, _ in OPTIONS])
def test_command_options_out_of_range_exit_1_at_once(tmp_path, argv, key, words):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    proc = subprocess.run([sys.executable, "-c", PROBE, *argv], cwd=REPO, env=ENV, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 1, (proc.returncode, proc.stderr[-2000:])
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {key}: ") and words in lines[0], proc.stderr
    assert "TORCH False" in proc.stdout, "the option was checked only after torch was imported"
    assert not (tmp_path / "run").exists() and not (tmp_path / "mini").exists()
