"""ganvo_lite.evaluation.evaluate_checkpoint (the runner behind `evaluate`) on the committed checkpoint.

The expected numbers are a regression record of ``python -m ganvo_lite evaluate --checkpoint
data/checkpoints/ganvo_mini.pt --max-frames 16 --sequences 10 --no-figures`` on the miniature dataset of seed
2019. The first record (of the 1000-step checkpoint) was made with the command as it was before the pipeline
moved into the library, and the library matched it; the model-dependent values were recorded again when the
committed checkpoint became the 20 000-step model (2026-12-18). The baselines' values are the first record's
(they do not depend on the model). The tolerance allows another CPU's rounding of the networks' float32
arithmetic, not another protocol. The 5-frame ATE is also recomputed here from the written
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
DEPTH_METRICS = {"abs_rel": 0.107244, "sq_rel": 0.756713, "rmse": 4.725763, "rmse_log": 0.188285,
                 "a1": 0.888385, "a2": 0.954156, "a3": 0.979869}
DEPTH_BASELINE = {"abs_rel": 0.463054, "sq_rel": 5.324328, "rmse": 13.715047, "rmse_log": 0.666504,
                  "a1": 0.274057, "a2": 0.519427, "a3": 0.734186}
SCALE_MEDIAN = 43.241132
SEQ10 = {"ate_mean": 0.028662833693486912, "ate_std": 0.013305387819484685, "ate_direct": 0.8236088980119256,
         "yaw_corr": 0.9937392834172911, "yaw_ratio": 0.8457256280520993, "heading_pred_deg": -10.039201914837454,
         "t_err": 12.561274722757604, "r_err": 4.5298147176698045, "rpe_trans": 0.18912100186641054,
         "rpe_rot": 0.2634247853814768, "rotation": 0.004376989389397066, "direction": 0.024976956332833672,
         "length": 0.012157111807137945, "straight_ate": 0.04303657212890791, "zero_ate": 1.338036766152691,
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
