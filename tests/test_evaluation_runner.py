"""ganvo_lite.evaluation.evaluate_checkpoint (the runner behind `evaluate`) on the committed checkpoint.

The expected numbers were recorded with the command as it was before the pipeline moved into the library
(``python -m ganvo_lite evaluate --checkpoint data/checkpoints/ganvo_mini.pt --max-frames 16 --sequences 10
--no-figures`` on the miniature dataset of seed 2019); the tolerance allows another CPU's rounding of the
networks' float32 arithmetic, not another protocol. The 5-frame ATE is also recomputed here from the written
trajectory files with a numpy transcription of SfMLearner's ``compute_ate``.
"""
import json

import numpy as np
import pytest

from ganvo_lite import evaluation as ev
from ganvo_lite.errors import ConfigError
from ganvo_lite.paths import REPO_ROOT

CHECKPOINT = REPO_ROOT / "data" / "checkpoints" / "ganvo_mini.pt"
REL = 1e-4

#: recorded with the command before the move (see the module docstring)
DEPTH_METRICS = {"abs_rel": 0.199755, "sq_rel": 1.310892, "rmse": 6.198531, "rmse_log": 0.269619,
                 "a1": 0.713018, "a2": 0.880578, "a3": 0.96309}
DEPTH_BASELINE = {"abs_rel": 0.463054, "sq_rel": 5.324328, "rmse": 13.715047, "rmse_log": 0.666504,
                  "a1": 0.274057, "a2": 0.519427, "a3": 0.734186}
SCALE_MEDIAN = 65.220515
SEQ10 = {"ate_mean": 0.03290991076265858, "ate_std": 0.01580324470992614, "ate_direct": 0.44888143578748396,
         "yaw_corr": 0.9368474306622424, "yaw_ratio": 0.727675318170604, "heading_pred_deg": -8.566695963180878,
         "t_err": 20.00407686499468, "r_err": 8.858120427831045, "rpe_trans": 0.28059032291346914,
         "rpe_rot": 0.5447356836611847, "rotation": 0.008933450596666694, "direction": 0.025805180673621374,
         "length": 0.015608349063559665, "straight_ate": 0.04303657212890791, "zero_ate": 1.338036766152691,
         "straight_t_err": 54.95475290717039}


@pytest.fixture(scope="module")
def report(mini_root, tmp_path_factory):
    out = tmp_path_factory.mktemp("runner")
    return ev.evaluate_checkpoint(CHECKPOINT, task="all", data=mini_root, out=out, max_frames=16, sequences=("10",),
                                  device="cpu", figures=False)


def test_depth_numbers_are_the_recorded_command_results(report):
    r = report.depth.result
    assert r["num_images"] == 16 and r["gt_source"] == "auto"
    for k, v in DEPTH_METRICS.items():
        assert r["metrics"][k] == pytest.approx(v, rel=REL, abs=1e-6), k
    for k, v in DEPTH_BASELINE.items():
        assert r["baselines"]["constant_median_depth"][k] == pytest.approx(v, rel=REL, abs=1e-6), k
    assert r["scale_median"] == pytest.approx(SCALE_MEDIAN, rel=REL)
    # the file holds the returned dict
    assert json.loads((report.out / "depth_results.json").read_text())["metrics"] == pytest.approx(r["metrics"])


def test_pose_numbers_are_the_recorded_command_results(report):
    s = report.pose.result["sequences"]["10"]
    got = {"ate_mean": s["ate"]["mean"], "ate_std": s["ate"]["std"], "ate_direct": s["ate_direct"]["mean"],
           "yaw_corr": s["yaw"]["yaw_corr"], "yaw_ratio": s["yaw"]["yaw_ratio"],
           "heading_pred_deg": s["yaw"]["heading_pred_deg"], "t_err": s["odometry"]["t_err"],
           "r_err": s["odometry"]["r_err"], "rpe_trans": s["rpe"]["trans_rmse"], "rpe_rot": s["rpe"]["rot_rmse"],
           **{k: s["ate_components"][k] for k in ("rotation", "direction", "length")},
           "straight_ate": s["baselines"]["constant_speed"]["ate"]["mean"],
           "zero_ate": s["baselines"]["zero_motion"]["ate"]["mean"],
           "straight_t_err": s["baselines"]["constant_speed"]["odometry"]["t_err"]}
    for k, v in SEQ10.items():
        assert got[k] == pytest.approx(v, rel=REL), k
    assert s["num_frames"] == 760 and s["ate"]["num_snippets"] == 756 and "refined" not in s
    assert json.loads((report.out / "pose_results.json").read_text())["sequences"]["10"]["ate"]["mean"] == s["ate"]["mean"]


def _sfmlearner_ate(gt_xyz: np.ndarray, pred_xyz: np.ndarray) -> float:
    """SfMLearner's compute_ate: shift the prediction onto the first gt position, one least-squares scale,
    then sqrt(sum |err|^2) / N."""
    pred_xyz = pred_xyz + (gt_xyz[0] - pred_xyz[0])[None]
    scale = np.sum(gt_xyz * pred_xyz) / np.sum(pred_xyz ** 2)
    return float(np.sqrt(np.sum((scale * pred_xyz - gt_xyz) ** 2)) / len(gt_xyz))


def test_written_trajectories_give_the_reported_ate(report):
    # every 5-frame snippet of the written (unaligned) trajectory, both expressed in its first camera's frame
    folder = report.out / "trajectories"
    gt = ev.read_kitti_trajectory(folder / "kitti_gt" / "10.txt")
    pred = ev.read_kitti_trajectory(folder / "kitti_unaligned" / "10.txt")
    errs = []
    for i in range(len(gt) - 4):
        g = np.linalg.inv(gt[i]) @ gt[i:i + 5]
        p = np.linalg.inv(pred[i]) @ pred[i:i + 5]
        errs.append(_sfmlearner_ate(g[:, :3, 3], p[:, :3, 3]))
    ate = report.pose.result["sequences"]["10"]["ate"]
    assert np.mean(errs) == pytest.approx(ate["mean"], rel=1e-5)
    assert np.std(errs) == pytest.approx(ate["std"], rel=1e-4)


def test_tables_and_nothing_written_without_out(mini_root, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = ev.evaluate_checkpoint(CHECKPOINT, task="depth", data=mini_root, max_frames=4, device="cpu")
    assert r.pose is None and r.out is None and r.depth.result["num_images"] == 4
    text = str(r)
    assert "Depth (Table II layout): 4 frames" in text and "ours (ganvo_mini)" in text and "GANVO (paper, KITTI)" in text
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("kwargs, key", [({"refine_steps": -1}, "refine_steps"), ({"batch_size": 0}, "batch_size"),
                                         ({"refine_scale": 0}, "refine_scale"), ({"cap": -5.0}, "cap"),
                                         ({"task": "everything"}, "task"), ({"ate_length": 1}, "ate_length")])
def test_out_of_range_options_are_one_line_config_errors(kwargs, key):
    # checked before the checkpoint is read: a missing file does not matter
    with pytest.raises(ConfigError, match=rf"^{key}: ") as info:
        ev.evaluate_checkpoint("no_such_checkpoint.pt", **kwargs)
    assert "\n" not in str(info.value)
