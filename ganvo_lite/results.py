"""Measured results: ``data/results/*.json`` -> the Markdown tables of the README, the docs and the checkpoint card.

Every measured number lives once, in a JSON file under ``data/results/`` that also says how it was made
(command, seed, steps, date, machine). The Markdown files hold *generated* copies between markers::

    <!-- results:NAME -->
    ...table written by table(NAME)...
    <!-- /results:NAME -->

``python -m ganvo_lite.results`` rewrites every such region in :data:`GENERATED_FILES`; ``--check`` only
reports stale regions (exit 1), which the tests run. After a new committed model:

    python -m ganvo_lite evaluate --checkpoint data/checkpoints/ganvo_mini.pt --task all --out runs/eval_committed
    python -m ganvo_lite.results --import-evaluation runs/eval_committed

The second command rewrites ``data/results/committed_model.json`` from evaluate's JSON files (and the
checkpoint's own step, seed and training time), then regenerates every region.

Notebooks read the same files: :func:`load` returns a file's dict, :func:`table` one named table.
"""
from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import re
import sys
from pathlib import Path

from .paths import REPO_ROOT

__all__ = ["RESULTS_DIR", "GENERATED_FILES", "TABLES", "load", "table", "render_regions", "regenerate",
           "committed_model_from_evaluation"]

#: where the measured JSON files live
RESULTS_DIR = REPO_ROOT / "data" / "results"
#: Markdown files with generated regions (relative to the repository root)
GENERATED_FILES = ("README.md", "data/checkpoints/README.md", "data/real/README.md", "docs/results.md",
                   "docs/benchmarks.md")
#: notebooks whose markdown cells hold generated regions (each chapter's run time in its first cell)
GENERATED_NOTEBOOKS = "notebooks/0*.ipynb"

_REGION = re.compile(r"(<!-- results:(?P<name>[\w-]+) -->\n)(?P<body>.*?)(<!-- /results:(?P=name) -->)", re.S)
SEQUENCES = ("09", "10")


def load(name: str, root: Path | None = None) -> dict:
    """The measured results ``data/results/<name>.json`` as a dict.

    Example:
        >>> depth = load("committed_model")["depth"]
        >>> depth["ours"]["abs_rel"] < depth["constant_depth"]["abs_rel"]
        True
    """
    path = (RESULTS_DIR if root is None else Path(root)) / f"{name}.json"
    return json.loads(path.read_text())


# ---------------------------------------------------------------------------------------------- formatting
def _f(x, digits: int = 3) -> str:
    """A number with ``digits`` decimals; empty for a missing or undefined (NaN) value."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return ""
    return f"{x:.{digits}f}"


def _pair(a, b, digits: int = 3, unit: str = "") -> str:
    """``a / b`` (the two routes 09 / 10)."""
    if a is None or b is None:
        return ""
    return f"{_f(a, digits)}{unit} / {_f(b, digits)}{unit}"


def _md(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------- the tables
def _paper():
    # published rows (real KITTI), kept once in evaluation.tables
    from .evaluation.tables import PAPER_ATE_ROWS, PAPER_DEPTH_ROWS

    return PAPER_DEPTH_ROWS, PAPER_ATE_ROWS


DEPTH_COLUMNS = ("abs_rel", "sq_rel", "rmse", "rmse_log", "a1")


def _depth_table(res: dict, with_paper: bool) -> str:
    d = res["depth"]
    rows = [["ganvo_lite, committed model (miniature data)", *(_f(d["ours"][k]) for k in DEPTH_COLUMNS)],
            ["constant depth, median-scaled (miniature data)", *(_f(d["constant_depth"][k]) for k in DEPTH_COLUMNS)]]
    if with_paper:
        depth_rows, _ = _paper()
        for name in ("GANVO (paper, KITTI)", "SfM-Learner (paper, KITTI)"):
            rows.append([name.replace("(paper, KITTI)", "— paper, real KITTI"),
                         *(f"{v:.3f}" for v in depth_rows[name][:len(DEPTH_COLUMNS)])])
    return _md(["depth (Eigen protocol, cap 80 m)", *DEPTH_COLUMNS], rows)


def _pose_table(res: dict, with_paper: bool) -> str:
    p = res["pose"]
    a, b = (p[s] for s in SEQUENCES)
    header = ["pose, routes 09 / 10", "5-frame ATE", "yaw corr", "worst heading drift", "t_err", "r_err (deg/100 m)"]
    rows = [["ganvo_lite, committed model (miniature data)", _pair(a["ate"], b["ate"], 4),
             _pair(a["yaw_corr"], b["yaw_corr"], 2), _pair(a["heading_drift_pct"], b["heading_drift_pct"], 1, " %"),
             _pair(a["t_err"], b["t_err"], 1, " %"), _pair(a["r_err"], b["r_err"], 1)]]
    sa, sb = a["baselines"]["straight"], b["baselines"]["straight"]
    rows.append(["straight constant speed (miniature data)", _pair(sa["ate"], sb["ate"], 4), "", "",
                 _pair(sa["t_err"], sb["t_err"], 1, " %"), _pair(sa["r_err"], sb["r_err"], 1)])
    za, zb = a["baselines"]["zero_motion"], b["baselines"]["zero_motion"]
    rows.append(["zero motion (miniature data)", _pair(za["ate"], zb["ate"], 3), "", "", "", ""])
    if with_paper:
        _, ate_rows = _paper()
        for name in ("GANVO (paper, KITTI)", "ORB-SLAM (paper, KITTI)"):
            r = ate_rows[name]
            rows.append([name.replace("(paper, KITTI)", "— paper, real KITTI"),
                         " / ".join(f"{r[s][0]:.3f}" for s in SEQUENCES), "", "", "", ""])
    return _md(header, rows)


def _checkpoint_table(res: dict) -> str:
    """The checkpoint card: every depth metric, and the pose measures per route."""
    d = res["depth"]
    cols = (*DEPTH_COLUMNS, "a2", "a3")
    depth = _md(["depth, 197 frames", *cols],
                [["this checkpoint", *(_f(d["ours"][k]) for k in cols)],
                 ["constant depth (median-scaled)", *(_f(d["constant_depth"][k]) for k in cols)]])
    measures = [("5-frame ATE (3-frame windows chained)", "ate", 4), ("5-frame ATE, net on 5-frame snippets", "ate_direct", 3),
                ("yaw correlation per frame", "yaw_corr", 3), ("yaw spread ratio pred / GT", "yaw_ratio", 2),
                ("net heading GT (deg)", "heading_gt_deg", 1), ("net heading predicted (deg)", "heading_pred_deg", 1),
                ("worst heading drift (% of the turning)", "heading_drift_pct", 1),
                ("t_err (%)", "t_err", 1), ("r_err (deg/100 m)", "r_err", 1),
                ("RPE 1-frame (m)", "rpe_trans", 3), ("RPE 1-frame (deg)", "rpe_rot", 3)]
    p = res["pose"]
    rows = [[label, *(_f(p[s].get(key), n) for s in SEQUENCES)] for label, key, n in measures]
    rows.append(["5-frame ATE, straight constant speed", *(_f(p[s]["baselines"]["straight"]["ate"], 4) for s in SEQUENCES)])
    rows.append(["t_err (%), straight constant speed", *(_f(p[s]["baselines"]["straight"]["t_err"], 1) for s in SEQUENCES)])
    pose = _md(["pose", *(f"route {s} ({p[s]['frames']} frames, {p[s]['path_m']:.0f} m)" for s in SEQUENCES)], rows)
    return depth + "\n\n" + pose


def _mean_sd(values: list[float], digits: int) -> str:
    vals = [v for v in values if v is not None and math.isfinite(v)]
    if not vals:
        return ""
    m = sum(vals) / len(vals)
    if len(vals) == 1:
        return _f(m, digits)
    sd = math.sqrt(sum((v - m) ** 2 for v in vals) / (len(vals) - 1))
    return f"{_f(m, digits)} ± {_f(sd, digits)}"


def _seeds(seeds: list[int]) -> str:
    s = sorted(seeds)
    return f"{s[0]}-{s[-1]}" if len(s) > 2 and s == list(range(s[0], s[-1] + 1)) else ",".join(map(str, s))


def _ablation_table(res: dict) -> str:
    """One row per (dataset, variant) of ``ablation.json``: mean ± sd over its seeds."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for run in res["runs"]:
        groups.setdefault((run["data"], run["variant"]), []).append(run)
    labels = res.get("labels", {})
    datasets = list(dict.fromkeys(d for d, _ in groups))  # in order of first appearance
    order = {v: i for i, v in enumerate(labels)}           # the labels' order reads as a story ("the same, ...")
    rows = []
    for data, variant in sorted(groups, key=lambda k: (datasets.index(k[0]), order.get(k[1], len(order)))):
        runs = groups[(data, variant)]
        drift = [max(r["heading_drift_pct_09"], r["heading_drift_pct_10"]) for r in runs]
        stopped = [r["steps"] for r in runs if r["steps"] < 1000]
        label = labels.get(variant, variant) + (f" (collapse guard stopped {len(stopped)})" if stopped else "")
        rows.append([data, f"`{variant}`: {label}", _seeds([r["seed"] for r in runs]),
                     _mean_sd([r["abs_rel"] for r in runs], 3), _mean_sd([r["a1"] for r in runs], 3),
                     _mean_sd([r["yaw_corr"] for r in runs], 2), _mean_sd([r["ate"] for r in runs], 4),
                     _mean_sd(drift, 0)])
    return _md(["data", "variant", "seeds", "abs_rel", "a1", "yaw corr", "5-frame ATE", "worst heading drift (%)"], rows)


def _refinement_table(res: dict) -> str:
    """Net vs refined poses of every checkpoint of ``pose_refinement.json``, routes 09 / 10."""
    rows = []
    for name, ck in res["checkpoints"].items():
        for kind in ("net", "refined"):
            a, b = ck["09"][kind], ck["10"][kind]
            rows.append([name, kind, _pair(a["ate"], b["ate"], 4), _pair(a["yaw_corr"], b["yaw_corr"], 3),
                         _pair(a["heading_drift_pct"], b["heading_drift_pct"], 1),
                         _pair(a["t_err"], b["t_err"], 1), _pair(a["r_err"], b["r_err"], 1)])
    return _md(["model", "poses", "5-frame ATE 09 / 10", "yaw corr", "worst drift %", "t_err %", "r_err deg/100 m"], rows)


def _range(values: list[float], digits: int) -> str:
    """``min..max`` of the seeds' values (one value as it is)."""
    vals = [v for v in values if v is not None and math.isfinite(v)]
    if not vals:
        return ""
    lo, hi = min(vals), max(vals)
    return _f(lo, digits) if len(vals) == 1 else f"{_f(lo, digits)}..{_f(hi, digits)}"


#: how real_finetune.json's rows name the committed miniature model as their start
_MINI_START = "data/checkpoints/ganvo_mini.pt"


def _real_start(res: dict) -> str:
    """The miniature model the committed real model was fine-tuned from (its row's ``init``)."""
    return res["committed"].get("init", _MINI_START)


def _from_start(run: dict, start: str) -> bool:
    """Whether a real-frame row started from ``start``; rows without a start (from scratch) belong to every one."""
    return run.get("init") in (None, start)


def _real_table(res: dict) -> str:
    """Each real-frame recipe of ``real_finetune.json`` (min..max over its seeds) and the committed real model:
    held-out 07 frames (yaw correlation, 5-frame ATE / straight prior, worst drift, L_g on grey 07 and colour
    raw frames), and the trained-on frames."""
    # rows from the committed real model's start come first, unnamed; another start (e.g. the committed miniature
    # model when the real one was fine-tuned from an earlier one) is a group of its own, named after the recipe
    default = _real_start(res)
    groups: dict[tuple[str, int, str], list[dict]] = {}
    for run in res["runs"]:
        groups.setdefault((run["recipe"], run["steps"], run.get("init") or default), []).append(run)
    rows = []
    for (recipe, steps, init), runs in sorted(groups.items(),
                                              key=lambda kv: (kv[0][2] != default, kv[0][1] > 0, kv[0][1], kv[0][0])):
        seeds = [r["seed"] for r in runs if r["seed"] is not None]
        name = f"`{recipe}`" + ("" if init == default else f" from `{init}`")
        rows.append([name, str(steps), _seeds(seeds) if seeds else "-",
                     *(_range([r[k] for r in runs], d) for k, d in (
                         ("yaw_corr_heldout", 2), ("ate_ratio_heldout", 2), ("heading_drift_pct_heldout", 0),
                         ("l_g_heldout", 3), ("l_g_raw_heldout", 3), ("yaw_corr_train", 2), ("ate_ratio_train", 2)))])
    c = res["committed"]
    rows.append([f"**committed** `{c['recipe']}`", str(c["steps"]), str(c["seed"]),
                 *(_f(c[k], d) for k, d in (("yaw_corr_heldout", 2), ("ate_ratio_heldout", 2),
                                           ("heading_drift_pct_heldout", 0), ("l_g_heldout", 3),
                                           ("l_g_raw_heldout", 3), ("yaw_corr_train", 2), ("ate_ratio_train", 2)))])
    return _md(["recipe", "steps", "seeds", "held-out yaw corr", "ATE / prior", "drift %", "L_g grey", "L_g colour",
                "trained-on yaw corr", "ATE / prior"], rows)


def _real_short_table(res: dict) -> str:
    """The README's cut of :func:`_real_table`: the miniature-only model, the committed recipe over its
    seeds, and the committed real model (the full table is in docs/results.md)."""
    c, start = res["committed"], _real_start(res)
    keep = {"runs": [r for r in res["runs"] if _from_start(r, start) and (
        r["recipe"] == "miniature_only" or (r["recipe"] == c["recipe"] and r["steps"] == c["steps"]))],
        "committed": c}
    return _real_table(keep)


def _real_committed_table(res: dict) -> str:
    """The committed real model beside the miniature-only model and the other seeds of its recipe
    (``real_finetune.json``), on the held-out and the trained-on 07 frames (data/real/README.md)."""
    c = res["committed"]
    start = _real_start(res)
    mini = next(r for r in res["runs"] if r["recipe"] == "miniature_only" and _from_start(r, start))
    seeds = [r for r in res["runs"] if r["recipe"] == c["recipe"] and r["steps"] == c["steps"] and _from_start(r, start)]

    def row(name, r, split, rng=False):
        cells = [("yaw_corr", 2), ("ate_ratio", 2), ("heading_drift_pct", 0), ("l_g", 3)]
        vals = [_range([x[f"{k}_{split}"] for x in r], d) if rng else _f(r[f"{k}_{split}"], d) for k, d in cells]
        colour = (_range([x["l_g_raw_heldout"] for x in r], 3) if rng else _f(r["l_g_raw_heldout"], 3)) \
            if split == "heldout" else ""
        return [name, *vals, colour]

    rows = [row(f"held out, miniature only (`{start}`)", mini, "heldout"),
            row("held out, **`ganvo_mini_real.pt`**", c, "heldout"),
            row(f"held out, its recipe, seeds {_seeds(sorted(r['seed'] for r in seeds))}", seeds, "heldout", rng=True),
            row("trained-on frames 0-119, miniature only", mini, "train"),
            row("trained-on frames 0-119, `ganvo_mini_real.pt`", c, "train")]
    return _md(["", "yaw corr", "5-frame ATE / prior", "worst heading drift %", "L_g grey", "L_g colour"], rows)


#: the long runs of the learning curves, in the order the table and figures show them: run -> label
CURVE_RUNS = {"long_gan_s0": "GAN on, seed 0", "long_gan_s1": "GAN on, seed 1", "long_nogan_s0": "GAN off, seed 0",
              "long_nearest_s0": "nearest-upsampling G, GAN on, seed 0"}
#: the kept steps the curves table prints for the long runs (the figure and the JSON hold every evaluated one)
CURVE_TABLE_STEPS = ("1000", "2000", "5000", "10000", "20000")


def _curves_table(res: dict) -> str:
    """The long runs at the table's steps (``learning_curves.json``) and the 4000-step schedule comparison:
    depth, and the pose measures per route 09 / 10."""
    def row(name, step, r):
        p = lambda k, d: _pair(r["09"][k], r["10"][k], d)  # noqa: E731
        return [name, str(step), _f(r["abs_rel"], 3), _f(r["a1"], 3), p("ate_over_prior", 2), p("yaw_corr", 2),
                p("worst_drift_pct", 0), p("t_err", 1), p("r_err", 1)]
    rows = []
    runs = {**{n: res["runs"][n] for n in CURVE_RUNS if n in res["runs"]},
            **{n: e for n, e in res["runs"].items() if n not in CURVE_RUNS}, **res.get("reference_runs", {})}
    for name, entry in runs.items():
        settings = entry.get("settings", {})
        label = f"`{name}`" + (f" ({settings.get('lr_schedule', 'step')}, {settings.get('max_steps')} steps)"
                               if settings else " (step decay, 4000 steps)")
        for step in sorted(entry["steps"], key=int):
            if name in CURVE_RUNS and step not in CURVE_TABLE_STEPS:
                continue
            rows.append(row(label, step, entry["steps"][step]))
    return _md(["run", "step", "abs_rel", "a1", "ATE / prior 09 / 10", "yaw corr", "worst drift %", "t_err %",
                "r_err deg/100 m"], rows)


#: the targets set for the committed model: (measure, words, unit, digits shown, "<=" or ">=", bound); pose
#: measures hold per route
TARGETS = (("abs_rel", "abs_rel", "", 3, "<=", 0.15), ("a1", "a1", "", 3, ">=", 0.82),
           ("ate_over_prior", "5-frame ATE / straight prior", "", 2, "<=", 0.6),
           ("yaw_corr", "yaw correlation", "", 2, ">=", 0.97),
           ("worst_drift_pct", "worst heading drift", "%", 1, "<=", 5.0),
           ("t_err", "t_err", "%", 1, "<=", 8.0), ("r_err", "r_err", "deg/100 m", 1, "<=", 3.0))
TARGET_STEP = "20000"  #: the step the targets are checked at: the end of the long runs


def _target_cells(r: dict) -> list[tuple[str, str, bool]]:
    """(measure in words, value(s) as text, met?) of one learning-curve entry, per :data:`TARGETS`."""
    cells = []
    for key, words, _, digits, op, bound in TARGETS:
        vals = [r[key]] if key in r else [r[q][key] for q in ("09", "10")]
        met = all(v <= bound if op == "<=" else v >= bound for v in vals)
        cells.append((words, " / ".join(_f(v, digits) for v in vals), met))
    return cells


def _targets_table(res: dict) -> str:
    """The long runs at :data:`TARGET_STEP` against :data:`TARGETS` (pose: routes 09 / 10; both must meet)."""
    runs = [(n, label) for n, label in CURVE_RUNS.items() if TARGET_STEP in res["runs"].get(n, {}).get("steps", {})]
    header = ["measure", "target"] + [("**committed:** " if n == "long_gan_s0" else "") + label for n, label in runs]
    cols = [_target_cells(res["runs"][n]["steps"][TARGET_STEP]) for n, _ in runs]
    rows = []
    for i, (_, words, unit, _, op, bound) in enumerate(TARGETS):
        rows.append([words + (f" ({unit})" if unit else ""), f"{op} {bound:g}"]
                    + [f"{c[i][1]} ({'met' if c[i][2] else 'missed'})" for c in cols])
    return _md(header, rows)


def _targets_line(res: dict) -> str:
    """One sentence: which targets the committed run (``long_gan_s0`` at :data:`TARGET_STEP`) meets."""
    entry = res["runs"].get("long_gan_s0", {}).get("steps", {}).get(TARGET_STEP)
    if entry is None:
        return "The committed run has not reached its last step in the results file."
    cells = _target_cells(entry)
    met = [w for w, _, ok in cells if ok]
    missed = [f"{w} {v}{' ' + unit if unit else ''} (target {op} {bound:g})"
              for (w, v, ok), (_, _, unit, _, op, bound) in zip(cells, TARGETS) if not ok]
    return (f"Against the targets set for it (held-out routes 09 / 10, step {TARGET_STEP}), the committed model meets "
            f"{', '.join(met) or 'none'}; it misses {'; '.join(missed) or 'none'}.")


#: the runs of the upsampling comparison: (run in learning_curves.json, its generator / loss in words)
UPSAMPLING_RUNS = (("long_gan_s0", "transposed 4x4 (paper), GAN on"), ("long_nearest_s0", "nearest x2 + 3x3, GAN on"),
                   ("long_nogan_s0", "transposed 4x4 (paper), GAN off"))


def _upsampling_table(res: dict) -> str:
    """G's upsampling at the long schedule: depth and the road roughness of the predicted disparity at the steps
    every compared run has reached (``learning_curves.json``)."""
    runs = [(name, words, res["runs"][name]["steps"]) for name, words in UPSAMPLING_RUNS if name in res["runs"]]
    common = set.intersection(set(CURVE_TABLE_STEPS),
                              *[{s for s, r in steps.items() if "road_roughness" in r} for _, _, steps in runs])
    rows = []
    for step in sorted(common, key=int):
        for name, words, steps in runs:
            r = steps[step]
            rows.append([f"`{name}`", words, str(step), _f(r["abs_rel"], 3), _f(r["a1"], 3), _f(r["road_roughness"], 3),
                         _f(r["road_roughness_gt"], 4)])
    return _md(["run", "G upsampling, loss", "step", "abs_rel", "a1", "road roughness", "same, ground truth"], rows)


def _upsampling_line(res: dict) -> str:
    """One sentence: the upsampling comparison at the last step every compared run has reached."""
    rows = _upsampling_table(res).splitlines()[2:]
    if not rows:
        return "No upsampling comparison has been measured yet."
    cells = [r.strip("| ").split(" | ") for r in rows]
    last = [c for c in cells if c[2] == cells[-1][2]]
    parts = [f"{words}: road roughness {rough}, abs_rel {abs_rel}" for _, words, _, abs_rel, _, rough, _ in last]
    return f"Step {last[0][2]}, seed 0 — " + "; ".join(parts) + f" (ground truth: {last[0][6]})."


def _minsec(seconds) -> str:
    return "" if seconds is None else f"{int(seconds) // 60} min {int(seconds) % 60:02d} s"


def _suite_table(res: dict) -> str:
    """The test command's runs (``benchmarks.json`` "suite"), newest first, and the slowest tests of the newest."""
    runs = res.get("suite", [])
    rows = [[r["date"], r["machine"], f"`{r['command']}`", _minsec(r.get("total_s")),
             f"{_minsec(r.get('tests_s'))} ({r.get('passed', '?')} passed, {r.get('skipped', 0)} skipped)",
             f"{_minsec(r.get('notebooks_s'))}" + (f" ({r['notebook_cells']} cells)" if r.get("notebook_cells") else "")]
            for r in runs]
    out = _md(["date", "machine", "command", "total", "pytest tests", "notebooks"], rows)
    slowest = runs[0].get("slowest", []) if runs else []
    if slowest:
        out += "\n\nSlowest tests of the newest run:\n\n" + _md(
            ["test", "seconds"], [[f"`{t['test']}`", f"{t['s']:.1f}"] for t in slowest])
    return out


def _suite_line(res: dict) -> str:
    """One sentence for the README: the newest run of the whole CI script (``total_s``), where it ran."""
    runs = [r for r in res.get("suite", []) if r.get("total_s")]
    if not runs:
        return "*No timed run of `.ci/run` recorded yet ([benchmarks](docs/benchmarks.md)).*"
    r = runs[0]
    return (f"The newest timed run of `.ci/run` (a fresh venv, this command, the docs build) took "
            f"{_minsec(r['total_s'])} on {r['machine'].split(',')[0]} ({r['date']}; [benchmarks](docs/benchmarks.md)).")


def _runtime_line(res: dict, chapter: str) -> str:
    """A chapter's measured Run All times (``benchmarks.json`` "notebooks"), in full and in the tests' short
    configuration, for the chapter's first cell."""
    nb = res.get("notebooks", {})
    t = nb.get("times", {}).get(chapter)
    if not t:
        return "*Run time not measured yet (`docs/record_timings.py notebooks`).*"
    return (f"**Run time** on a 2-core CPU ({nb['machine']}, {nb['date']}): Run All about {_duration(t['run_all_s'])}; "
            f"with `GANVO_MINI=1`, the short configuration the tests use, about {_duration(t['mini_s'])}.")


def _duration(seconds: float) -> str:
    """Rounded for a reader: 9 s -> "10 s", 95 s -> "1.5 min", 385 s -> "6.5 min"."""
    if seconds < 90:
        return f"{max(5, 5 * round(seconds / 5)):.0f} s"
    return f"{round(seconds / 30) / 2:g} min"


def _bench_table(res: dict) -> str:
    """The newest ``bench --json`` report of ``benchmarks.json``: when, where, under what load, every row."""
    reports = res.get("bench", [])
    if not reports:
        return "*No `bench` report recorded yet: run `python -m ganvo_lite bench --json b.json` on a quiet machine, then `python docs/record_timings.py bench b.json`.*"
    r = reports[0]
    m = r.get("machine", {})
    load = r.get("load_average") or {}
    head = (f"{r['timestamp']}, {r['device']}{' ' + r['device_name'] if r.get('device_name') else ''}, "
            f"{m.get('cpu_count', '?')} CPUs, {r['threads']} torch threads, torch {r['torch']}, {r['repeats']} repeats, "
            f"load average at start {load.get('start')}" + (" (quick workloads: not for reporting)" if r.get("quick") else ""))
    rows = [[row["section"], row["name"], f"{row['median_ms']:.2f}", f"{row['min_ms']:.2f}", f"{row['max_ms']:.2f}"]
            for row in r["rows"]]
    return head + "\n\n" + _md(["section", "what", "median ms", "min ms", "max ms"], rows)


def _docs_build_table(res: dict) -> str:
    rows = [[r["date"], r["machine"], f"{r['wall_s']:.0f} s", f"{r['cpu_s']:.0f} s", r.get("pages", "")]
            for r in res.get("docs_build", [])]
    return _md(["date", "machine", "wall", "CPU (user)", "what"], rows)


def _bench_earlier_table(res: dict) -> str:
    e = res["earlier"]
    return (f"{e['date']}, {e['machine']}:\n\n"
            + _md(["what", "measured", "target"], [[r["what"], r["measured"], r["target"]] for r in e["rows"]]))


def _model_line(res: dict) -> str:
    """One sentence: how the committed model was trained (from committed_model.json's "model")."""
    m = res["model"]
    return (f"the `{m['preset']}` preset's seed {m['seed']}, {m['steps']} steps on {m['threads']} CPU "
            f"thread{'s' if m['threads'] != 1 else ''}.")


#: table name -> (results file, function of its dict -> Markdown)
TABLES = {
    "model": ("committed_model", _model_line),
    "depth": ("committed_model", lambda r: _depth_table(r, with_paper=True)),
    "pose": ("committed_model", lambda r: _pose_table(r, with_paper=True)),
    "checkpoint": ("committed_model", _checkpoint_table),
    "ablation": ("ablation", _ablation_table),
    "refinement": ("pose_refinement", _refinement_table),
    "real": ("real_finetune", _real_table),
    "real_short": ("real_finetune", _real_short_table),
    "real_committed": ("real_finetune", _real_committed_table),
    "curves": ("learning_curves", _curves_table),
    "upsampling": ("learning_curves", _upsampling_table),
    "upsampling-line": ("learning_curves", _upsampling_line),
    "targets": ("learning_curves", _targets_table),
    "targets-line": ("learning_curves", _targets_line),
    "suite": ("benchmarks", _suite_table),
    "suite_line": ("benchmarks", _suite_line),
    "bench": ("benchmarks", _bench_table),
    "bench_earlier": ("benchmarks", _bench_earlier_table),
    "docs_build": ("benchmarks", _docs_build_table),
}
#: the chapters' run-time lines: region ``runtime-NN`` -> the "notebooks" times of chapter NN
CHAPTERS = ("00", "01", "02", "03", "04", "05", "06", "07")
TABLES.update({f"runtime-{c}": ("benchmarks", lambda r, c=c: _runtime_line(r, c)) for c in CHAPTERS})


def table(name: str, root: Path | None = None) -> str:
    """The Markdown table ``name`` (a key of :data:`TABLES`) made from its results file.

    Example:
        >>> print(table("depth").splitlines()[0])
        | depth (Eigen protocol, cap 80 m) | abs_rel | sq_rel | rmse | rmse_log | a1 |
    """
    if name not in TABLES:
        raise KeyError(f"no results table {name!r}; known: {', '.join(TABLES)}")
    source, make = TABLES[name]
    return make(load(source, root))


def render_regions(text: str, tables) -> str:
    """``text`` with the body of every ``<!-- results:NAME -->`` ... ``<!-- /results:NAME -->`` region
    replaced by ``tables(NAME)`` (a callable or a dict). An opening marker without its closing one is an error."""
    get = tables.__getitem__ if isinstance(tables, dict) else tables
    opened = re.findall(r"<!-- results:([\w-]+) -->", text)
    closed = re.findall(r"<!-- /results:([\w-]+) -->", text)
    if sorted(opened) != sorted(closed):
        raise ValueError(f"unbalanced results markers: opened {opened}, closed {closed}")
    return _REGION.sub(lambda m: m.group(1) + get(m.group("name")).rstrip("\n") + "\n" + m.group(4), text)


def regenerate(repo: Path = REPO_ROOT, check: bool = False) -> list[Path]:
    """Rewrite the generated regions of :data:`GENERATED_FILES` under ``repo`` -> the files that changed
    (with ``check``: that would change; nothing is written)."""
    cache: dict[str, str] = {}

    def get(name: str) -> str:
        if name not in cache:
            cache[name] = table(name, Path(repo) / "data" / "results")
        return cache[name]

    changed = []
    for rel in GENERATED_FILES:
        path = Path(repo) / rel
        if not path.is_file():
            continue
        old = path.read_text()
        new = render_regions(old, get)
        if new != old:
            changed.append(path)
            if not check:
                path.write_text(new)
    for path in sorted(Path(repo).glob(GENERATED_NOTEBOOKS)):
        if _regenerate_notebook(path, get, check):
            changed.append(path)
    return changed


def _regenerate_notebook(path: Path, get, check: bool) -> bool:
    """Render the regions inside ``path``'s markdown cells (the notebook's JSON layout kept: one-space
    indent, a line per source string); True when a cell changed."""
    nb = json.loads(path.read_text())
    changed = False
    for cell in nb["cells"]:
        if cell["cell_type"] != "markdown":
            continue
        old = "".join(cell["source"])
        if "<!-- results:" not in old:
            continue
        new = render_regions(old, get)
        if new != old:
            changed = True
            cell["source"] = new.splitlines(keepends=True)
    if changed and not check:
        path.write_text(json.dumps(nb, indent=1, ensure_ascii=False) + "\n")
    return changed


# ------------------------------------------------------------------------------ from evaluate's output folder
def committed_model_from_evaluation(out_dir: str | os.PathLike, repo: Path = REPO_ROOT) -> dict:
    """``committed_model.json``'s dict from ``evaluate --task all --out OUT_DIR``'s ``depth_results.json``
    and ``pose_results.json`` (per-snippet lists dropped), with the checkpoint's step, seed and training time."""
    from .training.checkpoint import load_checkpoint

    out_dir = Path(out_dir)
    depth = json.loads((out_dir / "depth_results.json").read_text())
    pose = json.loads((out_dir / "pose_results.json").read_text())
    ckpt_path = pose["checkpoint"]
    state = load_checkpoint(Path(repo) / ckpt_path if not Path(ckpt_path).is_absolute() else ckpt_path)
    train = state["config"]["train"]
    routes = {}
    for s in SEQUENCES:
        q = pose["sequences"][s]
        base = q["baselines"]
        routes[s] = {
            "frames": q["num_frames"], "path_m": q["path_length_m"],
            "ate": q["ate"]["mean"], "ate_std": q["ate"]["std"], "ate_direct": q["ate_direct"]["mean"],
            **{k: q["yaw"][k] for k in ("yaw_corr", "yaw_ratio", "heading_gt_deg", "heading_pred_deg", "turn_gt_deg",
                                        "heading_drift_pct")},
            "t_err": q["odometry"]["t_err"], "r_err": q["odometry"]["r_err"],
            "rpe_trans": q["rpe"]["trans_rmse"], "rpe_rot": q["rpe"]["rot_rmse"],
            "ate_components": {k: v for k, v in q["ate_components"].items() if k != "ate"},
            "baselines": {"straight": {"ate": base["constant_speed"]["ate"]["mean"],
                                       "t_err": base["constant_speed"]["odometry"]["t_err"],
                                       "r_err": base["constant_speed"]["odometry"]["r_err"]},
                          "zero_motion": {"ate": base["zero_motion"]["ate"]["mean"]}},
        }
    import torch

    return {
        "about": ("Held-out metrics of the committed model data/checkpoints/ganvo_mini.pt on the miniature dataset "
                  "(routes 09 and 10, never used in training): depth on the Eigen-style test frames (Garg crop, "
                  "cap 80 m, per-image median scaling), pose with the SfMLearner 5-frame ATE (3-frame windows "
                  "chained), per-frame yaw, the KITTI devkit's t_err / r_err after one least-squares scale. "
                  "Written by ganvo_lite.results --import-evaluation from evaluate's JSON files."),
        "made": {"command": f"python -m ganvo_lite evaluate --checkpoint {ckpt_path} --task all --out {out_dir}",
                 "date": datetime.date.today().isoformat(),
                 "machine": f"{platform.machine()}, {os.cpu_count()} CPU cores, torch {torch.__version__}"},
        "model": {"checkpoint": ckpt_path, "preset": state["config"].get("preset_name", "mini"),
                  "steps": state["step"], "seed": train["seed"], "threads": train["threads"],
                  "train_wall_s": round(state["wall_time"], 1)},
        "depth": {"frames": depth["num_images"], "protocol": depth["protocol"], "ours": depth["metrics"],
                  "constant_depth": depth["baselines"]["constant_median_depth"]},
        "pose": routes,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ganvo_lite.results",
                                 description="regenerate the result tables of the README, docs and checkpoint card")
    ap.add_argument("--check", action="store_true", help="only report stale tables (exit 1 if any)")
    ap.add_argument("--import-evaluation", metavar="OUT_DIR", type=Path,
                    help="first rewrite data/results/committed_model.json from `evaluate --task all --out OUT_DIR`")
    args = ap.parse_args(argv)
    if args.import_evaluation is not None:
        res = committed_model_from_evaluation(args.import_evaluation)
        (RESULTS_DIR / "committed_model.json").write_text(json.dumps(res, indent=1) + "\n")
        print(f"wrote {RESULTS_DIR / 'committed_model.json'}")
    changed = regenerate(check=args.check)
    for path in changed:
        print(f"{'stale' if args.check else 'rewrote'}: {path.relative_to(REPO_ROOT)}")
    if args.check and changed:
        print("run `python -m ganvo_lite.results` to regenerate them", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
