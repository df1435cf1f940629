"""Tables in the paper's layout (Table I ATE, Table II depth) and the pose-measure table, with the published rows."""
from __future__ import annotations

import math
from typing import Iterable, Sequence

from .depth import DEPTH_METRICS
from .pose import ODOMETRY_LENGTHS

__all__ = ["PAPER_DEPTH_ROWS", "PAPER_ATE_ROWS", "format_depth_table", "format_ate_table", "format_pose_table"]

# Published numbers (GANVO paper, KITTI; Table II cap 80 m / cap 50 m, Table I ATE seq 09 / 10).
PAPER_DEPTH_ROWS = {
    "SfM-Learner (paper, KITTI)": (0.183, 1.595, 6.709, 0.270, 0.734, 0.902, 0.959),
    "GeoNet (paper, KITTI)": (0.155, 1.296, 5.857, 0.233, 0.793, 0.931, 0.973),
    "GANVO (paper, KITTI)": (0.150, 1.141, 5.448, 0.216, 0.808, 0.939, 0.975),
    "GANVO cap 50m (paper, KITTI)": (0.137, 0.892, 3.671, 0.201, 0.867, 0.970, 0.983),
}
PAPER_ATE_ROWS = {  # method -> {sequence: (mean, std)}
    "ORB-SLAM (paper, KITTI)": {"09": (0.014, 0.008), "10": (0.012, 0.011)},
    "SfM-Learner (paper, KITTI)": {"09": (0.016, 0.009), "10": (0.013, 0.009)},
    "GeoNet (paper, KITTI)": {"09": (0.012, 0.007), "10": (0.012, 0.009)},
    "GANVO (paper, KITTI)": {"09": (0.009, 0.005), "10": (0.010, 0.013)},
}


def format_depth_table(rows: dict[str, dict | Sequence[float]], title: str | None = None) -> str:
    """Table II layout: one row per method, columns abs_rel sq_rel rmse rmse_log a1 a2 a3 (3 decimals)."""
    names = list(rows)
    w = max([len("Method")] + [len(n) for n in names]) + 2
    head = "Method".ljust(w) + "".join(f"{c:>10}" for c in DEPTH_METRICS)
    lines = ([title] if title else []) + [head, "-" * len(head)]
    for n in names:
        r = rows[n]
        vals = [r[k] for k in DEPTH_METRICS] if isinstance(r, dict) else list(r)
        lines.append(n.ljust(w) + "".join(f"{v:>10.3f}" for v in vals))
    return "\n".join(lines)


def format_ate_table(rows: dict[str, dict], sequences: Iterable[str], title: str | None = None) -> str:
    """Table I layout: one row per method, a ``mean ± std`` column per sequence (3 decimals).

    ``rows[method][seq]`` is either a :func:`sequence_ate` dict or a ``(mean, std)`` pair; missing -> ``-``.
    """
    seqs = list(sequences)
    names = list(rows)
    w = max([len("Method")] + [len(n) for n in names]) + 2
    head = "Method".ljust(w) + "".join(f"{'Seq.' + s:>18}" for s in seqs)
    lines = ([title] if title else []) + [head, "-" * len(head)]
    for n in names:
        cells = []
        for s in seqs:
            v = rows[n].get(s)
            if v is None:
                cells.append(f"{'-':>18}")
                continue
            m, sd = (v["mean"], v["std"]) if isinstance(v, dict) else v
            cells.append(f"{f'{m:.3f} ± {sd:.3f}':>18}")
        lines.append(n.ljust(w) + "".join(cells))
    return "\n".join(lines)


#: a heading error in % of the route's net turn means nothing when that turn is this small (a loop that ends
#: where it started: route 10 turns -1 deg net, so 7.6 deg of error read as 750 %); such a cell prints n/a
MIN_NET_TURN_DEG = 10.0


def format_pose_table(metrics: dict, sequences: Iterable[str], title: str | None = None,
                      rows: dict[str, dict] | None = None) -> str:
    """The pose measures of :func:`ganvo_lite.training.validation.pose_metrics` as a table, one column a sequence.

    Args:
        metrics: flat dict with keys ``<measure>_<seq>`` (``ate``, ``ate_direct``, ``yaw_corr``,
            ``yaw_ratio``, ``heading_gt_deg``, ``heading_pred_deg``, ``heading_err_pct``,
            ``t_err``, ``r_err``, ``path_m``, ``rpe_trans``, ``rpe_rot``); missing keys print ``-``.
        sequences: the sequence names (column order).
        rows: optional extra ``{label: metrics}`` whose ``ate_<seq>`` is printed under the ATE rows
            (baselines: zero motion, straight constant speed).
    A NaN ``t_err`` / ``r_err`` with a path shorter than 100 m prints "path < 100 m: no segment"
    (the devkit has no segment to measure, which is not an error of 0); ``heading_err_pct`` of a route whose
    net turn is under ``MIN_NET_TURN_DEG`` prints "n/a" (a percentage of almost nothing).
    """
    seqs = list(sequences)
    labels = [
        ("ate", "ATE 5-frame, 3-frame windows chained", "{:.4f}"),
        ("ate_direct", "ATE 5-frame, net on 5-frame snippets", "{:.4f}"),
        ("yaw_corr", "yaw correlation per frame", "{:.3f}"),
        ("yaw_ratio", "yaw spread ratio pred/GT", "{:.3f}"),
        ("heading_gt_deg", "total heading GT (deg)", "{:+.1f}"),
        ("heading_pred_deg", "total heading pred (deg)", "{:+.1f}"),
        ("heading_err_pct", "heading error (% of GT net turn)", "{:.1f}"),
        ("turn_gt_deg", "GT turning sum|yaw| (deg)", "{:.1f}"),
        ("heading_drift_deg", "worst heading drift (deg)", "{:.1f}"),
        ("heading_drift_pct", "worst drift (% of GT turning)", "{:.1f}"),
        ("t_err", "t_err (%, scale-aligned)", "{:.2f}"),
        ("r_err", "r_err (deg/100 m)", "{:.2f}"),
        ("rpe_trans", "RPE 1-frame trans RMSE (m)", "{:.4f}"),
        ("rpe_rot", "RPE 1-frame rot RMSE (deg)", "{:.4f}"),
    ]
    extra = [(f"ATE 5-frame, {name}", r) for name, r in (rows or {}).items()
             if any(f"ate_{s}" in r for s in seqs)]
    w = max(len(l) for _, l, _ in labels + [(None, n, None) for n, _ in extra]) + 2
    cw = max(18, *(len(f"Seq.{s}") + 2 for s in seqs))
    head = "Measure".ljust(w) + "".join(f"{'Seq.' + s:>{cw}}" for s in seqs)
    lines = ([title] if title else []) + [head, "-" * len(head)]

    def cell(m: dict, key: str, s: str, fmt: str) -> str:
        v = m.get(f"{key}_{s}")
        if v is None:
            return "-"
        turn = m.get(f"heading_gt_deg_{s}")
        if key == "heading_err_pct" and turn is not None and abs(turn) < MIN_NET_TURN_DEG:
            return f"n/a (turn {turn:+.0f} deg)"
        if isinstance(v, float) and math.isnan(v):
            length = m.get(f"path_m_{s}")
            if key in ("t_err", "r_err") and length is not None and length <= min(ODOMETRY_LENGTHS):
                return f"n/a: {length:.0f} m < 100"
            return "undefined"
        return fmt.format(v)

    for key, label, fmt in labels:
        lines.append(label.ljust(w) + "".join(f"{cell(metrics, key, s, fmt):>{cw}}" for s in seqs))
    for name, r in extra:
        lines.append(name.ljust(w) + "".join(f"{cell(r, 'ate', s, '{:.4f}'):>{cw}}" for s in seqs))
    return "\n".join(lines)
