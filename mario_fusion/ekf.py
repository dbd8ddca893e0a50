"""The EKF core: robot_localization's 3-D omnidirectional model, thesis eqs 6.1–6.5.

State (15,): [x y z roll pitch yaw vx vy vz vroll vpitch vyaw ax ay az]; position in the
world frame (m), orientation as ROS roll-pitch-yaw (rad), velocities and accelerations in
base_link (m/s, rad/s, m/s²). Body-frame velocities are rotated into the world, so the robot
may move sideways (4WD4S crab motion). Pure numpy; no ROS import.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from mario_fusion.errors import FusionConfigError, MeasurementError
from mario_fusion.geometry import TAU, wrap_angles

STATE_SIZE = 15
X, Y, Z, ROLL, PITCH, YAW, VX, VY, VZ, VROLL, VPITCH, VYAW, AX, AY, AZ = range(STATE_SIZE)
STATE_NAMES = ("x", "y", "z", "roll", "pitch", "yaw", "vx", "vy", "vz",
               "vroll", "vpitch", "vyaw", "ax", "ay", "az")
ANGLES = (ROLL, PITCH, YAW)
_ANGLE_MASK = np.zeros(STATE_SIZE, dtype=bool)
_ANGLE_MASK[list(ANGLES)] = True
_EYE = np.eye(STATE_SIZE)
#: Members that 2-D mode holds at zero (robot_localization's forceTwoD set).
TWO_D_MEMBERS = (Z, ROLL, PITCH, VZ, VROLL, VPITCH, AZ)
#: Smallest measurement variance the filter accepts (robot_localization floors to this).
MIN_VARIANCE = 1e-9

#: robot_localization's default process_noise_covariance diagonal (filter_base.cpp reset()).
DEFAULT_PROCESS_NOISE_DIAGONAL = (0.05, 0.05, 0.06, 0.03, 0.03, 0.06, 0.025, 0.025, 0.04,
                                  0.01, 0.01, 0.02, 0.01, 0.01, 0.015)
#: robot_localization's default initial_estimate_covariance diagonal.
DEFAULT_INITIAL_COVARIANCE_DIAGONAL = (1e-9,) * STATE_SIZE


@dataclass(frozen=True)
class Measurement:
    """One measurement in state space, ready for :meth:`Ekf.correct`.

    ``z`` (15,) values in state units, ``covariance`` (15, 15) in squared state units (only
    the ``mask`` rows/columns are read), ``mask`` (15,) which members it measures,
    ``source`` a label such as ``"odom0_twist"`` for counting, ``time_s`` its stamp (s).
    """

    source: str
    time_s: float
    z: NDArray[np.float64]
    covariance: NDArray[np.float64]
    mask: NDArray[np.bool_]
    mahalanobis_threshold: float = math.inf
    #: Largest x-y-z position step this update may make (m): beyond it R is scaled up.
    max_step_m: float = math.inf
    #: Set by :func:`validated`: the measured indices and their checked covariance.
    indices: NDArray[np.intp] | None = field(default=None, compare=False, repr=False)
    checked_covariance: NDArray[np.float64] | None = field(default=None, compare=False,
                                                           repr=False)


@dataclass(frozen=True)
class Correction:
    """What :meth:`Ekf.correct` did: ``accepted``, else ``reason``; squared Mahalanobis distance."""

    accepted: bool
    reason: str | None = None
    squared_mahalanobis: float = 0.0


def transfer_matrices(state: NDArray[np.float64],
                      dt_s: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Transfer function F and its Jacobian J for one step of ``dt_s`` (eq 6.1, 6.2).

    x⁺ = F x: position += R(rpy)(v dt + a dt²/2); rpy += E(roll, pitch) ω dt (Euler rates from
    body rates); v += a dt. J adds the derivatives of R and E with respect to roll/pitch/yaw.
    """
    roll, pitch, yaw = state[ROLL], state[PITCH], state[YAW]
    vx, vy, vz = state[VX], state[VY], state[VZ]
    vpitch, vyaw = state[VPITCH], state[VYAW]
    ax, ay, az = state[AX], state[AY], state[AZ]
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    sy, cy = math.sin(yaw), math.cos(yaw)
    cpi = 1.0 / cp
    tp = sp * cpi
    d = dt_s
    h = 0.5 * d * d

    r00, r01, r02 = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    r10, r11, r12 = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    r20, r21, r22 = -sp, cp * sr, cp * cr
    F = np.eye(STATE_SIZE)
    F[0:3, 6:9] = np.array([[r00, r01, r02], [r10, r11, r12], [r20, r21, r22]]) * d
    F[0:3, 12:15] = F[0:3, 6:9] * (0.5 * d)
    F[ROLL, VROLL] = d
    F[ROLL, VPITCH] = sr * tp * d
    F[ROLL, VYAW] = cr * tp * d
    F[PITCH, VPITCH] = cr * d
    F[PITCH, VYAW] = -sr * d
    F[YAW, VPITCH] = sr * cpi * d
    F[YAW, VYAW] = cr * cpi * d
    F[VX, AX] = F[VY, AY] = F[VZ, AZ] = d

    J = F.copy()
    # d(R v)/d(roll), d(R v)/d(pitch), d(R v)/d(yaw), each with v dt + a dt²/2.
    def lin(c0: float, c1: float, c2: float) -> float:
        return (c0 * vx + c1 * vy + c2 * vz) * d + (c0 * ax + c1 * ay + c2 * az) * h

    J[X, ROLL] = lin(0.0, cy * sp * cr + sy * sr, -cy * sp * sr + sy * cr)
    J[X, PITCH] = lin(-cy * sp, cy * cp * sr, cy * cp * cr)
    J[X, YAW] = lin(-sy * cp, -sy * sp * sr - cy * cr, -sy * sp * cr + cy * sr)
    J[Y, ROLL] = lin(0.0, sy * sp * cr - cy * sr, -sy * sp * sr - cy * cr)
    J[Y, PITCH] = lin(-sy * sp, sy * cp * sr, sy * cp * cr)
    J[Y, YAW] = lin(cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr)
    J[Z, ROLL] = lin(0.0, cp * cr, -cp * sr)
    J[Z, PITCH] = lin(-cp, -sp * sr, -sp * cr)
    J[ROLL, ROLL] = 1.0 + (cr * tp * vpitch - sr * tp * vyaw) * d
    J[ROLL, PITCH] = (cpi * cpi * sr * vpitch + cpi * cpi * cr * vyaw) * d
    J[PITCH, ROLL] = (-sr * vpitch - cr * vyaw) * d
    J[YAW, ROLL] = (cr * cpi * vpitch - sr * cpi * vyaw) * d
    J[YAW, PITCH] = (sr * tp * cpi * vpitch + cr * tp * cpi * vyaw) * d
    return F, J


def _check_square(name: str, matrix: NDArray[np.float64]) -> NDArray[np.float64]:
    m = np.asarray(matrix, dtype=np.float64)
    if m.shape != (STATE_SIZE, STATE_SIZE):
        msg = f"{name} must be {STATE_SIZE}x{STATE_SIZE}, got shape {m.shape}"
        raise FusionConfigError(msg)
    if not np.all(np.isfinite(m)):
        msg = f"{name} has non-finite entries: {m[~np.isfinite(m)][:3]}"
        raise FusionConfigError(msg)
    return m


class Ekf:
    """The filter state and its predict/correct cycle (robot_localization's FilterBase + Ekf).

    ``process_noise`` (15, 15) is Q per second (the prediction adds Q·dt);
    ``initial_covariance`` (15, 15) is P before the first measurement. The first measurement
    initialises the members it measures (value and covariance) instead of correcting.
    """

    def __init__(self, process_noise: NDArray[np.float64],
                 initial_covariance: NDArray[np.float64], two_d_mode: bool = False) -> None:
        self.process_noise = _check_square("process_noise_covariance", process_noise)
        self.initial_covariance = _check_square("initial_estimate_covariance", initial_covariance)
        self.two_d_mode = two_d_mode
        #: Velocity members held at 0 because nothing alive observes them or their pose
        #: member (set by FusionCore when a source falls silent; docs/fusion.md).
        self.held_members: tuple[int, ...] = ()
        self.reset()

    def reset(self) -> None:
        """Forget everything: zero state, initial covariance, not initialised."""
        self.state = np.zeros(STATE_SIZE)
        self.covariance = self.initial_covariance.copy()
        self.last_time_s = 0.0
        self.initialized = False

    def set_state(self, state: NDArray[np.float64], covariance: NDArray[np.float64],
                  time_s: float) -> None:
        """Overwrite state and covariance (set_pose, history revert)."""
        self.state = np.array(state, dtype=np.float64)
        self.covariance = np.array(covariance, dtype=np.float64)
        self.last_time_s = time_s
        self.initialized = True
        self._post_step()

    def _post_step(self) -> None:
        s = self.state
        s[3:6] = (s[3:6] + math.pi) % TAU - math.pi
        if self.two_d_mode:
            s[list(TWO_D_MEMBERS)] = 0.0
        if self.held_members:
            s[list(self.held_members)] = 0.0
        P = self.covariance
        self.covariance = 0.5 * (P + P.T)

    def predict(self, dt_s: float) -> None:
        """Project state and covariance ``dt_s`` ahead: x = f(x), P = J P Jᵀ + Q dt (eq 6.1–6.2)."""
        if dt_s <= 0.0:
            return
        F, J = transfer_matrices(self.state, dt_s)
        self.state = F @ self.state
        self.covariance = J @ self.covariance @ J.T + self.process_noise * dt_s
        self._post_step()

    def correct(self, m: Measurement) -> Correction:
        """Kalman update with the members in ``m.mask`` (eqs 6.3–6.5, Joseph form).

        K = P Hᵀ (H P Hᵀ + R)⁻¹ (eq 6.3 as printed has Hᵀ P Hᵀ: a typo), x += K (z − H x)
        with wrapped angle innovations (6.4), P = (I − K H) P (I − K H)ᵀ + K R Kᵀ (6.5).
        The update is refused (and nothing changes) when the squared Mahalanobis distance
        reaches ``m.mahalanobis_threshold``².
        """
        if m.indices is not None and m.checked_covariance is not None:
            idx, R = m.indices, m.checked_covariance
        else:
            idx = np.flatnonzero(m.mask)
            R = measurement_covariance(m, idx) if idx.size else None
        if R is None or idx.size == 0:
            return Correction(False, "empty_mask")
        P = self.covariance
        PHt = P[:, idx]
        S = PHt[idx] + R
        innovation = m.z[idx] - self.state[idx]
        angles = _ANGLE_MASK[idx]
        if angles.any():
            innovation[angles] = wrap_angles(innovation[angles])
        try:
            S_inv = np.linalg.inv(S)
        except np.linalg.LinAlgError:
            return Correction(False, "singular_innovation")
        d2 = float(innovation.dot(S_inv.dot(innovation)))
        if not d2 < m.mahalanobis_threshold * m.mahalanobis_threshold:  # NaN fails too
            return Correction(False, "mahalanobis", d2)
        K = PHt.dot(S_inv)
        if m.max_step_m < math.inf:
            K, R = _limit_step(PHt, PHt[idx], R, innovation, K, m.max_step_m)
        self.state += K.dot(innovation)
        IKH = _EYE.copy()
        IKH[:, idx] -= K
        self.covariance = IKH.dot(P).dot(IKH.T) + K.dot(R).dot(K.T)
        self._post_step()
        return Correction(True, None, d2)

    def process(self, m: Measurement) -> Correction:
        """Predict to ``m.time_s`` (if later than the last one) and correct; or initialise.

        robot_localization's FilterBase::processMeasurement: a measurement older than the
        last one is applied without prediction (the caller decides whether it may come).
        """
        if not self.initialized:
            if m.indices is not None and m.checked_covariance is not None:
                idx, R = m.indices, m.checked_covariance
            else:
                idx = np.flatnonzero(m.mask)
                R = measurement_covariance(m, idx)
            self.state[idx] = m.z[idx]
            self.covariance[np.ix_(idx, idx)] = R
            self.initialized = True
            self.last_time_s = m.time_s
            self._post_step()
            return Correction(True, "initialised")
        dt = m.time_s - self.last_time_s
        if dt > 0.0:
            self.predict(dt)
        result = self.correct(m)
        if dt >= 0.0:
            self.last_time_s = m.time_s
        return result


def _limit_step(PHt: NDArray[np.float64], HPHt: NDArray[np.float64], R: NDArray[np.float64],
                innovation: NDArray[np.float64], K: NDArray[np.float64], max_step_m: float
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Gain and noise with R scaled by the smallest f ≥ 1 whose position step ≤ ``max_step_m``.

    A fix that returns after a long outage then pulls the estimate over a few updates
    instead of one jump; the gate already judged it with the fix's own R, and the scaled R
    keeps the covariance update consistent (a less certain measurement, never a more
    certain one).
    """
    def step(f: float) -> tuple[float, NDArray[np.float64]]:
        k = PHt.dot(np.linalg.inv(HPHt + f * R))
        return float(np.linalg.norm(k.dot(innovation)[0:3])), k

    if float(np.linalg.norm(K.dot(innovation)[0:3])) <= max_step_m:
        return K, R
    lo, hi = 1.0, 2.0
    while step(hi)[0] > max_step_m and hi < 1e12:
        lo, hi = hi, hi * 4.0
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        if step(mid)[0] > max_step_m:
            lo = mid
        else:
            hi = mid
    return step(hi)[1], hi * R


def validated(m: Measurement) -> Measurement:
    """``m`` with its measured indices and checked covariance attached (checked once).

    Raises :class:`MeasurementError` like :func:`measurement_covariance`.
    """
    idx = np.flatnonzero(m.mask)
    return replace(m, indices=idx, checked_covariance=measurement_covariance(m, idx))


def measurement_covariance(m: Measurement, idx: NDArray[np.intp]) -> NDArray[np.float64]:
    """The (k, k) covariance of the measured members, validated (never NaN, always PD).

    Zero variances are floored to 1e-9 (robot_localization does the same, many drivers
    publish zeros); NaN/Inf values or covariances, negative variances and matrices that are
    not positive definite raise :class:`MeasurementError` with the offending value.
    """
    z = m.z[idx]
    if not np.isfinite(z).all():
        bad = [STATE_NAMES[i] for i, v in zip(idx, z, strict=True) if not math.isfinite(v)]
        msg = f"{m.source}: non-finite measured values for {bad}: {z}"
        raise MeasurementError("nan", msg)
    R = m.covariance[idx][:, idx]
    if not np.isfinite(R).all():
        msg = f"{m.source}: non-finite covariance entries {R[~np.isfinite(R)][:3]}"
        raise MeasurementError("nan", msg)
    diag = R.diagonal()
    if (diag < 0.0).any():
        bad = {STATE_NAMES[i]: float(v) for i, v in zip(idx, diag, strict=True) if v < 0}
        msg = f"{m.source}: negative variances {bad}"
        raise MeasurementError("covariance_not_pd", msg)
    small = diag < MIN_VARIANCE
    if small.any():
        k = np.flatnonzero(small)
        R[k, k] = MIN_VARIANCE
    off = R - np.diag(R.diagonal())
    if off.any():  # a diagonal matrix with positive entries is PD; only check full ones
        R = 0.5 * (R + R.T)
        try:
            np.linalg.cholesky(R)
        except np.linalg.LinAlgError:
            eig = float(np.linalg.eigvalsh(R).min())
            msg = (f"{m.source}: covariance is not positive definite "
                   f"(smallest eigenvalue {eig:.3g})")
            raise MeasurementError("covariance_not_pd", msg) from None
    return R
