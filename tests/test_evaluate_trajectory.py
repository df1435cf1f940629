"""evaluate_trajectory / `python -m ganvo_lite evaluate-trajectory`: hand cases with known answers, the
file formats (KITTI 12 and 13 columns, subsets, TUM), bad files, and kitti-odom-eval's own example
predictions when they are on disk (``KITTI_ODOM_EVAL_DIR``, see the last test)."""
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from ganvo_lite import evaluation as ev
from ganvo_lite.__main__ import main
from ganvo_lite.errors import DataFormatError


def ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def chain(steps):
    """Camera-to-world poses from a list of 4x4 frame-to-frame motions (independent of the library)."""
    P = [np.eye(4)]
    for T in steps:
        P.append(P[-1] @ T)
    return np.array(P)


def step(yaw=0.0, forward=1.0):
    T = np.eye(4)
    T[:3, :3] = ry(yaw)
    T[2, 3] = forward
    return T


N = 301  # 300 m at 1 m per frame: segments of 100 and 200 m exist


@pytest.fixture(scope="module")
def curvy_gt():
    """300 frames, 1 m a frame, an S-bend (yaw sin-shaped, both directions)."""
    return chain([step(0.02 * math.sin(k / 30)) for k in range(N - 1)])


def write_kitti13(path, idx, poses):
    with open(path, "w") as f:
        for i, T in zip(idx, poses):
            f.write(" ".join([str(int(i))] + [f"{v:.12e}" for v in T[:3].ravel()]) + "\n")


def test_scaled_prediction_has_zero_error_after_scale_alignment(curvy_gt, tmp_path):
    pred = curvy_gt.copy()
    pred[:, :3, 3] *= 2.0
    ev.write_kitti_trajectory(tmp_path / "gt.txt", curvy_gt)
    ev.write_kitti_trajectory(tmp_path / "pred.txt", pred)
    r = ev.evaluate_trajectory(tmp_path / "gt.txt", tmp_path / "pred.txt")
    assert r["num_segments"] > 0 and set(r["per_length"]) == {100.0, 200.0}
    for k in ("t_err", "r_err", "ate", "rpe_trans", "rpe_rot"):
        assert abs(r[k]) < 1e-4, (k, r[k])
    # without alignment the segments are twice as long: on a straight stretch |E t| = L, i.e. 100 %
    straight = chain([step() for _ in range(N - 1)])
    p2 = straight.copy()
    p2[:, :3, 3] *= 2.0
    none = ev.evaluate_trajectory(straight, p2, align="none")
    assert none["t_err"] == pytest.approx(100.0 * np.mean(_segment_lengths_plus_one(N) / _segment_lengths(N)), rel=1e-9)


def _segments(n):
    """(first, last, L) of every devkit segment of a straight 1 m/frame ground truth with n frames.

    dist[i] = i exactly, so the first frame farther than L from f is f + L + 1."""
    return [(f, f + L + 1, L) for f in range(0, n, 10) for L in ev.ODOMETRY_LENGTHS if f + L + 1 < n]


def _segment_lengths(n):
    return np.array([L for _, _, L in _segments(n)], dtype=float)


def _segment_lengths_plus_one(n):
    return np.array([l - f for f, l, _ in _segments(n)], dtype=float)


def test_constant_yaw_drift_gives_known_r_err():
    """GT straight at 1 m/frame; prediction turns by delta every frame. A segment f -> l = f+L+1 has a
    rotation error of (L+1) * delta, so r_err = mean over segments of 100 * (L+1) * delta / L deg/100 m."""
    delta = math.radians(0.1)
    gt = chain([step() for _ in range(N - 1)])
    pred = chain([step(delta) for _ in range(N - 1)])
    want = np.mean(100 * _segment_lengths_plus_one(N) * math.degrees(delta) / _segment_lengths(N))
    for align in ("scale", "none", "sim3"):  # rotation error does not depend on the scale or a global transform
        r = ev.evaluate_trajectory(gt, pred, align=align)
        assert r["num_segments"] == len(_segments(N))
        assert r["r_err"] == pytest.approx(want, rel=1e-6), align
    # 1-frame RPE: every motion is off by exactly delta
    assert ev.evaluate_trajectory(gt, pred)["rpe_rot"] == pytest.approx(math.degrees(delta), rel=1e-6)


def test_thirteen_column_subset_matches_by_frame_index(curvy_gt, tmp_path):
    delta = math.radians(0.05)
    gt = chain([step() for _ in range(N - 1)])
    pred = chain([step(delta) for _ in range(N - 1)])
    keep = np.arange(0, 200)  # the first 200 frames only
    ev.write_kitti_trajectory(tmp_path / "gt.txt", gt)
    write_kitti13(tmp_path / "pred13.txt", keep, pred[keep])
    r = ev.evaluate_trajectory(tmp_path / "gt.txt", tmp_path / "pred13.txt")
    segs = [(f, l, L) for f, l, L in _segments(N) if l < 200]  # both ends predicted
    want = np.mean([100 * (l - f) * math.degrees(delta) / L for f, l, L in segs])
    assert r["num_matched"] == 200 and r["num_gt_frames"] == N and r["num_segments"] == len(segs)
    assert r["r_err"] == pytest.approx(want, rel=1e-6)
    # the full 13-column file gives the same numbers as the 12-column one
    write_kitti13(tmp_path / "all13.txt", np.arange(N), pred)
    ev.write_kitti_trajectory(tmp_path / "all12.txt", pred)
    a, b = (ev.evaluate_trajectory(tmp_path / "gt.txt", tmp_path / n) for n in ("all13.txt", "all12.txt"))
    for k in ("t_err", "r_err", "ate", "rpe_trans", "rpe_rot"):
        assert a[k] == pytest.approx(b[k], rel=1e-9, abs=1e-12)
    # every other frame: devkit segment ends (f even, L even -> l = f+L+1 odd) are never predicted
    write_kitti13(tmp_path / "even.txt", np.arange(0, N, 2), pred[::2])
    even = ev.evaluate_trajectory(tmp_path / "gt.txt", tmp_path / "even.txt")
    assert even["num_segments"] == 0 and even["t_err"] is None and "both its ends" in even["odometry_note"]
    assert even["rpe_pairs"] == 0 and even["rpe_trans"] is None  # no consecutive predicted frames


def test_short_sequence_says_so_instead_of_a_number(tmp_path):
    gt = chain([step() for _ in range(50)])
    r = ev.evaluate_trajectory(gt, gt)
    assert r["t_err"] is None and r["r_err"] is None and "50.0 m long" in r["odometry_note"]
    assert "n/a" in ev.format_trajectory_result(r)


def test_tum_files_match_by_time(curvy_gt, tmp_path):
    t = 0.1 * np.arange(N)
    pred = curvy_gt.copy()
    pred[:, :3, 3] *= 0.5
    ev.write_tum_trajectory(tmp_path / "gt.txt", curvy_gt, t)
    ev.write_tum_trajectory(tmp_path / "pred.txt", pred[10:], t[10:] + 0.003)  # a later start, 3 ms clock offset
    r = ev.evaluate_trajectory(tmp_path / "gt.txt", tmp_path / "pred.txt", format="tum")
    assert r["num_matched"] == N - 10 and r["ate"] < 1e-6 and r["t_err"] < 1e-4
    ev.write_tum_trajectory(tmp_path / "far.txt", pred[:5], t[:5] + 0.05)  # halfway between two gt poses
    with pytest.raises(DataFormatError, match="far.txt.*no ground-truth pose within"):
        ev.evaluate_trajectory(tmp_path / "gt.txt", tmp_path / "far.txt", format="tum")


def test_sim3_and_se3_alignment(curvy_gt):
    rng = np.random.default_rng(1)
    A = np.eye(4)
    A[:3, :3] = ry(0.7) @ np.array([[1, 0, 0], [0, math.cos(0.2), -math.sin(0.2)], [0, math.sin(0.2), math.cos(0.2)]])
    A[:3, 3] = [5, -2, 30]
    moved = A @ curvy_gt                       # the same trajectory in another world frame
    scaled = moved.copy()
    scaled[:, :3, 3] *= 3.0
    assert ev.evaluate_trajectory(curvy_gt, moved, align="se3")["ate"] < 1e-6
    assert ev.evaluate_trajectory(curvy_gt, scaled, align="sim3")["ate"] < 1e-6
    assert ev.evaluate_trajectory(curvy_gt, scaled, align="7dof")["ate"] < 1e-6
    assert ev.evaluate_trajectory(curvy_gt, scaled, align="none")["ate"] > 1.0
    noisy = curvy_gt.copy()
    noisy[:, :3, 3] += rng.normal(0, 0.1, (N, 3))
    # the rigid + scale fit can only lower the error of the plain anchoring
    assert ev.evaluate_trajectory(curvy_gt, noisy, align="sim3")["ate"] <= ev.evaluate_trajectory(curvy_gt, noisy, align="none")["ate"] + 1e-12


@pytest.mark.parametrize("text, problem", [
    ("1 2 3 4 5 6 7 8 9 10 11\n", "line 1 has 11 columns"),
    ("0 " + "1 0 0 0 0 1 0 0 0 0 1 0\n" + "1 0 0 0 0 1 0 0 0 0 1 0\n", "line 2 has 12 columns, expected 13"),
    ("0 1 0 0 0 0 1 0 0 0 0 1 0\n0 1 0 0 0 0 1 0 0 0 0 1 0\n", "line 2: frame index 0 does not increase"),
    ("0.5 1 0 0 0 0 1 0 0 0 0 1 0\n", "line 1: frame index 0.5 is not a whole number"),
    ("0 1 0 0 0 0 1 0 0 0 0 1 x\n", "line 1 has a non-numeric value"),
    ("", "no poses"),
])
def test_bad_kitti_files_name_file_and_line(tmp_path, text, problem):
    p = tmp_path / "bad.txt"
    p.write_text(text)
    with pytest.raises(DataFormatError, match=f"bad.txt: {problem}"):
        ev.read_kitti_trajectory_indexed(p)


def test_twelve_column_file_of_another_length_and_unknown_frames(curvy_gt, tmp_path):
    ev.write_kitti_trajectory(tmp_path / "gt.txt", curvy_gt)
    ev.write_kitti_trajectory(tmp_path / "short.txt", curvy_gt[:100])
    with pytest.raises(DataFormatError, match="short.txt: 100 poses of 12 numbers but the ground truth has 301"):
        ev.evaluate_trajectory(tmp_path / "gt.txt", tmp_path / "short.txt")
    write_kitti13(tmp_path / "beyond.txt", [299, 300, 301], curvy_gt[:3])
    with pytest.raises(DataFormatError, match="beyond.txt: frame 301 is not in the ground truth"):
        ev.evaluate_trajectory(tmp_path / "gt.txt", tmp_path / "beyond.txt")


def test_cli_prints_the_measures_and_writes_json(curvy_gt, tmp_path, capsys):
    pred = chain([step(math.radians(0.1)) for _ in range(N - 1)])
    ev.write_kitti_trajectory(tmp_path / "gt.txt", chain([step() for _ in range(N - 1)]))
    ev.write_kitti_trajectory(tmp_path / "pred.txt", pred)
    assert main(["evaluate-trajectory", "--gt", str(tmp_path / "gt.txt"), "--pred", str(tmp_path / "pred.txt"),
                 "--align", "scale", "--json", str(tmp_path / "r.json")]) == 0
    out = capsys.readouterr().out
    want = np.mean(100 * _segment_lengths_plus_one(N) * 0.1 / _segment_lengths(N))
    assert f"Rotational error (deg/100m):   {want:.3f}" in out and "ATE (m):" in out and "RPE (deg):" in out
    saved = json.loads((tmp_path / "r.json").read_text())
    assert saved["r_err"] == pytest.approx(want, rel=1e-6) and saved["align"] == "scale"
    (tmp_path / "bad.txt").write_text("1 2 3\n")
    assert main(["evaluate-trajectory", "--gt", str(tmp_path / "gt.txt"), "--pred", str(tmp_path / "bad.txt")]) == 1
    err = capsys.readouterr().err
    assert "bad.txt: line 1 has 3 columns" in err and err.count("\n") == 1


# --------------------------------------------------------------------------- kitti-odom-eval's own examples
KOE_DIR = Path(os.environ.get("KITTI_ODOM_EVAL_DIR", "/tmp/kitti_odom_eval"))


def _reference_kitti_odom_eval(gt_file, pred_file, alignment):
    """A plain re-statement of what kitti-odom-eval computes for one sequence (written for this test from
    reading its description and code, dict-based like the tool; general matrix inverses)."""
    def load(path):
        poses = {}
        for n, line in enumerate(open(path).read().split("\n")):
            v = [float(x) for x in line.split()]
            if not v:
                continue
            T = np.eye(4)
            T[:3] = np.array(v[-12:]).reshape(3, 4)
            poses[int(v[0]) if len(v) == 13 else n] = T
        return poses

    gt, pr = load(gt_file), load(pred_file)
    k0 = sorted(pr)[0]
    g0, p0 = np.linalg.inv(gt[k0]), np.linalg.inv(pr[k0])
    gt = {k: g0 @ T for k, T in gt.items()}
    pr = {k: p0 @ T for k, T in pr.items()}
    keys = list(pr)
    X = np.array([pr[k][:3, 3] for k in keys])
    Y = np.array([gt[k][:3, 3] for k in keys])
    if alignment == "scale":
        s = np.sum(X * Y) / np.sum(X ** 2)
        for k in keys:
            pr[k][:3, 3] *= s
    elif alignment in ("7dof", "6dof"):
        mx, my = X.mean(0), Y.mean(0)
        U, D, Vt = np.linalg.svd((Y - my).T @ (X - mx) / len(X))
        S = np.eye(3)
        if np.linalg.det(U) * np.linalg.det(Vt) < 0:
            S[2, 2] = -1
        R = U @ S @ Vt
        c = np.trace(np.diag(D) @ S) / np.mean(np.sum((X - mx) ** 2, 1)) if alignment == "7dof" else 1.0
        A = np.eye(4)
        A[:3, :3], A[:3, 3] = R, my - c * R @ mx
        for k in keys:
            pr[k][:3, 3] *= c
            pr[k] = A @ pr[k]
    gk = sorted(gt)
    dist = np.concatenate([[0], np.cumsum([np.linalg.norm(gt[a][:3, 3] - gt[b][:3, 3]) for a, b in zip(gk, gk[1:])])])
    errs = []
    for f in range(0, len(gt), 10):
        for L in (100, 200, 300, 400, 500, 600, 700, 800):
            ls = [i for i in range(f, len(dist)) if dist[i] > dist[f] + L]
            if not ls or ls[0] not in pr or f not in pr:
                continue
            l = ls[0]
            E = np.linalg.inv(np.linalg.inv(pr[f]) @ pr[l]) @ (np.linalg.inv(gt[f]) @ gt[l])
            errs.append((np.linalg.norm(E[:3, 3]) / L, np.arccos(np.clip((np.trace(E[:3, :3]) - 1) / 2, -1, 1)) / L))
    errs = np.array(errs)
    ate = np.sqrt(np.mean([np.sum((gt[k][:3, 3] - pr[k][:3, 3]) ** 2) for k in keys]))
    rt, rr = [], []
    for a in keys[:-1]:
        E = np.linalg.inv(np.linalg.inv(gt[a]) @ gt[a + 1]) @ (np.linalg.inv(pr[a]) @ pr[a + 1])
        rt.append(np.linalg.norm(E[:3, 3]))
        rr.append(np.arccos(np.clip((np.trace(E[:3, :3]) - 1) / 2, -1, 1)))
    return {"t_err": 100 * errs[:, 0].mean(), "r_err": 100 * np.degrees(errs[:, 1].mean()), "ate": ate,
            "rpe_trans": np.mean(rt), "rpe_rot": np.degrees(np.mean(rr))}


@pytest.mark.skipif(not (KOE_DIR / "gt_poses").is_dir(),
                    reason=f"kitti-odom-eval's example predictions and KITTI ground truth not found: put "
                           f"result/example_<k>/<NN>.txt and gt_poses/<NN>.txt under {KOE_DIR} "
                           "(or set KITTI_ODOM_EVAL_DIR); they are data files, kept out of the repository")
@pytest.mark.parametrize("align", ["scale", "7dof", "6dof", "none"])
def test_kitti_odom_eval_examples(align, capsys):
    """Our numbers against a re-statement of the tool (to 1e-6) and, when ``published.json`` lists them
    (``{"example_1/09/scale": {"t_err": ..., ...}}``), against its printed numbers to their precision."""
    published = json.loads((KOE_DIR / "published.json").read_text()) if (KOE_DIR / "published.json").is_file() else {}
    ran = 0
    for pred_file in sorted(KOE_DIR.glob("result/*/*.txt")):
        gt_file = KOE_DIR / "gt_poses" / pred_file.name
        if not gt_file.is_file():
            continue
        ours = ev.evaluate_trajectory(gt_file, pred_file, align=align)
        ref = _reference_kitti_odom_eval(gt_file, pred_file, align)
        with capsys.disabled():
            print(f"\n{pred_file.parent.name}/{pred_file.stem} align={align}: "
                  + ", ".join(f"{k} {ours[k]:.3f} (reference {ref[k]:.3f})" for k in ref))
        for k in ref:
            assert ours[k] == pytest.approx(ref[k], rel=1e-6, abs=1e-9), k
        for k, v in published.get(f"{pred_file.parent.name}/{pred_file.stem}/{align}", {}).items():
            digits = len(str(v).split(".")[-1])
            assert round(ours[k], digits) == pytest.approx(v, abs=0.51 * 10 ** -digits), k
        ran += 1
    assert ran, f"no result/*/<NN>.txt with a matching gt_poses/<NN>.txt under {KOE_DIR}"


@pytest.mark.parametrize("align", ["scale", "7dof", "6dof", "none"])
def test_matches_the_restated_tool_on_a_noisy_trajectory(curvy_gt, tmp_path, align):
    """The same comparison as above on synthetic files (always runs): a drifting, noisy prediction of
    another scale, as 12- and 13-column files."""
    rng = np.random.default_rng(3)
    steps = []
    for k in range(N - 1):
        T = step(0.02 * math.sin(k / 30) + rng.normal(0, 0.002), 0.7 + rng.normal(0, 0.02))
        T[:3, 3] += rng.normal(0, 0.01, 3)
        steps.append(T)
    pred = chain(steps)
    ev.write_kitti_trajectory(tmp_path / "gt.txt", curvy_gt)
    ev.write_kitti_trajectory(tmp_path / "p12.txt", pred)
    write_kitti13(tmp_path / "p13.txt", np.arange(N), pred)
    ref = _reference_kitti_odom_eval(tmp_path / "gt.txt", tmp_path / "p12.txt", align)
    assert ref["t_err"] > 1.0 and ref["r_err"] > 0.1  # a real error, not a trivial zero
    for name in ("p12.txt", "p13.txt"):
        ours = ev.evaluate_trajectory(tmp_path / "gt.txt", tmp_path / name, align=align)
        for k in ref:
            assert ours[k] == pytest.approx(ref[k], rel=1e-6, abs=1e-9), (name, k)
