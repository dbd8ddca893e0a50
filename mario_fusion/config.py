"""Parameters with robot_localization's names: a dict (ROS 2 parameters, YAML) to a frozen config.

Pure: the node and the offline runner both call :func:`parse_params`. Every name the
parser does not know is returned in ``FusionConfig.unknown_parameters`` so the caller can
warn about it; names that robot_localization knows but this filter does not implement
(control input, tf timing) are in ``ignored_parameters``. docs/fusion.md lists them all.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import MISSING, dataclass, field, fields
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mario_fusion.ekf import (
    DEFAULT_INITIAL_COVARIANCE_DIAGONAL,
    DEFAULT_PROCESS_NOISE_DIAGONAL,
    STATE_SIZE,
    YAW,
)
from mario_fusion.errors import FusionConfigError
from mario_fusion.geometry import rotation_from_rpy
from mario_fusion.heading_bias import HeadingBiasConfig, RateSource

_DEFAULT_FREQUENCY_HZ = 30.0
_DEFAULT_GRAVITY_MPS2 = 9.80665
_SENSOR_KINDS = ("odom", "imu", "pose", "twist")
_SENSOR_RE = re.compile(r"^(odom|imu|pose|twist)(\d+)(?:_(.*))?$")


class SensorKind(StrEnum):
    """What a source publishes: Odometry, Imu, PoseWithCovarianceStamped or TwistWithCovariance."""

    ODOM = "odom"
    IMU = "imu"
    POSE = "pose"
    TWIST = "twist"


@dataclass(frozen=True)
class SensorConfig:
    """One input source (``odom0``, ``imu1`` ...) with its 15-element mask and options."""

    name: str
    kind: SensorKind
    topic: str
    mask: tuple[bool, ...]
    differential: bool = False
    relative: bool = False
    queue_size: int = 1
    pose_rejection_threshold: float = math.inf
    twist_rejection_threshold: float = math.inf
    linear_acceleration_rejection_threshold: float = math.inf
    remove_gravitational_acceleration: bool = False
    nodelay: bool = False
    #: *here*: largest position step (m) one absolute pose update may make (0/inf: no limit).
    pose_max_step_m: float = math.inf
    #: *here*: s of silence after which the node warns that the source is silent (0: never).
    timeout_s: float = 0.0

    @property
    def mask_array(self) -> NDArray[np.bool_]:
        """(15,) bool mask as an array."""
        return np.array(self.mask, dtype=bool)


@dataclass(frozen=True)
class StaticTransform:
    """A frame's pose in its parent: translation (m) and roll, pitch, yaw (rad)."""

    translation_m: tuple[float, float, float]
    rpy_rad: tuple[float, float, float]

    @property
    def rotation(self) -> NDArray[np.float64]:
        """(3, 3) rotation parent_R_frame."""
        return rotation_from_rpy(*self.rpy_rad)

    @property
    def translation(self) -> NDArray[np.float64]:
        """(3,) translation of the frame's origin in the parent, m."""
        return np.array(self.translation_m, dtype=np.float64)


_KNOWN_GLOBAL = {
    "frequency", "sensor_timeout", "two_d_mode", "map_frame", "odom_frame", "base_link_frame",
    "base_link_frame_output", "world_frame", "publish_tf", "publish_acceleration",
    "print_diagnostics", "debug", "debug_out_file", "smooth_lagged_data", "history_length",
    "reset_on_time_jump", "predict_to_current_time", "gravitational_acceleration",
    "process_noise_covariance", "initial_estimate_covariance", "initial_state",
    "dynamic_process_noise_covariance", "use_sim_time", "odometry_topic",
    "filter_type", "alpha", "kappa", "beta",
    "start_type_description_service",
}
#: robot_localization names accepted without effect here (reported as ignored).
_IGNORED_GLOBAL = {
    "clear_params", "transform_time_offset", "transform_timeout", "tf_prefix",
    "use_control", "stamped_control", "control_timeout", "control_config",
    "acceleration_limits", "acceleration_gains", "deceleration_limits", "deceleration_gains",
    "disabled_at_startup", "permit_corrected_publication",
}

@dataclass(frozen=True)
class FusionConfig:
    """The whole filter configuration, validated once (robot_localization's parameter set)."""

    frequency_hz: float = _DEFAULT_FREQUENCY_HZ
    odometry_topic: str = "odometry/filtered"
    sensor_timeout_s: float = 1.0 / _DEFAULT_FREQUENCY_HZ
    two_d_mode: bool = False
    map_frame: str = "map"
    odom_frame: str = "odom"
    base_link_frame: str = "base_link"
    base_link_frame_output: str = "base_link"
    world_frame: str = "odom"
    publish_tf: bool = True
    publish_acceleration: bool = False
    print_diagnostics: bool = True
    debug: bool = False
    smooth_lagged_data: bool = False
    history_length_s: float = 0.0
    reset_on_time_jump: bool = True
    predict_to_current_time: bool = False
    gravitational_acceleration_mps2: float = _DEFAULT_GRAVITY_MPS2
    dynamic_process_noise_covariance: bool = False
    process_noise: tuple[float, ...] = tuple(np.diag(DEFAULT_PROCESS_NOISE_DIAGONAL).ravel())
    initial_covariance: tuple[float, ...] = tuple(
        np.diag(DEFAULT_INITIAL_COVARIANCE_DIAGONAL).ravel())
    initial_state: tuple[float, ...] | None = None
    sensors: tuple[SensorConfig, ...] = ()
    static_transforms: Mapping[str, StaticTransform] = field(default_factory=dict)
    #: ``ekf`` or ``ukf`` (robot_localization's node choice; its ukf parameters below).
    filter_type: str = "ekf"
    alpha: float = 0.001
    kappa: float = 0.0
    beta: float = 2.0
    #: *here*: the heading filter with bias states (heading_bias.*; None: not used).
    heading_bias: HeadingBiasConfig | None = None
    unknown_parameters: tuple[str, ...] = ()
    ignored_parameters: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()

    @property
    def process_noise_matrix(self) -> NDArray[np.float64]:
        """(15, 15) Q per second."""
        return np.array(self.process_noise).reshape(STATE_SIZE, STATE_SIZE)

    @property
    def initial_covariance_matrix(self) -> NDArray[np.float64]:
        """(15, 15) initial estimate covariance."""
        return np.array(self.initial_covariance).reshape(STATE_SIZE, STATE_SIZE)

    def sensor(self, name: str) -> SensorConfig:
        """The source named ``name`` (``"odom0"``)."""
        for s in self.sensors:
            if s.name == name:
                return s
        msg = f"no sensor named {name!r}; configured: {[s.name for s in self.sensors]}"
        raise FusionConfigError(msg)

    def sensor_for_topic(self, topic: str) -> SensorConfig | None:
        """The first source subscribed to ``topic`` (leading slash ignored), or None."""
        t = topic.lstrip("/")
        for s in self.sensors:
            if s.topic.lstrip("/") == t:
                return s
        return None


def _flatten(params: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in params.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(_flatten(value, name + "."))
        else:
            out[name] = value
    return out


def _bool(name: str, value: Any) -> bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, (int, np.integer)) and value in (0, 1):
        return bool(value)
    if isinstance(value, str) and value.lower() in ("true", "false"):
        return value.lower() == "true"
    msg = f"{name} must be a boolean, got {value!r}"
    raise FusionConfigError(msg)


def _float(name: str, value: Any, positive: bool = False, nonneg: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        msg = f"{name} must be a number, got {value!r}"
        raise FusionConfigError(msg) from None
    if math.isnan(v) or (positive and not v > 0) or (nonneg and v < 0):
        need = "> 0" if positive else ">= 0" if nonneg else "a number"
        msg = f"{name} must be {need}, got {value!r}"
        raise FusionConfigError(msg)
    return v


def _matrix(name: str, value: Any) -> tuple[float, ...]:
    try:
        arr = np.asarray(value, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        msg = f"{name} must be a list of numbers, got {value!r}"
        raise FusionConfigError(msg) from None
    if arr.size == STATE_SIZE:
        arr = np.diag(arr).ravel()
    if arr.size != STATE_SIZE * STATE_SIZE:
        msg = (f"{name} must have {STATE_SIZE * STATE_SIZE} entries "
               f"(or a {STATE_SIZE}-entry diagonal), got {arr.size}")
        raise FusionConfigError(msg)
    m = arr.reshape(STATE_SIZE, STATE_SIZE)
    if not np.all(np.isfinite(m)):
        msg = f"{name} has non-finite entries"
        raise FusionConfigError(msg)
    if not np.allclose(m, m.T):
        msg = f"{name} must be symmetric"
        raise FusionConfigError(msg)
    if np.any(np.diag(m) < 0):
        msg = f"{name} has negative diagonal entries: {np.diag(m)[np.diag(m) < 0]}"
        raise FusionConfigError(msg)
    return tuple(float(v) for v in arr)


def _mask(name: str, value: Any) -> tuple[bool, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != STATE_SIZE:
        n = len(value) if isinstance(value, (list, tuple)) else value
        msg = (f"{name} must be a list of {STATE_SIZE} booleans [x y z roll pitch yaw vx vy vz "
               f"vroll vpitch vyaw ax ay az], got {n!r}")
        raise FusionConfigError(msg)
    return tuple(_bool(f"{name}[{i}]", v) for i, v in enumerate(value))


def _transform(name: str, value: Any) -> StaticTransform:
    try:
        arr = [float(v) for v in value]
    except (TypeError, ValueError):
        msg = f"{name} must be [x, y, z, roll, pitch, yaw], got {value!r}"
        raise FusionConfigError(msg) from None
    if len(arr) != 6 or not all(math.isfinite(v) for v in arr):
        msg = f"{name} must be 6 finite numbers [x, y, z, roll, pitch, yaw], got {value!r}"
        raise FusionConfigError(msg)
    return StaticTransform((arr[0], arr[1], arr[2]), (arr[3], arr[4], arr[5]))


_MASK_SLICES = {
    SensorKind.ODOM: (slice(0, 12),),
    SensorKind.IMU: (slice(3, 6), slice(9, 12), slice(12, 15)),
    SensorKind.POSE: (slice(0, 6),),
    SensorKind.TWIST: (slice(6, 12),),
}


def _sensor(kind: SensorKind, index: int, p: dict[str, Any], used: set[str],
            notes: list[str]) -> SensorConfig:
    name = f"{kind.value}{index}"

    def get(suffix: str, default: Any) -> Any:
        key = f"{name}_{suffix}"
        if key in p:
            used.add(key)
            return p[key]
        return default

    used.add(name)
    topic = p[name]
    if not isinstance(topic, str) or not topic:
        msg = f"{name} must be a topic name, got {topic!r}"
        raise FusionConfigError(msg)
    if f"{name}_config" not in p:
        msg = f"{name} ({topic}) has no {name}_config mask"
        raise FusionConfigError(msg)
    raw = _mask(f"{name}_config", get("config", None))
    # Keep only the members this message type carries (robot_localization zeroes the rest).
    allowed = np.zeros(STATE_SIZE, dtype=bool)
    for sl in _MASK_SLICES[kind]:
        allowed[sl] = True
    mask = tuple(bool(m and a) for m, a in zip(raw, allowed, strict=True))
    if mask != raw:
        notes.append(f"{name}_config: members a {kind.value} message does not carry "
                     "were set and are ignored")
    if not any(mask):
        notes.append(f"{name} ({topic}) is listed as an input, "
                     "but all its update variables are false")
    differential = _bool(f"{name}_differential", get("differential", False))
    relative = _bool(f"{name}_relative", get("relative", False))
    if differential and relative:
        notes.append(f"Both {name}_differential and {name}_relative were true; "
                     "using differential mode")
        relative = False
    if kind == SensorKind.TWIST:
        differential = relative = False

    def thr(*suffixes: str) -> float:
        for s in suffixes:
            v = get(s, None)
            if v is not None:
                return _float(f"{name}_{s}", v, positive=True)
        return math.inf

    if kind == SensorKind.POSE:
        pose_thr = thr("rejection_threshold", "pose_rejection_threshold")
        twist_thr = math.inf
    elif kind == SensorKind.TWIST:
        pose_thr = math.inf
        twist_thr = thr("rejection_threshold", "twist_rejection_threshold")
    elif kind == SensorKind.IMU:
        pose_thr = thr("pose_rejection_threshold")
        twist_thr = thr("angular_velocity_rejection_threshold", "twist_rejection_threshold")
    else:
        pose_thr = thr("pose_rejection_threshold")
        twist_thr = thr("twist_rejection_threshold")
    accel_thr = (thr("linear_acceleration_rejection_threshold") if kind == SensorKind.IMU
                 else math.inf)
    queue = get("queue_size", 1)
    try:
        queue_size = int(queue)
    except (TypeError, ValueError):
        msg = f"{name}_queue_size must be an integer, got {queue!r}"
        raise FusionConfigError(msg) from None
    if queue_size < 1:
        msg = f"{name}_queue_size must be >= 1, got {queue!r}"
        raise FusionConfigError(msg)
    get("pose_use_child_frame", False)
    max_step = _float(f"{name}_pose_max_step", get("pose_max_step", math.inf), nonneg=True)
    timeout = _float(f"{name}_timeout", get("timeout", 0.0), nonneg=True)
    return SensorConfig(
        name=name, kind=kind, topic=topic, mask=mask, differential=differential,
        relative=relative, queue_size=queue_size, pose_rejection_threshold=pose_thr,
        twist_rejection_threshold=twist_thr, linear_acceleration_rejection_threshold=accel_thr,
        remove_gravitational_acceleration=_bool(
            f"{name}_remove_gravitational_acceleration",
            get("remove_gravitational_acceleration", False)),
        nodelay=_bool(f"{name}_nodelay", get("nodelay", False)),
        pose_max_step_m=max_step if max_step > 0 else math.inf, timeout_s=timeout,
    )


def _per_rate_source(name: str, value: Any, n: int) -> list[Any]:
    items = list(value) if isinstance(value, (list, tuple)) else [value]
    if len(items) != n:
        msg = f"{name} must have one entry per rate source ({n}), got {value!r}"
        raise FusionConfigError(msg)
    return items


#: The ``heading_bias.*`` parameter names (flattened; docs/fusion.md).
HEADING_BIAS_PARAMETERS = (
    "heading_source", "bias_sigma", "bias_tau", "noise", "yaw_acceleration_noise",
    "rate_sources", "rate_noise", "rate_bias_walk", "rate_bias_sigma",
    "rate_turn_noise", "exact_rate_source", "exact_rate_noise", "min_probability",
    "track_source", "fix_source", "track_noise", "fix_rejection_threshold",
)


def parse_heading_bias(p: Mapping[str, Any], sensors: Sequence[str]) -> HeadingBiasConfig | None:
    """The config from flattened ``heading_bias.NAME`` parameters, or None when absent.

    ``sensors`` are the configured source names; each name here must be one of them.
    Raises :class:`FusionConfigError` on a bad or missing value.
    """
    prefix = "heading_bias."
    given = {k[len(prefix):]: v for k, v in p.items() if k.startswith(prefix)}
    if not given:
        return None
    unknown = sorted(set(given) - set(HEADING_BIAS_PARAMETERS))
    if unknown:
        msg = (f"unknown heading_bias parameters {unknown}; known: "
               f"{list(HEADING_BIAS_PARAMETERS)}")
        raise FusionConfigError(msg)
    for key in ("heading_source", "rate_sources"):
        if key not in given:
            msg = f"heading_bias.{key} is required when heading_bias is configured"
            raise FusionConfigError(msg)
    heading = str(given["heading_source"])
    raw = given["rate_sources"]
    names = [str(s) for s in (raw if isinstance(raw, (list, tuple)) else [raw])]
    for name in (heading, *names):
        if name not in sensors:
            msg = f"heading_bias names source {name!r}, which is not configured ({list(sensors)})"
            raise FusionConfigError(msg)
    if not heading.startswith("imu"):
        msg = f"heading_bias.heading_source must be an IMU source (imuN), got {heading!r}"
        raise FusionConfigError(msg)
    if len(set(names)) != len(names) or not names:
        msg = f"heading_bias.rate_sources must name distinct sources, got {names}"
        raise FusionConfigError(msg)
    n = len(names)
    defaults = {"rate_noise": 0.01, "rate_bias_walk": 1e-7, "rate_bias_sigma": 0.005,
                "rate_turn_noise": 0.0}
    noise, walk, sigma, turn = (
        _per_rate_source(f"heading_bias.{key}", given.get(key, [value] * n), n)
        for key, value in defaults.items())
    rates = tuple(
        RateSource(name, _float(f"heading_bias.rate_noise[{i}]", noise[i], positive=True),
                   _float(f"heading_bias.rate_bias_walk[{i}]", walk[i], nonneg=True),
                   _float(f"heading_bias.rate_bias_sigma[{i}]", sigma[i], nonneg=True),
                   turn_noise=_float(f"heading_bias.rate_turn_noise[{i}]", turn[i],
                                     nonneg=True))
        for i, name in enumerate(names))
    exact = given.get("exact_rate_source")
    if exact is not None and str(exact) not in names:
        msg = (f"heading_bias.exact_rate_source must be one of rate_sources {names}, "
               f"got {exact!r}")
        raise FusionConfigError(msg)
    default = {f.name: f.default for f in fields(HeadingBiasConfig) if f.default is not MISSING}

    def scalar(key: str, attr: str) -> float:
        """heading_bias.KEY, else HeadingBiasConfig's default for ATTR."""
        return _float(f"heading_bias.{key}", given.get(key, default[attr]), positive=True)

    track, fix = given.get("track_source"), given.get("fix_source")
    if (track is None) != (fix is None):
        msg = "heading_bias.track_source and heading_bias.fix_source go together: give both"
        raise FusionConfigError(msg)
    if track is not None:
        track, fix = str(track), str(fix)
        if track not in names or track.startswith("imu"):
            msg = (f"heading_bias.track_source must be an odometry or twist rate source "
                   f"of rate_sources {names}, got {track!r}")
            raise FusionConfigError(msg)
        if fix not in sensors or fix in names or fix == heading:
            msg = (f"heading_bias.fix_source must be a configured absolute position source "
                   f"that is not a rate or heading source, got {fix!r}")
            raise FusionConfigError(msg)
    min_probability = scalar("min_probability", "min_probability")
    if min_probability >= 0.5:
        msg = f"heading_bias.min_probability must be below 0.5, got {min_probability}"
        raise FusionConfigError(msg)
    return HeadingBiasConfig(
        heading_source=heading, rate_sources=rates,
        bias_sigma_rad=scalar("bias_sigma", "bias_sigma_rad"),
        bias_tau_s=scalar("bias_tau", "bias_tau_s"),
        noise_rad=scalar("noise", "noise_rad"),
        yaw_acceleration_noise=scalar("yaw_acceleration_noise", "yaw_acceleration_noise"),
        exact_rate_source=None if exact is None else str(exact),
        exact_rate_noise_radps=scalar("exact_rate_noise", "exact_rate_noise_radps"),
        min_probability=min_probability,
        track_source=track, fix_source=fix,
        track_noise_m2_per_m=scalar("track_noise", "track_noise_m2_per_m"),
        fix_rejection_threshold=scalar("fix_rejection_threshold", "fix_rejection_threshold"),
    )


def parse_params(params: Mapping[str, Any]) -> FusionConfig:
    """A :class:`FusionConfig` from robot_localization-style parameters.

    ``params`` is the node's ``ros__parameters`` mapping (nested mappings are flattened to
    dotted names, as ROS 2 does). Raises :class:`FusionConfigError` on a value that cannot
    work; unknown names are returned in ``unknown_parameters``, never silently dropped.
    """
    p = _flatten(params)
    used: set[str] = set()
    notes: list[str] = []

    def get(key: str, default: Any) -> Any:
        if key in p:
            used.add(key)
            return p[key]
        return default

    frequency = _float("frequency", get("frequency", _DEFAULT_FREQUENCY_HZ), positive=True)
    sensor_timeout = _float("sensor_timeout", get("sensor_timeout", 1.0 / frequency), nonneg=True)
    odom_frame = str(get("odom_frame", "odom"))
    map_frame = str(get("map_frame", "map"))
    base_link = str(get("base_link_frame", "base_link"))
    base_out = str(get("base_link_frame_output", base_link))
    world = str(get("world_frame", odom_frame))
    if len({map_frame, odom_frame, base_link}) < 3:
        msg = (f"map_frame, odom_frame and base_link_frame must be unique, got "
               f"{map_frame!r}, {odom_frame!r}, {base_link!r}")
        raise FusionConfigError(msg)
    if world not in (map_frame, odom_frame):
        msg = (f"world_frame must be map_frame ({map_frame!r}) or odom_frame "
               f"({odom_frame!r}), got {world!r}")
        raise FusionConfigError(msg)
    smooth = _bool("smooth_lagged_data", get("smooth_lagged_data", False))
    history = abs(_float("history_length", get("history_length", 0.0)))
    if not smooth and history > 1e-9:
        notes.append(f"history_length {history} given but smooth_lagged_data is false: "
                     "lagged data will not be re-filtered")

    process_noise = FusionConfig.process_noise
    if "process_noise_covariance" in p:
        process_noise = _matrix("process_noise_covariance", get("process_noise_covariance", None))
    initial_cov = FusionConfig.initial_covariance
    if "initial_estimate_covariance" in p:
        initial_cov = _matrix("initial_estimate_covariance",
                              get("initial_estimate_covariance", None))
    initial_state = None
    if "initial_state" in p:
        used.add("initial_state")
        arr = np.asarray(p["initial_state"], dtype=np.float64).ravel()
        if arr.size != STATE_SIZE or not np.all(np.isfinite(arr)):
            msg = f"initial_state must be {STATE_SIZE} finite numbers, got {p['initial_state']!r}"
            raise FusionConfigError(msg)
        initial_state = tuple(float(v) for v in arr)

    # Sensors: odom0, odom1, ... without gaps (a gap would silently drop the rest).
    sensors: list[SensorConfig] = []
    for kind in SensorKind:
        indices = sorted({int(m.group(2)) for k in p if (m := _SENSOR_RE.match(k))
                          and m.group(1) == kind.value})
        for expected, idx in enumerate(indices):
            if f"{kind.value}{idx}" not in p:
                continue  # only suffixed names for this index: reported as unknown below
            if idx != expected:
                msg = (f"{kind.value}{idx} is configured but {kind.value}{expected} is not: "
                       f"sources must be numbered from 0 without gaps")
                raise FusionConfigError(msg)
            sensors.append(_sensor(kind, idx, p, used, notes))

    transforms: dict[str, StaticTransform] = {}
    for key, value in p.items():
        if key.startswith("static_transforms."):
            frame = key[len("static_transforms."):]
            transforms[frame] = _transform(key, value)
            used.add(key)

    scalars = {
        "two_d_mode": _bool("two_d_mode", get("two_d_mode", False)),
        "publish_tf": _bool("publish_tf", get("publish_tf", True)),
        "publish_acceleration": _bool("publish_acceleration", get("publish_acceleration", False)),
        "print_diagnostics": _bool("print_diagnostics", get("print_diagnostics", True)),
        "debug": _bool("debug", get("debug", False)),
        "reset_on_time_jump": _bool("reset_on_time_jump", get("reset_on_time_jump", True)),
        "predict_to_current_time": _bool("predict_to_current_time",
                                         get("predict_to_current_time", False)),
        "dynamic_process_noise_covariance": _bool(
            "dynamic_process_noise_covariance", get("dynamic_process_noise_covariance", False)),
    }
    gravity = _float("gravitational_acceleration",
                     get("gravitational_acceleration", _DEFAULT_GRAVITY_MPS2), nonneg=True)
    for key in ("debug_out_file", "use_sim_time", "start_type_description_service"):
        get(key, None)
    for key in p:
        if key.startswith("qos_overrides."):  # rclpy's own QoS override parameters
            used.add(key)
    odometry_topic = str(get("odometry_topic", "odometry/filtered"))
    filter_type = str(get("filter_type", "ekf")).lower()
    if filter_type not in ("ekf", "ukf"):
        msg = f"filter_type must be 'ekf' or 'ukf', got {filter_type!r}"
        raise FusionConfigError(msg)
    ukf = {"alpha": _float("alpha", get("alpha", 0.001), positive=True),
           "kappa": _float("kappa", get("kappa", 0.0)),
           "beta": _float("beta", get("beta", 2.0), nonneg=True)}

    heading_bias = parse_heading_bias(p, [s.name for s in sensors])
    if heading_bias is not None:
        used.update(k for k in p if k.startswith("heading_bias."))
        source = next(s for s in sensors if s.name == heading_bias.heading_source)
        if not (source.relative and source.mask[YAW]):
            msg = (f"heading_bias.heading_source {source.name} must fuse its yaw relative "
                   f"({source.name}_relative: true, yaw in {source.name}_config): the "
                   "filter's heading starts at the odom frame's zero")
            raise FusionConfigError(msg)

    ignored = sorted(k for k in p if k not in used and k.split(".")[0] in _IGNORED_GLOBAL)
    unknown = sorted(k for k in p if k not in used and k not in ignored)
    if "use_control" in p and _bool("use_control", p["use_control"]):
        notes.append("use_control is true, but control input is not implemented here: "
                     "it is ignored")
    return FusionConfig(
        frequency_hz=frequency, odometry_topic=odometry_topic, sensor_timeout_s=sensor_timeout,
        map_frame=map_frame,
        odom_frame=odom_frame, base_link_frame=base_link, base_link_frame_output=base_out,
        world_frame=world, smooth_lagged_data=smooth, history_length_s=history,
        gravitational_acceleration_mps2=gravity, process_noise=process_noise,
        initial_covariance=initial_cov, initial_state=initial_state, sensors=tuple(sensors),
        static_transforms=transforms, unknown_parameters=tuple(unknown),
        ignored_parameters=tuple(ignored), warnings=tuple(notes), filter_type=filter_type,
        heading_bias=heading_bias, **ukf, **scalars,
    )


def load_params_file(path: str | Path, node_name: str | None = None) -> dict[str, Any]:
    """The ``ros__parameters`` of one node from a ROS 2 parameter YAML file.

    ``node_name`` picks the entry (``/**`` and ``/**/name`` wildcards match too); without
    it, the file must hold exactly one entry with filter sources (odom0/imu0/pose0/twist0).
    """
    import yaml  # local: only file loading needs it

    try:
        doc = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as err:
        msg = f"could not read parameter file {path}: {err}"
        raise FusionConfigError(msg) from None
    if not isinstance(doc, dict):
        msg = f"parameter file {path} is not a mapping of node names"
        raise FusionConfigError(msg)
    entries = {str(k): v.get("ros__parameters", {}) for k, v in doc.items()
               if isinstance(v, dict) and "ros__parameters" in v}
    if node_name is not None:
        bare = node_name.lstrip("/")
        for key, value in entries.items():
            k = key.lstrip("/")
            if k in (bare, "**", f"**/{bare}") or k.endswith("/" + bare):
                return dict(value)
        msg = f"no entry for node {node_name!r} in {path}; entries: {list(entries)}"
        raise FusionConfigError(msg)
    with_sources = {k: v for k, v in entries.items()
                    if any(_SENSOR_RE.match(str(n)) and str(n)[-1].isdigit() for n in v)}
    if len(with_sources) != 1:
        msg = (f"{path}: expected one node entry with filter sources, "
               f"found {list(with_sources)}; pass node_name")
        raise FusionConfigError(msg)
    return dict(next(iter(with_sources.values())))
