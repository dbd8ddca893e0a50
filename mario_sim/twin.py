"""The twin without ROS: physics + sensor models + an output schedule.

:class:`Twin` advances in fixed ticks (10 ms = 5 physics steps); each tick returns
the samples that fell due (joint states, IMU, ground truth, GPS, stereo pair).
The node (mario_sim.twin_node) only converts these to messages, so offline tools,
benchmarks and tests drive exactly the same twin.
"""

from __future__ import annotations

import math
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field, fields

import cv2
import numpy as np
from numpy.typing import NDArray

from mario_description import robot as description
from mario_description.worlds import OrchardParams, World, flat_field, orchard, with_terrain
from mario_sim import camera_effects as fx
from mario_sim import conditions as cnd
from mario_sim import sensor_models as sm
from mario_sim.camera_model import StereoCameraModel, preset
from mario_sim.errors import SimConfigError
from mario_sim.gps_model import GpsReading, sky_view_receiver
from mario_sim.model_builder import ActuatorParams
from mario_sim.physics import BaseState, MarioPhysics, StereoCapture

TICK_STEPS = 5  # physics steps per tick: 5 × 2 ms = 10 ms


def _coerce(name: str, value: object, default: object) -> object:
    """A parameter value in its field's type: YAML's ``0`` for a float field is 0.0.

    The node declares its parameters with dynamic typing, so this is where a wrong type is
    refused, naming the field, instead of rclpy refusing an integer for a double.
    """
    is_int = isinstance(value, int) and not isinstance(value, bool)
    if isinstance(default, bool):
        ok = isinstance(value, bool)
    elif isinstance(default, int):
        ok = is_int or (isinstance(value, float) and value.is_integer())
        value = int(value) if ok else value  # type: ignore[call-overload]
    elif isinstance(default, float):
        ok = is_int or isinstance(value, float)
        value = float(value) if ok else value  # type: ignore[arg-type]
    else:
        ok = isinstance(value, type(default))
    if not ok:
        msg = f"twin parameter {name} must be a {type(default).__name__}, got {value!r}"
        raise SimConfigError(msg)
    return value


@dataclass(frozen=True)
class TwinParams:
    """Everything the twin node reads from its parameters (names are the ROS parameter names)."""

    world: str = "flat"
    seed: int = 0
    rows: int = 4
    row_length_m: float = 78.0
    row_spacing_m: float = 3.0
    tree_spacing_m: float = 2.0
    spawn_x_m: float = 0.0
    spawn_y_m: float = 0.0
    spawn_yaw_rad: float = 0.0
    real_time_factor: float = 0.0          # 0: as fast as possible; 1: paced to wall time
    joint_state_rate_hz: float = 50.0
    imu_rate_hz: float = 50.0
    ground_truth_rate_hz: float = 50.0
    gps_rate_hz: float = 5.0
    gps_model: str = "perfect"             # perfect | sky_view (mario_sim.gps_model)
    clock_rate_hz: float = 50.0   # enough for 50 Hz controllers; drives with a 100 Hz base set 100
    camera: str = "off"                    # off | vga | hd720
    camera_rate_hz: float = 10.0
    image_encoding: str = "mono8"          # mono8 | rgb8
    image_noise_std: float = 2.0           # grey levels, per pixel
    render_msaa_samples: int = 4           # antialiasing of the rendered pairs (0: none, faster)
    #: capture to publication of a stereo pair, s (below one frame period). 0: the pair is
    #: rendered and out in the tick it is taken; > 0: rendered in a worker thread while the
    #: physics runs on, out in the first tick that much later, stamped with its capture
    camera_latency_s: float = 0.0
    command_timeout_s: float = 0.5         # motor controllers' own watchdog
    quantise_encoders: bool = True
    gyro_noise_rad_s: float = sm.ImuNoise.gyro_noise_rad_s
    gyro_bias_rad_s: float = sm.ImuNoise.gyro_bias_rad_s
    gyro_bias_tau_s: float = sm.ImuNoise.gyro_bias_tau_s
    accel_noise_m_s2: float = sm.ImuNoise.accel_noise_m_s2
    accel_bias_m_s2: float = sm.ImuNoise.accel_bias_m_s2
    accel_bias_tau_s: float = sm.ImuNoise.accel_bias_tau_s
    attitude_noise_rad: float = sm.ImuNoise.attitude_noise_rad
    yaw_noise_rad: float = sm.ImuNoise.yaw_noise_rad
    yaw_error_rad: float = sm.ImuNoise.yaw_error_rad
    yaw_error_tau_s: float = sm.ImuNoise.yaw_error_tau_s
    gps_horizontal_noise_m: float = sm.GpsNoise.horizontal_m
    gps_vertical_noise_m: float = sm.GpsNoise.vertical_m
    datum_latitude_deg: float = sm.GeodeticDatum.latitude_deg
    datum_longitude_deg: float = sm.GeodeticDatum.longitude_deg
    datum_altitude_m: float = sm.GeodeticDatum.altitude_m
    #: field conditions preset (mario_sim.conditions): ideal | field | harsh, seeded by seed
    conditions: str = "ideal"
    #: preset fields overridden one by one (ROS parameters of the same names)
    condition_overrides: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.world not in ("flat", "orchard"):
            msg = f"world must be 'flat' or 'orchard', got {self.world!r}"
            raise SimConfigError(msg)
        if self.camera != "off":
            preset(self.camera)
        if self.image_encoding not in ("mono8", "rgb8"):
            msg = f"image_encoding must be mono8 or rgb8, got {self.image_encoding!r}"
            raise SimConfigError(msg)
        for name in ("joint_state_rate_hz", "imu_rate_hz", "ground_truth_rate_hz", "gps_rate_hz",
                     "clock_rate_hz", "camera_rate_hz"):
            rate = getattr(self, name)
            if not 0 < rate <= 500:
                msg = f"{name} must be in (0, 500] Hz, got {rate}"
                raise SimConfigError(msg)
        if self.render_msaa_samples not in (0, 2, 4, 8):
            msg = f"render_msaa_samples must be 0, 2, 4 or 8, got {self.render_msaa_samples}"
            raise SimConfigError(msg)
        if not 0 <= self.camera_latency_s < 1.0 / self.camera_rate_hz:
            msg = (f"camera_latency_s must be in [0, {1.0 / self.camera_rate_hz:g}) s (below "
                   f"one frame period, so one pair is in flight at most), got "
                   f"{self.camera_latency_s}")
            raise SimConfigError(msg)
        if self.real_time_factor < 0:
            msg = f"real_time_factor must be >= 0 (0 = unpaced), got {self.real_time_factor}"
            raise SimConfigError(msg)
        self.field_conditions()  # an unknown preset or a bad override fails here

    @classmethod
    def from_mapping(cls, values: dict[str, object]) -> TwinParams:
        """Build from a parameter dict; unknown names are an error that lists them.

        Names of :class:`mario_sim.conditions.Conditions` fields override the preset;
        a NaN value (the node's "not set") leaves the preset's value.
        """
        known = {f.name for f in fields(cls)} - {"condition_overrides"}
        overrides = {k: float(v) for k, v in values.items()  # type: ignore[arg-type]
                     if k in cnd.CONDITION_FIELDS and not math.isnan(float(v))}  # type: ignore[arg-type]
        rest = {k: v for k, v in values.items() if k not in cnd.CONDITION_FIELDS}
        unknown = sorted(set(rest) - known)
        if unknown:
            msg = (f"unknown twin parameters {unknown}; known: {sorted(known)} and the "
                   f"conditions fields {sorted(cnd.CONDITION_FIELDS)}")
            raise SimConfigError(msg)
        defaults = {f.name: f.default for f in fields(cls) if f.name in rest}
        typed = {k: _coerce(k, v, defaults[k]) for k, v in rest.items()}
        return cls(**typed, condition_overrides=overrides)  # type: ignore[arg-type]

    def field_conditions(self) -> cnd.Conditions:
        """The conditions preset with this twin's overrides."""
        return cnd.resolve(self.conditions, self.condition_overrides)

    def make_world(self) -> World:
        """The world these parameters describe (with the preset's ground)."""
        c = self.field_conditions()
        if self.world == "flat":
            world = flat_field(seed=self.seed)
        else:
            world = orchard(OrchardParams(rows=self.rows, row_length_m=self.row_length_m,
                                          row_spacing_m=self.row_spacing_m,
                                          tree_spacing_m=self.tree_spacing_m, seed=self.seed,
                                          steel_post_spacing_m=c.steel_post_spacing_m))
        return with_terrain(world, c.terrain(), self.seed)

    def imu_noise(self) -> sm.ImuNoise:
        """The IMU noise figures."""
        return sm.ImuNoise(**{f.name: getattr(self, f.name) for f in fields(sm.ImuNoise)})


@dataclass(frozen=True)
class JointSample:
    """Encoder-like joint readings: steering (4,) rad, rad/s; wheels (4,) rad, rad/s."""

    steer_rad: NDArray[np.float64]
    steer_rate_rad_s: NDArray[np.float64]
    wheel_rad: NDArray[np.float64]
    wheel_rate_rad_s: NDArray[np.float64]


@dataclass(frozen=True)
class ImuSample:
    """Noisy IMU sample in imu_link: gyro rad/s, accel m/s², orientation (w, x, y, z)."""

    gyro_rad_s: NDArray[np.float64]
    accel_m_s2: NDArray[np.float64]
    quat_wxyz: NDArray[np.float64]


@dataclass
class TickOutput:
    """What fell due in one tick; ``None`` where nothing is due."""

    time_s: float
    clock: bool = False
    joints: JointSample | None = None
    imu: ImuSample | None = None
    ground_truth: BaseState | None = None
    gps: tuple[float, float, float] | None = None
    gps_reading: GpsReading | None = None  # with gps_model sky_view: the fix's quality
    stereo: tuple[NDArray[np.uint8], NDArray[np.uint8]] | None = None
    stereo_time_s: float | None = None  # the pair's capture (time_s unless camera_latency_s)
    notes: list[str] = field(default_factory=list)


class _Schedule:
    """Fires every ``period`` seconds of sim time without drift."""

    def __init__(self, rate_hz: float) -> None:
        self.period = 1.0 / rate_hz
        self.next_s = 0.0

    def due(self, t_s: float) -> bool:
        if t_s + 1e-9 >= self.next_s:
            self.next_s += self.period * max(1, math.floor((t_s - self.next_s) / self.period) + 1)
            return True
        return False


@dataclass
class _PairInFlight:
    """A stereo pair captured at ``capture_s``, rendering in the worker, out at ``release_s``."""

    capture_s: float
    release_s: float
    future: Future


class Twin:
    """MARIO's digital twin, advanced tick by tick."""

    def __init__(self, params: TwinParams) -> None:
        self.params = params
        self.rng = np.random.default_rng(params.seed)
        self.camera: StereoCameraModel | None = (
            None if params.camera == "off" else preset(params.camera))
        self.conditions = params.field_conditions()
        self.imperfections = cnd.draw_imperfections(self.conditions, params.seed)
        imp = self.imperfections
        actuators = None
        if imp.motor_lag_s > 0 or np.any(imp.wheel_radius_scale != 1):
            actuators = ActuatorParams(wheel_radius_scale=tuple(imp.wheel_radius_scale),
                                       motor_lag_s=imp.motor_lag_s)
        self.world = params.make_world()
        self.physics = MarioPhysics(self.world, self.camera, actuators,
                                    spawn_xy_yaw=(params.spawn_x_m, params.spawn_y_m,
                                                  params.spawn_yaw_rad),
                                    steer_zero_offset_rad=imp.steer_zero_offset_rad,
                                    steer_backlash_rad=imp.steer_backlash_rad,
                                    render_msaa_samples=params.render_msaa_samples)
        self.magnetic = sm.MagneticDisturbance.from_posts(
            self.world.posts, math.radians(self.conditions.magnetic_heading_error_deg),
            self.conditions.magnetic_radius_m, np.random.default_rng([params.seed, 0x3A6]))
        #: commands in flight to the servos and motor controllers: (act at s, steer, wheel)
        self._in_flight: deque[tuple[float, NDArray[np.float64], NDArray[np.float64]]] = deque()
        self._rate_from_counts = self.conditions.encoder_rate_from_counts > 0
        self._last_wheel: tuple[float, NDArray[np.float64]] | None = None
        self._effects = self.camera is not None and self.conditions.camera_effects
        if self._effects:
            self._init_camera_effects()
        self.imu = sm.ImuModel(params.imu_noise(), np.random.default_rng(params.seed + 1))
        self.datum = sm.GeodeticDatum(params.datum_latitude_deg, params.datum_longitude_deg,
                                      params.datum_altitude_m)
        self.gps_noise = sm.GpsNoise(params.gps_horizontal_noise_m, params.gps_vertical_noise_m)
        self._gps_rng = np.random.default_rng(params.seed + 2)
        self._sky_gps = sky_view_receiver(params.gps_model, self.world.trees, self.datum,
                                          self._gps_rng)
        self._image_rng = np.random.default_rng(params.seed + 3)
        self._schedules = {name: _Schedule(getattr(params, f"{name}_rate_hz"))
                           for name in ("clock", "joint_state", "imu", "ground_truth", "gps")}
        if self.camera is not None:
            self._schedules["camera"] = _Schedule(params.camera_rate_hz)
        self._last_command_s = -math.inf
        self._stopped_by_watchdog = False
        self._imu_last_s = 0.0
        self._axle_z = description.describe().axle_height_m
        #: camera_latency_s > 0: the one thread that owns the GL context and renders pairs
        self._render_worker: ThreadPoolExecutor | None = None
        self._in_flight_pair: _PairInFlight | None = None

    @property
    def tick_s(self) -> float:
        """Sim time per tick, s."""
        return TICK_STEPS * self.physics.timestep_s

    @property
    def time_s(self) -> float:
        """Sim time, s."""
        return self.physics.time_s

    def command(self, steer_rad: NDArray[np.float64], wheel_rad_s: NDArray[np.float64]) -> None:
        """Apply a /joint_commands sample (non-finite entries are held safe by the physics).

        With a ``command_delay_s`` (the serial links' latency) it acts that much later."""
        delay = self.conditions.command_delay_s
        if delay > 0:
            self._in_flight.append((self.time_s + delay, np.array(steer_rad, dtype=np.float64),
                                    np.array(wheel_rad_s, dtype=np.float64)))
        else:
            self.physics.command(steer_rad, wheel_rad_s)
        self._last_command_s = self.time_s
        self._stopped_by_watchdog = False

    def tick(self) -> TickOutput:
        """Advance one tick and return what fell due."""
        out = TickOutput(time_s=0.0)
        while self._in_flight and self._in_flight[0][0] <= self.time_s + 1e-9:
            _, steer, wheel = self._in_flight.popleft()
            self.physics.command(steer, wheel)
        if (not self._stopped_by_watchdog
                and self.time_s - self._last_command_s > self.params.command_timeout_s):
            self._in_flight.clear()
            self.physics.command(self.physics.steer_angles_rad(), np.zeros(4))
            self._stopped_by_watchdog = True
            if math.isfinite(self._last_command_s):
                out.notes.append("no /joint_commands for "
                                 f"{self.params.command_timeout_s} s: wheels stopped")
        self.physics.step(TICK_STEPS)
        t = out.time_s = self.time_s
        s = self._schedules
        out.clock = s["clock"].due(t)
        if s["joint_state"].due(t):
            out.joints = self._joint_sample()
        if s["imu"].due(t):
            dt = max(t - self._imu_last_s, 1e-6)
            self._imu_last_s = t
            yaw_disturbance = self.magnetic.heading_error_rad(
                self.physics.base_state().position_m[:2]) if self.magnetic else 0.0
            gyro, accel, quat = self.imu.measure(self.physics.imu_gyro_rad_s(),
                                                 self.physics.imu_accel_m_s2(),
                                                 self.physics.imu_quat_wxyz(), dt,
                                                 yaw_disturbance)
            out.imu = ImuSample(gyro, accel, quat)
        if s["ground_truth"].due(t):
            out.ground_truth = self.ground_truth()
        if s["gps"].due(t) and self._sky_gps is not None:
            out.gps_reading, out.gps = self._sky_gps.measure_geodetic(
                t, self.physics.base_state().position_m)
        elif s["gps"].due(t):
            out.gps = sm.gps_measure(self.physics.base_state().position_m, self.gps_noise,
                                     self.datum, self._gps_rng)
        pair = self._in_flight_pair
        if pair is not None and t + 1e-9 >= pair.release_s:
            # the release tick waits for the render: when it is out never depends on how fast
            out.stereo, out.stereo_time_s = pair.future.result(), pair.capture_s
            self._in_flight_pair = None
        if "camera" in s and s["camera"].due(t):
            capture = self.physics.capture_stereo()
            latency = self.params.camera_latency_s
            if latency <= 0:
                out.stereo, out.stereo_time_s = self._stereo_pair(capture), capture.time_s
            else:
                if self._render_worker is None:
                    self._render_worker = ThreadPoolExecutor(1, thread_name_prefix="twin-render")
                self._in_flight_pair = _PairInFlight(
                    capture.time_s, capture.time_s + latency,
                    self._render_worker.submit(self._stereo_pair, capture))
        return out

    def ground_truth(self) -> BaseState:
        """True base state in the ``odom`` frame: the world frame moved to the spawn pose
        (x, y, yaw of the spawn; z of the axle at rest), so every estimate starts at zero."""
        s = self.physics.base_state()
        p = self.params
        c, sn = math.cos(p.spawn_yaw_rad), math.sin(p.spawn_yaw_rad)
        dx, dy = s.position_m[0] - p.spawn_x_m, s.position_m[1] - p.spawn_y_m
        pos = np.array([c * dx + sn * dy, -sn * dx + c * dy, s.position_m[2] - self._axle_z])
        half = p.spawn_yaw_rad / 2
        q_spawn_inv = np.array([math.cos(half), 0.0, 0.0, -math.sin(half)])
        quat = sm.quat_multiply(q_spawn_inv, s.quat_wxyz)
        return BaseState(pos, quat, s.linear_body_m_s, s.angular_body_rad_s)

    def _joint_sample(self) -> JointSample:
        p = self.physics
        steer, wheel = p.servo_angles_rad(), p.wheel_angles_rad()
        if self.params.quantise_encoders:
            steer = sm.quantise(steer, sm.SERVO_TICK_RAD)
            wheel = sm.quantise(wheel, sm.ENCODER_TICK_RAD)
        rate = p.wheel_speeds_rad_s()
        if self._rate_from_counts:  # the motor controller counts ticks over its sample period
            t = self.time_s
            if self._last_wheel is not None and t > self._last_wheel[0]:
                rate = (wheel - self._last_wheel[1]) / (t - self._last_wheel[0])
            self._last_wheel = (t, wheel)
        return JointSample(steer, p.steer_rates_rad_s(), wheel, rate)

    def _init_camera_effects(self) -> None:
        c, cam = self.conditions, self.camera
        assert cam is not None
        rng = np.random.default_rng([self.params.seed, 0xCA3E])
        self._shade: fx.ShadeMap | None = None
        if c.sun_shadows > 0 and self.world.trees:
            (cx, cy), (hx, hy) = self.world.ground_center_m, self.world.ground_half_m
            self._shade = fx.ShadeMap.from_trees(self.world.trees,
                                                 (cx - hx, cx + hx, cy - hy, cy + hy), rng)
        self._light_phase = float(rng.uniform(0, 2 * np.pi))
        self._exposure = fx.AutoExposure(c.auto_exposure_tau_s)
        self._rays = fx.pixel_rays(cam.width_px, cam.height_px, cam.f_px, cam.cu_px, cam.cv_px)
        self._far_m = 0.9 * self.physics.model.vis.map.zfar * self.physics.model.stat.extent
        self._lens = (fx.LensResidual(cam.width_px, cam.height_px, cam.f_px, cam.cu_px,
                                      cam.cv_px, c.lens_distortion_k1)
                      if c.lens_distortion_k1 > 0 else None)
        #: last frame's effect figures (exposure gain, sun scale, blur streak px), for reports
        self.camera_state: dict[str, float] = {}

    def _stereo_with_effects(self, capture: StereoCapture
                             ) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
        """Shade, light along the route, lagging auto-exposure, motion blur, the lens's
        residual distortion and noise."""
        c, cam = self.conditions, self.camera
        assert cam is not None
        images, depths = self.physics.render_capture(capture, depth=True)
        assert depths is not None
        x, y = self._rays
        raws, rads = [], []
        pose_left = capture.poses_world[0]
        sun = fx.light_scale(pose_left[:2, 3], c.light_variation, c.light_variation_wavelength_m,
                             self._light_phase)
        for side, img, depth in zip(("left", "right"), images, depths, strict=True):
            raw = (cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) if self.params.image_encoding == "mono8"
                   else img).astype(np.float32)
            light = np.full(depth.shape, sun, dtype=np.float32)
            if self._shade is not None:
                pose = pose_left if side == "left" else capture.poses_world[1]
                shade, z_world = self._shade.on_pixels(depth, x, y, pose)
                # below the canopies only (their bottoms at 0.6-1.2 m; their own undersides are
                # dark from MuJoCo's shading): fade the shade out over that band
                below = np.clip((1.2 - z_world) / 0.6, 0, 1) * (depth < self._far_m)
                light *= 1 - shade * below
            gain_px = (1 - fx.SUN_SHARE) + fx.SUN_SHARE * light
            rads.append(raw * (gain_px if raw.ndim == 2 else gain_px[..., None]))
            raws.append(raw)
        # one exposure for the pair (the ZED exposes both sensors alike)
        wanted = float(raws[0].mean()) / max(float(rads[0].mean()), 1e-3)
        gain = self._exposure.update(wanted, 1.0 / self.params.camera_rate_hz)
        out = []
        streak = 0.0
        for side, rad, depth in zip(("left", "right"), rads, depths, strict=True):
            img = rad * gain
            if c.exposure_time_s > 0:
                v_cam, w_cam = capture.twists_optical[0 if side == "left" else 1]
                du, dv = fx.image_flow_px_s(depth, x, y, cam.f_px, v_cam, w_cam)
                du, dv = du * c.exposure_time_s, dv * c.exposure_time_s
                streak = max(streak, float(np.percentile(np.hypot(du, dv), 95)))
                img = (fx.motion_blur(img, du, dv) if img.ndim == 2 else np.stack(
                    [fx.motion_blur(img[..., k], du, dv) for k in range(3)], -1))
            if self._lens is not None:
                img = self._lens.apply(img)
            sigma = fx.noise_sigma(rad, gain, self.params.image_noise_std, c.dark_noise_std)
            img = img + sigma * fx.pixel_noise(self._image_rng, img.shape)
            out.append(np.clip(img, 0, 255).astype(np.uint8))
        self.camera_state = {"exposure_gain": gain, "sun_scale": sun, "blur_px_p95": streak}
        return out[0], out[1]

    def _stereo_pair(self, capture: StereoCapture) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
        """The published pair from a capture (runs in the render worker with a latency)."""
        if self._effects:
            return self._stereo_with_effects(capture)
        (left, right), _ = self.physics.render_capture(capture)
        images = []
        for img in (left, right):
            if self.params.image_encoding == "mono8":
                img = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
            if self.params.image_noise_std > 0:
                img = fx.add_noise_u8(img, self.params.image_noise_std, self._image_rng)
            images.append(img)
        return images[0], images[1]

    def close(self) -> None:
        """Release rendering resources (in the render worker's thread, which owns them)."""
        worker, self._render_worker = self._render_worker, None
        if worker is None:
            self.physics.close()
            return
        if self._in_flight_pair is not None:
            self._in_flight_pair.future.exception()  # let it finish; its pair is not wanted
            self._in_flight_pair = None
        worker.submit(self.physics.close).result()
        worker.shutdown()
