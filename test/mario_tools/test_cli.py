"""The mario CLI dispatches without importing rclpy for its help."""

from __future__ import annotations

import subprocess
import sys
import types

import pytest

from mario_tools import cli


def test_help_lists_every_command(capsys):
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in cli.COMMANDS:
        assert name in out
    assert "bench sim" in out


def test_unknown_command_is_refused(capsys):
    assert cli.main(["fly"]) == 2
    assert "unknown command 'fly'" in capsys.readouterr().err


def test_help_does_not_import_rclpy_or_mujoco():
    code = ("import sys; from mario_tools import cli; cli.main(['--help']); "
            "print('rclpy' in sys.modules, 'mujoco' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip().endswith("False False")


def _command_that_imports(monkeypatch, missing: str, where: str) -> None:
    """A registered command whose import (``where='import'``) or run raises ModuleNotFound."""
    module = types.ModuleType("fake_command")

    def run(args):
        raise ModuleNotFoundError(f"No module named {missing!r}", name=missing)

    module.add_arguments = lambda parser: None
    module.run = run
    if where == "import":
        def import_module(name):
            raise ModuleNotFoundError(f"No module named {missing!r}", name=missing)
        monkeypatch.setattr(cli.importlib, "import_module", import_module)
    else:
        monkeypatch.setitem(sys.modules, "fake_command", module)
    monkeypatch.setitem(cli.COMMANDS, "fake", ("fake_command", "a test command"))


@pytest.mark.parametrize("where", ["import", "run"])
@pytest.mark.parametrize("missing", ["rclpy", "rcl_interfaces.msg", "sensor_msgs"])
def test_a_ros_package_removed_by_uv_sync_is_named_with_its_repair(monkeypatch, capsys,
                                                                     missing, where):
    """An exact `uv sync` deletes rclpy's files (the egg-info nested in the ROS wheels): the
    command says so and how to repair, instead of a traceback from deep in a node."""
    _command_that_imports(monkeypatch, missing, where)
    assert cli.main(["fake"]) == 2
    err = capsys.readouterr().err
    assert repr(missing) in err
    assert "uv sync --inexact --reinstall" in err


def test_another_missing_module_is_not_blamed_on_uv_sync(monkeypatch):
    _command_that_imports(monkeypatch, "numpyx", "run")
    with pytest.raises(ModuleNotFoundError):
        cli.main(["fake"])
