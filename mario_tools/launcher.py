"""A thin process manager for the node graph: ``ros2 launch`` is not available here.

A launch description (YAML, schema in docs/launch.md) lists the graph's nodes; the
:class:`Launcher` writes one ROS 2 parameter file per node, starts each node as
``python -m MODULE --ros-args --params-file FILE`` in a process group of its own, writes its
stdout and stderr into ``LOG_DIR/<key>.log``, respawns nodes that ask for it, reports a
required node's exit, and shuts everything down with SIGINT, then SIGTERM, then SIGABRT
(Python's fault handler writes the stuck node's stacks to its log), then SIGKILL.
Every child also gets ``PR_SET_PDEATHSIG`` (SIGKILL), so no node outlives a launcher that was
itself killed. This module never imports rclpy: the launcher only starts processes.

All process bookkeeping happens on the thread that calls :meth:`Launcher.start` and
:meth:`Launcher.poll` (Linux ties the parent-death signal to the thread that forked).
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import functools
import importlib.util
import json
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import IO, Any

import yaml

import mario_tools
from mario_tools import nodes as node_registry
from mario_tools.ros_env import GraphConfigError, free_domain_id, graph_env, release_domain_id
from mario_tools.ros_yaml import load_yaml

#: set in every node's environment: how many times the launcher has respawned it (0 at the
#: first start), so a node can tell a restart after a crash from a fresh start (the VO node
#: resumes from the fused pose; docs/launch.md)
RESPAWN_ENV = "MARIO_RESPAWN_COUNT"

#: Repository / installed-package root: params_file paths are relative to it.
PACKAGE_ROOT = Path(mario_tools.__file__).resolve().parents[1]
#: Where ``mario launch NAME`` looks for NAME.yaml.
LAUNCH_FILES_DIR = Path(__file__).resolve().with_name("launch_files")

_DEFAULT_GRACE_S = 5.0
_DEFAULT_TERM_GRACE_S = 2.0
#: seconds a node has to write its stacks after SIGABRT before SIGKILL
_ABORT_GRACE_S = 1.0
_DEFAULT_RESPAWN_DELAY_S = 1.0
_POLL_PERIOD_S = 0.05
_DISCOVERY = {"localhost": "LOCALHOST", "subnet": "SUBNET", "off": "OFF",
              "system_default": "SYSTEM_DEFAULT"}
_TOP_KEYS = frozenset({"graph", "description", "domain_id", "discovery", "use_sim_time",
                       "env", "nodes", "viz"})
_ENV_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_NODE_KEYS = frozenset({"node", "module", "script", "name", "namespace", "params_file",
                        "params", "remappings", "args", "respawn", "respawn_delay_s",
                        "required", "enabled"})
_PR_SET_PDEATHSIG = 1
_MANIFEST = "launch.json"


class LaunchError(Exception):
    """Base class of the launcher's errors."""


class LaunchFileError(LaunchError):
    """A launch description or parameter file that is malformed; the message names file and key."""


class NodeUnavailableError(LaunchError):
    """A node whose module, script or parameter file is not present in this build."""


# --------------------------------------------------------------------------- description


@dataclasses.dataclass(frozen=True)
class NodeSpec:
    """One node process of a launch.

    Exactly one of ``node`` (a key of :data:`mario_tools.nodes.NODES`), ``module`` (a module run
    with ``python -m``) or ``script`` (a Python file) says what to run. ``params`` is the merged
    ``ros__parameters`` mapping (params_file < launch-wide use_sim_time < entry params <
    overrides), nested the way ROS 2 parameter YAML nests dotted names.
    """

    key: str
    node: str | None = None
    module: str | None = None
    script: Path | None = None
    name: str | None = None
    namespace: str | None = None
    params_file: Path | None = None
    params: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    remappings: tuple[tuple[str, str], ...] = ()
    args: tuple[str, ...] = ()
    respawn: bool = False
    respawn_delay_s: float = _DEFAULT_RESPAWN_DELAY_S
    required: bool = False

    def __post_init__(self) -> None:
        chosen = [x for x in (self.node, self.module, self.script) if x is not None]
        if len(chosen) != 1:
            msg = f"node {self.key!r}: give exactly one of node, module, script (got {chosen})"
            raise LaunchFileError(msg)
        if self.node is not None and self.node not in node_registry.NODES:
            known = ", ".join(sorted(node_registry.NODES))
            msg = f"node {self.key!r}: unknown node {self.node!r}; known nodes: {known}"
            raise LaunchFileError(msg)
        if not (self.respawn_delay_s >= 0 and math.isfinite(self.respawn_delay_s)):
            msg = f"node {self.key!r}: respawn_delay_s must be >= 0, got {self.respawn_delay_s}"
            raise LaunchFileError(msg)
        if self.respawn and self.required:
            msg = f"node {self.key!r}: a node cannot be both required and respawn"
            raise LaunchFileError(msg)

    @property
    def target(self) -> str:
        """What runs: the module name, or the script path."""
        if self.script is not None:
            return str(self.script)
        return self.module or node_registry.NODES[self.node or ""]

    def command(self, params_path: Path) -> list[str]:
        """The argv that starts this node with its parameter file ``params_path``."""
        head = [sys.executable, str(self.script)] if self.script is not None else [
            sys.executable, "-m", self.target]
        ros = ["--ros-args", "--params-file", str(params_path)]
        if self.name is not None:
            ros += ["-r", f"__node:={self.name}"]
        if self.namespace is not None:
            ros += ["-r", f"__ns:={self.namespace}"]
        for src, dst in self.remappings:
            ros += ["-r", f"{src}:={dst}"]
        return [*head, *self.args, *ros]

    def problems(self) -> list[str]:
        """What is missing for this node to start (empty when it can)."""
        found: list[str] = []
        if self.script is not None:
            if not self.script.is_file():
                found.append(f"node {self.key!r}: script {self.script} not found")
        else:
            try:
                present = importlib.util.find_spec(self.target) is not None
            except (ImportError, ValueError):
                present = False
            if not present:
                found.append(f"node {self.key!r}: module {self.target} is not available "
                             "in this build")
        if self.params_file is not None and not self.params_file.is_file():
            found.append(f"node {self.key!r}: params_file {self.params_file} not found")
        return found

    def parameter_yaml(self) -> dict[str, Any]:
        """The ROS 2 parameter file content: ``/**: {ros__parameters: params}``."""
        merged: dict[str, Any] = {}
        if self.params_file is not None:
            merged = _deep_merge(merged, read_params_file(self.params_file, self._ros_names()))
        merged = _deep_merge(merged, _nest(dict(self.params), where=f"node {self.key!r}"))
        return {"/**": {"ros__parameters": merged}}

    def _ros_names(self) -> set[str]:
        return {n for n in (self.name, self.key, self.node) if n}


@dataclasses.dataclass(frozen=True)
class LaunchSpec:
    """A validated launch description: the graph's nodes and its DDS settings."""

    graph: str
    nodes: tuple[NodeSpec, ...]
    domain_id: int | None = None  # None: a free random domain chosen at launch
    discovery: str = "LOCALHOST"
    use_sim_time: bool = False
    #: environment variables every node gets unless the caller's environment sets them
    env: Mapping[str, str] = dataclasses.field(default_factory=dict)
    source: Path | None = None

    def __post_init__(self) -> None:
        keys = [n.key for n in self.nodes]
        if len(set(keys)) != len(keys):
            msg = f"{self.source}: duplicate node keys in {keys}"
            raise LaunchFileError(msg)
        if not self.nodes:
            msg = f"{self.source}: no node is enabled in graph {self.graph!r}"
            raise LaunchFileError(msg)

    def node(self, key: str) -> NodeSpec:
        """The node entry ``key``."""
        for spec in self.nodes:
            if spec.key == key:
                return spec
        msg = f"no node {key!r} in graph {self.graph!r}; nodes: {[n.key for n in self.nodes]}"
        raise KeyError(msg)

    def problems(self) -> list[str]:
        """Everything missing for this graph to start (modules, scripts, parameter files)."""
        return [p for spec in self.nodes for p in spec.problems()]

    @classmethod
    def from_yaml(cls, path: str | Path, overrides: Mapping[str, Any] | None = None, *,
                  enable: Iterable[str] = (), disable: Iterable[str] = (),
                  viz: bool = False,
                  params_files: Mapping[str, str | Path] | None = None) -> LaunchSpec:
        """Read and validate a launch description.

        ``overrides`` sets node parameters, as ``{"node.param": value}`` or
        ``{"node": {"param": value}}``; ``enable`` / ``disable`` switch entries on or off;
        ``viz`` applies the file's ``viz:`` section (its parameters, and its nodes switched
        on); ``params_files`` (``{"node": path}``) replaces an entry's ``params_file``, so
        the node reads that file alone (overrides still apply on top) and nothing of the
        launch file's own file leaks in. Errors name the file and key.
        """
        path = Path(path)
        try:
            raw = load_yaml(path.read_text())
        except OSError as err:
            msg = f"could not read launch file {path}: {err}"
            raise LaunchFileError(msg) from None
        except yaml.YAMLError as err:
            msg = f"launch file {path} is not valid YAML: {err}"
            raise LaunchFileError(msg) from None
        return cls.from_dict(raw, path, overrides, enable=enable, disable=disable, viz=viz,
                             params_files=params_files)

    @classmethod
    def from_dict(cls, raw: Any, path: Path, overrides: Mapping[str, Any] | None = None, *,
                  enable: Iterable[str] = (), disable: Iterable[str] = (),
                  viz: bool = False,
                  params_files: Mapping[str, str | Path] | None = None) -> LaunchSpec:
        """Validate an already parsed launch description (``path`` is for messages)."""
        if not isinstance(raw, dict):
            msg = f"{path}: a launch file is a mapping with a 'nodes' key, got {type(raw).__name__}"
            raise LaunchFileError(msg)
        _no_unknown(raw, _TOP_KEYS, path, "")
        graph = raw.get("graph", path.stem)
        if not isinstance(graph, str) or not graph:
            msg = f"{path}: key 'graph' must be a non-empty string, got {graph!r}"
            raise LaunchFileError(msg)
        domain_id = _domain(raw.get("domain_id", "auto"), path)
        discovery = raw.get("discovery", "localhost")
        if not isinstance(discovery, str) or discovery.lower() not in _DISCOVERY:
            msg = (f"{path}: key 'discovery' must be one of {sorted(_DISCOVERY)}, "
                   f"got {discovery!r}")
            raise LaunchFileError(msg)
        use_sim_time = _typed(raw, "use_sim_time", bool, False, path, "")
        env = _env(raw.get("env"), path)
        entries = raw.get("nodes")
        if not isinstance(entries, dict) or not entries:
            msg = f"{path}: key 'nodes' must be a non-empty mapping, got {entries!r}"
            raise LaunchFileError(msg)
        for key, entry in entries.items():
            if not isinstance(entry, dict):
                msg = f"{path}: key 'nodes.{key}' must be a mapping, got {entry!r}"
                raise LaunchFileError(msg)
            _no_unknown(entry, _NODE_KEYS, path, f"nodes.{key}.")

        per_node: dict[str, dict[str, Any]] = {str(k): {} for k in entries}
        enable = set(enable)
        for key, params in _mapping(raw.get("viz", {}), path, "viz").items():  # always checked
            _known_key(key, per_node, path, f"viz.{key}")
            nested = _nest(_mapping(params, path, f"viz.{key}"), where=f"{path} viz.{key}")
            if viz:  # --viz: the section's params, and its nodes on even if enabled: false
                per_node[key] = _deep_merge(per_node[key], nested)
                enable.add(key)
        for key, params in split_overrides(overrides or {}).items():
            _known_key(key, per_node, path, f"override {key}")
            per_node[key] = _deep_merge(per_node[key], _nest(params, where=f"override {key}"))

        disable = set(disable)
        for key in enable | disable:
            _known_key(key, per_node, path, f"enable/disable {key}")
        for key, file in (params_files or {}).items():
            _known_key(key, per_node, path, f"params_files {key}")
            entries = {**entries, key: {**entries[key], "params_file": str(file)}}
        specs = []
        for key, entry in entries.items():
            key = str(key)
            on = _typed(entry, "enabled", bool, True, path, f"nodes.{key}.")
            spec = _node_spec(key, entry, path, use_sim_time, per_node[key])  # checked if off
            if (on or key in enable) and key not in disable:
                specs.append(spec)
        return cls(graph=graph, nodes=tuple(specs), domain_id=domain_id,
                   discovery=_DISCOVERY[discovery.lower()], use_sim_time=use_sim_time,
                   env=env, source=path)


class _ParameterDumper(yaml.SafeDumper):
    """Block mappings, inline lists: how ROS 2 parameter files are usually written."""


_ParameterDumper.add_representer(
    list, lambda dumper, data: dumper.represent_sequence("tag:yaml.org,2002:seq", data,
                                                         flow_style=True))


def parameter_text(content: Mapping[str, Any]) -> str:
    """A parameter file's YAML text (keys in merge order)."""
    return yaml.dump(dict(content), Dumper=_ParameterDumper, sort_keys=False,
                     default_flow_style=False)


def resolve_launch_file(graph: str) -> Path:
    """``sim`` -> the packaged launch_files/sim.yaml; anything else is taken as a path."""
    packaged = LAUNCH_FILES_DIR / f"{graph}.yaml"
    if "/" not in graph and not graph.endswith((".yaml", ".yml")) and packaged.is_file():
        return packaged
    path = Path(graph)
    if not path.is_file():
        names = sorted(p.stem for p in LAUNCH_FILES_DIR.glob("*.yaml"))
        msg = f"no launch file {graph!r}: not a file, and not one of the packaged graphs {names}"
        raise LaunchFileError(msg)
    return path


def parse_set(item: str) -> tuple[str, Any]:
    """``"route.route=rectangle:6x4"`` -> ``("route.route", "rectangle:6x4")``; values are YAML."""
    name, sep, text = item.partition("=")
    if not sep or "." not in name or name.startswith(".") or name.endswith("."):
        msg = f"--set expects NODE.PARAM=VALUE, got {item!r}"
        raise LaunchFileError(msg)
    try:
        value = load_yaml(text) if text.strip() else text
    except yaml.YAMLError:
        value = text
    if isinstance(value, dict) or value is None:
        value = text
    return name, value


def split_overrides(overrides: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Group ``{"node.param": v}`` and ``{"node": {"param": v}}`` overrides by node key."""
    grouped: dict[str, dict[str, Any]] = {}
    for key, value in overrides.items():
        node, dot, param = str(key).partition(".")
        if dot:
            grouped.setdefault(node, {})[param] = value
        elif isinstance(value, Mapping):
            grouped.setdefault(node, {}).update(value)
        else:
            msg = f"override {key!r}={value!r}: expected 'node.param' or a mapping of params"
            raise LaunchFileError(msg)
    return grouped


def read_params_file(path: Path, ros_names: Iterable[str] = ()) -> dict[str, Any]:
    """The ``ros__parameters`` of ``path`` that apply to a node called one of ``ros_names``.

    Sections ``/**`` (or ``**``) always apply; a section whose last name component is one of
    ``ros_names`` applies too; a file with a single section applies whatever its key.
    """
    try:
        raw = load_yaml(path.read_text())
    except OSError as err:
        msg = f"could not read params_file {path}: {err}"
        raise LaunchFileError(msg) from None
    except yaml.YAMLError as err:
        msg = f"params_file {path} is not valid YAML: {err}"
        raise LaunchFileError(msg) from None
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        msg = f"params_file {path}: expected a mapping of node sections, got {raw!r}"
        raise LaunchFileError(msg)
    names = set(ros_names)
    merged: dict[str, Any] = {}
    matched = 0
    for section, body in raw.items():
        last = str(section).rstrip("/").rsplit("/", 1)[-1]
        if not (str(section) in ("/**", "**") or last in names or len(raw) == 1):
            continue
        if not isinstance(body, dict) or set(body) != {"ros__parameters"}:
            msg = f"params_file {path}: section {section!r} must hold only 'ros__parameters'"
            raise LaunchFileError(msg)
        params = body["ros__parameters"] or {}
        merged = _deep_merge(merged, _nest(_mapping(params, path, f"{section}.ros__parameters"),
                                           where=f"{path} {section}"))
        matched += 1
    if not matched:
        msg = (f"params_file {path} has no section for node {sorted(names)} "
               f"(sections: {list(raw)}); use '/**' or the node's name")
        raise LaunchFileError(msg)
    return merged


def _node_spec(key: str, entry: Mapping[str, Any], path: Path, use_sim_time: bool,
               extra: Mapping[str, Any]) -> NodeSpec:
    where = f"nodes.{key}."
    script = entry.get("script")
    params_file = entry.get("params_file")
    params = _nest(_mapping(entry.get("params", {}), path, f"{where}params"),
                   where=f"{path} {where}params")
    merged = _deep_merge(_deep_merge({"use_sim_time": use_sim_time}, params), extra)
    remaps = _mapping(entry.get("remappings", {}), path, f"{where}remappings")
    args = entry.get("args", [])
    if not isinstance(args, list) or not all(isinstance(a, str | int | float) for a in args):
        msg = f"{path}: key '{where}args' must be a list of strings, got {args!r}"
        raise LaunchFileError(msg)
    delay = entry.get("respawn_delay_s", _DEFAULT_RESPAWN_DELAY_S)
    if isinstance(delay, bool) or not isinstance(delay, int | float):
        msg = f"{path}: key '{where}respawn_delay_s' must be a number, got {delay!r}"
        raise LaunchFileError(msg)
    for field in ("node", "module", "name", "namespace"):
        value = entry.get(field)
        if value is not None and (not isinstance(value, str) or not value):
            msg = f"{path}: key '{where}{field}' must be a non-empty string, got {value!r}"
            raise LaunchFileError(msg)
    try:
        return NodeSpec(
            key=key, node=entry.get("node"), module=entry.get("module"),
            script=_resolve(script, path, f"{where}script") if script is not None else None,
            name=entry.get("name"), namespace=entry.get("namespace"),
            params_file=(_resolve(params_file, path, f"{where}params_file")
                         if params_file is not None else None),
            params=merged,
            remappings=tuple((str(a), str(b)) for a, b in remaps.items()),
            args=tuple(str(a) for a in args),
            respawn=_typed(entry, "respawn", bool, False, path, where),
            respawn_delay_s=float(delay),
            required=_typed(entry, "required", bool, False, path, where),
        )
    except LaunchFileError as err:
        raise LaunchFileError(f"{path}: key 'nodes.{key}': {err}") from None


def _resolve(value: Any, path: Path, key: str) -> Path:
    """A path relative to the package root (or, failing that, to the launch file's folder)."""
    if not isinstance(value, str) or not value:
        msg = f"{path}: key '{key}' must be a path string, got {value!r}"
        raise LaunchFileError(msg)
    candidate = Path(value).expanduser()
    if candidate.is_absolute():
        return candidate
    beside = path.parent / candidate
    rooted = PACKAGE_ROOT / candidate
    return beside if beside.exists() and not rooted.exists() else rooted


def _domain(value: Any, path: Path) -> int | None:
    if value == "auto" or value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 232:
        msg = f"{path}: key 'domain_id' must be 'auto' or an integer 0..232, got {value!r}"
        raise LaunchFileError(msg)
    return value


def _typed(raw: Mapping[str, Any], key: str, kind: type, default: Any, path: Path,
           where: str) -> Any:
    value = raw.get(key, default)
    if not isinstance(value, kind):
        msg = f"{path}: key '{where}{key}' must be {kind.__name__}, got {value!r}"
        raise LaunchFileError(msg)
    return value


def _mapping(value: Any, path: Path | str, key: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        msg = f"{path}: key '{key}' must be a mapping, got {value!r}"
        raise LaunchFileError(msg)
    return {str(k): v for k, v in value.items()}


def _env(value: Any, path: Path) -> dict[str, str]:
    """The launch file's ``env:`` mapping: variable names to strings (numbers are written out)."""
    out = {}
    for name, text in _mapping(value, path, "env").items():
        if not _ENV_NAME.fullmatch(name):
            msg = f"{path}: key 'env.{name}' is not an environment variable name"
            raise LaunchFileError(msg)
        if isinstance(text, bool) or not isinstance(text, str | int | float):
            msg = f"{path}: key 'env.{name}' must be a string or a number, got {text!r}"
            raise LaunchFileError(msg)
        out[name] = str(text)
    return out


def _no_unknown(raw: Mapping[str, Any], allowed: frozenset[str], path: Path, where: str) -> None:
    unknown = sorted(str(k) for k in raw if k not in allowed)
    if unknown:
        msg = (f"{path}: unknown key '{where}{unknown[0]}' (allowed here: "
               f"{', '.join(sorted(allowed))})")
        raise LaunchFileError(msg)


def _known_key(key: str, per_node: Mapping[str, Any], path: Path, what: str) -> None:
    if key not in per_node:
        msg = f"{path}: {what} names no node of this graph (nodes: {', '.join(per_node)})"
        raise LaunchFileError(msg)


def _nest(params: Mapping[str, Any], where: str) -> dict[str, Any]:
    """Dotted parameter names as nested mappings (ROS 2 YAML form); values checked."""
    out: dict[str, Any] = {}
    for name, value in params.items():
        parts = str(name).split(".")
        if not all(parts):
            msg = f"{where}: bad parameter name {name!r}"
            raise LaunchFileError(msg)
        leaf: Any = (_nest(value, where) if isinstance(value, Mapping)
                     else _param_value(value, f"{where}: parameter {name!r}"))
        for part in reversed(parts[1:]):
            leaf = {part: leaf}
        out = _deep_merge(out, {parts[0]: leaf})
    return out


def _param_value(value: Any, where: str) -> Any:
    """A value ROS 2 can type: bool, int, float, str, or a list of one of them."""
    if isinstance(value, bool | int | str):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            msg = f"{where} must be finite, got {value!r}"
            raise LaunchFileError(msg)
        return value
    if isinstance(value, list | tuple):
        items = [_param_value(v, where) for v in value]
        kinds = {bool if isinstance(v, bool) else type(v) for v in items}
        if kinds == {int, float}:
            return [float(v) for v in items]
        if len(kinds) > 1 or list in kinds:
            msg = f"{where}: a list parameter holds one scalar type, got {value!r}"
            raise LaunchFileError(msg)
        return items
    msg = f"{where}: not a ROS 2 parameter value: {value!r}"
    raise LaunchFileError(msg)


def _deep_merge(base: Mapping[str, Any], top: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``top`` laid over it, mappings merged key by key."""
    out = dict(base)
    for key, value in top.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = _deep_merge(out[key], value)
        else:
            out[key] = value
    return out


# --------------------------------------------------------------------------- processes


def _libc() -> Any:
    try:
        return ctypes.CDLL(None, use_errno=True)
    except OSError:  # not Linux / no libc: no parent-death signal
        return None


_LIBC = _libc() if sys.platform.startswith("linux") else None


def _child_setup(parent_pid: int) -> None:
    """Between fork and exec in the child: die with the launcher (two syscalls, nothing else)."""
    if _LIBC is not None:
        _LIBC.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    if os.getppid() != parent_pid:  # the launcher died before prctl took effect
        os._exit(127)


@dataclasses.dataclass
class _Child:
    """The mutable state of one node's process (internal to :class:`Launcher`)."""

    spec: NodeSpec
    params_path: Path
    log_path: Path
    proc: subprocess.Popen[bytes] | None = None
    log: IO[bytes] | None = None
    reader: threading.Thread | None = None
    restarts: int = 0
    exited_at: float | None = None
    final_code: int | None = None
    reported: bool = False


class Launcher:
    """Start, watch and stop the processes of a :class:`LaunchSpec`.

    ``domain_id`` overrides the file's; ``None`` with ``domain_id: auto`` picks a free random
    one. ``echo`` copies each node's output to stderr with a ``[key]`` prefix (the log file
    gets it either way). ``env`` is the environment every node runs in.
    """

    def __init__(self, spec: LaunchSpec, log_dir: str | Path, domain_id: int | None = None,
                 *, echo: bool = False, base_env: Mapping[str, str] | None = None) -> None:
        self.spec = spec
        self.log_dir = Path(log_dir)
        chosen = domain_id if domain_id is not None else spec.domain_id
        self._claimed_domain = chosen is None
        self.domain_id = free_domain_id() if chosen is None else chosen
        try:
            self.env = graph_env(self.domain_id, spec.discovery, base=base_env)
        except GraphConfigError as err:
            raise LaunchError(str(err)) from None
        for name, value in spec.env.items():  # the caller's environment wins
            self.env.setdefault(name, value)
        self.env.setdefault("ROS_LOG_DIR", str(self.log_dir / "ros"))
        self.echo = echo
        self._children = {n.key: _Child(n, self.log_dir / "params" / f"{n.key}.yaml",
                                        self.log_dir / f"{n.key}.log") for n in spec.nodes}
        self._started = False
        self._stopping = False
        self._hurry = threading.Event()
        self._echo_lock = threading.Lock()

    # -- lifecycle ---------------------------------------------------------------------

    def start(self) -> None:
        """Check the graph, write the parameter files, start every node in file order."""
        if self._started:
            msg = f"graph {self.spec.graph!r} already started"
            raise LaunchError(msg)
        from mario_tools.preflight import parameter_problems

        problems = self.spec.problems() + parameter_problems(self.spec)
        if problems:
            msg = f"graph {self.spec.graph!r} cannot start:\n  " + "\n  ".join(problems)
            raise NodeUnavailableError(msg)
        (self.log_dir / "params").mkdir(parents=True, exist_ok=True)
        for child in self._children.values():  # all files first: a bad one starts nothing
            child.params_path.write_text(parameter_text(child.spec.parameter_yaml()))
        self._started = True
        try:
            for child in self._children.values():
                self._spawn(child)
        except LaunchError:
            self.shutdown(grace_s=1.0)  # a half-started graph is worse than none
            raise
        self._write_manifest()

    def poll(self) -> dict[str, int | None]:
        """Each node's exit code, or None while it runs (or waits to be respawned).

        Respawns happen here: call it regularly (``wait`` and ``wait_any_required`` do).
        A code below zero is the signal that ended the process (subprocess convention).
        """
        if not self._started:
            return {key: None for key in self._children}
        states: dict[str, int | None] = {}
        now = time.monotonic()
        respawned = False
        for key, child in self._children.items():
            if child.final_code is not None:
                states[key] = child.final_code
                continue
            code = child.proc.poll() if child.proc is not None else None
            if code is None and child.proc is not None:
                states[key] = None
                continue
            if child.exited_at is None:
                child.exited_at = now
                self._close_log(child)
                self._say(f"{key} exited with code {code}")
            if child.spec.respawn and not self._stopping and child.proc is not None:
                if now - child.exited_at >= child.spec.respawn_delay_s:
                    child.restarts += 1
                    self._say(f"respawning {key} (restart {child.restarts})")
                    self._spawn(child)
                    respawned = True
                states[key] = None
                continue
            child.final_code = code if code is not None else -int(signal.SIGKILL)
            states[key] = child.final_code
        if respawned:
            self._write_manifest()
        return states

    def wait(self, name: str, timeout_s: float | None = None) -> int | None:
        """Block until node ``name`` has exited for good; its code, or None on timeout."""
        if name not in self._children:
            msg = f"no node {name!r} in graph {self.spec.graph!r}"
            raise KeyError(msg)
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            code = self.poll()[name]
            if code is not None:
                return code
            if deadline is not None and time.monotonic() >= deadline:
                return None
            time.sleep(_POLL_PERIOD_S)

    def wait_any_required(self, timeout_s: float | None = None,
                          stop: threading.Event | None = None) -> tuple[str, int] | None:
        """Block until a required node exits: ``(key, code)``; None on timeout or ``stop``."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            done = self.required_exit()
            if done is not None:
                return done
            if stop is not None and stop.is_set():
                return None
            if deadline is not None and time.monotonic() >= deadline:
                return None
            time.sleep(_POLL_PERIOD_S)

    def required_exit(self) -> tuple[str, int] | None:
        """The first required node that has exited, with its code (polls once)."""
        states = self.poll()
        for key, code in states.items():
            if code is not None and self._children[key].spec.required:
                return key, code
        return None

    def shutdown(self, grace_s: float = _DEFAULT_GRACE_S,
                 term_grace_s: float = _DEFAULT_TERM_GRACE_S) -> dict[str, int]:
        """Stop every node: SIGINT, SIGTERM after ``grace_s``, SIGABRT ``term_grace_s`` later
        (the node's Python stacks go to its log: where it was stuck), SIGKILL after that.

        Signals go to each node's process group, so whatever a node started stops too.
        Returns each node's exit code. Safe to call more than once.
        """
        self._stopping = True
        if not self._started:
            self._release_domain()
            return {}
        steps = ((signal.SIGINT, grace_s), (signal.SIGTERM, term_grace_s),
                 (signal.SIGABRT, _ABORT_GRACE_S), (signal.SIGKILL, 5.0))
        for signum, budget in steps:
            running = [c for c in self._children.values()
                       if c.proc is not None and c.proc.poll() is None]
            if not running:
                break
            for child in running:
                if signum != signal.SIGINT:
                    self._say(f"{child.spec.key} still running: sending {signum.name}")
                _signal_group(child.proc, signum)
            deadline = time.monotonic() + budget
            while time.monotonic() < deadline and any(c.proc.poll() is None for c in running):
                if self._hurry.is_set() and signum != signal.SIGKILL:
                    break
                time.sleep(0.02)
        for child in self._children.values():  # leftovers of a node's group (grandchildren)
            if child.proc is not None:
                _signal_group(child.proc, signal.SIGKILL)
                with contextlib.suppress(subprocess.TimeoutExpired):
                    child.proc.wait(timeout=1.0)
        codes = {k: v if v is not None else -int(signal.SIGKILL) for k, v in self.poll().items()}
        for child in self._children.values():
            self._close_log(child)
        self._release_domain()
        return codes

    def _release_domain(self) -> None:
        if self._claimed_domain:
            release_domain_id(self.domain_id)

    def hurry(self) -> None:
        """Cut a running :meth:`shutdown` short: skip the grace periods (a second Ctrl-C)."""
        self._hurry.set()

    def __enter__(self) -> Launcher:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.shutdown()

    # -- inspection --------------------------------------------------------------------

    @property
    def pids(self) -> dict[str, int]:
        """Each started node's current process id."""
        return {k: c.proc.pid for k, c in self._children.items() if c.proc is not None}

    @property
    def restarts(self) -> dict[str, int]:
        """How many times each node has been respawned."""
        return {k: c.restarts for k, c in self._children.items()}

    def log_path(self, key: str) -> Path:
        """The log file of node ``key``."""
        return self._children[key].log_path

    def params_path(self, key: str) -> Path:
        """The parameter file written for node ``key``."""
        return self._children[key].params_path

    def command(self, key: str) -> list[str]:
        """The argv node ``key`` runs with."""
        child = self._children[key]
        return child.spec.command(child.params_path)

    # -- internals ---------------------------------------------------------------------

    def _spawn(self, child: _Child) -> None:
        argv = child.spec.command(child.params_path)
        log = child.log_path.open("ab")
        log.write(f"--- {time.strftime('%Y-%m-%dT%H:%M:%S')} start {child.restarts}: "
                  f"{' '.join(argv)}\n".encode())
        log.flush()
        child.log = log
        out: int | IO[bytes] = subprocess.PIPE if self.echo else log
        try:
            child.proc = subprocess.Popen(
                argv, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                env={**self.env, RESPAWN_ENV: str(child.restarts)}, cwd=str(self.log_dir),
                start_new_session=True,
                preexec_fn=functools.partial(_child_setup, os.getpid()),
            )
        except OSError as err:
            log.close()
            msg = f"could not start node {child.spec.key!r} ({argv[0]}): {err}"
            raise NodeUnavailableError(msg) from None
        child.exited_at = None
        if self.echo:
            child.reader = threading.Thread(target=self._pump, args=(child, child.proc, log),
                                            daemon=True, name=f"log-{child.spec.key}")
            child.reader.start()
        self._say(f"started {child.spec.key} (pid {child.proc.pid}): {child.spec.target}")

    def _pump(self, child: _Child, proc: subprocess.Popen[bytes], log: IO[bytes]) -> None:
        assert proc.stdout is not None
        prefix = f"[{child.spec.key}] "
        for line in iter(proc.stdout.readline, b""):
            with contextlib.suppress(ValueError, OSError):
                log.write(line)
                log.flush()
            text = line.decode(errors="replace")
            with self._echo_lock, contextlib.suppress(ValueError, OSError):
                sys.stderr.write(prefix + text + ("" if text.endswith("\n") else "\n"))
                sys.stderr.flush()
        proc.stdout.close()

    def _close_log(self, child: _Child) -> None:
        if child.reader is not None:
            child.reader.join(timeout=2.0)
            child.reader = None
        if child.log is not None:
            child.log.close()
            child.log = None

    def _write_manifest(self) -> None:
        manifest = {
            "graph": self.spec.graph, "source": str(self.spec.source),
            "domain_id": self.domain_id, "discovery": self.spec.discovery,
            "launcher_pid": os.getpid(),
            "nodes": {k: {"pid": c.proc.pid if c.proc else None, "target": c.spec.target,
                          "argv": c.spec.command(c.params_path), "log": str(c.log_path),
                          "params_file": str(c.params_path), "restarts": c.restarts}
                      for k, c in self._children.items()},
        }
        tmp = self.log_dir / f".{_MANIFEST}.tmp"
        tmp.write_text(json.dumps(manifest, indent=2))
        tmp.replace(self.log_dir / _MANIFEST)

    def _say(self, message: str) -> None:
        with self._echo_lock:
            print(f"[launch] {message}", file=sys.stderr, flush=True)



def _signal_group(proc: subprocess.Popen[bytes], signum: int) -> None:
    """Send ``signum`` to the process group ``proc`` leads (its own session)."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signum)
