"""The demo's closing summary: short, against the baselines, and without measures that mean nothing here.

Hand cases for :func:`printable` and :func:`summary`, one in-process ``demo --checkpoint`` run of the
committed model (no training; validation cut to 8 depth frames and route 10, the loop whose net turn is
about -1 degree, to keep it cheap), and the demo's own option checks.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from ganvo_lite.__main__ import main
from ganvo_lite.commands.demo import printable, summary
from ganvo_lite.evaluation.tables import MIN_NET_TURN_DEG
from ganvo_lite.paths import REPO_ROOT

CHECKPOINT = REPO_ROOT / "data" / "checkpoints" / "ganvo_mini.pt"

OURS = {  # a hand-made validation result: route 10 is a loop with a net turn of -1 deg
    "abs_rel": 0.2, "a1": 0.7, "ate_09": 0.03, "ate_direct_09": math.nan, "ate_10": 0.02,
    "yaw_corr_09": 0.91, "yaw_corr_10": 0.94, "heading_gt_deg_09": 100.0, "heading_gt_deg_10": -1.0,
    "heading_err_pct_09": 44.0, "heading_err_pct_10": 750.0, "heading_drift_pct_09": 11.4,
    "heading_drift_pct_10": 6.6, "t_err_09": 37.7, "t_err_10": 20.0, "r_err_09": 12.06, "r_err_10": 8.86,
    "heading_err_pct_max": 750.0,
}
BASE = {"constant_depth": {"abs_rel": 0.5, "a1": 0.25},
        "constant_speed": {"ate_09": 0.04, "ate_10": 0.025}}


def test_printable_drops_undefined_and_near_zero_denominators():
    shown, not_shown = printable(OURS)
    assert abs(OURS["heading_gt_deg_10"]) < MIN_NET_TURN_DEG <= abs(OURS["heading_gt_deg_09"])
    assert set(not_shown) == {"ate_direct_09", "heading_err_pct_10", "heading_err_pct_max"}
    assert not_shown["ate_direct_09"] == "undefined"
    assert "heading_err_pct_09" in shown          # 44 % of a 100-degree net turn is a real measure
    assert set(shown) | set(not_shown) == set(OURS)


def test_summary_hand_case():
    text = summary(OURS, BASE, "trained 1000 of 1000 steps in 124 s", [Path("o/depth.png"), Path("o/metrics.json")])
    lines = text.splitlines()
    assert len(lines) <= 12
    assert "routes 09 / 10" in lines[0] and "124 s" in lines[0]
    assert "abs_rel 0.200 (constant depth 0.500)" in text and "a1 0.700 (0.250)" in text
    # ATE against the straight prior, per route: 0.03 / 0.04 = 0.75x, 0.02 / 0.025 = 0.80x
    assert "5-frame ATE 0.0300 / 0.0200 (straight constant speed 0.0400 / 0.0250: 0.75x / 0.80x)" in text
    assert "yaw correlation 0.91 / 0.94" in text and "worst heading drift 11 % / 7 %" in text
    assert "t_err 37.7 % / 20.0 %, r_err 12.1 / 8.9 deg/100 m" in text
    assert "750" not in text and "heading error" not in text and "nan" not in text.lower()
    assert "o/depth.png" in text and "o/metrics.json" in text


REF = {  # a hand-made committed_model.json: ATE 0.02 against a straight prior of 0.04 (0.50x), 0.03 / 0.04 (0.75x)
    "model": {"checkpoint": "data/checkpoints/ganvo_mini.pt", "steps": 20000},
    "depth": {"ours": {"abs_rel": 0.1234, "a1": 0.8766}},
    "pose": {r: {"ate": ate, "baselines": {"straight": {"ate": 0.04}}, "yaw_corr": yc, "heading_drift_pct": dr,
                 "t_err": te} for r, ate, yc, dr, te in (("09", 0.02, 0.981, 3.4, 7.94), ("10", 0.03, 0.975, 4.6, 9.0))},
}


def test_summary_puts_the_committed_model_beside_the_run():
    text = summary(OURS, BASE, "trained 1000 of 1000 steps in 124 s", [Path("o/metrics.json")], reference=REF)
    lines = text.splitlines()
    assert len(lines) <= 12 and max(map(len, lines)) <= 110, lines
    assert "committed model (data/checkpoints/ganvo_mini.pt, 20000 steps): abs_rel 0.123, a1 0.877" in text
    assert "5-frame ATE 0.50x / 0.75x the prior, yaw correlation 0.98 / 0.97, drift 3 % / 5 %, t_err 7.9 % / 9.0 %" in text
    assert "committed model" not in summary(OURS, BASE, "t", [Path("o/metrics.json")])


def test_summary_of_a_run_that_is_not_a_result_has_no_numbers():
    text = summary(OURS, BASE, "trained 12 of 600 steps in 3 s", [Path("o/metrics.json")], not_a_result="too short")
    assert "NOT A RESULT: too short" in text
    assert "abs_rel" not in text and "ATE" not in text


def test_demo_of_the_committed_model_prints_a_short_summary(tmp_path, mini_root, capsys, monkeypatch):
    import ganvo_lite.training.data as training_data

    build = training_data.build_val_sets

    def small(cfg):  # 8 depth frames and the loop route 10 only: the demo itself uses everything
        cfg.data.val_max_frames, cfg.data.pose_sequences = 8, ["10"]
        return build(cfg)

    monkeypatch.setattr(training_data, "build_val_sets", small)
    out = tmp_path / "demo"
    assert main(["demo", "--checkpoint", str(CHECKPOINT), "--data", str(mini_root), "--out", str(out),
                 "--threads", "1", "--quiet"]) == 0
    printed = capsys.readouterr().out
    tail = printed[printed.index("held-out"):].strip().splitlines()
    assert 5 <= len(tail) <= 12, tail
    report = json.loads((out / "metrics.json").read_text())
    assert abs(report["ours"]["heading_gt_deg_10"]) < MIN_NET_TURN_DEG      # the loop: a near-zero net turn
    assert "heading_err_pct_10" in report["ours"] and "heading_err_pct_10" in report["not_printed"]
    assert f"{report['ours']['heading_err_pct_10']:.1f}" not in printed and "heading_err" not in printed
    assert f"abs_rel {report['ours']['abs_rel']:.3f}" in printed
    assert f"5-frame ATE {report['ours']['ate_10']:.4f}" in printed
    from ganvo_lite.training import load_checkpoint

    assert f"trained {load_checkpoint(CHECKPOINT)['step']} steps" in tail[0]
    assert (out / "depth.png").is_file() and (out / "trajectory.png").is_file()


@pytest.mark.parametrize("argv, word", [(["--steps", "-1"], "--steps"), (["--minutes", "0"], "--minutes"),
                                        (["--threads", "0"], "--threads"), (["--seed", "-3"], "--seed"),
                                        (["--checkpoint", "x.pt", "--resume"], "--resume")])
def test_demo_rejects_out_of_range_options_in_one_line(tmp_path, capsys, argv, word):
    rc = main(["demo", "--out", str(tmp_path / "demo"), *argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1 and err[0].startswith("error: demo") and word in err[0], err
    assert not (tmp_path / "demo").exists()                           # nothing ran
