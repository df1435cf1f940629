"""Tests of ganvo_lite.evaluation against hand-computed values and independent constructions."""
import math

import numpy as np
import pytest
import torch

from ganvo_lite import evaluation as ev
from ganvo_lite.errors import DataFormatError


# ----------------------------------------------------------------------------- helpers (independent)
def rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def se3(R=np.eye(3), t=(0, 0, 0)):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def curved_trajectory(n=300, step=1.0, yaw_rate=0.01):
    """Camera driving forward (+z of its own frame) at `step` m/frame while turning at `yaw_rate` rad/frame."""
    P = [np.eye(4)]
    for _ in range(n - 1):
        P.append(P[-1] @ se3(ry(yaw_rate), (0, 0, step)))
    return np.stack(P)


# ----------------------------------------------------------------------------- depth metrics
def test_depth_errors_hand_case():
    # gt=[1,2,4], pred=[1,1,8]: |g-p|/g = [0, 1/2, 1]; (g-p)^2/g = [0, 1/2, 4]; (g-p)^2 = [0, 1, 16];
    # ln g - ln p = [0, ln2, -ln2]; max(g/p, p/g) = [1, 2, 2].
    e = ev.depth_errors(np.array([1.0, 2.0, 4.0]), np.array([1.0, 1.0, 8.0]))
    assert e["abs_rel"] == pytest.approx(0.5)
    assert e["sq_rel"] == pytest.approx(1.5)
    assert e["rmse"] == pytest.approx(math.sqrt(17 / 3))
    assert e["rmse_log"] == pytest.approx(math.log(2) * math.sqrt(2 / 3))
    assert (e["a1"], e["a2"], e["a3"]) == pytest.approx((1 / 3, 1 / 3, 1 / 3))


def test_depth_errors_thresholds_and_torch_input():
    # ratios 1.2 (< 1.25), 1.5 (< 1.5625), 1.9 (< 1.953125), 3 (none)
    gt = torch.tensor([10.0, 10.0, 10.0, 10.0])
    pred = torch.tensor([12.0, 15.0, 19.0, 30.0])
    e = ev.depth_errors(gt, pred)
    assert (e["a1"], e["a2"], e["a3"]) == pytest.approx((0.25, 0.5, 0.75))
    assert isinstance(e["abs_rel"], float)


def test_garg_crop_box_kitti_size():
    # 0.40810811*375 = 153.04, 0.99189189*375 = 371.96, 0.03594771*1242 = 44.65, 0.96405229*1242 = 1197.35
    assert ev.garg_crop_box(375, 1242) == (153, 371, 44, 1197)
    # truncation, not rounding: 0.40810811*370 = 151.0000007, 0.99189189*370 = 366.9999993 -> 366,
    # 0.03594771*1226 = 44.07, 0.96405229*1226 = 1181.93
    assert ev.garg_crop_box(370, 1226) == (151, 366, 44, 1181)


def test_eval_mask_crop_and_caps_exact():
    gt = np.full((375, 1242), 10.0)
    m = ev.depth_eval_mask(gt)
    assert m.sum() == (371 - 153) * (1197 - 44)
    rows, cols = np.flatnonzero(m.any(1)), np.flatnonzero(m.any(0))
    assert (rows[0], rows[-1], cols[0], cols[-1]) == (153, 370, 44, 1196)
    g = np.array([[0.0, 1e-3, 0.002, 49.9, 50.0, 60.0, 80.0, 85.0]])
    assert ev.depth_eval_mask(g, cap=80.0, crop=None).tolist() == [[False, False, True, True, True, True, False, False]]
    assert ev.depth_eval_mask(g, cap=50.0, crop=None).tolist() == [[False, False, True, True, False, False, False, False]]


def test_evaluate_depth_median_scaling_hand_case():
    # valid gt [1, 2, 4] (0 = no measurement); pred [.5, 1, 1.5] -> scale median(gt)/median(pred) = 2/1
    # -> [1, 2, 3]; abs_rel = (0 + 0 + 1/4) / 3.
    gt = np.array([[1.0, 2.0], [4.0, 0.0]])
    pred = np.array([[0.5, 1.0], [1.5, 7.0]])
    r = ev.evaluate_depth([gt], [pred], crop=None)
    assert r["abs_rel"] == pytest.approx(1 / 12)
    assert r["rmse"] == pytest.approx(math.sqrt(1 / 3))
    assert r["per_image"][0]["scale"] == pytest.approx(2.0)
    assert r["num_images"] == 1 and r["per_image"][0]["num_pixels"] == 3
    # metric prediction (no median scaling): errors of [.5, 1, 1.5] against [1, 2, 4] directly
    r = ev.evaluate_depth([gt], [pred], crop=None, median_scaling=False)
    assert r["abs_rel"] == pytest.approx((0.5 + 0.5 + 2.5 / 4) / 3)
    assert r["scale_median"] == 1.0


def test_evaluate_depth_clamps_to_cap_and_averages_over_images():
    gt = np.array([[1.0, 2.0, 4.0]])
    # image 0: median pred = 2 = median gt -> scale 1; 100 is clamped to the 80 m cap: |4-80|/4 = 19
    # image 1: perfect -> 0. Mean over images.
    r = ev.evaluate_depth([gt, gt], [np.array([[1.0, 2.0, 100.0]]), gt], crop=None)
    assert r["per_image"][0]["abs_rel"] == pytest.approx(19 / 3)
    assert r["abs_rel"] == pytest.approx(19 / 6)
    # cap 50: prediction clamped to 50
    r = ev.evaluate_depth([gt], [np.array([[1.0, 2.0, 100.0]])], crop=None, cap=50.0)
    assert r["abs_rel"] == pytest.approx(46 / 4 / 3)


def test_evaluate_depth_resizes_prediction_and_accepts_tensors():
    gt = torch.full((1, 40, 60), 7.0)
    pred = torch.full((1, 1, 10, 15), 3.0)[0]  # (1, h, w), a quarter of the size, other scale
    r = ev.evaluate_depth(gt[None], [pred])
    assert r["abs_rel"] == pytest.approx(0.0, abs=1e-12)
    assert r["a1"] == 1.0
    assert r["per_image"][0]["scale"] == pytest.approx(7 / 3)


def test_evaluate_depth_bad_inputs_name_the_image():
    gt = np.full((20, 30), 5.0)
    with pytest.raises(ValueError, match="2 images but pred_depths has 1"):
        ev.evaluate_depth([gt, gt], [gt])
    with pytest.raises(ValueError, match=r"gt_depths\[1\] has no valid depth"):
        ev.evaluate_depth([gt, np.zeros_like(gt)], [gt, gt])
    with pytest.raises(ValueError, match=r"gt_depths\[0\] has no valid depth"):
        ev.evaluate_depth([np.full((20, 30), 90.0)], [gt])  # everything beyond the cap
    bad = gt.copy()
    bad[3, 4] = np.nan
    with pytest.raises(ValueError, match=r"pred_depths\[1\] contains 1 NaN"):
        ev.evaluate_depth([gt, gt], [gt, bad])
    with pytest.raises(ValueError, match=r"pred_depths\[0\]: median"):
        ev.evaluate_depth([gt], [np.zeros_like(gt)])
    with pytest.raises(ValueError, match="gt contains NaN"):
        ev.depth_errors([1.0, np.nan], [1.0, 1.0])
    with pytest.raises(ValueError, match="same number"):
        ev.depth_errors([1.0, 2.0], [1.0])
    with pytest.raises(ValueError, match="empty"):
        ev.depth_errors([], [])


def test_constant_depth_baseline():
    gt = np.array([[1.0, 2.0, 4.0]])
    pred = ev.constant_depth_baseline([gt], value=3.0)
    assert pred[0].shape == gt.shape and np.all(pred[0] == 3.0)
    # after median scaling the constant becomes 2: abs_rel = (1/1 + 0 + 2/4) / 3
    assert ev.evaluate_depth([gt], pred, crop=None)["abs_rel"] == pytest.approx(0.5)


def test_depth_error_image():
    gt = np.array([[1.0, 2.0], [4.0, 0.0]])
    err = ev.depth_error_image(gt, np.array([[0.5, 1.0], [1.5, 7.0]]), crop=None)
    assert err[0, 0] == pytest.approx(0.0) and err[1, 0] == pytest.approx(0.25)
    assert np.isnan(err[1, 1])


# ----------------------------------------------------------------------------- 5-frame ATE
def test_snippet_ate_hand_case_divides_by_n():
    gt = np.array([[0, 0, 0], [0, 0, 1], [0, 0, 2.0]])
    pred = np.array([[0, 0, 0], [0, 0, 1], [0, 0, 1.0]])
    # scale = (0 + 1 + 2) / (0 + 1 + 1) = 1.5 -> errors [0, .5, -.5] -> sqrt(0.5) / 3 (N = 3, not sqrt 3)
    assert ev.snippet_ate(gt, pred) == pytest.approx(math.sqrt(0.5) / 3)
    # the prediction is shifted so the first positions coincide
    assert ev.snippet_ate(gt, pred + [5.0, -1.0, 2.0]) == pytest.approx(math.sqrt(0.5) / 3)


def test_snippet_ate_perfect_scale_invariant_and_zero_motion():
    rng = np.random.default_rng(0)
    gt = np.vstack([np.zeros(3), rng.normal(size=(4, 3))])
    pred = gt + np.vstack([np.zeros(3), 0.1 * rng.normal(size=(4, 3))])
    assert ev.snippet_ate(gt, gt) == pytest.approx(0.0, abs=1e-12)
    assert ev.snippet_ate(gt, 0.01 * gt) == pytest.approx(0.0, abs=1e-12)
    assert ev.snippet_ate(gt, 37.0 * pred) == pytest.approx(ev.snippet_ate(gt, pred))
    assert ev.snippet_ate(gt, torch.tensor(pred) * 0.2) == pytest.approx(ev.snippet_ate(gt, pred))
    # no motion at all: every scale fits equally badly -> sqrt(sum |gt|^2) / N, no NaN
    assert ev.snippet_ate(gt, np.zeros((5, 3))) == pytest.approx(np.sqrt(np.sum(gt ** 2)) / 5)
    with pytest.raises(ValueError, match="NaN"):
        ev.snippet_ate(gt, np.full((5, 3), np.nan))
    with pytest.raises(ValueError, match=r"\(5, 3\) and \(4, 3\)"):
        ev.snippet_ate(gt, gt[:4])


def test_gt_snippet_positions_relative_to_first_frame():
    # P_k = [Ry(90 deg * k) | (k, 0, 0)]; snippet 1, frame 2: Ry(90)^T (t_2 - t_1) = Ry(90)^T (1,0,0) = (0,0,1)
    P = np.stack([se3(ry(math.pi / 2 * k), (k, 0, 0)) for k in range(4)])
    S = ev.gt_snippet_positions(P, snippet_length=3)
    assert S.shape == (2, 3, 3)
    np.testing.assert_allclose(S[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(S[0, 1], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(S[1, 1], [0, 0, 1], atol=1e-12)
    # snippet 1, frame 3: Ry(90)^T (2, 0, 0) = (0, 0, 2)
    np.testing.assert_allclose(S[1, 2], [0, 0, 2], atol=1e-12)


def test_sequence_ate_mean_std_over_snippets():
    P = curved_trajectory(12, yaw_rate=0.05)
    gt = ev.gt_snippet_positions(P, 5)
    r = ev.sequence_ate(P, 3.0 * gt)
    assert r["num_snippets"] == 8 and r["mean"] == pytest.approx(0.0, abs=1e-12)
    # two snippet errors by hand: zero motion everywhere -> sqrt(sum|gt|^2)/5 each, mean and population std
    pred = np.zeros_like(gt)
    expect = np.sqrt((gt ** 2).sum(axis=(1, 2))) / 5
    r = ev.sequence_ate(P, pred)
    assert r["mean"] == pytest.approx(expect.mean()) and r["std"] == pytest.approx(expect.std())
    # straight-line baseline on a straight road is perfect
    line = ev.constant_velocity_baseline(9, step=0.7)
    assert ev.sequence_ate(line, ev.constant_velocity_snippets(5))["mean"] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match="8 snippets"):
        ev.sequence_ate(P, gt[:7])


def test_snippet_poses_from_pose_vectors_hand_case():
    # camera moves +1 m along z per frame; 3-frame snippet, target = frame 1:
    # T_tgt_to_src = inv(P_src) P_tgt: src 0 -> (0,0,+1), src 2 -> (0,0,-1)
    vec = np.array([[0, 0, 1.0, 0, 0, 0], [0, 0, -1.0, 0, 0, 0]])
    xyz = ev.snippet_positions_from_vectors(vec)
    np.testing.assert_allclose(xyz, [[0, 0, 0], [0, 0, 1], [0, 0, 2]], atol=1e-6)


def test_snippet_poses_from_pose_vectors_matches_euler_construction():
    rng = np.random.default_rng(1)
    vec = np.concatenate([rng.normal(size=(2, 4, 3)), 0.2 * rng.normal(size=(2, 4, 3))], axis=2)  # (B=2, 4, 6)

    def mat(v):  # independent Euler construction R = Rx Ry Rz, T_tgt_to_src
        return se3(rx(v[3]) @ ry(v[4]) @ rz(v[5]), v[:3])

    out = ev.snippet_poses_from_vectors(torch.tensor(vec, dtype=torch.float64))
    assert out.shape == (2, 5, 4, 4)
    for b in range(2):
        T = [mat(vec[b, 0]), mat(vec[b, 1]), np.eye(4), mat(vec[b, 2]), mat(vec[b, 3])]
        for j in range(5):
            np.testing.assert_allclose(out[b, j], T[0] @ np.linalg.inv(T[j]), atol=1e-5)
    # ATE on these positions: a prediction built from the truth's own T_tgt_to_src is perfect
    P = curved_trajectory(5, yaw_rate=0.1)
    tgt = P[2]
    srcs = [np.linalg.inv(P[j]) @ tgt for j in (0, 1, 3, 4)]

    def vec_of(T):  # invert R = Rx Ry Rz for small angles (independent of geometry.pose_mat_to_vec)
        R = T[:3, :3]
        b = math.asin(R[0, 2])
        a = math.atan2(-R[1, 2], R[2, 2])
        c = math.atan2(-R[0, 1], R[0, 0])
        return [*T[:3, 3], a, b, c]

    xyz = ev.snippet_positions_from_vectors(np.array([vec_of(T) for T in srcs]))
    assert ev.snippet_ate(ev.gt_snippet_positions(P, 5)[0], xyz) == pytest.approx(0.0, abs=1e-6)


# ----------------------------------------------------------------------------- trajectories
def test_integrate_relative_poses_hand_case():
    # rel0 = [Ry(90) | (0,0,1)], rel1 = [I | (0,0,1)] -> P2 position = (0,0,1) + Ry(90) (0,0,1) = (1,0,1)
    P = ev.integrate_relative_poses(np.stack([se3(ry(math.pi / 2), (0, 0, 1)), se3(t=(0, 0, 1))]))
    assert P.shape == (3, 4, 4)
    np.testing.assert_allclose(P[0], np.eye(4))
    np.testing.assert_allclose(P[2, :3, 3], [1, 0, 1], atol=1e-12)
    np.testing.assert_allclose(ev.relative_poses(P), [se3(ry(math.pi / 2), (0, 0, 1)), se3(t=(0, 0, 1))], atol=1e-12)


def test_trajectory_from_snippets_recovers_truth():
    P = curved_trajectory(15, yaw_rate=0.07)
    P = np.stack([np.linalg.inv(P[0]) @ p for p in P])
    snippets = np.stack([[np.linalg.inv(P[k]) @ P[k + j] for j in range(5)] for k in range(11)])
    traj = ev.trajectory_from_snippets(snippets)
    assert traj.shape == (15, 4, 4)
    np.testing.assert_allclose(traj, P, atol=1e-9)


def test_umeyama_recovers_similarity():
    rng = np.random.default_rng(2)
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    a = 0.8
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    R = np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * K @ K  # Rodrigues
    s, t = 2.5, np.array([1.0, -2.0, 3.0])
    src = rng.normal(size=(20, 3))
    dst = s * src @ R.T + t
    s_hat, R_hat, t_hat = ev.umeyama_alignment(src, dst)
    assert s_hat == pytest.approx(s)
    np.testing.assert_allclose(R_hat, R, atol=1e-10)
    np.testing.assert_allclose(t_hat, t, atol=1e-10)
    s1, R1, _ = ev.umeyama_alignment(src, src @ R.T + t, with_scale=False)
    assert s1 == 1.0
    np.testing.assert_allclose(R1, R, atol=1e-10)


def test_align_trajectory_scale_and_sim3():
    G = curved_trajectory(50, yaw_rate=0.03)
    P = G.copy()
    P[:, :3, 3] *= 0.25
    np.testing.assert_allclose(ev.align_trajectory(G, P, "scale"), G, atol=1e-9)
    A = se3(rz(0.4) @ rx(-0.2), (3, 1, -2))
    Q = np.stack([A @ p for p in P])
    np.testing.assert_allclose(ev.align_trajectory(G, Q, "sim3"), G, atol=1e-8)
    with pytest.raises(ValueError, match="method"):
        ev.align_trajectory(G, P, "bogus")


def _segments(n_frames, step, lengths):
    """(first, length) pairs of the devkit for a trajectory with 1 m per frame: last = first + L + 1."""
    return [(f, L) for f in range(0, n_frames, step) for L in lengths if f + L + 1 <= n_frames - 1]


def test_odometry_errors_scaled_copy_is_zero_after_scale_alignment():
    G = curved_trajectory(900, yaw_rate=0.004)
    P = G.copy()
    P[:, :3, 3] *= 0.3
    r = ev.odometry_errors(G, P)
    assert r["align"] == "scale"
    assert r["t_err"] == pytest.approx(0.0, abs=1e-7) and r["r_err"] == pytest.approx(0.0, abs=1e-7)
    assert r["num_segments"] > 0 and set(r["per_length"]) == {100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0}


def test_odometry_errors_unaligned_scale_gives_expected_t_err():
    # straight road, 1 m/frame; prediction travels 0.3 m/frame. Segment f -> f+L+1 has gt chord L+1,
    # E = inv(pred_delta) gt_delta = translation 0.7 (L+1): t_err = 0.7 (L+1) / L.
    G = ev.constant_velocity_baseline(905)
    P = ev.constant_velocity_baseline(905, step=0.3)
    segs = _segments(905, 10, ev.ODOMETRY_LENGTHS)
    r = ev.odometry_errors(G, P, align="none")
    assert r["num_segments"] == len(segs)
    assert r["t_err"] == pytest.approx(100 * np.mean([0.7 * (L + 1) / L for _, L in segs]))
    assert r["r_err"] == pytest.approx(0.0, abs=1e-9)


def test_odometry_errors_constant_heading_drift():
    # gt: straight ahead 1 m/frame; prediction turns by d rad every frame. Over f -> f+L+1 the rotation
    # error is (L+1) d, so r_err = (L+1) d / L rad/m, reported in deg per 100 m.
    n, d = 1000, 1e-4
    G = ev.constant_velocity_baseline(n)
    P = curved_trajectory(n, yaw_rate=d)
    segs = _segments(n, 10, ev.ODOMETRY_LENGTHS)
    expect = 100 * math.degrees(np.mean([(L + 1) * d / L for _, L in segs]))
    for align in ("scale", "sim3", "none"):
        assert ev.odometry_errors(G, P, align=align)["r_err"] == pytest.approx(expect, rel=1e-6)
    with pytest.raises(ValueError, match="only 9.0 m long"):
        ev.odometry_errors(G[:10], P[:10])
    short = ev.odometry_errors(G[:60], P[:60], lengths=(10, 20))
    assert short["per_length"][10.0]["num_segments"] == len(_segments(60, 10, (10,)))


def test_relative_pose_error():
    G = ev.constant_velocity_baseline(11)
    P = ev.constant_velocity_baseline(11, step=1.5)
    r = ev.relative_pose_error(G, P, align="none")
    assert r["trans_rmse"] == pytest.approx(0.5) and r["rot_rmse"] == pytest.approx(0.0)
    assert r["num_pairs"] == 10
    assert ev.relative_pose_error(G, P)["trans_rmse"] == pytest.approx(0.0, abs=1e-12)  # scale aligned
    # constant yaw error of 0.01 rad per step
    r = ev.relative_pose_error(G, curved_trajectory(11, yaw_rate=0.01), align="none", delta=2)
    assert r["rot_mean"] == pytest.approx(math.degrees(0.02))


# ----------------------------------------------------------------------------- files
def test_quaternion_hand_values_and_roundtrip():
    # Ry(90 deg): q = (0, sin 45, 0, cos 45); Rx(180 deg): q = (1, 0, 0, 0)
    np.testing.assert_allclose(ev.matrix_to_quaternion(ry(math.pi / 2)), [0, math.sqrt(0.5), 0, math.sqrt(0.5)], atol=1e-12)
    np.testing.assert_allclose(ev.matrix_to_quaternion(rx(math.pi)), [1, 0, 0, 0], atol=1e-12)
    rng = np.random.default_rng(3)
    Rs = np.stack([rx(a) @ ry(b) @ rz(c) for a, b, c in rng.uniform(-3.1, 3.1, size=(50, 3))])
    np.testing.assert_allclose(ev.quaternion_to_matrix(ev.matrix_to_quaternion(Rs)), Rs, atol=1e-12)


def test_kitti_and_tum_files_roundtrip(tmp_path):
    rng = np.random.default_rng(4)
    P = np.stack([se3(rx(a) @ ry(b) @ rz(c), rng.normal(scale=50, size=3)) for a, b, c in rng.uniform(-3, 3, (20, 3))])
    ev.write_kitti_trajectory(tmp_path / "09.txt", P)
    lines = (tmp_path / "09.txt").read_text().splitlines()
    assert len(lines) == 20 and all(len(line.split()) == 12 for line in lines)
    np.testing.assert_allclose(ev.read_kitti_trajectory(tmp_path / "09.txt"), P, atol=1e-7)

    times = 0.1 * np.arange(20) + 3.0
    ev.write_tum_trajectory(tmp_path / "09.tum", P, times)
    rows = [line.split() for line in (tmp_path / "09.tum").read_text().splitlines() if not line.startswith("#")]
    assert len(rows) == 20 and all(len(r) == 8 for r in rows)
    assert float(rows[2][0]) == pytest.approx(3.2) and float(rows[2][1]) == pytest.approx(P[2, 0, 3])
    t, Q = ev.read_tum_trajectory(tmp_path / "09.tum")
    np.testing.assert_allclose(t, times)
    np.testing.assert_allclose(Q, P, atol=1e-7)


def test_trajectory_reader_errors(tmp_path):
    (tmp_path / "bad.txt").write_text("1 0 0 0 0 1 0 0 0 0 1\n")
    with pytest.raises(DataFormatError, match="line 1 has 11 columns, expected 12"):
        ev.read_kitti_trajectory(tmp_path / "bad.txt")
    (tmp_path / "bad.tum").write_text("# header\n0 1 2 3 0 0 0 1\n1 nan 2 3 0 0 0 1\n")
    with pytest.raises(DataFormatError, match="line 3"):
        ev.read_tum_trajectory(tmp_path / "bad.tum")
    with pytest.raises(ValueError, match=r"poses\[1\] contains NaN"):
        ev.write_kitti_trajectory(tmp_path / "x.txt", np.stack([np.eye(4), np.full((4, 4), np.nan)]))


# ----------------------------------------------------------------------------- tables
def test_tables_layout():
    depth = ev.format_depth_table({"ours (mini)": dict(zip(ev.DEPTH_METRICS, [0.1234, 1, 2, 3, 0.5, 0.6, 0.7])),
                                   **ev.PAPER_DEPTH_ROWS})
    head = depth.splitlines()[0].split()
    assert head == ["Method", *ev.DEPTH_METRICS]
    assert "0.123" in depth and "5.448" in depth
    ate = ev.format_ate_table({"ours": {"09": {"mean": 0.0123, "std": 0.0046}}, **ev.PAPER_ATE_ROWS}, ["09", "10"])
    assert "0.012 ± 0.005" in ate and "0.009 ± 0.005" in ate
    assert ate.splitlines()[2].split()[-1] == "-"


def test_snippets_for_ate_from_three_frame_windows():
    # a 3-frame net's windows of the true trajectory give, after chaining, the true 5-frame snippets
    P = curved_trajectory(9, yaw_rate=0.2)
    three = np.stack([[np.linalg.inv(P[k]) @ P[k + j] for j in range(3)] for k in range(7)])
    five = ev.snippets_for_ate(three, 5)
    assert five.shape == (5, 5, 4, 4)
    np.testing.assert_allclose(five[..., :3, 3], ev.gt_snippet_positions(P, 5), atol=1e-9)
    assert ev.sequence_ate(P, five)["mean"] == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_array_equal(ev.snippets_for_ate(five, 5), five)  # a 5-frame net: unchanged


def test_pose_bad_inputs_are_clear_errors():
    G = ev.constant_velocity_baseline(30)
    with pytest.raises(ValueError, match="gt_poses has 30 poses but pred_poses has 29"):
        ev.odometry_errors(G, G[:29], lengths=(5,))
    bad = G.copy()
    bad[7, 0, 3] = np.nan
    with pytest.raises(ValueError, match=r"pred_poses\[7\] contains NaN"):
        ev.odometry_errors(G, bad, lengths=(5,))
    with pytest.raises(ValueError, match=r"pred_poses\[7\] contains NaN"):
        ev.relative_pose_error(G, bad)
    with pytest.raises(ValueError, match="pose_vecs contains NaN"):
        ev.snippet_poses_from_vectors(np.full((4, 6), np.nan))
    with pytest.raises(ValueError, match=r"pose_vecs must be \(N-1, 6\)"):
        ev.snippet_poses_from_vectors(np.zeros((4, 5)))


def test_evaluate_depth_keeps_float64_when_no_resize_is_needed():
    # |1 - .37|/1 = |2 - .74|/2 = |4 - 1.48|/4 = 0.63 exactly up to float64 rounding
    gt = np.array([[1.0, 2.0, 4.0]])
    r = ev.evaluate_depth([gt], [0.37 * gt], crop=None, median_scaling=False)
    assert r["abs_rel"] == pytest.approx(0.63, abs=1e-14)


# ----------------------------------------------------------------------------- yaw measures
def drive(yaws_deg, step=1.0, pitch_deg=None):
    """Camera-to-world poses of a car driving ``step`` m forward then turning by yaw_k about camera y."""
    P = [np.eye(4)]
    for k, y in enumerate(yaws_deg):
        R = ry(math.radians(y))
        if pitch_deg is not None:
            R = R @ rx(math.radians(pitch_deg[k])) @ rz(math.radians(0.5 * pitch_deg[k]))
        P.append(P[-1] @ se3(R, (0, 0, step)))
    return np.array(P)


def test_frame_yaws_pure_turns_known_values():
    yaws = [1.0, 2.0, -3.0, 0.5, 4.0, 0.0, -10.0]
    got = np.degrees(ev.frame_yaws(drive(yaws)))
    np.testing.assert_allclose(got, yaws, atol=1e-12)
    # a right turn (camera z towards +x) is positive: one frame turned 90 degrees looks along +x
    P = np.array([np.eye(4), se3(ry(math.pi / 2))])
    assert np.allclose(P[1][:3, :3] @ [0, 0, 1], [1, 0, 0])
    assert ev.frame_yaws(P)[0] == pytest.approx(math.pi / 2)


def test_frame_yaws_ignore_pitch_and_translation_and_scale():
    yaws = [2.0, -1.0, 3.0]
    base = np.degrees(ev.frame_yaws(drive(yaws)))
    scaled = drive(yaws, step=7.5)
    np.testing.assert_allclose(np.degrees(ev.frame_yaws(scaled)), base, atol=1e-12)
    # yaw-pitch-roll R = Ry(yaw) Rx(pitch) Rz(roll): the yaw is recovered whatever pitch and roll are
    pitched = drive(yaws, pitch_deg=[5.0, -3.0, 2.0])
    np.testing.assert_allclose(np.degrees(ev.frame_yaws(pitched)), yaws, atol=1e-9)


def test_yaw_errors_scaled_down_prediction():
    """Prediction turning by exactly 1/3 of every GT yaw: corr 1, ratio 1/3, heading error 2/3 of the turn."""
    rng = np.random.default_rng(0)
    g = rng.normal(1.0, 1.5, size=50)                      # degrees per frame, mostly turning right
    r = ev.yaw_errors(drive(g), drive(g / 3, step=0.1))    # scale of the prediction is irrelevant
    assert r["yaw_corr"] == pytest.approx(1.0, abs=1e-12)
    assert r["yaw_ratio"] == pytest.approx(1 / 3, rel=1e-9)
    assert r["heading_gt_deg"] == pytest.approx(g.sum(), abs=1e-9)
    assert r["heading_pred_deg"] == pytest.approx(g.sum() / 3, abs=1e-9)
    assert r["heading_err_deg"] == pytest.approx(abs(g.sum()) * 2 / 3, abs=1e-9)
    assert r["heading_err_pct"] == pytest.approx(100 * 2 / 3, rel=1e-9)
    assert r["yaw_std_gt_deg"] == pytest.approx(g.std(), rel=1e-9)
    cum = np.cumsum(g)
    assert r["turn_gt_deg"] == pytest.approx(np.abs(g).sum(), rel=1e-9)
    assert r["heading_drift_deg"] == pytest.approx(np.abs(cum / 3 - cum).max(), rel=1e-9)


def test_yaw_errors_there_and_back():
    """Turn 90 deg left then 90 right: net heading 0 (% undefined), turning 180, and a prediction that
    misses the first turn entirely drifts by 90 deg on the way (50 % of the turning)."""
    g = [-3.0] * 30 + [3.0] * 30
    p = [0.0] * 30 + [3.0] * 30
    r = ev.yaw_errors(drive(g), drive(p))
    assert abs(r["heading_gt_deg"]) < 1e-9 and math.isnan(r["heading_err_pct"])
    assert r["turn_gt_deg"] == pytest.approx(180.0)
    assert r["heading_drift_deg"] == pytest.approx(90.0) and r["heading_drift_pct"] == pytest.approx(50.0)


def test_yaw_errors_opposite_and_constant_predictions():
    g = [1.0, -2.0, 3.0, 0.0, -1.0]
    r = ev.yaw_errors(drive(g), drive([-v for v in g]))
    assert r["yaw_corr"] == pytest.approx(-1.0) and r["yaw_ratio"] == pytest.approx(1.0)
    assert r["heading_err_deg"] == pytest.approx(2 * abs(sum(g)))
    straight = ev.yaw_errors(drive(g), drive([0.0] * 5))
    assert math.isnan(straight["yaw_corr"])             # constant output: correlation undefined
    assert straight["yaw_ratio"] == 0.0 and straight["heading_err_pct"] == pytest.approx(100.0)
    loop = ev.yaw_errors(drive([10.0] * 36), drive([10.0] * 36))
    assert loop["heading_gt_deg"] == pytest.approx(360.0)  # summed per frame: a full loop is 360, not 0
    # a steady turn has constant per-frame yaw: correlation and spread ratio are undefined, not huge
    assert math.isnan(loop["yaw_corr"]) and math.isnan(loop["yaw_ratio"]) and loop["heading_err_deg"] < 1e-9
    with pytest.raises(ValueError, match="pred_poses has"):
        ev.yaw_errors(drive(g), drive(g[:3]))


def test_format_pose_table_says_when_no_segment_fits():
    m = {"ate_09": 0.1, "t_err_09": float("nan"), "r_err_09": float("nan"), "path_m_09": 90.0,
         "t_err_10": 12.5, "path_m_10": 500.0, "yaw_corr_09": float("nan")}
    txt = ev.format_pose_table(m, ["09", "10"])
    assert "n/a: 90 m < 100" in txt and "12.50" in txt and "undefined" in txt


# ----------------------------------------------------------------------------- ATE by component
def chain(steps):
    """Trajectory from a list of (R, t) frame-to-frame motions (independent of the library's chaining)."""
    P = [np.eye(4)]
    for R, t in steps:
        P.append(P[-1] @ se3(R, t))
    return np.stack(P)


def test_ate_components_constant_sideways_angle_analytic():
    """Straight 1 m steps predicted at a constant angle th off the axis: every 5-frame snippet has
    pred_i = i (sin th, 0, cos th), scale cos th, error i sin th, so ATE = sin th sqrt(0+1+4+9+16) / 5."""
    th, n = math.radians(3.0), 30
    gt = chain([(np.eye(3), (0, 0, 1.0))] * (n - 1))
    pred = chain([(np.eye(3), (2.0 * math.sin(th), 0, 2.0 * math.cos(th)))] * (n - 1))  # any scale
    r = ev.ate_components(gt, pred)
    expected = math.sin(th) * math.sqrt(30) / 5
    assert r["ate"] == pytest.approx(expected, rel=1e-9)
    assert r["direction"] == pytest.approx(expected, rel=1e-9)
    assert r["rotation"] == pytest.approx(0.0, abs=1e-12)
    assert r["length"] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("wrong", ev.ATE_COMPONENTS)
def test_ate_components_single_wrong_part_is_the_whole_ate(wrong):
    """Only one part of each motion is wrong: that part alone gives the full ATE, the two others give 0."""
    rng = np.random.default_rng(3)
    n = 40
    yaw = rng.normal(0, 0.03, n - 1)
    length = rng.uniform(0.6, 1.4, n - 1)
    side = rng.normal(0, 0.05, n - 1)
    gt_steps = [(ry(y), np.array([s, 0.02, 1.0]) / np.linalg.norm([s, 0.02, 1.0]) * L)
                for y, L, s in zip(yaw, length, side)]
    pred_steps = []
    for (R, t), k in zip(gt_steps, range(n - 1)):
        if wrong == "rotation":
            R = R @ rz(rng.normal(0, 0.02)) @ ry(rng.normal(0, 0.02))
        elif wrong == "direction":
            t = np.linalg.norm(t) * (ry(rng.normal(0, 0.03)) @ (t / np.linalg.norm(t)))
        else:
            t = t * rng.uniform(0.7, 1.3)
        pred_steps.append((R, t))
    gt, pred = chain(gt_steps), chain(pred_steps)
    scaled = pred.copy()
    scaled[:, :3, 3] *= 0.37                                            # monocular: any scale
    r = ev.ate_components(gt, scaled)
    assert r["ate"] > 1e-3
    assert r[wrong] == pytest.approx(r["ate"], rel=1e-9)
    for other in set(ev.ATE_COMPONENTS) - {wrong}:
        assert r[other] == pytest.approx(0.0, abs=1e-12)
    # and the full ATE is the protocol's number for the prediction as it is
    assert r["ate"] == pytest.approx(ev.sequence_ate(gt, ev.snippets_from_trajectory(pred))["mean"], rel=1e-9)


def test_ate_components_standing_still_and_bad_input():
    gt = chain([(np.eye(3), (0, 0, 1.0))] * 9)
    still = np.tile(np.eye(4), (10, 1, 1))
    r = ev.ate_components(gt, still)          # no steps at all: only the lengths are wrong
    assert r["length"] == pytest.approx(r["ate"]) and r["ate"] > 0
    assert r["direction"] == pytest.approx(0.0, abs=1e-12) and r["rotation"] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match="pred_poses has 9"):
        ev.ate_components(gt, still[:9])


def test_pose_table_does_not_print_a_percentage_of_a_near_zero_net_turn():
    """Route 10 of the miniature data is a loop with a net turn of about -1 deg: 7.6 deg of heading error
    would read as 750 %. Such a cell says n/a; a 100-degree net turn keeps its percentage."""
    from ganvo_lite.evaluation.tables import format_pose_table

    table = format_pose_table({"heading_err_pct_09": 44.0, "heading_gt_deg_09": 100.0,
                               "heading_err_pct_10": 750.0, "heading_gt_deg_10": -1.0}, ["09", "10"])
    row = next(line for line in table.splitlines() if line.startswith("heading error"))
    assert "44.0" in row and "750" not in row and "n/a (turn -1 deg)" in row
