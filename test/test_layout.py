"""The layout rules of DESIGN.md §2 / STYLE.md, checked on the source (these can fail)."""

from __future__ import annotations

import ast
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
NODE_PACKAGES = ("mario_base", "mario_sim", "mario_vo", "mario_fusion", "mario_teleop",
                 "mario_drift", "mario_hw", "mario_description")
ROS_MODULES = {"rclpy", "geometry_msgs", "nav_msgs", "sensor_msgs", "std_msgs",
               "diagnostic_msgs", "rosgraph_msgs", "builtin_interfaces", "stereo_msgs"}
# the only modules of the node packages allowed to touch ROS: the shells
SHELL_SUFFIXES = ("_node.py", "ros_conversions.py")
# a package may build on these (mario_sim on mario_description: the URDF is the one source)
ALLOWED_CROSS = {"mario_sim": {"mario_description"}}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def _modules(package: str) -> list[Path]:
    return sorted((REPO / package).rglob("*.py"))


@pytest.mark.parametrize("package", NODE_PACKAGES)
def test_pure_modules_import_no_ros(package):
    offenders = [str(p.relative_to(REPO)) for p in _modules(package)
                 if not p.name.endswith(SHELL_SUFFIXES) and _imports(p) & ROS_MODULES]
    assert not offenders, f"pure modules importing ROS: {offenders}"


def test_tools_touch_ros_only_in_node_shells_and_benchmarks():
    """mario_tools' cores (metrics, drive figures, reports, launcher, CLI) stay ROS-free;
    ROS lives in its nodes (the drive's monitor, the recorder, replay, the live view), their
    conversions, and the benchmarks that time the ROS path itself."""
    def allowed(p: Path) -> bool:
        return p.name.endswith(SHELL_SUFFIXES) or p.parent.name == "bench"

    offenders = [str(p.relative_to(REPO)) for p in _modules("mario_tools")
                 if not allowed(p) and _imports(p) & (ROS_MODULES | {"mujoco", "serial"})]
    assert not offenders, f"mario_tools modules importing ROS outside the shells: {offenders}"


def test_only_the_physics_wrapper_imports_mujoco():
    users = [str(p.relative_to(REPO)) for package in NODE_PACKAGES for p in _modules(package)
             if "mujoco" in _imports(p)]
    assert users == ["mario_sim/physics.py"]


@pytest.mark.parametrize("package", NODE_PACKAGES)
def test_node_packages_do_not_import_each_other(package):
    others = set(NODE_PACKAGES) - {package} - ALLOWED_CROSS.get(package, set())
    offenders = {str(p.relative_to(REPO)): sorted(_imports(p) & others)
                 for p in _modules(package) if _imports(p) & others}
    assert not offenders, f"{package} reaches into other node packages: {offenders}"


def test_ruff_is_clean():
    ruff = shutil.which("ruff")
    if ruff is None:
        pytest.skip("ruff is not installed in this environment")
    proc = subprocess.run([ruff, "check", str(REPO)], capture_output=True, text=True,
                          check=False)
    assert proc.returncode == 0, proc.stdout[-4000:]


def test_only_the_hw_io_layer_opens_devices():
    """mario_hw's protocols (herkulex, dynamixel2, roboclaw, razor) and its driver rules
    (driver_core) are bytes and numbers only; pyserial, termios and the Dynamixel SDK live in
    the I/O layer (serial_link, buses), ROS in the node."""
    io_layer = {"serial_link.py", "buses.py"}
    device_modules = {"serial", "termios", "dynamixel_sdk"}
    offenders = [str(p.relative_to(REPO)) for p in _modules("mario_hw")
                 if p.name not in io_layer and _imports(p) & device_modules]
    assert not offenders, f"mario_hw modules touching devices outside the I/O layer: {offenders}"
