"""The filter loop shared by the node and the offline runner (robot_localization's RosFilter core).

:class:`FusionCore` takes measurement records (:mod:`mario_fusion.measurements`) with
:meth:`FusionCore.add` and integrates them when told the time with :meth:`FusionCore.update`
(the node's timer at ``frequency``; the offline runner's simulated ticks). Pure numpy.

Time rules (documented in docs/fusion.md):

* Measurements wait in a queue ordered by stamp; ``update(now)`` processes those stamped
  at or before ``now``, predicting to each one's stamp before correcting.
* A record older than the previous record of the same source is dropped and counted as
  ``out_of_order`` — unless ``reset_on_time_jump`` (default true here) in which case a
  jump back of the source's clock resets the filter, as does ``now`` going backwards.
* A measurement older than the filter's last processed measurement (it arrived late):
  with ``smooth_lagged_data`` the filter reverts to the last saved state before it and
  re-filters every later measurement (``history_length`` seconds of states are kept;
  older than that it is dropped and counted as ``too_old``); without it, it is fused at
  the filter's current time without prediction (robot_localization's behaviour) and
  counted as ``late``.
* The heading filter (``heading_bias.*``) keeps its own log of the last
  ``history_length`` seconds of inputs (with ``smooth_lagged_data``; else
  ``_HEADING_HISTORY_S``): a late rate sample goes back to its place in
  stamp order and the later inputs are taken again, whatever ``smooth_lagged_data`` says
  (counted as ``heading_refiltered``); older than the log it is dropped
  (``heading_too_old``).
* No measurement for ``sensor_timeout`` seconds: the state is predicted to ``now``.
* Invalid records (NaN, non-positive-definite covariance, missing transform) are never
  fused; each is counted by reason and the last reason is kept for the log.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mario_fusion.config import FusionConfig, SensorConfig
from mario_fusion.ekf import (
    PITCH,
    ROLL,
    STATE_NAMES,
    STATE_SIZE,
    VX,
    VY,
    VYAW,
    YAW,
    Ekf,
    Measurement,
    X,
    Y,
    validated,
)
from mario_fusion.errors import MeasurementError
from mario_fusion.frontend import SensorFrontEnd, force_two_d, frontends_for
from mario_fusion.geometry import rotation_from_quaternion, rpy_from_rotation, yaw_rate_row
from mario_fusion.heading_bias import HeadingBiasFilter, HeadingModelBank, heading_filter
from mario_fusion.measurements import (
    AnyMeasurement,
    ImuMeasurement,
    OdometryMeasurement,
    PoseMeasurement,
    TwistMeasurement,
)

_TIME_EPS_S = 1e-9
#: Rate samples the heading filter holds for the next heading sample, at most (beyond:
#: the oldest goes in at once, so a silent AHRS cannot grow the buffer).
_MAX_PENDING_RATES = 500
#: s of the heading filter's inputs kept to re-filter a late sample in stamp order, where
#: the config does not smooth lagged data (else its ``history_length``).
_HEADING_HISTORY_S = 1.0
#: The heading filter's log names the heading source's yaw samples so (its rates by name).
_HEADING = "heading"
#: One entry of the heading filter's log: (order, stamp, sensor, payload, the filter's
#: snapshot before it).
_LogEntry = tuple[tuple[float, int, str], float, str, tuple[Any, ...], Any]
#: s of silence after which a source without ``<src>_timeout`` counts as silent.
_DEFAULT_SILENCE_S = 1.0
#: Planar rates coast this many timeouts on a silent source before they are held.
_PLANAR_HOLD_FACTOR = 3.0
_PLANAR = (VX, VY, VYAW)


@dataclass
class FusionStats:
    """Counters a caller logs or publishes as diagnostics."""

    processed: int = 0
    rejected: dict[str, int] = field(default_factory=dict)   # by part, Mahalanobis gate
    invalid: dict[str, int] = field(default_factory=dict)    # by reason: nan, covariance_not_pd
    out_of_order: int = 0
    late: int = 0
    too_old: int = 0
    refiltered: int = 0
    #: Heading-filter samples taken back to their place in stamp order, and those older than
    #: its log (dropped).
    heading_refiltered: int = 0
    heading_too_old: int = 0
    before_set_pose: int = 0
    resets: int = 0
    timeouts: int = 0
    last_invalid_reason: str = ""
    silent: list[str] = field(default_factory=list)   # sources silent past their timeout
    held: list[str] = field(default_factory=list)     # velocity members held at 0

    def as_dict(self) -> dict[str, object]:
        """Plain dict for logs and JSON."""
        return {k: (dict(v) if isinstance(v, dict) else v) for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class FilterOutput:
    """The published estimate.

    stamp_s: time of the last fused measurement (s); state (15,); covariance (15, 15).
    """

    stamp_s: float
    state: NDArray[np.float64]
    covariance: NDArray[np.float64]


@dataclass(frozen=True)
class _Saved:
    time_s: float
    state: NDArray[np.float64]
    covariance: NDArray[np.float64]


def _observed_members(sensor: SensorConfig) -> NDArray[np.bool_]:
    """(15,) the state members a source's updates measure (differential poses → velocities)."""
    mask = sensor.mask_array.copy()
    if sensor.differential:
        pose = mask[0:6].copy()
        mask[0:6] = False
        mask[6:12] |= pose
    return mask


def merge_parts(sensor: str, parts: list[Measurement]) -> list[Measurement]:
    """One measurement for the parts of one record when no part has a Mahalanobis gate.

    Parts of one message share a stamp and their errors are independent, so one joint
    linear update equals the sequential ones (and costs a third of an IMU's three). Parts
    with a gate, or measuring the same members, stay separate.
    """
    if len(parts) < 2 or any(math.isfinite(p.mahalanobis_threshold) for p in parts):
        return parts
    mask = np.zeros(STATE_SIZE, dtype=bool)
    z = np.zeros(STATE_SIZE)
    cov = np.zeros((STATE_SIZE, STATE_SIZE))
    for p in parts:
        m = p.mask
        if (mask & m).any():
            return parts
        mask |= m
        z[m] = p.z[m]
        cov += p.covariance * (m[:, None] & m[None, :])
    return [Measurement(source=sensor, time_s=parts[0].time_s, z=z, covariance=cov, mask=mask)]


def _heading_order(sensor: str, stamp_s: float) -> tuple[float, int, str]:
    """Where an input goes in the heading filter's order, as on-time inputs take it: by
    stamp; at one stamp the heading sample first (the rates of its tick wait for the next
    one), then the rates and fixes by source name (the pending queue's order). The order
    matters at a tie: a fix compared with the track before or after the track source's
    move to the same stamp is compared with a different position."""
    return (stamp_s, 0 if sensor == _HEADING else 1, sensor)


def _yaw_rate(record: AnyMeasurement, fe: SensorFrontEnd, roll_pitch_rad: tuple[float, float]
              ) -> tuple[float, float] | None:
    """The heading rate a record carries (rad/s) and its variance as the message states it.

    Odometry and twist rates, the gyro's; turned from the message's frame (an odometry's
    child frame, a twist's or an IMU's frame) into base_link with the configured static
    transforms, then into the rate of the heading (the EKF's yaw) with
    :func:`~mario_fusion.geometry.yaw_rate_row` at base_link's roll and pitch: the record's
    own (an odometry's pose, an IMU's orientation) where it carries one, else
    ``roll_pitch_rad`` (the filter's). A variance the message does not give (an IMU's −1)
    is 0.
    """
    attitude: NDArray[np.float64] | None = None  # world_R_(message frame), when stated
    if isinstance(record, OdometryMeasurement):
        frame, cov = record.child_frame_id, np.asarray(record.twist_covariance)
        attitude = rotation_from_quaternion(np.asarray(record.orientation_xyzw))
    elif isinstance(record, TwistMeasurement):
        frame, cov = record.frame_id, np.asarray(record.covariance)
    elif isinstance(record, ImuMeasurement):
        frame = record.frame_id
        cov = np.zeros((6, 6))
        c3 = np.asarray(record.angular_velocity_covariance, dtype=np.float64).reshape(3, 3)
        if c3[0, 0] != -1.0:
            cov[3:, 3:] = c3
        if np.asarray(record.orientation_covariance).reshape(-1)[0] != -1.0:
            attitude = rotation_from_quaternion(np.asarray(record.orientation_xyzw))
    else:
        return None
    w = np.asarray(record.angular_velocity_radps, dtype=np.float64)
    cov = np.asarray(cov, dtype=np.float64).reshape(6, 6)
    if w.shape != (3,) or not np.isfinite(w).all() or not np.isfinite(cov[3:, 3:]).all():
        return None
    try:
        R, _ = fe.body_transform(frame or fe.config.base_link_frame)
    except MeasurementError:
        return None  # a frame without a transform: no rate from it (the parts say why)
    roll, pitch = roll_pitch_rad
    if attitude is not None and np.isfinite(attitude).all():
        roll, pitch, _ = rpy_from_rotation(attitude @ R.T)  # world_R_base_link
    g = yaw_rate_row(roll, pitch)
    variance = float(g @ R @ cov[3:, 3:] @ R.T @ g)
    return float(g @ (R @ w)), max(variance, 0.0)


def _body_velocity(record: AnyMeasurement, fe: SensorFrontEnd) -> NDArray[np.float64] | None:
    """base_link's planar velocity (vx, vy, m/s) an odometry's or twist's record states,
    turned through the source's mount (the lever arm is left out: it is a few cm/s in turns)."""
    if not isinstance(record, OdometryMeasurement | TwistMeasurement):
        return None
    frame = (record.child_frame_id if isinstance(record, OdometryMeasurement)
             else record.frame_id)
    v = np.asarray(record.linear_velocity_mps, dtype=np.float64)
    if v.shape != (3,) or not np.isfinite(v).all():
        return None
    try:
        R, _ = fe.body_transform(frame or fe.config.base_link_frame)
    except MeasurementError:
        return None
    return (R @ v)[:2]


def _fix_xy(parts: list[Measurement]) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """(x, y) and their (2, 2) covariance from a record's measurements in the world frame
    (as the EKF gets them), or None when none of them measures both x and y."""
    for m in parts:
        if m.mask[X] and m.mask[Y]:
            xy = np.array([m.z[X], m.z[Y]])
            return xy, np.array(m.covariance[np.ix_([X, Y], [X, Y])])
    return None


class FusionCore:
    """Queue, history, front ends and the EKF for one :class:`FusionConfig`."""

    def __init__(self, config: FusionConfig) -> None:
        self.config = config
        if config.filter_type == "ukf":
            from mario_fusion.ukf import Ukf  # filterpy is imported only when asked for

            self.ekf: Ekf = Ukf(config.process_noise_matrix, config.initial_covariance_matrix,
                                two_d_mode=config.two_d_mode, alpha=config.alpha,
                                kappa=config.kappa, beta=config.beta)
        else:
            self.ekf = Ekf(config.process_noise_matrix, config.initial_covariance_matrix,
                           two_d_mode=config.two_d_mode)
        self.frontends: dict[str, SensorFrontEnd] = frontends_for(config)
        #: The heading filter with bias states (docs/fusion.md), when configured.
        self.heading: HeadingBiasFilter | HeadingModelBank | None = (
            heading_filter(config.heading_bias) if config.heading_bias is not None else None)
        self.stats = FusionStats()
        self._heading_history_s = (
            config.history_length_s if config.smooth_lagged_data and config.history_length_s > 0
            else _HEADING_HISTORY_S)
        self._seq = itertools.count()
        self._observes = {s.name: _observed_members(s) for s in config.sensors if any(s.mask)}
        #: ("silent" | "back", source, seconds): for the node to log once each, then drained.
        self.events: list[tuple[str, str, float]] = []
        self._silent: set[str] = set()
        self._clear()
        self._last_set_pose_s = -math.inf

    # ---- state ----------------------------------------------------------------------
    def _clear(self) -> None:
        self.ekf.reset()
        if self.config.initial_state is not None:
            self.ekf.state = np.array(self.config.initial_state)
        self._queue: list[tuple[float, str, int, Measurement]] = []
        self._states: deque[_Saved] = deque()
        self._history: deque[Measurement] = deque()
        self._last_stamp: dict[str, float] = {}
        self._last_now_s = -math.inf
        for fe in self.frontends.values():
            fe.reset()
        if self.heading is not None:
            self.heading.reset()
        #: Samples not yet given to the heading filter: (stamp, sensor, order, payload).
        self._heading_pending: list[tuple[float, str, int, tuple[Any, ...]]] = []
        self._pending_count = itertools.count()  # ties of stamp and source keep arrival order
        self._heading_stamp_s = -math.inf
        #: The heading filter's inputs in the order applied, each with the filter as it was
        #: before it.
        self._heading_log: deque[_LogEntry] = deque()

    def reset(self) -> None:
        """Forget everything (time jumped backwards): state, queue, history, relative zeros."""
        self._clear()
        self._last_set_pose_s = -math.inf
        self.stats.resets += 1

    @property
    def initialized(self) -> bool:
        """True once a measurement (or set_pose) gave the filter a state."""
        return self.ekf.initialized

    def output(self) -> FilterOutput | None:
        """The current estimate, or None before the first measurement."""
        if not self.ekf.initialized:
            return None
        return FilterOutput(self.ekf.last_time_s, self.ekf.state.copy(),
                            self.ekf.covariance.copy())

    # ---- input ----------------------------------------------------------------------
    def add(self, record: AnyMeasurement) -> bool:
        """Validate and queue ``record``; False (and a counted reason) if it is not used.

        Raises nothing for bad data: invalid records are counted in ``stats.invalid`` and
        the reason is kept in ``stats.last_invalid_reason``.
        """
        fe = self.frontends.get(record.sensor)
        if fe is None:
            self._invalid("unknown_sensor", f"record for unconfigured source {record.sensor!r}")
            return False
        stamp = float(record.stamp_s)
        if not math.isfinite(stamp):
            self._invalid("nan", f"{record.sensor}: stamp is {stamp}")
            return False
        if stamp <= self._last_set_pose_s:
            self.stats.before_set_pose += 1
            return False
        last = self._last_stamp.get(record.sensor)
        if last is not None and stamp < last:
            if self.config.reset_on_time_jump:
                self.reset()
                fe = self.frontends[record.sensor]
            else:
                self.stats.out_of_order += 1
                return False
        try:
            # Checked now (NaN, non-PD refused), so the caller can log it at once.
            parts = merge_parts(record.sensor,
                                fe.prepare(record, self.ekf.state, force_2d=False,
                                           joint=True))
            if self.config.two_d_mode:
                for m in parts:
                    force_two_d(m.z, m.covariance, m.mask)
            if self.heading is not None:
                self._heading_filter(record, parts)
            measurements = [validated(m) for m in parts]
        except MeasurementError as err:
            self._invalid(err.reason, str(err))
            self._last_stamp[record.sensor] = stamp
            return False
        self._last_stamp[record.sensor] = stamp
        if record.sensor in self._silent:
            self._silent.discard(record.sensor)
            self.stats.silent = sorted(self._silent)
            self.events.append(("back", record.sensor, 0.0))
        for m in measurements:
            self._push(m)
        return True

    def _heading_filter(self, record: AnyMeasurement, parts: list[Measurement]) -> None:
        """Feed the heading filter; put its heading in place of the AHRS's relative yaw.

        Runs on records the front end accepted. A rate sample stamped at or after the last
        heading sample waits for the next one, and goes in before it in stamp order: so
        which of two records of the same tick arrived first (the wheels' or the IMU's) does
        not change the heading handed to the EKF, and same-seed drives agree. One stamped
        before the last heading sample (late) is re-filtered in its place
        (:meth:`_refilter_heading`); the EKF's own re-filtering does not rewind the
        heading filter, which keeps its own log.
        """
        hb = self.heading
        assert hb is not None
        name = record.sensor
        cfg = hb.config
        payload: tuple[Any, ...] | None = None
        if name in cfg.sensors[1:]:
            if name == cfg.fix_source:
                payload = _fix_xy(parts)
            else:
                tilt = (float(self.ekf.state[ROLL]), float(self.ekf.state[PITCH]))
                rate = _yaw_rate(record, self.frontends[name], tilt)
                if rate is not None:
                    velocity = (_body_velocity(record, self.frontends[name])
                                if name == cfg.track_source else None)
                    payload = (*rate, velocity)
        if payload is not None:
            stamp = float(record.stamp_s)
            if stamp < self._heading_stamp_s:
                self._refilter_heading(name, stamp, payload)  # late
            else:
                heapq.heappush(self._heading_pending,
                               (stamp, name, next(self._pending_count), payload))
                if len(self._heading_pending) > _MAX_PENDING_RATES:  # no heading coming
                    self._give_oldest_pending()
        if name != cfg.heading_source:
            return
        for m in parts:
            if m.mask[YAW]:
                while self._heading_pending and self._heading_pending[0][0] < m.time_s:
                    self._give_oldest_pending()
                self._heading_stamp_s = m.time_s
                filtered = self._give_heading_filter(_HEADING, m.time_s, (float(m.z[YAW]),))
                assert filtered is not None
                psi, var = filtered
                m.z[YAW] = psi
                m.covariance[YAW, :] = 0.0
                m.covariance[:, YAW] = 0.0
                m.covariance[YAW, YAW] = var

    def _give_oldest_pending(self) -> None:
        """The oldest waiting sample (a rate, or a fix) to the heading filter."""
        stamp, sensor, _, payload = heapq.heappop(self._heading_pending)
        self._give_heading_filter(sensor, stamp, payload)

    def _give_heading_filter(self, sensor: str, stamp_s: float,
                             payload: tuple[Any, ...]) -> tuple[float, float] | None:
        """One input to the heading filter (``sensor``: a rate or fix source, or
        ``_HEADING`` for the heading source's yaw), logged with the filter as it was before
        it; after a heading sample, the filter's (ψ, Var ψ)."""
        hb = self.heading
        assert hb is not None
        log = self._heading_log
        log.append((_heading_order(sensor, stamp_s), stamp_s, sensor, payload, hb.snapshot()))
        while log and log[0][1] < stamp_s - self._heading_history_s:
            log.popleft()
        if sensor == _HEADING:
            return hb.add_heading(stamp_s, *payload)
        if sensor == hb.config.fix_source:
            hb.add_fix(stamp_s, *payload)
        else:
            rate, variance, velocity = payload
            hb.add_rate(sensor, stamp_s, rate, variance, velocity)
        return None

    def _refilter_heading(self, sensor: str, stamp_s: float, payload: tuple[Any, ...]) -> None:
        """A sample stamped before the last heading sample (it arrived late): the filter
        goes back to before the first input that comes after it in the order on-time inputs
        take (:func:`_heading_order`), takes it, and takes the later inputs again, so it
        sees every input in that order (the headings already handed to the EKF stay as they
        were). Older than the log, it is dropped and counted, as the EKF drops a
        measurement older than its history: taken now, its increment would be compared with
        the heading's change over another span (docs/fusion.md, *Late samples in stamp
        order*); the source's next sample spans the gap."""
        log = self._heading_log
        if not log or log[0][1] > stamp_s:
            self.stats.heading_too_old += 1
            return
        self.stats.heading_refiltered += 1
        hb = self.heading
        assert hb is not None
        order = _heading_order(sensor, stamp_s)
        later: list[_LogEntry] = []
        while log and log[-1][0] > order:
            later.append(log.pop())
        if later:
            hb.restore(later[-1][4])
        self._give_heading_filter(sensor, stamp_s, payload)
        for _, stamp, name, data, _ in reversed(later):
            self._give_heading_filter(name, stamp, data)

    def _invalid(self, reason: str, message: str) -> None:
        self.stats.invalid[reason] = self.stats.invalid.get(reason, 0) + 1
        self.stats.last_invalid_reason = message

    def set_pose(self, pose: PoseMeasurement) -> None:
        """Reset to ``pose`` (robot_localization's set_pose): velocities zero, older data ignored.

        The covariance is the message's for the pose members and 1e-6 elsewhere.
        """
        p = np.asarray(pose.position_m, dtype=np.float64)
        q = np.asarray(pose.orientation_xyzw, dtype=np.float64)
        cov6 = np.asarray(pose.covariance, dtype=np.float64).reshape(6, 6)
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(q)) and np.all(np.isfinite(cov6))
                and np.linalg.norm(q) > 1e-9):
            self._invalid("nan", f"set_pose with non-finite values: {p}, {q}")
            return
        self._clear()
        state = np.zeros(STATE_SIZE)
        state[0:3] = p
        state[3:6] = rpy_from_rotation(rotation_from_quaternion(q / np.linalg.norm(q)))
        cov = np.eye(STATE_SIZE) * 1e-6
        cov[0:6, 0:6] = 0.5 * (cov6 + cov6.T)
        cov[np.diag_indices(6)] = np.maximum(np.diag(cov)[:6], 1e-9)
        self.ekf.set_state(state, cov, float(pose.stamp_s))
        self._last_set_pose_s = float(pose.stamp_s)

    # ---- integration ----------------------------------------------------------------
    def _timeout(self, name: str) -> float:
        t = self.config.sensor(name).timeout_s
        return t if t > 0 else _DEFAULT_SILENCE_S

    def _check_silence(self, now_s: float) -> None:
        """Flag sources silent past their timeout; hold the velocities nothing alive observes.

        A velocity member (vx ... vyaw) is held at 0 when no live source measures it or its
        pose member (z after VO died, with nothing else measuring z or vz): the state
        cannot run away on a stale rate. A source is live once heard and until silent; for
        the planar rates (vx, vy, vyaw) a silent source still counts for 3 timeouts, so a
        short gap in the wheel odometry coasts on the last velocity instead of stopping.
        """
        for name in self._observes:
            last = self._last_stamp.get(name)
            if last is None or name in self._silent:
                continue
            if now_s - last > self._timeout(name):
                self._silent.add(name)
                self.stats.silent = sorted(self._silent)
                self.events.append(("silent", name, now_s - last))
        observed = np.zeros(STATE_SIZE, dtype=bool)
        for name, members in self._observes.items():
            last = self._last_stamp.get(name)
            if last is None:
                continue
            if name not in self._silent:
                observed |= members
            elif now_s - last <= _PLANAR_HOLD_FACTOR * self._timeout(name):
                observed[list(_PLANAR)] |= members[list(_PLANAR)]  # coast a little longer
        held = tuple(int(i) for i in range(VX, VX + 6)
                     if not observed[i] and not observed[i - VX])
        if held != self.ekf.held_members:
            self.ekf.held_members = held
            self.stats.held = [STATE_NAMES[i] for i in held]

    def update(self, now_s: float) -> FilterOutput | None:
        """Fuse every queued measurement stamped at or before ``now_s``; the estimate after."""
        if now_s < self._last_now_s - _TIME_EPS_S and self.config.reset_on_time_jump:
            self.reset()
        self._last_now_s = now_s
        if self.ekf.initialized:
            self._check_silence(now_s)
        cfg = self.config
        predict_now = cfg.predict_to_current_time
        if self._queue and self._queue[0][0] <= now_s:
            first_time = self._queue[0][0]
            if cfg.smooth_lagged_data and self.ekf.initialized \
                    and first_time < self.ekf.last_time_s:
                self._revert(first_time)  # without smoothing: fused late, counted below
            while self._queue and self._queue[0][0] <= now_s:
                *_, m = heapq.heappop(self._queue)
                if self.ekf.initialized and m.time_s < self.ekf.last_time_s:
                    if cfg.smooth_lagged_data:
                        self.stats.too_old += 1
                        continue
                    self.stats.late += 1
                self._process(m)
                if cfg.smooth_lagged_data:
                    self._history.append(m)
                    nxt = self._queue[0][0] if self._queue else math.inf
                    if abs(nxt - self.ekf.last_time_s) > _TIME_EPS_S:
                        self._states.append(_Saved(self.ekf.last_time_s, self.ekf.state.copy(),
                                                   self.ekf.covariance.copy()))
        elif self.ekf.initialized and now_s - self.ekf.last_time_s >= cfg.sensor_timeout_s:
            predict_now = True
            self.stats.timeouts += 1
        if self.ekf.initialized and predict_now and now_s > self.ekf.last_time_s:
            self._predict(now_s - self.ekf.last_time_s)
            self.ekf.last_time_s = now_s
        if cfg.smooth_lagged_data:
            cutoff = self.ekf.last_time_s - cfg.history_length_s
            while self._history and self._history[0].time_s < cutoff:
                self._history.popleft()
            while len(self._states) > 1 and self._states[0].time_s < cutoff:
                self._states.popleft()
        return self.output()

    def _predict(self, dt_s: float) -> None:
        if self.config.dynamic_process_noise_covariance:
            q = self.config.process_noise_matrix
            speed = float(np.linalg.norm(self.ekf.state[6:12]))
            dyn = q.copy()
            dyn[0:6, 0:6] = q[0:6, 0:6] * speed * speed
            self.ekf.process_noise = dyn
        self.ekf.predict(dt_s)

    def _process(self, m: Measurement) -> None:
        if self.config.dynamic_process_noise_covariance and self.ekf.initialized:
            dt = m.time_s - self.ekf.last_time_s
            if dt > 0:
                self._predict(dt)
                self.ekf.last_time_s = m.time_s
        try:
            result = self.ekf.process(m)
        except MeasurementError as err:
            self._invalid(err.reason, str(err))
            return
        if result.accepted:
            self.stats.processed += 1
        elif result.reason == "mahalanobis":
            self.stats.rejected[m.source] = self.stats.rejected.get(m.source, 0) + 1

    def _revert(self, time_s: float) -> None:
        """Go back to the newest saved state before ``time_s``; requeue later measurements.

        With no saved state old enough the filter keeps going and the late measurement is
        dropped (counted as ``too_old``).
        """
        keep = len(self._states)
        while keep > 0 and self._states[keep - 1].time_s > time_s - _TIME_EPS_S:
            keep -= 1
        if keep == 0:
            return
        while len(self._states) > keep:
            self._states.pop()
        saved = self._states[-1]
        self.ekf.set_state(saved.state, saved.covariance, saved.time_s)
        self.stats.refiltered += 1
        while self._history and self._history[-1].time_s > saved.time_s:
            self._push(self._history.pop())

    def _push(self, m: Measurement) -> None:
        """Queue ``m`` by (stamp, source name, arrival). Measurements of one stamp are fused
        in the order of their names, not in arrival order: the EKF's updates do not commute
        to the bit, and which of the wheels' and the IMU's records of a lockstep tick
        arrives first is the scheduler's choice."""
        heapq.heappush(self._queue, (m.time_s, m.source, next(self._seq), m))
