"""Where the miniature dataset is: in a checkout ``<repo>/data/mini`` (or ``$GANVO_MINI_ROOT``); in an installed
copy (no checkout next to the package) only ``--data`` / ``$GANVO_MINI_ROOT``, with a one-line error otherwise."""
from pathlib import Path

import pytest

from ganvo_lite import paths
from ganvo_lite.__main__ import main
from ganvo_lite.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def installed(tmp_path, monkeypatch):
    """ganvo_lite as if it lay in site-packages: its parent folder holds no pyproject.toml."""
    site = tmp_path / "site-packages"
    site.mkdir()
    monkeypatch.setattr(paths, "REPO_ROOT", site)
    monkeypatch.delenv(paths.ENV["mini_root"], raising=False)
    monkeypatch.delenv(paths.ENV["data_root"], raising=False)
    return site


def test_in_a_checkout_the_default_is_the_repository_folder(monkeypatch):
    monkeypatch.delenv(paths.ENV["mini_root"], raising=False)
    assert paths.in_checkout()
    assert paths.mini_root() == REPO / "data" / "mini"
    monkeypatch.setenv(paths.ENV["mini_root"], "/somewhere/mini")
    assert paths.mini_root() == Path("/somewhere/mini")


def test_installed_copy_has_no_default_and_says_what_to_pass(installed, monkeypatch, tmp_path):
    assert not paths.in_checkout()
    (installed / "pyproject.toml").write_text('[project]\nname = "another_project"\n')   # someone else's
    assert not paths.in_checkout()
    with pytest.raises(ConfigError) as err:
        paths.mini_root()
    message = str(err.value)
    assert message.startswith("GANVO_MINI_ROOT: not set") and "--data ROOT" in message and "\n" not in message
    with pytest.raises(ConfigError):
        paths.kitti_raw_root()                       # falls back to the miniature copy: the same error
    monkeypatch.setenv(paths.ENV["mini_root"], str(tmp_path / "mine"))
    assert paths.mini_root() == tmp_path / "mine"


def test_installed_command_without_data_is_one_line(installed, capsys):
    rc = main(["make-mini", "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1, err
    assert err[0].startswith("error: GANVO_MINI_ROOT: not set") and "--root for make-mini" in err[0]
