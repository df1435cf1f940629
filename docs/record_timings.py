"""Record run times into data/results/benchmarks.json and regenerate docs/benchmarks.md (never edit by hand).

    python -m ganvo_lite bench --json b.json && python docs/record_timings.py bench b.json
    (pytest -n 2 tests --durations=15 && ATEN_CPU_CAPABILITY=default pytest -n 2 notebooks) 2>&1 | tee suite.log
    python docs/record_timings.py suite suite.log --machine "2-core course machine, quiet" [--total-s 530]
    python docs/record_timings.py docs --wall-s 60 --cpu-s 47 --machine "2-core course machine, quiet"
    python docs/record_timings.py notebooks --full full.log --mini mini.log --machine "quiet"

``notebooks`` reads two logs of one line per chapter, ``notebooks/NN_name.ipynb rc=0 SECONDS s``, made by
timing ``jupyter nbconvert --to notebook --execute`` of each chapter without and with ``GANVO_MINI=1``
(``TQDM_DISABLE=1``); the chapters' first cells show them (``results`` regions ``runtime-NN``).

``bench`` stores the report as it is (it carries its timestamp, machine and load average). ``suite`` reads
pytest's summary lines (``N passed, M skipped in S s``: the first one is ``pytest tests``, the second the
notebooks) and its ``slowest durations`` block; ``--total-s`` is the whole command's wall time when it was
measured from outside (e.g. ``time .ci/run``).
"""
from __future__ import annotations

import argparse
import datetime
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ganvo_lite import results  # noqa: E402

FILE = results.RESULTS_DIR / "benchmarks.json"
SUMMARY = re.compile(r"=+ (?P<body>[^=]*?) in (?P<s>[\d.]+)s")
DURATION = re.compile(r"^(?P<s>[\d.]+)s (?:call|setup|teardown)\s+(?P<test>\S+)")


def parse_pytest_log(text: str, slowest: int = 10) -> dict:
    """pytest output -> ``tests_s``, ``passed``, ``skipped`` (first summary line), ``notebooks_s`` and
    ``notebook_cells`` (second, if any), ``slowest``: the longest ``--durations`` entries."""
    summaries = []
    for m in SUMMARY.finditer(text):
        counts = {k: int(v) for v, k in re.findall(r"(\d+) (passed|skipped|failed|errors?|xfailed)", m["body"])}
        if counts:
            summaries.append((float(m["s"]), counts))
    if not summaries:
        raise SystemExit("record_timings: no pytest summary line ('N passed in S s') in the log")
    out = {"tests_s": round(summaries[0][0], 1), "passed": summaries[0][1].get("passed", 0),
           "skipped": summaries[0][1].get("skipped", 0)}
    if len(summaries) > 1:
        out["notebooks_s"] = round(summaries[1][0], 1)
        out["notebook_cells"] = summaries[1][1].get("passed", 0)
    durations = [(float(m["s"]), m["test"]) for m in map(DURATION.match, text.splitlines()) if m]
    out["slowest"] = [{"test": t, "s": s} for s, t in sorted(durations, reverse=True)[:slowest]]
    return out


NOTEBOOK_LINE = re.compile(r"notebooks/(?P<ch>\d\d)_\S+\.ipynb rc=(?P<rc>\d+) (?P<s>[\d.]+) s")


def parse_notebook_log(text: str) -> dict[str, float]:
    """``{chapter: seconds}`` from lines ``notebooks/NN_name.ipynb rc=0 12.3 s``; a failed run is an error."""
    out = {}
    for m in NOTEBOOK_LINE.finditer(text):
        if m["rc"] != "0":
            raise SystemExit(f"record_timings: chapter {m['ch']} failed (rc={m['rc']}); time a clean run")
        out[m["ch"]] = float(m["s"])
    if not out:
        raise SystemExit("record_timings: no 'notebooks/NN_name.ipynb rc=0 S s' line in the log")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    b = sub.add_parser("bench", help="add a `python -m ganvo_lite bench --json` report")
    b.add_argument("report", type=Path)
    s = sub.add_parser("suite", help="add a test-suite run from pytest's output")
    s.add_argument("log", type=Path)
    s.add_argument("--machine", required=True, help="where it ran, and how busy the machine was")
    s.add_argument("--command", default="pytest -n 2 tests && ATEN_CPU_CAPABILITY=default pytest -n 2 notebooks")
    s.add_argument("--total-s", type=float, default=None, help="the whole command's wall time, if measured")
    s.add_argument("--date", default=datetime.date.today().isoformat())
    d = sub.add_parser("docs", help="add a clean docs build's wall and CPU time")
    d.add_argument("--wall-s", type=float, required=True)
    d.add_argument("--cpu-s", type=float, required=True)
    d.add_argument("--machine", required=True)
    d.add_argument("--date", default=datetime.date.today().isoformat())
    n = sub.add_parser("notebooks", help="the chapters' Run All times, full and with GANVO_MINI=1")
    n.add_argument("--full", type=Path, required=True, help="log of the full-size runs")
    n.add_argument("--mini", type=Path, required=True, help="log of the GANVO_MINI=1 runs")
    n.add_argument("--machine", required=True)
    n.add_argument("--date", default=datetime.date.today().isoformat())
    args = ap.parse_args(argv)

    data = json.loads(FILE.read_text())
    if args.what == "bench":
        data["bench"].insert(0, json.loads(args.report.read_text()))
    elif args.what == "docs":
        from importlib.metadata import version   # the installed Sphinx's version, without importing Sphinx

        data.setdefault("docs_build", []).insert(0, {"date": args.date, "machine": args.machine, "wall_s": args.wall_s,
                                                     "cpu_s": args.cpu_s, "sphinx": version("sphinx")})
    elif args.what == "notebooks":
        full, mini = parse_notebook_log(args.full.read_text()), parse_notebook_log(args.mini.read_text())
        data["notebooks"] = {"date": args.date, "machine": args.machine,
                             "how": "jupyter nbconvert --execute of each chapter, wall time; mini: GANVO_MINI=1",
                             "times": {c: {"run_all_s": full[c], "mini_s": mini[c]} for c in sorted(full) if c in mini}}
    else:
        run = {"date": args.date, "machine": args.machine, "command": args.command, "total_s": args.total_s}
        run.update(parse_pytest_log(args.log.read_text()))
        data["suite"].insert(0, run)
    FILE.write_text(json.dumps(data, indent=1) + "\n")
    for path in results.regenerate():
        print("rewrote", path.relative_to(ROOT))
    return 0


if __name__ == "__main__":
    sys.exit(main())
