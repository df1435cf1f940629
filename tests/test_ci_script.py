"""`.ci/run` runs the README's test command, verbatim, inside a virtual environment it creates itself."""
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TEST_COMMAND = "pip install -r environment.txt && pytest -n 2 tests && ATEN_CPU_CAPABILITY=default pytest -n 2 notebooks"


def test_ci_runs_the_readme_command_in_a_new_venv():
    script = (REPO / ".ci" / "run").read_text()
    readme = (REPO / "README.md").read_text()
    assert TEST_COMMAND in readme
    lines = [line.strip() for line in script.splitlines()]
    assert TEST_COMMAND in lines                                   # a command line of its own, unchanged
    venv = next(i for i, line in enumerate(lines) if line.startswith("python3 -m venv "))
    activate = next(i for i, line in enumerate(lines) if line.startswith("source ") and "bin/activate" in line)
    assert venv < activate < lines.index(TEST_COMMAND)
    assert "--system-site-packages" not in script
    # set -e does not stop inside an && list: the command's status must be taken right after it and acted on,
    # or a failing test would be hidden by the steps after it (the docs build)
    assert lines[lines.index(TEST_COMMAND) + 1] == "status=$?"
    assert 'exit "$status"' in script
