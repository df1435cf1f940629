"""The command line as a new user meets it: `--set` parses values to the field's type, the
project's own errors are one line and a non-zero exit (traceback only with --debug / GANVO_DEBUG=1),
`--help` does not import torch, created files respect the umask, and the demo's table does not present
a run that stopped before it could learn as a result."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ganvo_lite.__main__ import main
from ganvo_lite.config import Config, ConfigError, LossConfig, parse_value
from ganvo_lite.errors import CheckpointError, DataFormatError, DepthCollapseError, NonFiniteLossError

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(REPO), "TQDM_DISABLE": "1", "OMP_NUM_THREADS": "1"}


# ---------------------------------------------------------------- --set
@pytest.mark.parametrize("text, value", [("False", False), ("false", False), ("0", False), ("NO", False),
                                         ("off", False), ("True", True), ("1", True), ("yes", True)])
def test_set_bool_spellings(text, value):
    cfg = Config.preset("kitti")
    cfg.loss.gan = not value
    cfg.apply_overrides([f"loss.gan={text}"])
    assert cfg.loss.gan is value


def test_set_parses_to_the_field_type():
    cfg = Config.preset("mini").apply_overrides([
        "train.lr=2e-4", "train.max_steps=300", "train.device=cuda:1", "train.amp=bf16", "loss.beta=0.5",
        "data.pose_sequences=09", "model.enc_channels=[8, 16, 32, 64, 64, 64, 64]", "train.seed=200_000"])
    assert cfg.train.lr == 2e-4 and type(cfg.train.lr) is float
    assert cfg.train.max_steps == 300 and type(cfg.train.max_steps) is int
    assert cfg.train.device == "cuda:1" and cfg.train.amp == "bf16" and cfg.train.seed == 200000
    assert cfg.loss.beta == 0.5 and type(cfg.loss.beta) is float
    assert cfg.data.pose_sequences == ["09"]
    assert cfg.model.enc_channels == (8, 16, 32, 64, 64, 64, 64)   # a tuple field stays a tuple of ints
    cfg.apply_overrides(["loss.beta=auto", "data.pose_sequences=09,10", 'data.pose_sequences=["00", "10"]'])
    assert cfg.loss.beta == "auto" and cfg.data.pose_sequences == ["00", "10"]
    # a float field accepts an integer literal as a float
    assert type(Config.preset("mini").apply_overrides(["train.lr=1"]).train.lr) is float


@pytest.mark.parametrize("item, words", [
    ("train.lr=abc", ["train.lr", "'abc'", "float"]),
    ("loss.gan=maybe", ["loss.gan", "'maybe'", "bool"]),
    ("train.max_steps=1.5", ["train.max_steps", "'1.5'", "int"]),
    ("loss.beta=often", ["loss.beta", "'often'", "float", "'auto'"]),
    ("train.amp=fp8", ["train.amp", "'fp8'", "'bf16'"]),
    ("model.enc_channels=[8, x]", ["model.enc_channels", "list"]),
    ("loss.nope=1", ["loss", "no field 'nope'"]),
    ("optim.lr=1", ["unknown config section 'optim'"]),
    ("train.lr", ["SECTION.FIELD=VALUE"]),
])
def test_set_rejects_what_does_not_parse(item, words):
    cfg = Config.preset("mini")
    before = cfg.to_dict()
    with pytest.raises(ConfigError) as err:
        cfg.apply_overrides(["train.lr=5e-5", item])   # a valid item first: nothing may be applied
    message = str(err.value)
    assert "\n" not in message
    for w in words:
        assert w in message, (w, message)
    assert cfg.to_dict() == before


def test_parse_value_hand_cases():
    assert parse_value("3", int) == 3 and parse_value("-2.5e-3", float) == -2.5e-3
    assert parse_value("1,2", tuple[int, int]) == (1, 2)
    with pytest.raises(ValueError, match="2 items, expected 3"):
        parse_value("1,2", tuple[int, int, int])
    assert parse_value("none", float | None) is None
    assert parse_value("", list[str]) == []


def test_set_on_the_command_line_gives_false(tmp_path, mini_root):
    """`--set loss.gan=False` used to store the string 'False' (true) and switch the GAN on."""
    from ganvo_lite.commands.train import config_from_args
    from ganvo_lite.__main__ import build_parser

    args = build_parser("train").parse_args(["train", "--preset", "kitti", "--out", str(tmp_path),
                                             "--set", "loss.gan=False", "--set", "train.lr=1e-4"])
    cfg = config_from_args(args)
    assert cfg.loss.gan is False and cfg.train.lr == 1e-4
    assert LossConfig().gan is True   # the class default is untouched


# ---------------------------------------------------------------- one-line errors
def _one_line_error(capsys, argv, *words):
    rc = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1, (rc, err)
    assert len(err) == 1 and err[0].startswith("error: "), err
    for w in words:
        assert w in err[0], (w, err[0])
    assert "Traceback" not in err[0]
    return err[0]


def test_bad_set_value_is_one_line(capsys, tmp_path):
    _one_line_error(capsys, ["train", "--out", str(tmp_path), "--set", "loss.gan=maybe"], "loss.gan", "maybe", "bool")
    _one_line_error(capsys, ["train", "--out", str(tmp_path), "--set", "train.lr=abc"], "train.lr", "abc", "float")


def test_resume_without_checkpoint_is_an_error(capsys, tmp_path):
    line = _one_line_error(capsys, ["train", "--out", str(tmp_path / "empty"), "--resume"],
                           str(tmp_path / "empty" / "checkpoint.pt"), "--resume")
    assert "without --resume" in line    # what to do
    assert not (tmp_path / "empty" / "checkpoint.pt").exists()


def test_missing_data_root_and_config_file(capsys, tmp_path):
    _one_line_error(capsys, ["train", "--out", str(tmp_path / "r"), "--data", str(tmp_path / "nowhere"), "--quiet"],
                    str(tmp_path / "nowhere"), "not found")
    _one_line_error(capsys, ["train", "--out", str(tmp_path / "r"), "--config", str(tmp_path / "c.json")],
                    str(tmp_path / "c.json"))


def test_truncated_checkpoint_is_one_line_without_torch_internals(capsys, tmp_path, mini_root):
    from ganvo_lite.models import build_models
    from ganvo_lite.training import save_checkpoint

    cfg = Config.preset("mini")
    good = tmp_path / "good.pt"
    save_checkpoint(good, {"format": "ganvo_lite.checkpoint/1", "config": cfg.to_dict(),
                           "models": {k: m.state_dict() for k, m in build_models(cfg.model).items()}})
    data = good.read_bytes()
    cut = tmp_path / "cut.pt"
    cut.write_bytes(data[: len(data) // 2])
    line = _one_line_error(capsys, ["demo", "--checkpoint", str(cut), "--data", str(mini_root),
                                    "--out", str(tmp_path / "demo")], str(cut), "truncated")
    assert "miniz" not in line and "PytorchStreamReader" not in line
    (tmp_path / "empty.pt").write_bytes(b"")
    _one_line_error(capsys, ["demo", "--checkpoint", str(tmp_path / "empty.pt"), "--data", str(mini_root),
                             "--out", str(tmp_path / "demo")], "empty.pt", "empty")


def test_prepare_without_input_fails(capsys, tmp_path):
    (tmp_path / "empty").mkdir()
    rc = main(["prepare", "kitti-raw", "--root", str(tmp_path / "empty"), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc != 0
    assert len(err) == 1 and str(tmp_path / "empty") in err[0], err


@pytest.mark.parametrize("exc", [
    DataFormatError("/data/calib.txt", "line 3 'P2:' has 11 numbers, expected 12"),
    CheckpointError("/runs/a/checkpoint.pt", "trained with preset 'mini', requested 'kitti'"),
    ConfigError("train.amp must be 'none', 'bf16' or 'fp16', got 'fp8'"),
    NonFiniteLossError("non-finite loss at step 4 (L_g): nan; the last checkpoint is unchanged"),
    DepthCollapseError("depth collapse at step 400: log-depth spread 0.100 < 0.3 for 4 log rows"),
    FileNotFoundError(2, "No such file or directory", "/data/missing.png"),
])
def test_every_project_error_is_one_line(capsys, monkeypatch, tmp_path, exc):
    from ganvo_lite.commands import train

    def fail(args):
        raise exc

    monkeypatch.setattr(train, "run", fail)
    line = _one_line_error(capsys, ["train", "--out", str(tmp_path)])
    assert line == f"error: {' '.join(str(exc).split()) if not isinstance(exc, FileNotFoundError) else '/data/missing.png: No such file or directory'} (--debug for the traceback)"


def test_an_unexpected_error_keeps_its_traceback(monkeypatch, tmp_path):
    """A bug is not dressed up as a user error."""
    from ganvo_lite.commands import train

    def fail(args):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(train, "run", fail)
    with pytest.raises(ZeroDivisionError):
        main(["train", "--out", str(tmp_path)])


def test_depth_collapse_on_the_command_line_is_one_line(capsys, tmp_path, mini_root):
    tiny = ["data.height=32", "data.width=96", "train.batch_size=2", "train.val_every=0", "train.log_every=1",
            "train.threads=1", "train.collapse_spread=100", "train.collapse_warmup=1", "train.collapse_patience=2"]
    argv = ["train", "--data", str(mini_root), "--out", str(tmp_path / "run"), "--max-steps", "5", "--quiet"]
    for item in tiny:
        argv += ["--set", item]
    _one_line_error(capsys, argv, "depth collapse at step 2", "learning rate")


def test_debug_shows_the_traceback(tmp_path, monkeypatch):
    argv = ["train", "--out", str(tmp_path), "--set", "train.lr=abc"]
    with pytest.raises(ConfigError, match="train.lr"):
        main(["--debug", *argv])
    with pytest.raises(ConfigError):
        main([*argv, "--debug"])            # also after the command
    monkeypatch.setenv("GANVO_DEBUG", "1")
    with pytest.raises(ConfigError):
        main(argv)
    with pytest.raises(CheckpointError):
        main(["train", "--out", str(tmp_path / "x"), "--resume"])


def test_error_in_a_real_process_is_one_line_and_exit_1(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "ganvo_lite", "train", "--out", str(tmp_path), "--resume"],
                          cwd=REPO, env=ENV, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("error: "), proc.stderr
    assert "Traceback" not in proc.stderr


# ---------------------------------------------------------------- --help is light
HELP_PROBE = """
import sys
from ganvo_lite.__main__ import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
print("HEAVY", sorted(m for m in ("torch", "matplotlib") if m in sys.modules))  # seconds each to import
"""


def _heavy_modules_after(argv):
    proc = subprocess.run([sys.executable, "-c", HELP_PROBE, *argv], cwd=REPO, env=ENV, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "usage:" in proc.stdout
    return proc.stdout.rsplit("HEAVY", 1)[1].strip()


@pytest.mark.parametrize("argv", [["--help"], ["bench", "--help"], ["prepare", "--help"], ["evaluate", "--help"],
                                  ["make-mini", "--help"], ["evaluate-trajectory", "--help"], ["infer", "--help"]])
def test_help_does_not_import_torch(argv):
    assert _heavy_modules_after(argv) == "[]"


@pytest.mark.parametrize("argv", [["train", "--help"], ["demo", "--help"]])
def test_help_of_training_commands_does_not_import_torch(argv):
    assert _heavy_modules_after(argv) == "[]"


def test_lr_help_shows_the_presets_values(capsys):
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    lr = {name: Config.preset(name).train.lr for name in ("mini", "kitti")}
    assert f"mini {lr['mini']:g}, kitti {lr['kitti']:g}" in text, text
    assert lr["mini"] == 1e-3 and lr["kitti"] == 5e-4   # the help once mis-stated them


# ---------------------------------------------------------------- file modes
@pytest.mark.skipif(sys.platform.startswith("win"), reason="POSIX file modes")
@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_written_files_respect_the_umask(tmp_path, umask, mode):
    import numpy as np

    from ganvo_lite.fileio import atomic_write, write_png
    from ganvo_lite.training import save_checkpoint

    old = os.umask(umask)
    try:
        with atomic_write(tmp_path / "metrics.json", "w") as f:
            f.write("{}")
        save_checkpoint(tmp_path / "checkpoint.pt", {"format": "x"})
        write_png(tmp_path / "depth.png", np.zeros((4, 4), np.uint16))
    finally:
        os.umask(old)
    for name in ("metrics.json", "checkpoint.pt", "depth.png"):
        assert (tmp_path / name).stat().st_mode & 0o777 == mode, (name, oct((tmp_path / name).stat().st_mode))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.pt", "depth.png", "metrics.json"]


# ---------------------------------------------------------------- demo
def test_demo_stopped_by_time_limit_is_not_presented_as_a_result(tmp_path, mini_root, capsys, monkeypatch):
    """A tiny --minutes limit stops after the first step: the table must say it is not a result, the
    progress bar counts to the requested steps, and metrics.json records it. (In-process, validating on
    8 depth frames and sequence 09 only, to keep the test cheap; the demo itself uses everything.)"""
    from ganvo_lite.commands import demo

    def small_validation(args):
        cfg = demo_config(args)
        cfg.data.val_max_frames, cfg.data.pose_sequences = 8, ["09"]
        return cfg

    demo_config = demo.demo_config
    monkeypatch.setattr(demo, "demo_config", small_validation)
    monkeypatch.delenv("TQDM_DISABLE", raising=False)
    out = tmp_path / "demo"
    assert main(["demo", "--data", str(mini_root), "--out", str(out), "--steps", "600", "--minutes", "0.0001",
                 "--threads", "1", "--verbose"]) == 0
    captured = capsys.readouterr()
    assert "/600" in captured.err                 # the bar's total is the step budget
    report = json.loads((out / "metrics.json").read_text())
    assert report["result"] is False and 1 <= report["steps"] < demo.MIN_STEPS_TO_LEARN
    table = captured.out.split("every measure", 1)[1]
    assert "NOT A RESULT" in table and "--minutes" in table and f"{report['steps']} of 600 steps" in table
    ours_rows = [ln for ln in table.splitlines() if ln.startswith("abs_rel")]
    assert ours_rows and ours_rows[0].split()[1] == "n/a"    # our column has no numbers
    assert "Garg crop" in captured.out and "Eigen crop" not in captured.out
    # every metric validate() returned (depth and pose, whatever they are) is a row of the table
    assert any(k.startswith("ate") for k in report["ours"]) and "abs_rel" in report["ours"]
    for key in report["ours"]:
        assert any(ln.split()[:1] == [key] for ln in table.splitlines()), key
    assert (out / "depth.png").is_file() and (out / "trajectory.png").is_file()


def test_results_table_lists_every_metric_and_sizes_columns():
    from ganvo_lite.commands.demo import results_table

    ours = {"abs_rel": 0.2, "ate_09": 0.11, "a_new_pose_metric_with_a_long_name_09": 12.5}
    base = {"constant_depth": {"abs_rel": 0.488}, "constant_speed": {"ate_09": 0.0535}}
    lines = results_table(ours, base).splitlines()
    assert [ln.split()[0] for ln in lines[2:]] == list(ours)
    header_end = len(lines[0])
    assert all(len(ln) == header_end for ln in lines[2:])           # right-aligned, nothing overflows
    row = lines[2 + 2].split()
    assert row == ["a_new_pose_metric_with_a_long_name_09", "12.500", "-", "-", "-"]
    assert lines[2].split()[1:] == ["0.200", "0.488", "-", "-"]


def test_demo_shows_progress_while_the_dataset_renders(monkeypatch):
    """The demo asks ensure_mini for its progress bar (silent only with --quiet)."""
    import ganvo_lite.mini as mini
    from ganvo_lite.commands import demo

    calls = []
    monkeypatch.setattr(mini, "ensure_mini", lambda **kw: calls.append(kw) or Path("/mini"))
    assert demo._ensure_mini(quiet=False) == Path("/mini") and demo._ensure_mini(quiet=True) == Path("/mini")
    assert [c.get("progress") for c in calls] == [True, False]
