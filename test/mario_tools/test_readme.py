"""The README's commands: the fast ones run here, the slow ones are the figures script's,
and the rest name the test that runs them; what the README says about files is true."""

from __future__ import annotations

import importlib.util
import re
import shlex
import subprocess
import sys
from dataclasses import fields
from pathlib import Path

import pytest

from mario_sim.twin import TwinParams
from mario_tools.launcher import LaunchSpec, read_params_file, resolve_launch_file

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text()

#: README commands this test runs (quick: seconds each)
FAST = ("mario --help", "mario bag info bags/crab_vga",
        "mario eval bags/crab_vga --report out/eval", "mario plot singularity --out out/fig5")
#: README commands other tests run (long-lived graphs, interactive nodes)
COVERED = {
    "mario launch sim --enable route": "test/mario_tools/test_launcher_processes.py",
    "mario node base": "test/mario_tools/test_launcher_cli.py",
    "mario launch robot --fake-devices": "test/mario_hw/test_fake_robot.py",
    "mario drive --driver hw-fake": "test/mario_hw/test_fake_robot.py",
    "mario drive --route orchard-loop:4x3 --camera vga --camera-rate 5 --conditions field":
        "test/mario_sim/test_field_drive.py",
    "mario record -o out/run1 --all": "test/mario_tools/test_bag_record_replay.py",
    "mario replay out/run1 --pipeline vo,fusion": "test/mario_tools/test_replay_defaults.py",
    "mario bench sim|base|vo|fusion|replay": "scripts/figures.py (benches)",
}


def readme_commands() -> list[str]:
    """Every `uv run mario ...` of the README's code blocks (';' splits two), comments cut."""
    out = []
    for block in re.findall(r"```bash\n(.*?)```", README, flags=re.S):
        for line in block.splitlines():
            for part in line.split("#")[0].split(" ; "):
                part = part.strip()
                if part.startswith("uv run mario"):
                    out.append(part.removeprefix("uv run "))
    return out


def _figures_commands() -> list[str]:
    spec = importlib.util.spec_from_file_location("figures", ROOT / "scripts" / "figures.py")
    assert spec is not None and spec.loader is not None
    figures = importlib.util.module_from_spec(spec)
    sys.modules["figures"] = figures  # dataclasses look their module up
    spec.loader.exec_module(figures)
    return [" ".join(["mario", *r.argv]) for _, rows in figures.SECTIONS.values()
            for row in rows for r in (row, row.field_row()) if r is not None]


def test_every_readme_command_is_run_by_a_test_or_the_figures_script():
    scripted = _figures_commands()
    missing = []
    for cmd in readme_commands():
        words = shlex.split(cmd)
        for opt in ("--report", "--out"):  # where the output goes is not what is measured
            if opt in words:
                i = words.index(opt)
                words = words[:i] + words[i + 2:]
        bare = " ".join(a for a in words if a not in ("--json", "--no-report"))
        if any(cmd.startswith(f) or bare.startswith(f) for f in FAST):
            continue
        if any(bare.startswith(k) and (ROOT / v.split()[0]).exists() for k, v in COVERED.items()):
            continue
        args = shlex.split(bare)[1:]
        if any(all(a in s.split() for a in args) for s in scripted):
            continue
        missing.append(cmd)
    assert not missing, f"README commands nothing runs: {missing}"


@pytest.mark.parametrize("cmd", FAST)
def test_fast_readme_command_runs(cmd, tmp_path):
    assert any(c.startswith(cmd) for c in readme_commands()), f"{cmd!r} left the README"
    argv = [a.replace("out/", f"{tmp_path}/") for a in shlex.split(cmd)[1:]]
    proc = subprocess.run([sys.executable, "-m", "mario_tools.cli", *argv], cwd=ROOT,
                          capture_output=True, text=True, timeout=240, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_readme_names_only_shipped_bags():
    named = set(re.findall(r"\bbags/([A-Za-z0-9_]+)(?![\w.])", README))
    assert named, "the README shows a bag"
    assert all((ROOT / "bags" / b).is_dir() for b in named), named


def test_twin_yaml_holds_what_the_readme_says_with_the_code_defaults():
    """README: twin.yaml has the IMU/GPS noise, real_time_factor and lockstep."""
    assert "IMU/GPS noise" in README and "`lockstep`" in README
    values = read_params_file(ROOT / "mario_sim" / "config" / "twin.yaml")
    defaults = TwinParams()
    noise = [f.name for f in fields(TwinParams) if f.name.startswith(
        ("gyro_", "accel_", "attitude_", "yaw_", "gps_", "datum_"))]
    assert len(noise) >= 15
    for name in [*noise, "real_time_factor"]:
        assert name in values, name
        assert values[name] == pytest.approx(getattr(defaults, name)), name
    assert values["lockstep"] is False  # drives turn it on with their own set-up


def test_launch_sim_runs_the_twin_at_wall_clock_pace_and_drives_do_not():
    spec = LaunchSpec.from_yaml(resolve_launch_file("sim"))
    assert spec.node("twin").parameter_yaml()["/**"]["ros__parameters"][
        "real_time_factor"] == 1.0
    from mario_tools import drive

    parser = __import__("argparse").ArgumentParser()
    drive.add_arguments(parser)
    args = parser.parse_args([])
    overrides = drive._overrides(args, "flat")
    assert overrides["twin.real_time_factor"] == 0.0 and overrides["twin.lockstep"] is True
