"""Test-session set-up shared by the unit tests and the notebook runs (nbval).

- ``GANVO_MINI=1`` makes every notebook use its short configuration (read in its ``parameters`` cell);
  the kernels nbval starts inherit this environment.
- stderr (progress bars, warnings) is kept out of nbval's output comparisons.
"""
import os

os.environ.setdefault("GANVO_MINI", "1")
os.environ.setdefault("TQDM_DISABLE", "1")


def pytest_collectstart(collector):
    try:
        from nbval.plugin import IPyNbFile
    except ImportError:  # nbval not installed: notebooks are not collected anyway
        return
    if isinstance(collector, IPyNbFile) and "stderr" not in collector.skip_compare:
        collector.skip_compare = collector.skip_compare + ("stderr",)
