"""Test-session set-up shared by the unit tests and the notebook runs (nbval).

- ``GANVO_MINI=1`` makes every notebook use its short configuration (read in its ``parameters`` cell);
  the kernels nbval starts inherit this environment.
- stderr (progress bars, warnings) is kept out of nbval's output comparisons.
- In a parallel run (``pytest -n 2``, pytest-xdist) each worker gets its share of the CPUs as torch threads
  (``GANVO_MAX_THREADS``, read by ``runtime.configure_torch``; ``OMP_NUM_THREADS`` for torch's default in
  the kernels and subprocesses the tests start): two 2-thread jobs on 2 cores spin-wait on each other and run
  far slower than two 1-thread jobs. The cells of one notebook stay together on one worker (one kernel), and
  the long tests (marked ``slow``) are handed out first, so that the run does not end waiting on one of them.
"""
import os

import pytest

os.environ.setdefault("GANVO_MINI", "1")
os.environ.setdefault("TQDM_DISABLE", "1")


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


_WORKERS = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
if _WORKERS > 1:
    _share = str(max(1, _cpus() // _WORKERS))
    os.environ.setdefault("GANVO_MAX_THREADS", _share)
    os.environ.setdefault("OMP_NUM_THREADS", _share)


def pytest_collectstart(collector):
    try:
        from nbval.plugin import IPyNbFile
    except ImportError:  # nbval not installed: notebooks are not collected anyway
        return
    if isinstance(collector, IPyNbFile) and "stderr" not in collector.skip_compare:
        collector.skip_compare = collector.skip_compare + ("stderr",)


def pytest_collection_modifyitems(config, items):
    """Keep each notebook's cells in one xdist group (``--dist loadgroup``: one worker, one kernel) and put
    the tests marked ``slow`` first (a stable sort: the order is otherwise the collection's). Without
    pytest-xdist both are harmless."""
    if config.pluginmanager.hasplugin("xdist"):
        for item in items:
            if ".ipynb::" in item.nodeid:
                item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
