"""Training machinery: checkpoints (atomic, weights_only, architecture checks), exact resume after
SIGKILL, the NaN guard, the collapse guard, config round trips and the CLI."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from ganvo_lite.config import Config, ConfigError, LossConfig
from ganvo_lite.errors import CheckpointError, NonFiniteLossError
from ganvo_lite.training import (DepthCollapseError, ResumableSampler, Trainer, load_checkpoint, load_models,
                                 save_checkpoint)

REPO = Path(__file__).resolve().parents[1]
#: a tiny run: mini networks at 32x96, batch 2, one thread (each step ~0.1 s; robust to a busy machine)
TINY = ["data.height=32", "data.width=96", "train.batch_size=2", "train.val_every=0", "train.log_every=1",
        "train.threads=1", "data.augment=true",
        "loss.gan=true", "loss.gan_start_step=2"]   # the full GANVO step (D update + adversarial term) from step 2


def tiny_config(root, **train) -> Config:
    """The TINY run's config; also applies its one torch thread to this process, as the CLI would (a
    Trainer sets no threads itself; 2 threads on a busy 2-core machine made these steps ~10x slower)."""
    from ganvo_lite.commands.train import apply_overrides
    from ganvo_lite.runtime import configure_torch

    cfg = apply_overrides(Config.preset("mini"), TINY)
    cfg.data.root = str(root)
    for k, v in train.items():
        setattr(cfg.train, k, v)
    configure_torch(cfg.train.threads)
    return cfg


@pytest.fixture(autouse=True, scope="module")
def _flush_denormal():
    """In-process training here runs GAN steps: flush subnormals as the CLI does (ganvo_lite.runtime;
    ~10x faster CPU GAN steps). Trainer itself no longer sets it."""
    from ganvo_lite.runtime import configure_torch

    configure_torch(0, flush_denormal=True)


def _states_equal(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


# ---------------------------------------------------------------- config
def test_config_round_trip_and_presets():
    for name in ("mini", "kitti"):
        cfg = Config.preset(name)
        assert Config.from_dict(cfg.to_dict()) == cfg
    mini, kitti = Config.preset("mini"), Config.preset("kitti")
    assert (mini.data.height, mini.data.width) == (64, 208)
    assert (kitti.data.height, kitti.data.width, kitti.train.batch_size) == (128, 416, 8)
    assert (kitti.train.adam_beta1, kitti.train.adam_beta2, kitti.train.lr) == (0.9, 0.999, 5e-4)
    with pytest.raises(ValueError, match="unknown field"):
        Config.from_dict({**mini.to_dict(), "loss": {"no_such_switch": 1}})
    with pytest.raises(ValueError, match="preset"):
        Config.preset("huge")


def test_cli_set_overrides_fields_with_types():
    from ganvo_lite.commands.train import apply_overrides

    cfg = apply_overrides(Config.preset("mini"), ["loss.gan=false", "train.lr=1e-3", "loss.beta=0.5",
                                                  "data.pose_sequences=[\"09\"]", "train.amp=bf16"])
    assert cfg.loss.gan is False and cfg.train.lr == 1e-3 and cfg.loss.beta == 0.5
    assert cfg.data.pose_sequences == ["09"] and cfg.train.amp == "bf16"
    with pytest.raises(ConfigError, match="no field"):
        apply_overrides(Config.preset("mini"), ["loss.nope=1"])


# ---------------------------------------------------------------- sampler
def test_resumable_sampler_skips_consumed_batches_and_splits_ranks():
    data = list(range(10))
    full = ResumableSampler(data, seed=3)
    full.set_position(epoch=2, batches_done=0, batch_size=3)
    order = list(full)
    part = ResumableSampler(data, seed=3)
    part.set_position(epoch=2, batches_done=2, batch_size=3)
    assert list(part) == order[6:] and len(part) == 4
    other = ResumableSampler(data, seed=3)
    other.set_position(epoch=3, batches_done=0, batch_size=3)
    assert list(other) != order and sorted(other) == sorted(order)
    r0, r1 = ResumableSampler(data, 2, 0, seed=3), ResumableSampler(data, 2, 1, seed=3)
    assert not set(r0) & set(r1) and len(list(r0)) == 5


# ---------------------------------------------------------------- checkpoints
def test_checkpoint_atomic_and_weights_only(tmp_path):
    path = tmp_path / "c.pt"
    save_checkpoint(path, {"format": "ganvo_lite.checkpoint/1", "x": torch.arange(3)})
    assert torch.equal(load_checkpoint(path)["x"], torch.arange(3))
    assert [p.name for p in tmp_path.iterdir()] == ["c.pt"]   # no temporary file left behind
    # a pickle that needs arbitrary code (a python object) is refused by weights_only=True
    torch.save({"format": "ganvo_lite.checkpoint/1", "obj": Path("x")}, tmp_path / "evil.pt")
    with pytest.raises(CheckpointError, match="evil.pt"):
        load_checkpoint(tmp_path / "evil.pt")
    with pytest.raises(CheckpointError, match="not found"):
        load_checkpoint(tmp_path / "missing.pt")
    torch.save({"something": 1}, tmp_path / "other.pt")
    with pytest.raises(CheckpointError, match="not a ganvo_lite checkpoint"):
        load_checkpoint(tmp_path / "other.pt")


def _fake_checkpoint(path, cfg: Config, models) -> None:
    save_checkpoint(path, {"format": "ganvo_lite.checkpoint/1", "config": cfg.to_dict(),
                           "models": {k: m.state_dict() for k, m in models.items()}})


def test_load_models_rejects_other_preset_and_architecture(tmp_path):
    from ganvo_lite.models import build_models

    cfg = Config.preset("mini")
    torch.manual_seed(1)
    models = build_models(cfg.model)
    path = tmp_path / "mini.pt"
    _fake_checkpoint(path, cfg, models)
    loaded, loaded_cfg = load_models(path, "cpu", expect="mini")
    assert loaded_cfg == cfg
    assert _states_equal(loaded["depth"].state_dict(), models["depth"].state_dict())
    with pytest.raises(CheckpointError, match=r"mini\.pt.*preset 'mini', requested 'kitti'"):
        load_models(path, "cpu", expect="kitti")
    other = Config.preset("mini")
    other.model = other.model.replace(lstm_hidden=64)
    with pytest.raises(CheckpointError, match=r"mini\.pt.*lstm_hidden"):
        load_models(path, "cpu", expect=other)
    # weights of one architecture under the config of another: caught by the key/shape check
    bad = tmp_path / "bad.pt"
    _fake_checkpoint(bad, other, models)
    with pytest.raises(CheckpointError, match=r"bad\.pt.*pose network has another architecture"):
        load_models(bad, "cpu")


# ---------------------------------------------------------------- resume after SIGKILL (CLI)
def _train_cmd(root, out, steps, resume=False):
    cmd = [sys.executable, "-m", "ganvo_lite", "train", "--preset", "mini", "--data", str(root), "--out", str(out),
           "--max-steps", str(steps), "--ckpt-every", "3", "--quiet"]
    for s in TINY:
        cmd += ["--set", s]
    return cmd + (["--resume"] if resume else [])


@pytest.mark.slow   # three training processes
def test_resume_after_sigkill_is_exact(tmp_path, mini_root):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    steps = 12
    ref, run = tmp_path / "ref", tmp_path / "run"
    subprocess.run(_train_cmd(mini_root, ref, steps), check=True, env=env, cwd=REPO, timeout=120)

    proc = subprocess.Popen(_train_cmd(mini_root, run, steps), env=env, cwd=REPO)
    ckpt = run / "checkpoint.pt"
    deadline = time.time() + 120
    while not ckpt.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.005)
    assert proc.poll() is None, "training ended before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    killed_at = load_checkpoint(ckpt)["step"]
    assert 0 < killed_at < steps
    subprocess.run(_train_cmd(mini_root, run, steps, resume=True), check=True, env=env, cwd=REPO, timeout=120)

    a, b = load_checkpoint(ref / "checkpoint.pt"), load_checkpoint(ckpt)
    assert a["step"] == b["step"] == steps
    for name in ("depth", "disc", "pose"):
        assert _states_equal(a["models"][name], b["models"][name]), name
    assert a["beta"] == b["beta"]
    # the log of the resumed run has each step once (the killed run's tail was dropped)
    rows = (run / "log.csv").read_text().splitlines()[1:]
    assert [int(r.split(",")[0]) for r in rows] == list(range(1, steps + 1))


# ---------------------------------------------------------------- Ctrl-C (CLI)
@pytest.mark.slow   # a training process stopped by a real SIGINT, then resumed
def test_ctrl_c_saves_a_checkpoint_that_resume_continues(tmp_path, mini_root, capsys):
    """SIGINT after the first log row (the periodic checkpoint interval is far away) stops after
    a whole step, saves it, prints the exact --resume command and exits 130; that command finishes the run."""
    import shlex

    env = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1"}
    steps, run = 20, tmp_path / "run"
    cmd = _train_cmd(mini_root, run, steps)
    cmd[cmd.index("--ckpt-every") + 1] = "1000"      # no periodic checkpoint: only Ctrl-C writes one
    proc = subprocess.Popen(cmd, env=env, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    log = run / "log.csv"
    deadline = time.time() + 120
    while proc.poll() is None and time.time() < deadline:
        if log.is_file() and len(log.read_text().splitlines()) >= 2:   # header + the first step's row
            break
        time.sleep(0.005)
    assert proc.poll() is None, "training ended before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr[-2000:]
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr[-2000:]
    stopped_at = load_checkpoint(run / "checkpoint.pt")["step"]
    assert 1 <= stopped_at < steps
    assert f"interrupted at step {stopped_at}" in stdout
    resume = [ln.split("resume with: ", 1)[1] for ln in stdout.splitlines() if ln.startswith("resume with: ")]
    assert len(resume) == 1, stdout
    argv = shlex.split(resume[0])
    assert argv[1:3] == ["-m", "ganvo_lite"] and argv[-1] == "--resume" and argv[3:-1] == cmd[3:]
    # the printed command, run in this process (its argv after `python -m ganvo_lite`; saves a start-up)
    from ganvo_lite.__main__ import main

    assert main(argv[3:]) == 0
    assert f"resumed from {run / 'checkpoint.pt'} at step {stopped_at}" in capsys.readouterr().out
    assert load_checkpoint(run / "checkpoint.pt")["step"] == steps
    rows = (run / "log.csv").read_text().splitlines()[1:]
    assert [int(r.split(",")[0]) for r in rows] == list(range(1, steps + 1))


class SignalAt(torch.utils.data.Dataset):
    """Wraps a dataset; sends this process SIGINT while loading the ``at``-th item (``times`` signals)."""

    def __init__(self, ds, at, times=1):
        self.ds, self.at, self.times, self.calls = ds, at, times, 0

    def __len__(self):
        return len(self.ds)

    def set_epoch(self, epoch):
        self.ds.set_epoch(epoch)

    def __getitem__(self, i):
        self.calls += 1
        if self.calls == self.at:
            for _ in range(self.times):
                os.kill(os.getpid(), signal.SIGINT)
        return self.ds[i]


def test_interrupt_in_process_stops_after_the_step_and_saves(tmp_path, mini_root):
    """SIGINT while step 3's batch loads: step 3 completes, is saved, TrainingInterrupted (a
    KeyboardInterrupt) says so; the previous SIGINT handler is back. Two SIGINTs: out at once."""
    from ganvo_lite.errors import TrainingInterrupted
    from ganvo_lite.training.data import build_train_set

    cfg = tiny_config(mini_root, ckpt_every=100)
    handler = signal.getsignal(signal.SIGINT)
    trainer = Trainer(cfg, tmp_path / "a", train_set=SignalAt(build_train_set(cfg), at=2 * 2 + 1), val_sets={},
                      quiet=True)
    with pytest.raises(TrainingInterrupted) as stop:
        trainer.fit(max_steps=10)
    assert isinstance(stop.value, KeyboardInterrupt)
    assert stop.value.step == trainer.step == 3 and stop.value.checkpoint == str(tmp_path / "a" / "checkpoint.pt")
    assert load_checkpoint(tmp_path / "a" / "checkpoint.pt")["step"] == 3
    assert signal.getsignal(signal.SIGINT) is handler

    trainer = Trainer(cfg, tmp_path / "b", train_set=SignalAt(build_train_set(cfg), at=1, times=2), val_sets={},
                      quiet=True)
    with pytest.raises(KeyboardInterrupt) as stop:
        trainer.fit(max_steps=10)
    assert not isinstance(stop.value, TrainingInterrupted) and trainer.step == 0
    assert not (tmp_path / "b" / "checkpoint.pt").exists()
    assert signal.getsignal(signal.SIGINT) is handler


def test_trainer_sets_no_global_torch_state(tmp_path):
    """Constructing a Trainer leaves torch's threads and flush-denormal mode alone;
    runtime.configure_torch sets them (checked in a fresh process: both are process-wide)."""
    script = f"""
import torch
from ganvo_lite.config import Config
from ganvo_lite.runtime import configure_torch
from ganvo_lite.training import Trainer

def flushed():  # 1e-38 / 100 is a subnormal float32, 0 when subnormals are flushed
    return (torch.tensor([1e-38]) / 100).item() == 0.0

torch.set_num_threads(2)
assert not flushed()
cfg = Config.preset("mini")
cfg.train.threads, cfg.train.val_every = 1, 0
Trainer(cfg, {str(tmp_path)!r}, train_set=list(range(8)), val_sets={{}}, quiet=True)
assert torch.get_num_threads() == 2 and not flushed(), "Trainer changed global torch state"
configure_torch(cfg.train.threads)
assert torch.get_num_threads() == 1
assert flushed() or not torch.set_flush_denormal(True)   # (a CPU without flush-to-zero support: no-op)
configure_torch(0, flush_denormal=False)
assert torch.get_num_threads() == 1
print("ok")
"""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    out = subprocess.run([sys.executable, "-c", script], env=env, cwd=REPO, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-2000:]


# ---------------------------------------------------------------- NaN guard
class Poisoned(torch.utils.data.Dataset):
    """Wraps a dataset; once ``on`` is set, every snippet is NaN."""

    def __init__(self, ds):
        self.ds, self.on = ds, False

    def __len__(self):
        return len(self.ds)

    def set_epoch(self, epoch):
        self.ds.set_epoch(epoch)

    def __getitem__(self, i):
        item = self.ds[i]
        if self.on:
            item["imgs"] = torch.full_like(item["imgs"], float("nan"))
        return item


def test_nan_guard_stops_and_keeps_last_checkpoint(tmp_path, mini_root):
    from ganvo_lite.training.data import build_train_set

    cfg = tiny_config(mini_root, ckpt_every=2)
    data = Poisoned(build_train_set(cfg))
    trainer = Trainer(cfg, tmp_path, train_set=data, val_sets={}, quiet=True)
    trainer.fit(max_steps=4)
    before = {k: {n: t.clone() for n, t in m.state_dict().items()} for k, m in trainer.models.items()}
    data.on = True
    with pytest.raises(NonFiniteLossError, match=r"non-finite loss at step 4 .*last checkpoint is unchanged"):
        trainer.fit(max_steps=8)
    saved = load_checkpoint(tmp_path / "checkpoint.pt")
    assert saved["step"] == 4
    for k in before:
        assert _states_equal(saved["models"][k], before[k]), k
        # no optimiser update was applied (BatchNorm running stats did see the NaN batch in the forward
        # pass, which is why training stops instead of carrying on)
        params = dict(trainer.models[k].named_parameters())
        assert all(torch.equal(p, before[k][n]) for n, p in params.items()), k


# ---------------------------------------------------------------- collapse guard
def test_collapse_guard_stops_a_constant_depth_run(tmp_path, mini_root):
    from ganvo_lite.training.data import build_train_set

    # an impossible threshold makes every row a "collapse": the guard must fire after `patience` rows
    cfg = tiny_config(mini_root, collapse_spread=100.0, collapse_warmup=2, collapse_patience=2, ckpt_every=100)
    trainer = Trainer(cfg, tmp_path, train_set=build_train_set(cfg), val_sets={}, quiet=True)
    with pytest.raises(DepthCollapseError, match="depth collapse at step 3"):
        trainer.fit(max_steps=10)


def test_no_gan_config_trains_without_discriminator(tmp_path, mini_root):
    from ganvo_lite.training.data import build_train_set

    cfg = tiny_config(mini_root)
    cfg.loss = LossConfig(gan=False)
    trainer = Trainer(cfg, tmp_path, train_set=build_train_set(cfg), val_sets={}, quiet=True)
    d0 = {n: t.clone() for n, t in trainer.models["disc"].state_dict().items()}
    trainer.fit(max_steps=2)
    assert trainer.opts.disc is None
    assert _states_equal(trainer.models["disc"].state_dict(), d0)
    assert "l_adv" not in trainer.history[-1]


def test_export_checkpoint_is_small_loadable_and_not_resumable(tmp_path):
    from ganvo_lite.models import build_models
    from ganvo_lite.training import export_checkpoint

    cfg = Config.preset("mini")
    models = build_models(cfg.model)
    full = tmp_path / "full.pt"
    _fake_checkpoint(full, cfg, models)
    small = export_checkpoint(full, tmp_path / "small.pt")
    loaded, _ = load_models(small, "cpu")
    for name, m in models.items():
        for key, t in m.state_dict().items():
            want = t.half().float() if t.is_floating_point() else t   # float16 round trip, by hand
            assert torch.equal(loaded[name].state_dict()[key], want), f"{name}.{key}"
    trainer_cfg = Config.preset("mini")
    trainer_cfg.train.val_every = 0
    trainer = Trainer(trainer_cfg, tmp_path / "run", train_set=list(range(8)), val_sets={}, quiet=True)
    with pytest.raises(CheckpointError, match="inference-only"):
        trainer.resume(small)


def test_init_from_copies_weights_only_and_checks_architecture(tmp_path, mini_root):
    """`train --init-from` (Cityscapes pretraining -> KITTI fine-tuning) starts from another
    run's network weights with fresh optimisers at step 0, reads inference-only exports, and refuses a
    checkpoint of another architecture, naming the file."""
    from ganvo_lite.__main__ import main
    from ganvo_lite.training import export_checkpoint

    first = tmp_path / "first"
    assert main(_train_cmd(mini_root, first, 3)[3:]) == 0
    source = load_checkpoint(first / "checkpoint.pt")
    assert source["step"] == 3

    trainer = Trainer(tiny_config(mini_root), tmp_path / "second", val_sets={}, quiet=True)
    before = {n: t.clone() for n, t in trainer.models["depth"].state_dict().items()}
    trainer.init_from(first / "checkpoint.pt")
    for name, module in trainer.models.items():
        assert _states_equal(module.state_dict(), source["models"][name]), name
    assert not _states_equal(trainer.models["depth"].state_dict(), before)   # the weights really changed
    assert trainer.step == 0 and not trainer.opts.gen.state                   # fresh optimiser, step 0

    exported = export_checkpoint(first / "checkpoint.pt", tmp_path / "first_fp16.pt")
    trainer = Trainer(tiny_config(mini_root), tmp_path / "third", val_sets={}, quiet=True)
    trainer.init_from(exported)
    for key, t in source["models"]["pose"].items():
        want = t.half().float() if t.is_floating_point() else t               # float16 round trip, by hand
        assert torch.equal(trainer.models["pose"].state_dict()[key], want), key
    trainer.fit(max_steps=1)
    with pytest.raises(ValueError, match="before training starts"):
        trainer.init_from(exported)

    # the command line: a fresh run that starts from the export and counts its own steps from 0
    fine = tmp_path / "fine"
    assert main(_train_cmd(mini_root, fine, 2)[3:] + ["--init-from", str(exported)]) == 0
    assert load_checkpoint(fine / "checkpoint.pt")["step"] == 2

    kitti = Config.preset("kitti")
    kitti.data.root = str(mini_root)
    kitti.train.val_every = 0
    other = Trainer(kitti, tmp_path / "kitti", val_sets={}, quiet=True)
    with pytest.raises(CheckpointError, match=r"checkpoint\.pt.*another architecture"):
        other.init_from(first / "checkpoint.pt")


def test_kitti_preset_trains_a_few_steps_and_evaluate_reads_it(tmp_path, mini_root):
    """The paper's preset (128x416, batch 8, GAN on) runs on the CPU, gives finite losses, and its
    checkpoint is read by `evaluate`."""
    import json
    import math

    from ganvo_lite.__main__ import main

    # one step: its log row has the losses before the update, evaluate below reads the weights after it
    run = tmp_path / "run"
    assert main(["train", "--preset", "kitti", "--data", str(mini_root), "--out", str(run), "--max-steps", "1",
                 "--val-every", "0", "--log-every", "1", "--threads", "1", "--quiet"]) == 0
    header, *rows = (run / "log.csv").read_text().splitlines()
    cols = header.split(",")
    assert len(rows) == 1
    for row in rows:
        values = dict(zip(cols, row.split(",")))
        assert math.isfinite(float(values["loss"])), row
    out = tmp_path / "eval"
    assert main(["evaluate", "--checkpoint", str(run / "checkpoint.pt"), "--data", str(mini_root), "--task", "depth",
                 "--max-frames", "4", "--out", str(out), "--no-figures", "--device", "cpu"]) == 0
    depth = json.loads((out / "depth_results.json").read_text())
    assert depth["num_images"] == 4
    assert all(math.isfinite(v) for v in depth["metrics"].values()), depth["metrics"]
