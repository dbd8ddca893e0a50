"""Launch descriptions: validation, parameter merging, the packaged graphs (no processes)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from mario_tools import launcher as lm
from mario_tools import nodes
from mario_tools.launcher import (
    Launcher,
    LaunchFileError,
    LaunchSpec,
    NodeSpec,
    NodeUnavailableError,
    parse_set,
)


def _write(tmp_path: Path, text: str, name: str = "graph.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


# ---- validation ------------------------------------------------------------------------------


def test_minimal_file_takes_the_documented_defaults(tmp_path):
    spec = LaunchSpec.from_yaml(_write(tmp_path, "nodes: {base: {node: base}}", "mini.yaml"))
    assert spec.graph == "mini"
    assert spec.domain_id is None  # auto
    assert spec.discovery == "LOCALHOST"
    assert spec.use_sim_time is False
    (base,) = spec.nodes
    assert base.target == "mario_base.base_node"
    assert base.parameter_yaml() == {"/**": {"ros__parameters": {"use_sim_time": False}}}
    assert not base.respawn and not base.required


@pytest.mark.parametrize(("text", "needle"), [
    ("colour: red\nnodes: {base: {node: base}}", "unknown key 'colour'"),
    ("nodes: {base: {node: base, colour: red}}", "unknown key 'nodes.base.colour'"),
    ("nodes: {base: {node: nope}}", "unknown node 'nope'"),
    ("nodes: {base: {node: base, module: x.y}}", "exactly one of node, module, script"),
    ("nodes: {base: {}}", "exactly one of node, module, script"),
    ("nodes: {base: {node: base, respawn: true, required: true}}", "both required and respawn"),
    ("nodes: {base: {node: base, respawn_delay_s: -1}}", "respawn_delay_s must be >= 0, got -1"),
    ("nodes: {base: {node: base, respawn: 'yes'}}", "'nodes.base.respawn' must be bool"),
    ("nodes: {base: {node: base, args: oops}}", "'nodes.base.args' must be a list"),
    ("domain_id: 300\nnodes: {base: {node: base}}", "got 300"),
    ("domain_id: true\nnodes: {base: {node: base}}", "got True"),
    ("domain_id: seven\nnodes: {base: {node: base}}", "got 'seven'"),
    ("discovery: wan\nnodes: {base: {node: base}}", "got 'wan'"),
    ("nodes: []", "'nodes' must be a non-empty mapping"),
    ("nodes: {base: {node: base, enabled: false}}", "no node is enabled"),
    ("nodes: {a: {node: base}, b: {node: nope, enabled: false}}", "unknown node 'nope'"),
    ("nodes: {base: {node: base}}\nviz: {twin: {camera: vga}}", "viz.twin names no node"),
    ("nodes: {base: {node: base}}\nviz: {base: {x: .inf}}", "must be finite"),
    ("- just\n- a list", "a launch file is a mapping"),
    ("nodes: {base: {node: base, params: {rate: .nan}}}", "must be finite"),
    ("nodes: {base: {node: base, params: {rate: null}}}", "not a ROS 2 parameter value"),
    ("nodes: {base: {node: base, params: {mixed: [1, a]}}}", "one scalar type"),
    ("env: [A]\nnodes: {base: {node: base}}", "key 'env' must be a mapping"),
    ("env: {1A: x}\nnodes: {base: {node: base}}", "'env.1A' is not an environment variable"),
    ("env: {A: [1]}\nnodes: {base: {node: base}}", "'env.A' must be a string or a number"),
    ("env: {A: true}\nnodes: {base: {node: base}}", "'env.A' must be a string or a number"),
])
def test_bad_files_are_refused_naming_file_and_key(tmp_path, text, needle):
    path = _write(tmp_path, text)
    with pytest.raises(LaunchFileError) as err:
        LaunchSpec.from_yaml(path)
    assert needle in str(err.value)
    assert str(path) in str(err.value)


def test_unreadable_and_invalid_yaml_are_launch_file_errors(tmp_path):
    with pytest.raises(LaunchFileError, match="could not read launch file"):
        LaunchSpec.from_yaml(tmp_path / "absent.yaml")
    with pytest.raises(LaunchFileError, match="not valid YAML"):
        LaunchSpec.from_yaml(_write(tmp_path, "nodes: {base: [unclosed"))


def test_domain_and_discovery_bounds(tmp_path):
    for domain in (0, 232):
        text = f"domain_id: {domain}\ndiscovery: SUBNET\nnodes: {{b: {{node: base}}}}"
        path = _write(tmp_path, text)
        spec = LaunchSpec.from_yaml(path)
        assert (spec.domain_id, spec.discovery) == (domain, "SUBNET")


# ---- parameters ------------------------------------------------------------------------------


def test_parameter_precedence_file_then_sim_time_then_entry_then_overrides(tmp_path):
    params = _write(tmp_path, """
        /**:
          ros__parameters: {greeting: file, rate_hz: 1.0, use_sim_time: false, nested: {a: 1, b: 1}}
        base:
          ros__parameters: {rate_hz: 2.0}
        other_node:
          ros__parameters: {rate_hz: 99.0, only_other: true}
        """, "params.yaml")
    path = _write(tmp_path, f"""
        use_sim_time: true
        nodes:
          base: {{node: base, params_file: {params}, params: {{greeting: entry, nested.b: 2}}}}
        """)
    spec = LaunchSpec.from_yaml(path, {"base.nested.c": 3, "base": {"greeting": "override"}})
    written = spec.node("base").parameter_yaml()
    assert written == {"/**": {"ros__parameters": {
        "greeting": "override",             # override > entry > file
        "rate_hz": 2.0,                     # the node's own section > /**
        "use_sim_time": True,               # the launch-wide value > the file's
        "nested": {"a": 1, "b": 2, "c": 3},  # dotted names nest and merge
    }}}


def test_a_replaced_params_file_is_read_alone_and_overrides_still_apply(tmp_path):
    """``params_files`` swaps an entry's file: nothing of the launch file's own file leaks
    in. Merged as overrides over it, wo_imu.yaml's ``odom0_differential`` once ran in every
    camera drive that named svo_wo_imu.yaml."""
    own = _write(tmp_path, "/**:\n  ros__parameters: {odom0: /wheel/odom, "
                           "odom0_differential: true, rate_hz: 1.0}\n", "own.yaml")
    chosen = _write(tmp_path, "/**:\n  ros__parameters: {odom0: /vo/odom}\n", "chosen.yaml")
    path = _write(tmp_path, f"nodes: {{fusion: {{node: fusion, params_file: {own}}}}}")
    spec = LaunchSpec.from_yaml(path, {"fusion.rate_hz": 50.0},
                                params_files={"fusion": chosen})
    assert spec.node("fusion").params_file == chosen
    assert spec.node("fusion").parameter_yaml()["/**"]["ros__parameters"] == {
        "odom0": "/vo/odom", "rate_hz": 50.0, "use_sim_time": False}
    with pytest.raises(LaunchFileError, match="params_files vo names no node"):
        LaunchSpec.from_yaml(path, params_files={"vo": chosen})


def test_a_single_section_applies_whatever_its_key(tmp_path):
    params = _write(tmp_path, "base_controller:\n  ros__parameters: {k: 4}\n", "p.yaml")
    text = f"nodes: {{b: {{node: base, params_file: {params}}}}}"
    spec = LaunchSpec.from_yaml(_write(tmp_path, text))
    assert spec.nodes[0].parameter_yaml()["/**"]["ros__parameters"]["k"] == 4


def test_a_params_file_without_a_section_for_the_node_is_refused(tmp_path):
    params = _write(tmp_path, "a: {ros__parameters: {k: 1}}\nb: {ros__parameters: {k: 2}}\n",
                    "p.yaml")
    text = f"nodes: {{base: {{node: base, params_file: {params}}}}}"
    spec = LaunchSpec.from_yaml(_write(tmp_path, text))
    with pytest.raises(LaunchFileError, match=r"no section for node .*sections: \['a', 'b'\]"):
        spec.nodes[0].parameter_yaml()


def test_params_file_paths_resolve_against_the_package_root(tmp_path):
    text = "nodes: {b: {node: base, params_file: pkg/x.yaml}}"
    spec = LaunchSpec.from_yaml(_write(tmp_path, text))
    assert spec.nodes[0].params_file == lm.PACKAGE_ROOT / "pkg" / "x.yaml"
    assert Path(lm.__file__).resolve().parents[1] == lm.PACKAGE_ROOT


def test_mixed_int_float_lists_become_doubles(tmp_path):
    spec = LaunchSpec.from_yaml(_write(tmp_path, "nodes: {b: {node: base, params: {v: [1, 2.5]}}}"))
    assert spec.nodes[0].params["v"] == [1.0, 2.5]
    assert all(isinstance(x, float) for x in spec.nodes[0].params["v"])


@pytest.mark.parametrize(("text", "value"), [
    ("3", 3), ("0.5", 0.5), ("true", True), ("rectangle:6x4", "rectangle:6x4"),
    ("[1, 2]", [1, 2]), ("a: b", "a: b"), ("", ""), ("orchard", "orchard"),
    # an exponent without a point is a float to YAML 1.2 and to ROS 2's parameter parser;
    # PyYAML's YAML 1.1 left it a string, and the twin refused '1e-6' for a float parameter
    ("1e-6", 1e-6), ("-2E+3", -2000.0), ("'1e-6'", "1e-6"), ("x1e5", "x1e5"),
])
def test_set_values_are_yaml_scalars(text, value):
    assert parse_set(f"route.route={text}") == ("route.route", value)


def test_a_params_file_reads_an_exponent_as_ros_2_does(tmp_path):
    params = _write(tmp_path, "/**:\n  ros__parameters: {tol: 1e-6, big: 2E5, name: '3e2'}\n",
                    "p.yaml")
    assert lm.read_params_file(params) == {"tol": 1e-6, "big": 2e5, "name": "3e2"}


@pytest.mark.parametrize("item", ["route", "route=3", ".x=1", "route.=1"])
def test_malformed_set_is_refused(item):
    with pytest.raises(LaunchFileError, match=r"NODE\.PARAM=VALUE"):
        parse_set(item)


_scalars = (st.integers(-(2**62), 2**62) | st.booleans()
            | st.floats(allow_nan=False, allow_infinity=False)
            | st.text(st.characters(min_codepoint=32, max_codepoint=126), max_size=20)
            # PyYAML writes "1e5" unquoted (a string to YAML 1.1); read as ROS 2 does it is
            # a float, the case above
            .filter(lambda t: not re.fullmatch(r"\s*[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+\s*", t)))


@settings(deadline=None)  # a loaded two-core machine
@given(_scalars)
def test_set_round_trips_any_scalar_written_as_yaml(value):
    text = yaml.safe_dump(value, default_flow_style=True).removesuffix("\n...\n").strip()
    assert parse_set(f"n.p={text}")[1] == value


_names = st.lists(st.from_regex(r"[a-z]{1,4}", fullmatch=True), min_size=1,
                  max_size=3).map(".".join)


@settings(deadline=None)
@given(st.dictionaries(_names, st.integers(), max_size=8))
def test_every_dotted_override_can_be_read_back_from_the_nested_file(overrides):
    # drop names that are a prefix of another (a parameter cannot be both a value and a group)
    names = [n for n in overrides if not any(m.startswith(n + ".") for m in overrides)]
    spec = LaunchSpec.from_dict({"nodes": {"b": {"node": "base"}}}, Path("x.yaml"),
                                {f"b.{n}": overrides[n] for n in names})
    tree = spec.nodes[0].parameter_yaml()["/**"]["ros__parameters"]
    for name in names:
        leaf = tree
        for part in name.split("."):
            leaf = leaf[part]
        assert leaf == overrides[name]


def test_overrides_for_unknown_nodes_are_refused(tmp_path):
    path = _write(tmp_path, "nodes: {base: {node: base}}")
    with pytest.raises(LaunchFileError, match="override twin names no node"):
        LaunchSpec.from_yaml(path, {"twin.world": "flat"})
    with pytest.raises(LaunchFileError, match="enable/disable twin names no node"):
        LaunchSpec.from_yaml(path, enable=["twin"])


# ---- commands --------------------------------------------------------------------------------


def test_node_is_renamed_only_when_the_entry_asks():
    plain = NodeSpec(key="base", node="base")
    assert plain.command(Path("/p.yaml")) == [
        sys.executable, "-m", "mario_base.base_node", "--ros-args", "--params-file", "/p.yaml"]
    named = NodeSpec(key="b", node="base", name="base2", namespace="/left",
                     remappings=(("/cmd_vel", "/cmd_vel_safe"),), args=("--fast",))
    assert named.command(Path("/p.yaml")) == [
        sys.executable, "-m", "mario_base.base_node", "--fast", "--ros-args",
        "--params-file", "/p.yaml", "-r", "__node:=base2", "-r", "__ns:=/left",
        "-r", "/cmd_vel:=/cmd_vel_safe"]
    script = NodeSpec(key="s", script=Path("/x/child.py"))
    assert script.command(Path("/p.yaml"))[:2] == [sys.executable, "/x/child.py"]


def test_missing_modules_and_files_are_reported_and_nothing_starts(tmp_path):
    path = _write(tmp_path, """
        nodes:
          a: {module: mario_tools.no_such_module}
          b: {script: /nonexistent/child.py}
          c: {module: json, params_file: /nonexistent/params.yaml}
        """)
    spec = LaunchSpec.from_yaml(path)
    problems = spec.problems()
    assert problems == [
        "node 'a': module mario_tools.no_such_module is not available in this build",
        "node 'b': script /nonexistent/child.py not found",
        "node 'c': params_file /nonexistent/params.yaml not found",
    ]
    launcher = Launcher(spec, tmp_path / "log", domain_id=5)
    with pytest.raises(NodeUnavailableError, match="no_such_module"):
        launcher.start()
    assert launcher.pids == {}


def test_env_isolates_the_graph(tmp_path):
    spec = LaunchSpec.from_yaml(_write(tmp_path, "nodes: {b: {node: base}}"))
    env = Launcher(spec, tmp_path, domain_id=33).env
    assert env["ROS_DOMAIN_ID"] == "33"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["ROS_LOG_DIR"] == str(tmp_path / "ros")
    auto = Launcher(spec, tmp_path).domain_id
    assert 1 <= auto <= 101 or 215 <= auto <= 232  # the port-safe ranges


def test_the_files_env_reaches_every_node_unless_the_caller_set_it(tmp_path):
    spec = LaunchSpec.from_yaml(_write(tmp_path, """
        env: {MARIO_A: one, MARIO_B: 2}
        nodes: {b: {node: base}}"""))
    env = Launcher(spec, tmp_path, domain_id=33, base_env={"MARIO_B": "mine"}).env
    assert (env["MARIO_A"], env["MARIO_B"]) == ("one", "mine")


def test_the_twin_graphs_nodes_run_numpy_without_its_avx512_code(tmp_path):
    """sim.yaml's pin (docs/sim.md, *The same drive on another CPU*), checked in a child
    process with the environment the launcher gives a node. On a CPU without AVX-512 the
    flags are off either way; on one with it, only the pin turns them off."""
    spec = LaunchSpec.from_yaml(lm.resolve_launch_file("sim"))
    env = Launcher(spec, tmp_path, domain_id=33,
                   base_env={k: v for k, v in os.environ.items()
                             if k != "NPY_DISABLE_CPU_FEATURES"}).env
    code = ("from numpy._core._multiarray_umath import __cpu_features__ as f; "
            "print(sorted(k for k in ('X86_V4', 'AVX512_ICL', 'AVX512_SPR') if f[k]))")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True).stdout
    assert out.strip() == "[]"


def test_the_launcher_core_imports_no_rclpy():
    code = ("import sys, mario_tools.launcher, mario_tools.launch, mario_tools.node; "
            "print('rclpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "False"


# ---- the packaged graphs ---------------------------------------------------------------------


def test_sim_graph_is_the_twin_base_and_drift_corrector_on_a_private_localhost_domain():
    spec = LaunchSpec.from_yaml(lm.resolve_launch_file("sim"))
    assert spec.graph == "sim"
    assert spec.domain_id is None
    assert spec.discovery == "LOCALHOST"
    assert [n.key for n in spec.nodes] == ["twin", "base", "drift"]
    for node in spec.nodes:
        assert node.params["use_sim_time"] is True
    assert spec.node("twin").params["world"] == "orchard"


def test_sim_graph_parameter_files_are_shipped():
    spec = LaunchSpec.from_yaml(lm.resolve_launch_file("sim"),
                                enable=["route", "joy", "teleop", "vo", "fusion", "foxglove"])
    assert [p for p in spec.problems() if "params_file" in p] == []
    base = spec.node("base").parameter_yaml()["/**"]["ros__parameters"]
    assert base["wheel_radius_m"] == 0.0825  # interfaces.md, from mario_base/config/base.yaml
    assert spec.node("fusion").params["use_sim_time"] is True
    # the twin's VO runs the robot's settings (deploy/robot_jetson.yaml's file), not the
    # library's defaults: what differs between the two is the robot's choice
    robot_vo = yaml.safe_load((lm.PACKAGE_ROOT / "mario_vo" / "config" / "vo.yaml").read_text())
    sim_vo = spec.node("vo").parameter_yaml()["/**"]["ros__parameters"]
    for name, value in robot_vo["stereo_vo"]["ros__parameters"].items():
        assert sim_vo[name] == value, name


def test_parameter_text_is_ros_yaml_with_inline_lists():
    text = lm.parameter_text({"/**": {"ros__parameters": {"v": [1.0, 2.0], "n": {"k": "x"}}}})
    assert text == "/**:\n  ros__parameters:\n    v: [1.0, 2.0]\n    n:\n      k: x\n"


def test_sim_graph_options_route_and_viz():
    spec = LaunchSpec.from_yaml(lm.resolve_launch_file("sim"), {"route.route": "rectangle:6x4"},
                                enable=["route"], viz=True)
    route = spec.node("route")
    assert route.required and route.params["route"] == "rectangle:6x4"
    assert spec.node("twin").params["camera"] == "vga"
    assert spec.node("twin").params["real_time_factor"] == 1.0
    assert spec.node("foxglove").target == "mario_tools.viz_node"
    assert spec.node("foxglove").problems() == []
    plain = LaunchSpec.from_yaml(lm.resolve_launch_file("sim"))
    assert "foxglove" not in [n.key for n in plain.nodes]
    assert "camera" not in plain.node("twin").params


def test_robot_graph_starts_the_hardware_node():
    spec = LaunchSpec.from_yaml(lm.resolve_launch_file("robot"))
    assert spec.node("hw").target == "mario_hw.hw_node"
    assert spec.problems() == []


def test_robot_graph_is_a_fixed_subnet_domain_on_wall_time(monkeypatch):
    monkeypatch.setitem(nodes.NODES, "hw", "mario_hw.hw_node")
    spec = LaunchSpec.from_yaml(lm.resolve_launch_file("robot"))
    assert spec.discovery == "SUBNET"
    assert isinstance(spec.domain_id, int)
    assert spec.use_sim_time is False
    assert [n.key for n in spec.nodes] == ["hw", "joy", "teleop", "base", "fusion"]
    assert spec.node("hw").respawn
    assert spec.node("hw").params_file == lm.PACKAGE_ROOT / "mario_hw" / "config" / "hw.yaml"
    fusion = spec.node("fusion").parameter_yaml()["/**"]["ros__parameters"]
    assert fusion["use_sim_time"] is False  # wall time wins over the config file's sim time


def test_unknown_graph_names_the_packaged_ones():
    with pytest.raises(LaunchFileError, match=r"\['robot', 'robot_fake', 'sim'\]"):
        lm.resolve_launch_file("moon")
