"""From measurement records to state-space measurements (robot_localization's prepare* steps).

Per source: split a message into its pose, twist and acceleration parts; move each into
the frame the state uses (pose → world_frame, twist/acceleration → base_link_frame) with
the static transforms of the config (tf2 is not available); rotate masks and covariances
with it; apply ``relative`` (first pose is the zero) and ``differential`` (consecutive poses
→ body velocity) modes; remove gravity from IMU accelerations; force 2-D. Stateful only in
what those modes remember (first and previous pose per source). Pure numpy.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from mario_fusion.config import FusionConfig, SensorConfig, SensorKind
from mario_fusion.ekf import (
    AX,
    STATE_SIZE,
    TWO_D_MEMBERS,
    VROLL,
    VX,
    Measurement,
)
from mario_fusion.errors import MeasurementError
from mario_fusion.geometry import (
    block_rotation,
    rotate_mask,
    rotation_from_quaternion,
    rotation_from_rpy,
    rpy_from_rotation,
)
from mario_fusion.measurements import (
    AnyMeasurement,
    ImuMeasurement,
    OdometryMeasurement,
    PoseMeasurement,
    TwistMeasurement,
)

_TWO_D_VARIANCE = 1e-6
_I3 = np.eye(3)
_Z3 = np.zeros(3)


def _unit_quaternion(source: str, q: NDArray[np.float64]) -> NDArray[np.float64]:
    q = np.asarray(q, dtype=np.float64)
    if q.shape != (4,) or not np.all(np.isfinite(q)):
        msg = f"{source}: orientation quaternion is not 4 finite numbers: {q}"
        raise MeasurementError("nan", msg)
    n = float(np.linalg.norm(q))
    if n < 1e-9:
        msg = f"{source}: orientation quaternion is all zeros: {q}"
        raise MeasurementError("bad_quaternion", msg)
    return q / n


def _cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _rotate(R: NDArray[np.float64], mask3: NDArray[np.bool_]) -> NDArray[np.bool_]:
    return mask3.copy() if R is _I3 else rotate_mask(R, mask3)


def _turn(R: NDArray[np.float64], cov6: NDArray[np.float64]) -> NDArray[np.float64]:
    if R is _I3:
        return cov6
    rot6 = block_rotation(R)
    return rot6 @ cov6 @ rot6.T


def _finite(source: str, what: str, v: NDArray[np.float64]) -> NDArray[np.float64]:
    arr = np.asarray(v, dtype=np.float64)
    if not np.isfinite(arr).all():
        msg = f"{source}: {what} has non-finite values: {arr.ravel()[:6]}"
        raise MeasurementError("nan", msg)
    return arr


def force_two_d(z: NDArray[np.float64], cov: NDArray[np.float64],
                mask: NDArray[np.bool_]) -> None:
    """Measure z, roll, pitch, vz, vroll, vpitch, az as 0 ± 1e-3 (robot_localization forceTwoD)."""
    for i in TWO_D_MEMBERS:
        z[i] = 0.0
        cov[i, :] = 0.0
        cov[:, i] = 0.0
        cov[i, i] = _TWO_D_VARIANCE
        mask[i] = True


class SensorFrontEnd:
    """Turns one source's records into :class:`Measurement` objects for the EKF."""

    def __init__(self, sensor: SensorConfig, config: FusionConfig) -> None:
        self.sensor = sensor
        self.config = config
        self._force_2d = config.two_d_mode
        self._joint_imu = not (sensor.differential or sensor.relative or any(
            math.isfinite(t) for t in (sensor.pose_rejection_threshold,
                                       sensor.twist_rejection_threshold,
                                       sensor.linear_acceleration_rejection_threshold)))
        self.reset()

    def reset(self) -> None:
        """Forget the relative-mode zero and the differential-mode previous pose."""
        self._frames: dict[tuple[str, str], tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
        self._initial: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
        self._previous: dict[str, tuple[float, NDArray[np.float64], NDArray[np.float64],
                                        NDArray[np.float64]]] = {}

    # ---- frames -------------------------------------------------------------------
    def _cached(self, kind: str, frame: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        key = (kind, frame)
        hit = self._frames.get(key)
        if hit is None:
            R, t = (self._body_transform_uncached(frame) if kind == "body"
                    else self._world_transform_uncached(frame))
            if R is not _I3 and np.array_equal(R, _I3):
                R = _I3  # exact identity rotation: take the fast paths
            hit = self._frames[key] = (R, t)
        return hit

    def body_transform(self, frame: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """base_link_R_frame and the frame's origin in base_link (identity for base_link)."""
        return self._cached("body", frame)

    def _world_transform(self, frame: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """world_R_frame and the frame's origin in the world frame (identity for world_frame)."""
        return self._cached("world", frame)

    def _body_transform_uncached(self, frame: str
                                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        if frame in ("", self.config.base_link_frame):
            return _I3, _Z3
        tf = self.config.static_transforms.get(frame)
        if tf is None:
            msg = (f"{self.sensor.name}: no transform from {frame!r} to "
                   f"{self.config.base_link_frame!r}; add static_transforms.{frame}: "
                   f"[x, y, z, roll, pitch, yaw]")
            raise MeasurementError("no_transform", msg)
        return tf.rotation, tf.translation

    def _world_transform_uncached(self, frame: str
                                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        if frame in ("", self.config.world_frame):
            return _I3, _Z3
        tf = self.config.static_transforms.get(frame)
        if tf is None:
            msg = (f"{self.sensor.name}: no transform from {frame!r} to world frame "
                   f"{self.config.world_frame!r}; add static_transforms.{frame}")
            raise MeasurementError("no_transform", msg)
        return tf.rotation, tf.translation

    # ---- entry point ----------------------------------------------------------------
    def prepare(self, record: AnyMeasurement, state: NDArray[np.float64],
                force_2d: bool = True, joint: bool = False) -> list[Measurement]:
        """The measurements ``record`` contributes (0 to 3), given the current ``state`` (15,).

        In ``two_d_mode`` each is forced 2-D unless ``force_2d`` is False (the caller then
        forces after merging parts, see :func:`mario_fusion.fusion.merge_parts`). With
        ``joint``, an IMU record without gates or modes comes back as one merged measurement.
        """
        self._force_2d = force_2d and self.config.two_d_mode
        s = self.sensor
        out: list[Measurement] = []
        mask = s.mask_array
        if isinstance(record, OdometryMeasurement):
            if mask[0:6].any():
                m = self._pose(record.stamp_s, record.frame_id, record.position_m,
                               rotation_from_quaternion(
                                   _unit_quaternion(s.name, record.orientation_xyzw)),
                               record.pose_covariance, mask, "pose", imu_frame=None)
                if m is not None:
                    out.append(m)
            if mask[6:12].any():
                out.append(self._twist(record.stamp_s, record.child_frame_id,
                                       record.linear_velocity_mps, record.angular_velocity_radps,
                                       record.twist_covariance, mask, state))
        elif isinstance(record, PoseMeasurement):
            m = self._pose(record.stamp_s, record.frame_id, record.position_m,
                           rotation_from_quaternion(
                               _unit_quaternion(s.name, record.orientation_xyzw)),
                           record.covariance, mask, "pose", imu_frame=None)
            if m is not None:
                out.append(m)
        elif isinstance(record, TwistMeasurement):
            out.append(self._twist(record.stamp_s, record.frame_id, record.linear_velocity_mps,
                                   record.angular_velocity_radps, record.covariance, mask, state))
        elif isinstance(record, ImuMeasurement):
            if joint and self._joint_imu:
                m = self._imu_joint(record, mask, state)
                if m is not None:
                    if self._force_2d:
                        force_two_d(m.z, m.covariance, m.mask)
                    out.append(m)
            else:
                out.extend(self._imu(record, mask, state))
        else:
            msg = f"{s.name}: unsupported record type {type(record).__name__}"
            raise MeasurementError("bad_type", msg)
        return out

    # ---- parts ------------------------------------------------------------------------
    def _finish(self, part: str, stamp_s: float, z: NDArray[np.float64],
                cov: NDArray[np.float64], mask: NDArray[np.bool_], threshold: float,
                max_step_m: float = math.inf) -> Measurement:
        if self._force_2d:
            force_two_d(z, cov, mask)
        return Measurement(source=f"{self.sensor.name}_{part}", time_s=stamp_s, z=z,
                           covariance=cov, mask=mask, mahalanobis_threshold=threshold,
                           max_step_m=max_step_m)

    def _pose(self, stamp_s: float, frame: str, position: NDArray[np.float64],
              R_meas: NDArray[np.float64], cov6: NDArray[np.float64], mask15: NDArray[np.bool_],
              part: str, imu_frame: str | None) -> Measurement | None:
        """Pose (or IMU orientation) → world-frame pose, or body velocity if differential."""
        s = self.sensor
        p = _finite(s.name, "position", position).astype(np.float64)
        cov = _finite(s.name, f"{part} covariance", np.asarray(cov6).reshape(6, 6)).copy()
        mask_pos = mask15[0:3].copy()
        mask_rot = mask15[3:6].copy()
        if imu_frame is not None:
            # The IMU reports the orientation of its own mount frame in the world:
            # world_R_base = world_R_imu · (base_R_imu)ᵀ. Masks and covariance turn with it.
            R_bi, _ = self.body_transform(imu_frame)
            R_meas = R_meas @ R_bi.T
            mask_rot = _rotate(R_bi, mask_rot)
            R_cov = R_bi
            R_tgt, t_tgt = _I3, _Z3
        else:
            R_tgt, t_tgt = (self._world_transform(frame) if not s.differential else (_I3, _Z3))
            mask_pos = _rotate(R_tgt, mask_pos)
            mask_rot = _rotate(R_tgt, mask_rot)
            R_cov = R_tgt
        cov_rot = _turn(R_cov, cov)

        if s.differential:
            prev = self._previous.get(part)
            self._previous[part] = (stamp_s, p.copy(), R_meas.copy(), cov.copy())
            if prev is None:
                return None
            t0, p0, R0, cov0 = prev
            dt = stamp_s - t0
            if dt <= 0.0:
                return None
            # Motion between the two poses in the previous pose's frame: T0⁻¹ T.
            dR = R0.T @ R_meas
            dp = R0.T @ (p - p0)
            roll, pitch, yaw = rpy_from_rotation(dR)
            z = np.zeros(STATE_SIZE)
            z[VX:VX + 3] = dp / dt
            z[VROLL:VROLL + 3] = np.array([roll, pitch, yaw]) / dt
            mask = np.zeros(STATE_SIZE, dtype=bool)
            mask[VX:VX + 3] = mask_pos
            mask[VROLL:VROLL + 3] = mask_rot
            full = np.zeros((STATE_SIZE, STATE_SIZE))
            # robot_localization's choice: (Σ_prev + Σ_cur)·dt (keeps its users' tuning).
            full[VX:VX + 6, VX:VX + 6] = (cov_rot + _turn(R_cov, cov0)) * dt
            # The pose part's gate, as robot_localization applies it to differential data.
            return self._finish(f"{part}_differential", stamp_s, z, full, mask,
                                s.pose_rejection_threshold)

        if s.relative:
            first = self._initial.setdefault(part, (p.copy(), R_meas.copy()))
            p0, R0 = first
            p = R0.T @ (p - p0)
            R_meas = R0.T @ R_meas
        p_w = R_tgt @ p + t_tgt
        R_w = R_tgt @ R_meas
        z = np.zeros(STATE_SIZE)
        z[0:3] = p_w
        z[3:6] = rpy_from_rotation(R_w)
        mask = np.zeros(STATE_SIZE, dtype=bool)
        mask[0:3] = mask_pos
        mask[3:6] = mask_rot
        full = np.zeros((STATE_SIZE, STATE_SIZE))
        full[0:6, 0:6] = cov_rot
        return self._finish(part, stamp_s, z, full, mask, s.pose_rejection_threshold,
                            s.pose_max_step_m)

    def _twist(self, stamp_s: float, frame: str, linear: NDArray[np.float64],
               angular: NDArray[np.float64], cov6: NDArray[np.float64], mask15: NDArray[np.bool_],
               state: NDArray[np.float64], part: str = "twist",
               threshold: float | None = None) -> Measurement:
        """Twist in ``frame`` → base_link: ω_b = R ω, v_b = R v + t × ω_state (lever arm)."""
        s = self.sensor
        v = _finite(s.name, "linear velocity", linear)
        w = _finite(s.name, "angular velocity", angular)
        cov = _finite(s.name, f"{part} covariance", np.asarray(cov6).reshape(6, 6))
        R, t = self.body_transform(frame)
        w_state = state[VROLL:VROLL + 3]
        z = np.zeros(STATE_SIZE)
        z[VX:VX + 3] = v if R is _I3 else R @ v
        z[VROLL:VROLL + 3] = w if R is _I3 else R @ w
        if t is not _Z3 and t.any():  # lever arm: the sensor also moves with ω × t
            z[VX:VX + 3] += _cross(t, w_state)
        mask = np.zeros(STATE_SIZE, dtype=bool)
        mask[VX:VX + 3] = _rotate(R, mask15[VX:VX + 3])
        mask[VROLL:VROLL + 3] = _rotate(R, mask15[VROLL:VROLL + 3])
        full = np.zeros((STATE_SIZE, STATE_SIZE))
        full[VX:VX + 6, VX:VX + 6] = _turn(R, cov)
        thr = s.twist_rejection_threshold if threshold is None else threshold
        return self._finish(part, stamp_s, z, full, mask, thr)

    def _imu(self, rec: ImuMeasurement, mask15: NDArray[np.bool_],
             state: NDArray[np.float64]) -> list[Measurement]:
        s = self.sensor
        out: list[Measurement] = []
        ocov = np.asarray(rec.orientation_covariance, dtype=np.float64).reshape(3, 3)
        has_orientation = not math.isclose(float(ocov[0, 0]), -1.0, abs_tol=1e-9)
        R_wi = None
        if has_orientation and (mask15[3:6].any() or s.remove_gravitational_acceleration):
            R_wi = rotation_from_quaternion(_unit_quaternion(s.name, rec.orientation_xyzw))
        if mask15[3:6].any() and R_wi is not None:
            cov6 = np.zeros((6, 6))
            cov6[3:, 3:] = ocov
            mask = np.zeros(STATE_SIZE, dtype=bool)
            mask[3:6] = mask15[3:6]
            m = self._pose(rec.stamp_s, rec.frame_id, _Z3, R_wi, cov6, mask, "orientation",
                           imu_frame=rec.frame_id or self.config.base_link_frame)
            if m is not None:
                out.append(m)
        wcov = np.asarray(rec.angular_velocity_covariance, dtype=np.float64).reshape(3, 3)
        if mask15[VROLL:VROLL + 3].any() and not math.isclose(float(wcov[0, 0]), -1.0,
                                                               abs_tol=1e-9):
            cov6 = np.zeros((6, 6))
            cov6[3:, 3:] = wcov
            mask = np.zeros(STATE_SIZE, dtype=bool)
            mask[VROLL:VROLL + 3] = mask15[VROLL:VROLL + 3]
            out.append(self._twist(rec.stamp_s, rec.frame_id, _Z3, rec.angular_velocity_radps,
                                   cov6, mask, state, part="angular_velocity"))
        acov = np.asarray(rec.linear_acceleration_covariance, dtype=np.float64).reshape(3, 3)
        if mask15[AX:AX + 3].any() and not math.isclose(float(acov[0, 0]), -1.0, abs_tol=1e-9):
            out.append(self._acceleration(rec, mask15, acov, R_wi, state))
        return out

    def _imu_joint(self, rec: ImuMeasurement, mask15: NDArray[np.bool_],
                   state: NDArray[np.float64]) -> Measurement | None:
        """The three IMU parts as one measurement, built directly (no gates, no modes).

        Equal to merging :meth:`_imu`'s parts (a test checks it), without their overhead.
        """
        s = self.sensor
        name = s.name
        R_bi, _ = self.body_transform(rec.frame_id)
        ident = R_bi is _I3
        z = np.zeros(STATE_SIZE)
        cov = np.zeros((STATE_SIZE, STATE_SIZE))
        mask = np.zeros(STATE_SIZE, dtype=bool)
        ocov = np.asarray(rec.orientation_covariance, dtype=np.float64).reshape(3, 3)
        has_orientation = not math.isclose(float(ocov[0, 0]), -1.0, abs_tol=1e-9)
        want_rot = bool(mask15[3:6].any())
        R_wi = None
        if has_orientation and (want_rot or s.remove_gravitational_acceleration):
            R_wi = rotation_from_quaternion(_unit_quaternion(name, rec.orientation_xyzw))
        if want_rot and R_wi is not None:
            ocov = _finite(name, "orientation covariance", ocov)
            z[3:6] = rpy_from_rotation(R_wi if ident else R_wi @ R_bi.T)
            mask[3:6] = _rotate(R_bi, mask15[3:6])
            cov[3:6, 3:6] = ocov if ident else R_bi @ ocov @ R_bi.T
        wcov = np.asarray(rec.angular_velocity_covariance, dtype=np.float64).reshape(3, 3)
        if mask15[VROLL:VROLL + 3].any() and not math.isclose(float(wcov[0, 0]), -1.0,
                                                               abs_tol=1e-9):
            w = _finite(name, "angular velocity", rec.angular_velocity_radps)
            wcov = _finite(name, "angular_velocity covariance", wcov)
            z[VROLL:VROLL + 3] = w if ident else R_bi @ w
            mask[VROLL:VROLL + 3] = _rotate(R_bi, mask15[VROLL:VROLL + 3])
            cov[VROLL:VROLL + 3, VROLL:VROLL + 3] = wcov if ident else R_bi @ wcov @ R_bi.T
        acov = np.asarray(rec.linear_acceleration_covariance, dtype=np.float64).reshape(3, 3)
        if mask15[AX:AX + 3].any() and not math.isclose(float(acov[0, 0]), -1.0, abs_tol=1e-9):
            a = _finite(name, "linear acceleration", rec.linear_acceleration_mps2)
            acov = _finite(name, "linear acceleration covariance", acov)
            if s.remove_gravitational_acceleration:
                if R_wi is None:  # no orientation in the message: use the filter's
                    R_wi = rotation_from_rpy(*state[3:6]) @ R_bi
                a = a - R_wi[2] * self.config.gravitational_acceleration_mps2  # R_wiᵀ (0,0,g)
            z[AX:AX + 3] = a if ident else R_bi @ a
            mask[AX:AX + 3] = _rotate(R_bi, mask15[AX:AX + 3])
            cov[AX:AX + 3, AX:AX + 3] = acov if ident else R_bi @ acov @ R_bi.T
        if not mask.any():
            return None
        return Measurement(source=name, time_s=rec.stamp_s, z=z, covariance=cov, mask=mask)

    def _acceleration(self, rec: ImuMeasurement, mask15: NDArray[np.bool_],
                      acov: NDArray[np.float64], R_wi: NDArray[np.float64] | None,
                      state: NDArray[np.float64]) -> Measurement:
        """Linear acceleration → base_link, gravity removed in the IMU frame if configured."""
        s = self.sensor
        a = _finite(s.name, "linear acceleration", rec.linear_acceleration_mps2).copy()
        acov = _finite(s.name, "linear acceleration covariance", acov)
        R_bi, _ = self.body_transform(rec.frame_id)
        if s.remove_gravitational_acceleration:
            if R_wi is None:  # no orientation in the message: use the filter's
                R_wi = rotation_from_rpy(*state[3:6]) @ R_bi
            g_world = np.array([0.0, 0.0, self.config.gravitational_acceleration_mps2])
            a = a - R_wi.T @ g_world
        z = np.zeros(STATE_SIZE)
        z[AX:AX + 3] = R_bi @ a
        mask = np.zeros(STATE_SIZE, dtype=bool)
        mask[AX:AX + 3] = _rotate(R_bi, mask15[AX:AX + 3])
        full = np.zeros((STATE_SIZE, STATE_SIZE))
        full[AX:AX + 3, AX:AX + 3] = R_bi @ acov @ R_bi.T
        return self._finish("linear_acceleration", rec.stamp_s, z, full, mask,
                            s.linear_acceleration_rejection_threshold)


def frontends_for(config: FusionConfig) -> dict[str, SensorFrontEnd]:
    """One front end per configured source, by source name."""
    return {s.name: SensorFrontEnd(s, config) for s in config.sensors}


__all__ = ["SensorFrontEnd", "SensorKind", "force_two_d", "frontends_for"]
