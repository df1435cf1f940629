"""torchrun --nproc_per_node=2 (gloo, CPU): DDP keeps the ranks' weights identical."""
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import torch

REPO = Path(__file__).resolve().parents[1]

SCRIPT = textwrap.dedent("""
    import os, sys, torch
    from ganvo_lite.commands.train import apply_overrides
    from ganvo_lite.config import Config
    from ganvo_lite.training import Trainer

    root, out = sys.argv[1], sys.argv[2]
    cfg = apply_overrides(Config.preset("mini"), [
        "data.height=32", "data.width=96", "train.batch_size=2", "train.val_every=0", "train.threads=1",
        "train.log_every=1", "train.ckpt_every=100", "loss.gan=true", "loss.gan_start_step=0"])
    cfg.data.root = root
    trainer = Trainer(cfg, out, quiet=True)
    assert trainer.world == 2 and trainer.distributed
    trainer.fit(max_steps=3)
    state = {k: m.state_dict() for k, m in trainer.models.items()}
    torch.save({"state": state, "indices": list(trainer.sampler), "history": trainer.history},
               os.path.join(out, f"rank{trainer.rank}.pt"))
    torch.distributed.destroy_process_group()
""")


def test_torchrun_two_ranks_hold_identical_weights(tmp_path, mini_root):
    script = tmp_path / "ddp_run.py"
    script.write_text(SCRIPT)
    env = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2", str(script),
           str(mini_root), str(tmp_path)]
    subprocess.run(cmd, check=True, env=env, cwd=REPO, timeout=180)
    r0 = torch.load(tmp_path / "rank0.pt", weights_only=True)
    r1 = torch.load(tmp_path / "rank1.pt", weights_only=True)
    for name in ("depth", "disc", "pose"):
        a, b = r0["state"][name], r1["state"][name]
        assert a.keys() == b.keys()
        for key in a:
            assert torch.equal(a[key], b[key]), f"{name}.{key} differs between ranks"
    # the two ranks saw different data (DistributedSampler split), yet ended with the same weights
    assert not set(r0["indices"]) & set(r1["indices"])
    assert r0["history"][0]["l_g"] != r1["history"][0]["l_g"]
    # and training moved the weights away from the initialisation
    from ganvo_lite import set_seed
    from ganvo_lite.models import build_models
    from ganvo_lite.config import Config

    set_seed(0)
    init = build_models(Config.preset("mini").model)["depth"].state_dict()
    assert any(not torch.equal(init[k], r0["state"]["depth"][k]) for k in init if init[k].is_floating_point())
