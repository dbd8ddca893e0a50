"""The one MuJoCo wrapper: builds the twin's model and exposes named accessors.

Nothing else in MARIO knows MJCF names. Units are SI; angles in rad; arrays of four
follow the wheel order 1..4 (front-right, front-left, rear-left, rear-right).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

# Headless rendering needs the GL platform chosen before mujoco is imported.
os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
from numpy.typing import NDArray

from mario_description import robot as description
from mario_description.worlds import World
from mario_sim.camera_model import StereoCameraModel
from mario_sim.errors import SimConfigError
from mario_sim.model_builder import ActuatorParams, build_mjcf, height_fields

_CAMERA_ZNEAR_M = 0.05
_CAMERA_ZFAR_M = 150.0
_MAX_GEOM = 10000  # mujoco.Renderer's default scene size


@dataclass(frozen=True)
class StereoCapture:
    """One instant of the stereo camera, ready to render elsewhere (:meth:`MarioPhysics.
    capture_stereo`): sim time, both cameras' MuJoCo scenes, their (4, 4) world poses of the
    optical frames and (linear m/s, angular rad/s) twists in them, left first."""

    time_s: float
    scenes: tuple[mujoco.MjvScene, mujoco.MjvScene]
    poses_world: tuple[NDArray[np.float64], NDArray[np.float64]]
    twists_optical: tuple[tuple[NDArray[np.float64], NDArray[np.float64]],
                          tuple[NDArray[np.float64], NDArray[np.float64]]]


@dataclass(frozen=True)
class BaseState:
    """True state of base_link: position (3,) m and quaternion (w, x, y, z) in the world;
    linear (3,) m/s and angular (3,) rad/s velocity in the body frame."""

    position_m: NDArray[np.float64]
    quat_wxyz: NDArray[np.float64]
    linear_body_m_s: NDArray[np.float64]
    angular_body_rad_s: NDArray[np.float64]


class MarioPhysics:
    """MARIO in a world: step the physics, command the joints, read the sensors."""

    def __init__(self, world: World, camera: StereoCameraModel | None = None,
                 actuators: ActuatorParams | None = None,
                 spawn_xy_yaw: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 steer_rate_limit_rad_s: float | None = None,
                 steer_zero_offset_rad: NDArray[np.float64] | None = None,
                 steer_backlash_rad: float = 0.0, render_msaa_samples: int = 4) -> None:
        xml, assets = build_mjcf(world, camera, actuators, spawn_xy_yaw)
        self.model = mujoco.MjModel.from_xml_string(xml, assets)
        # the offscreen buffer's multisampling (MuJoCo's default 4): on software GL the
        # resolve in mjr_readPixels costs about three times the render itself (docs/sim.md)
        self.model.vis.quality.offsamples = render_msaa_samples
        for spec in height_fields(world):  # heights go in after compiling (float, not PNG)
            hf = self.model.hfield(spec.name)
            n = spec.nrow * spec.ncol
            self.model.hfield_data[hf.adr[0]:hf.adr[0] + n] = spec.data.ravel()
        self.data = mujoco.MjData(self.model)
        self.world = world
        self.camera = camera
        #: steering zero offsets (the wheel sits at servo angle + offset) and horn backlash
        self.steer_zero_offset_rad = (np.zeros(4) if steer_zero_offset_rad is None
                                      else np.asarray(steer_zero_offset_rad, dtype=np.float64))
        self.steer_backlash_rad = float(steer_backlash_rad)
        self._play = np.zeros(4)  # where the wheel is pushed to inside the backlash
        self._servo = np.zeros(4)  # the servo's own slewed position target
        desc = description.describe()
        self.steer_rate_limit_rad_s = (steer_rate_limit_rad_s if steer_rate_limit_rad_s
                                       else desc.steer_limits[0].velocity_rad_s)
        self._steer_lo = desc.steer_limits[0].lower_rad
        self._steer_hi = desc.steer_limits[0].upper_rad
        self._wheel_max = desc.wheel_limits[0].velocity_rad_s
        m = self.model
        self._steer_q = np.array([m.jnt_qposadr[m.joint(n).id] for n in description.STEER_JOINTS])
        self._steer_v = np.array([m.jnt_dofadr[m.joint(n).id] for n in description.STEER_JOINTS])
        self._wheel_q = np.array([m.jnt_qposadr[m.joint(n).id] for n in description.WHEEL_JOINTS])
        self._wheel_v = np.array([m.jnt_dofadr[m.joint(n).id] for n in description.WHEEL_JOINTS])
        self._steer_u = np.array([m.actuator(n).id for n in description.STEER_JOINTS])
        self._wheel_u = np.array([m.actuator(n).id for n in description.WHEEL_JOINTS])
        free = m.joint("base_free").id
        self._free_q = m.jnt_qposadr[free]
        self._free_v = m.jnt_dofadr[free]
        self._base_body = m.body("base_link").id
        self._wheel_geoms = np.array([m.geom(f"{link}_collision0").id
                                      for link in description.WHEEL_LINKS])
        terrain = world.terrain
        self._friction_map = terrain if terrain is not None and terrain.params.patchy else None
        self._sensor = {name: (m.sensor_adr[m.sensor(name).id], m.sensor_dim[m.sensor(name).id])
                        for name in ("imu_gyro", "imu_accel", "imu_quat")}
        # MuJoCo's clip planes are relative to the model extent (large for an orchard):
        # set them in metres so the ground just in front of the camera is not clipped.
        m.vis.map.znear = _CAMERA_ZNEAR_M / m.stat.extent
        m.vis.map.zfar = _CAMERA_ZFAR_M / m.stat.extent
        self._steer_target = np.zeros(4)
        self._renderer: mujoco.Renderer | None = None
        self._scenes: tuple[mujoco.MjvScene, mujoco.MjvScene] | None = None
        self._scene_option = mujoco.MjvOption()
        mujoco.mj_forward(self.model, self.data)
        self._update_wheel_friction()

    # --- time ------------------------------------------------------------------------------
    @property
    def timestep_s(self) -> float:
        """Physics step, s (0.002: 500 Hz)."""
        return float(self.model.opt.timestep)

    @property
    def time_s(self) -> float:
        """Simulated time since start, s."""
        return float(self.data.time)

    def step(self, n_steps: int = 1) -> None:
        """Advance ``n_steps`` physics steps; steering targets slew at the servo's rate limit."""
        # the servo's own trajectory generator: the position target moves at the rate limit
        # (updated once per call; callers step a few milliseconds at a time)
        max_delta = self.steer_rate_limit_rad_s * self.timestep_s * n_steps
        self._servo = self._servo + np.clip(self._steer_target - self._servo,
                                            -max_delta, max_delta)
        ctrl = self.data.ctrl
        if self.steer_backlash_rad > 0 or np.any(self.steer_zero_offset_rad):
            # the horn drags the wheel only once the play is taken up (backlash operator)
            half = self.steer_backlash_rad / 2
            horn = self._servo + self.steer_zero_offset_rad
            self._play = np.clip(self._play, horn - half, horn + half)
            ctrl[self._steer_u] = self._play
        else:
            ctrl[self._steer_u] = self._servo
        self._update_wheel_friction()
        mujoco.mj_step(self.model, self.data, nstep=n_steps)
        if self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number:
            msg = f"physics diverged at t={self.time_s:.3f} s (bad qacc)"
            raise SimConfigError(msg)

    # --- commands --------------------------------------------------------------------------
    def command(self, steer_rad: NDArray[np.float64], wheel_rad_s: NDArray[np.float64]) -> None:
        """Set steering targets (4,) rad and wheel speeds (4,) rad/s, clipped to the limits.

        Non-finite values are replaced by a safe hold (current target / zero speed).
        """
        steer = np.asarray(steer_rad, dtype=np.float64)
        wheel = np.asarray(wheel_rad_s, dtype=np.float64)
        if steer.shape != (4,) or wheel.shape != (4,):
            msg = f"expected 4 steering and 4 wheel values, got {steer.shape}, {wheel.shape}"
            raise SimConfigError(msg)
        steer = np.where(np.isfinite(steer), steer, self._steer_target)
        wheel = np.where(np.isfinite(wheel), wheel, 0.0)
        self._steer_target = np.clip(steer, self._steer_lo, self._steer_hi)
        self.data.ctrl[self._wheel_u] = np.clip(wheel, -self._wheel_max, self._wheel_max)

    # --- joint and base state --------------------------------------------------------------
    def steer_angles_rad(self) -> NDArray[np.float64]:
        """(4,) steering angles ψ_i, rad."""
        return self.data.qpos[self._steer_q].copy()

    def servo_angles_rad(self) -> NDArray[np.float64]:
        """(4,) steering angles as the servos' own encoders read them: the wheel's angle less
        its zero offset and less the backlash the horn has not taken up (ideal: ψ_i)."""
        if self.steer_backlash_rad > 0 or np.any(self.steer_zero_offset_rad):
            horn = self._servo + self.steer_zero_offset_rad
            return self.steer_angles_rad() - self.steer_zero_offset_rad - (self._play - horn)
        return self.steer_angles_rad()

    def steer_rates_rad_s(self) -> NDArray[np.float64]:
        """(4,) steering rates, rad/s."""
        return self.data.qvel[self._steer_v].copy()

    def wheel_angles_rad(self) -> NDArray[np.float64]:
        """(4,) unwrapped wheel angles φ_i, rad."""
        return self.data.qpos[self._wheel_q].copy()

    def wheel_speeds_rad_s(self) -> NDArray[np.float64]:
        """(4,) wheel rates φ̇_i, rad/s."""
        return self.data.qvel[self._wheel_v].copy()

    def base_state(self) -> BaseState:
        """True pose and body-frame twist of base_link."""
        q = self.data.qpos[self._free_q:self._free_q + 7]
        v = self.data.qvel[self._free_v:self._free_v + 6]
        rot = self.data.xmat[self._base_body].reshape(3, 3)
        return BaseState(q[:3].copy(), q[3:7].copy(), rot.T @ v[:3], v[3:6].copy())

    # --- ground -------------------------------------------------------------------------
    def wheel_ground_xy_m(self) -> NDArray[np.float64]:
        """(4, 2) world x, y of each wheel's centre (its contact patch is below it)."""
        return self.data.geom_xpos[self._wheel_geoms, :2].copy()

    def wheel_friction(self) -> NDArray[np.float64]:
        """(4,) sliding friction each wheel's contacts use now."""
        return self.model.geom_friction[self._wheel_geoms, 0].copy()

    def _update_wheel_friction(self) -> None:
        """Friction patches: each wheel's contacts take the μ of the ground under it (the wheel
        geoms have priority, so their friction is the contact's). Updated every call to
        :meth:`step` (10 ms in the twin: 5 mm of travel at 0.5 m/s)."""
        if self._friction_map is None:
            return
        xy = self.data.geom_xpos[self._wheel_geoms, :2]
        self.model.geom_friction[self._wheel_geoms, 0] = self._friction_map.friction_at(
            xy[:, 0], xy[:, 1])

    # --- IMU -------------------------------------------------------------------------------
    def _read(self, name: str) -> NDArray[np.float64]:
        adr, dim = self._sensor[name]
        return self.data.sensordata[adr:adr + dim].copy()

    def imu_gyro_rad_s(self) -> NDArray[np.float64]:
        """(3,) true angular velocity at the IMU site, in imu_link, rad/s."""
        return self._read("imu_gyro")

    def imu_accel_m_s2(self) -> NDArray[np.float64]:
        """(3,) true specific force at the IMU site (includes +g upward at rest), m/s²."""
        return self._read("imu_accel")

    def imu_quat_wxyz(self) -> NDArray[np.float64]:
        """(4,) true orientation of imu_link in the world."""
        return self._read("imu_quat")

    # --- cameras ---------------------------------------------------------------------------
    def capture_stereo(self) -> StereoCapture:
        """Take from this instant what rendering the pair needs: both cameras' scenes (MuJoCo's
        ``mjv_updateScene``), poses and twists. Cheap, and it must run where the physics
        does; :meth:`render_capture` may then run in another thread while the physics moves
        on. The two scenes are reused: render a capture before taking the next."""
        if self.camera is None:
            msg = "this twin was built without a camera (camera preset 'off')"
            raise SimConfigError(msg)
        if self._scenes is None:
            self._scenes = (mujoco.MjvScene(self.model, maxgeom=_MAX_GEOM),
                            mujoco.MjvScene(self.model, maxgeom=_MAX_GEOM))
        for scene, side in zip(self._scenes, ("left", "right"), strict=True):
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
            cam.fixedcamid = self.model.camera(f"{side}_camera").id
            mujoco.mjv_updateScene(self.model, self.data, self._scene_option, None, cam,
                                   mujoco.mjtCatBit.mjCAT_ALL.value, scene)
        return StereoCapture(self.time_s, self._scenes,
                             (self.camera_pose_world("left"), self.camera_pose_world("right")),
                             (self.camera_twist_optical("left"),
                              self.camera_twist_optical("right")))

    def render_capture(self, capture: StereoCapture, depth: bool = False
                       ) -> tuple[tuple[NDArray[np.uint8], NDArray[np.uint8]],
                                  tuple[NDArray[np.float32], NDArray[np.float32]] | None]:
        """The captured pair as (H, W, 3) uint8 RGB images and, with ``depth``, their metric
        depth (H, W) m along the optical axis from the same render (one pass per camera).

        The GL context lives in the thread that first calls this; call it (and
        :meth:`close`) from that thread only."""
        assert self.camera is not None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, self.camera.height_px,
                                             self.camera.width_px, max_geom=_MAX_GEOM)
        r = self._renderer
        h, w = self.camera.height_px, self.camera.width_px
        extent = self.model.stat.extent
        near = np.float32(self.model.vis.map.znear * extent)
        far = np.float32(self.model.vis.map.zfar * extent)
        # mujoco.Renderer's reverse-Z depth conversion (its depth mode renders a second time)
        c_coef = np.float32(-0.5) * (-(far + near) / (far - near)) - np.float32(0.5)
        d_coef = np.float32(-0.5) * (-(np.float32(2) * far * near) / (far - near))
        if r._gl_context:
            r._gl_context.make_current()
        images, depths = [], []
        for scene in capture.scenes:
            rgb = np.empty((h, w, 3), dtype=np.uint8)
            raw = np.empty((h, w), dtype=np.float32) if depth else None
            mujoco.mjr_render(r._rect, scene, r._mjr_context)
            mujoco.mjr_readPixels(rgb, raw, r._rect, r._mjr_context)
            images.append(np.flipud(rgb).copy())
            if raw is not None:
                depths.append(np.flipud(d_coef / (raw.astype(np.float64) + c_coef))
                              .astype(np.float32))
        return (images[0], images[1]), ((depths[0], depths[1]) if depth else None)

    def render_stereo(self) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
        """Render the left and right rectified images (H, W, 3) uint8 RGB, now."""
        return self.render_capture(self.capture_stereo())[0]

    def render_stereo_depth(self) -> tuple[tuple[NDArray[np.uint8], NDArray[np.uint8]],
                                           tuple[NDArray[np.float32], NDArray[np.float32]]]:
        """Left and right images (H, W, 3) uint8 with their metric depth (H, W) m, now."""
        images, depths = self.render_capture(self.capture_stereo(), depth=True)
        assert depths is not None
        return images, depths

    def camera_twist_optical(self, side: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Linear (3,) m/s and angular (3,) rad/s velocity of the ``left``/``right`` camera in
        its optical frame (z forward, x right, y down)."""
        res = np.zeros(6)
        cam = self.model.camera(f"{side}_camera").id
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_CAMERA, cam, res, 1)
        flip = np.array([1.0, -1.0, -1.0])  # MuJoCo camera: x right, y up, looking along −z
        return res[3:] * flip, res[:3] * flip

    def set_sun_castshadow(self, on: bool) -> None:
        """Let the sun light cast MuJoCo shadow maps (off in the twin's presets: cost)."""
        self.model.light_castshadow[self.model.light("sun").id] = int(on)

    def camera_pose_world(self, side: str) -> NDArray[np.float64]:
        """(4, 4) world pose of the ``left``/``right`` optical frame (z fwd, x right, y down)."""
        cam = self.model.camera(f"{side}_camera").id
        pose = np.eye(4)
        # MuJoCo cameras look along −z with y up: flip y and z to get the optical frame
        pose[:3, :3] = self.data.cam_xmat[cam].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
        pose[:3, 3] = self.data.cam_xpos[cam]
        return pose

    def close(self) -> None:
        """Release the renderer's GL context."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
