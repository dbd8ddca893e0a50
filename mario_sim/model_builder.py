"""Generate the twin's MJCF from the URDF (the one source of geometry) and a world.

The robot's bodies, joints, inertias and collision shapes are read from the URDF
with yourdfpy; MuJoCo-only details (actuators, sensors, contact classes, cameras)
are added here. Nothing outside mario_sim.physics needs the names defined here.

Contact classes: wheels and chassis touch the ground and trees but not each
other (MuJoCo does not exclude grandparent bodies from contacts by itself).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import yourdfpy
from numpy.typing import NDArray

from mario_description import robot as description
from mario_description.worlds import World
from mario_sim import textures
from mario_sim.camera_model import StereoCameraModel
from mario_sim.errors import ModelBuildError

PHYSICS_TIMESTEP_S = 0.002  # 500 Hz physics


@dataclass(frozen=True)
class ActuatorParams:
    """Servo and motor models: position servo with torque limit, velocity-controlled wheels."""

    servo_kp_nm_per_rad: float = 300.0
    servo_damping_nms: float = 0.02
    servo_kv_nms_per_rad: float = 1.5   # the servo's derivative term (inside its torque limit)
    servo_armature_kgm2: float = 0.002
    #: the wheel speed loop's gain, N m per rad/s of error. Explicit under the Euler
    #: integrator, so it must stay below 2·I/h = 4 for a wheel in the air (0.004 kg m²
    #: with its armature, h = 2 ms); 3 leaves 0.02 rad/s of steady error rolling on grass
    #: (docs/sim.md, *The integrator and the wheels*)
    wheel_kv_nms: float = 3.0
    # firm rubber on firm ground: 0.1 mm of contact penetration (the default 0.02 s time
    # constant let the wheel sink 0.3 mm and roll 0.2 % short of its radius)
    wheel_solref: tuple[float, float] = (0.005, 1.0)
    wheel_armature_kgm2: float = 0.002
    wheel_friction: tuple[float, float, float] = (0.9, 0.01, 0.001)
    #: each wheel's true radius over the nominal (field conditions: build tolerance)
    wheel_radius_scale: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    #: first-order lag of each wheel's speed loop, s (0: the ideal instant velocity servo)
    motor_lag_s: float = 0.0


def _fmt(values: NDArray[np.float64] | tuple[float, ...] | list[float]) -> str:
    return " ".join(f"{float(v):.6g}" for v in values)


def _quat_wxyz(rot: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation matrix → unit quaternion (w, x, y, z)."""
    m = rot
    tr = np.trace(m)
    if tr > 0:
        s = np.sqrt(tr + 1.0) * 2
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k]) * 2
        q = [0.0, 0.0, 0.0, 0.0]
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    q = np.asarray(q)
    return q / np.linalg.norm(q) * (1 if q[0] >= 0 else -1)


def _pose_attrs(tf: NDArray[np.float64] | None) -> str:
    if tf is None:
        return ""
    return f'pos="{_fmt(tf[:3, 3])}" quat="{_fmt(_quat_wxyz(tf[:3, :3]))}"'


def _geom_xml(geom: yourdfpy.Geometry, origin: NDArray[np.float64] | None, cls: str,
              rgba: str | None, name: str | None = None, radius_scale: float = 1.0) -> str:
    if geom.box is not None:
        shape = f'type="box" size="{_fmt(np.asarray(geom.box.size) / 2)}"'
    elif geom.cylinder is not None and cls == "wheel":
        # A wheel touches the ground in one patch. MuJoCo's cylinder-plane contact puts two
        # points at the rims, whose scrub stalled the 1 N m steering servo in place; an
        # ellipsoid with the cylinder's radius and width rolls the same and touches once.
        r, half = geom.cylinder.radius * radius_scale, geom.cylinder.length / 2
        shape = f'type="ellipsoid" size="{r:.6g} {r:.6g} {half:.6g}"'
    elif geom.cylinder is not None:
        shape = f'type="cylinder" size="{geom.cylinder.radius:.6g} {geom.cylinder.length / 2:.6g}"'
    elif geom.sphere is not None:
        shape = f'type="sphere" size="{geom.sphere.radius:.6g}"'
    else:
        msg = f"unsupported URDF geometry {geom} (MARIO uses primitives only)"
        raise ModelBuildError(msg)
    name_attr = f' name="{name}"' if name else ""
    color = f' rgba="{rgba}"' if rgba else ""
    return f'<geom{name_attr} class="{cls}" {shape} {_pose_attrs(origin)}{color}/>'


def _inertial_xml(link: yourdfpy.Link) -> str:
    if link.inertial is None or link.inertial.mass is None:
        return ""
    i = np.asarray(link.inertial.inertia)
    origin = link.inertial.origin
    tf = np.eye(4) if origin is None else origin
    i = tf[:3, :3] @ i @ tf[:3, :3].T  # the tensor in the link frame (MuJoCo: pos + tensor)
    full = f"{i[0, 0]:.6g} {i[1, 1]:.6g} {i[2, 2]:.6g} {i[0, 1]:.6g} {i[0, 2]:.6g} {i[1, 2]:.6g}"
    return (f'<inertial pos="{_fmt(tf[:3, 3])}" mass="{link.inertial.mass:.6g}" '
            f'fullinertia="{full}"/>')


def _robot_body(urdf: yourdfpy.URDF, link_name: str, camera: StereoCameraModel | None,
                indent: int, radius_scale: tuple[float, ...] = (1.0,) * 4) -> list[str]:
    """The MJCF children of body ``link_name``: inertial, geoms, sites, child bodies."""
    pad = " " * indent
    link = urdf.link_map[link_name]
    out = [pad + _inertial_xml(link)] if link.inertial else []
    wheel = link_name in description.WHEEL_LINKS
    for k, visual in enumerate(link.visuals):
        rgba = None
        if visual.material is not None and visual.material.name in urdf._material_map:
            color = urdf._material_map[visual.material.name].color
            if color is not None:
                rgba = _fmt(color.rgba)
        out.append(pad + _geom_xml(visual.geometry, visual.origin, "visual", rgba,
                                   f"{link_name}_visual{k}"))
    for k, collision in enumerate(link.collisions):
        cls = "wheel" if wheel else "chassis"
        scale = radius_scale[description.WHEEL_LINKS.index(link_name)] if wheel else 1.0
        out.append(pad + _geom_xml(collision.geometry, collision.origin, cls, None,
                                   f"{link_name}_collision{k}", scale))
    if link_name == "imu_link":
        out.append(pad + '<site name="imu" size="0.01"/>')
    if link_name == "base_link":
        out.append(pad + '<site name="base" size="0.01"/>')
    if camera is not None and link_name in ("left_camera_link", "right_camera_link"):
        side = link_name.split("_")[0]
        w, h = camera.width_px, camera.height_px
        # MuJoCo pixel (i) spans [i, i+1]; ROS pixel centres sit on integers: shift by 0.5.
        ppx = w / 2 - (camera.cu_px + 0.5)
        ppy = h / 2 - (camera.cv_px + 0.5)
        out.append(pad + f'<camera name="{side}_camera" pos="0 0 0" xyaxes="0 -1 0 0 0 1" '
                   f'resolution="{w} {h}" focalpixel="{camera.f_px:.6g} {camera.f_px:.6g}" '
                   f'principalpixel="{ppx:.6g} {ppy:.6g}" sensorsize="{w * 1e-5:.6g} '
                   f'{h * 1e-5:.6g}"/>')
    for joint in urdf.robot.joints:
        if joint.parent != link_name:
            continue
        out.append(pad + f'<body name="{joint.child}" {_pose_attrs(joint.origin)}>')
        if joint.type in ("revolute", "continuous"):
            limited = joint.type == "revolute"
            rng = f' range="{joint.limit.lower:.6g} {joint.limit.upper:.6g}"' if limited else ""
            cls = "steer" if joint.name in description.STEER_JOINTS else "drive"
            out.append(pad + f'  <joint name="{joint.name}" class="{cls}" type="hinge" '
                       f'axis="{_fmt(joint.axis)}" limited="{str(limited).lower()}"{rng}/>')
        elif joint.type != "fixed":
            msg = f"joint {joint.name!r} of type {joint.type!r} is not supported"
            raise ModelBuildError(msg)
        out += _robot_body(urdf, joint.child, camera, indent + 2, radius_scale)
        out.append(pad + "</body>")
    return out


#: Visual height field grid, m: coarser than the collision grid (0.1 m) so that rendering
#: costs about what the plane did; the bumps it smooths out are millimetres high.
VISUAL_HFIELD_GRID_M = 0.4
#: Trunks and posts reach this far below the local ground (no gap where the ground dips).
_SINK_M = 0.1


@dataclass(frozen=True)
class HFieldSpec:
    """A height field to fill after compiling: MuJoCo name, grid (nrow, ncol) and the
    normalised [0, 1] data the physics writes into ``hfield_data``."""

    name: str
    nrow: int
    ncol: int
    data: NDArray[np.float32]


def height_fields(world: World) -> list[HFieldSpec]:
    """The collision and visual height fields of ``world`` (none for a flat plane)."""
    t = world.terrain
    if t is None or not t.params.rough:
        return []
    h = t.heights_m
    lo, span = float(h.min()), max(float(np.ptp(h)), 1e-6)
    step = max(1, round(VISUAL_HFIELD_GRID_M / t.grid_m))
    nr, nc = h.shape
    rows = np.unique(np.r_[np.arange(0, nr, step), nr - 1])
    cols = np.unique(np.r_[np.arange(0, nc, step), nc - 1])
    vis = h[np.ix_(rows, cols)]
    if not (np.allclose(np.diff(rows), step) and np.allclose(np.diff(cols), step)):
        # the last row/column fall off the coarse grid: resample it evenly instead
        ys = np.linspace(0, nr - 1, len(rows))
        xs = np.linspace(0, nc - 1, len(cols))
        vis = np.array([np.interp(xs, np.arange(nc), h[round(y)]) for y in ys])
    norm = ((h - lo) / span).astype(np.float32)
    vis_norm = ((vis - lo) / span).astype(np.float32)
    return [HFieldSpec("terrain", nr, nc, norm),
            HFieldSpec("terrain_visual", vis.shape[0], vis.shape[1], vis_norm)]


def _hfield_assets(world: World) -> list[str]:
    t = world.terrain
    if t is None or not t.params.rough:
        return []
    x0, x1, y0, y1 = t.extent_m
    span = max(float(np.ptp(t.heights_m)), 1e-6)
    return [f'    <hfield name="{spec.name}" nrow="{spec.nrow}" ncol="{spec.ncol}" '
            f'size="{(x1 - x0) / 2:.6g} {(y1 - y0) / 2:.6g} {span:.6g} 0.2"/>'
            for spec in height_fields(world)]


def _ground_z(world: World, x_m: float, y_m: float) -> float:
    t = world.terrain
    if t is None or not t.params.rough:
        return 0.0
    return float(t.height_at(x_m, y_m))


def _world_xml(world: World) -> list[str]:
    cx, cy = world.ground_center_m
    hx, hy = world.ground_half_m
    t = world.terrain
    if t is not None and t.params.rough:
        x0, x1, y0, y1 = t.extent_m
        pos = f'{(x0 + x1) / 2:.6g} {(y0 + y1) / 2:.6g} {float(t.heights_m.min()):.6g}'
        # collision at the full grid (hidden group 3); a coarser copy is what cameras see
        out = [f'<geom name="ground" type="hfield" hfield="terrain" pos="{pos}" '
               'class="terrain" group="3"/>',
               f'<geom name="ground_visual" type="hfield" hfield="terrain_visual" pos="{pos}" '
               'material="ground" class="foliage" group="0"/>']
    else:
        # the third size is the grid MuJoCo tessellates the plane into for per-vertex
        # lighting: at 0.1 m software GL spent a quarter of an HD720 render on its thousands
        # of quads; at 2 m the image differs by at most 2 grey levels (docs/sim.md)
        out = [f'<geom name="ground" type="plane" pos="{cx:.6g} {cy:.6g} 0" '
               f'size="{hx:.6g} {hy:.6g} 2" material="ground" class="terrain"/>']
    sink = _SINK_M if world.terrain is not None and world.terrain.params.rough else 0.0
    for k, tree in enumerate(world.trees):
        z = _ground_z(world, tree.x_m, tree.y_m)
        zc = (tree.trunk_height_m + sink) / 2
        out.append(f'<geom name="trunk{k}" class="terrain" type="cylinder" material="bark" '
                   f'pos="{tree.x_m:.4f} {tree.y_m:.4f} {z - sink + zc:.4f}" '
                   f'size="{tree.trunk_radius_m:.4f} {zc:.4f}"/>')
        r = tree.canopy_radius_m
        out.append(f'<geom name="canopy{k}" class="foliage" type="ellipsoid" material="leaves" '
                   f'pos="{tree.x_m:.4f} {tree.y_m:.4f} {z + tree.trunk_height_m + 0.7 * r:.4f}" '
                   f'size="{r:.4f} {r:.4f} {1.1 * r:.4f}"/>')
    for k, (x, y) in enumerate(world.posts):
        z = _ground_z(world, x, y)
        zs = (f"{z - sink / 2 + 0.6:.4f}" if sink else "0.6",
              f"{0.6 + sink / 2:.4f}" if sink else "0.6")
        out.append(f'<geom name="post{k}" class="terrain" type="box" material="bark" '
                   f'pos="{x:.4f} {y:.4f} {zs[0]}" size="0.05 0.05 {zs[1]}"/>')
    return out


def _wheel_priority(world: World) -> str:
    """With a friction map the wheels' friction (set per tick to the ground's μ under each
    wheel) wins every contact: MuJoCo uses the higher-priority geom's friction."""
    return ' priority="1"' if world.terrain is not None and world.terrain.params.patchy else ""


def build_mjcf(world: World, camera: StereoCameraModel | None = None,
               actuators: ActuatorParams | None = None,
               spawn_xy_yaw: tuple[float, float, float] = (0.0, 0.0, 0.0),
               ) -> tuple[str, dict[str, bytes]]:
    """MJCF text and its asset files (textures) for MARIO in ``world``.

    ``camera`` adds the stereo pair with those intrinsics (None: no cameras).
    """
    urdf = description.load_urdf()
    desc = description.describe()
    act = actuators or ActuatorParams()
    assets = {
        "ground.png": textures.ground_png(world.texture_seed),
        "bark.png": textures.bark_png(world.texture_seed),
        "leaves.png": textures.leaves_png(world.texture_seed),
    }
    hx, hy = world.ground_half_m
    offw, offh = (camera.width_px, camera.height_px) if camera else (640, 480)
    lim = desc.steer_limits[0]
    wlim = desc.wheel_limits[0]
    x0, y0, yaw0 = spawn_xy_yaw
    c0, s0 = np.cos(yaw0), np.sin(yaw0)
    under = [_ground_z(world, x0 + c0 * wx - s0 * wy, y0 + s0 * wx + c0 * wy)
             for wx, wy in desc.wheel_xy_m]
    grow = desc.wheel_radius_m * (max(act.wheel_radius_scale) - 1.0)
    z0 = desc.axle_height_m + 0.003 + max(under) + max(grow, 0.0)
    quat0 = f"{np.cos(yaw0 / 2):.6g} 0 0 {np.sin(yaw0 / 2):.6g}"
    lines = [
        '<mujoco model="mario">',
        '  <compiler angle="radian" autolimits="true"/>',
        # Euler, not implicitfast: the implicit step integrates the wheel servo's damping
        # with a mass matrix the contact solve did not use, so the rims slid under the
        # chassis (a spot turn out-ran its wheels by 0.041 rad/s; docs/sim.md)
        f'  <option timestep="{PHYSICS_TIMESTEP_S}" integrator="Euler" cone="elliptic" '
        'iterations="20" ls_iterations="10"/>',
        f'  <visual><global offwidth="{offw}" offheight="{offh}"/>'
        # 12 slices: software GL renders 4x faster than MuJoCo's default 28, still round
        '<quality shadowsize="2048" numslices="12" numstacks="6"/>'
        '<headlight ambient="0.25 0.25 0.25" diffuse="0.2 0.2 0.2" '
        'specular="0 0 0"/></visual>',
        "  <asset>",
        '    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.9" '
        'rgb2="0.95 0.95 1.0" width="256" height="256"/>',
        '    <texture name="ground" type="2d" file="ground.png"/>',
        '    <texture name="bark" type="2d" file="bark.png"/>',
        '    <texture name="leaves" type="2d" file="leaves.png"/>',
        f'    <material name="ground" texture="ground" texrepeat="{hx / 2:.4g} {hy / 2:.4g}"/>',
        '    <material name="bark" texture="bark" texrepeat="1 3"/>',
        '    <material name="leaves" texture="leaves" texrepeat="2 2"/>',
        *_hfield_assets(world),
        "  </asset>",
        "  <default>",
        '    <default class="visual"><geom contype="0" conaffinity="0" group="1" '
        'density="0"/></default>',
        '    <default class="chassis"><geom contype="2" conaffinity="1" group="3" '
        'density="0"/></default>',
        f'    <default class="wheel"><geom contype="2" conaffinity="1" group="3" density="0" '
        f'condim="4" friction="{_fmt(act.wheel_friction)}" '
        f'solref="{_fmt(act.wheel_solref)}"{_wheel_priority(world)}/></default>',
        '    <default class="terrain"><geom contype="1" conaffinity="1" group="0" '
        'friction="0.9 0.01 0.001"/></default>',
        '    <default class="foliage"><geom contype="0" conaffinity="0" group="1"/></default>',
        f'    <default class="steer"><joint damping="{act.servo_damping_nms}" '
        f'armature="{act.servo_armature_kgm2}"/></default>',
        f'    <default class="drive"><joint damping="0.01" '
        f'armature="{act.wheel_armature_kgm2}"/></default>',
        "  </default>",
        "  <worldbody>",
        '    <light name="sun" directional="true" castshadow="false" pos="0 0 30" '
        'dir="-0.4 -0.3 -1" diffuse="0.8 0.78 0.7" specular="0.1 0.1 0.1"/>',
        '    <light name="fill" directional="true" castshadow="false" pos="0 0 30" '
        'dir="0.5 0.4 -0.6" diffuse="0.25 0.27 0.3"/>',
        *("    " + line for line in _world_xml(world)),
        f'    <body name="base_link" pos="{x0:.6g} {y0:.6g} {z0:.6g}" quat="{quat0}">',
        '      <freejoint name="base_free"/>',
        *_robot_body(urdf, "base_link", camera, 6, act.wheel_radius_scale),
        "    </body>",
        "  </worldbody>",
        "  <actuator>",
    ]
    for name in description.STEER_JOINTS:
        lines.append(f'    <position name="{name}" joint="{name}" kp="{act.servo_kp_nm_per_rad}" '
                     f'kv="{act.servo_kv_nms_per_rad}" '
                     f'forcerange="{-lim.effort_nm:.6g} {lim.effort_nm:.6g}" '
                     f'ctrlrange="{lim.lower_rad:.6g} {lim.upper_rad:.6g}"/>')
    for name in description.WHEEL_JOINTS:
        limits = (f'forcerange="{-wlim.effort_nm:.6g} {wlim.effort_nm:.6g}" '
                  f'ctrlrange="{-wlim.velocity_rad_s:.6g} {wlim.velocity_rad_s:.6g}"')
        if act.motor_lag_s > 0:  # the speed loop's set point reaches the motor with a lag
            kv = act.wheel_kv_nms
            lines.append(f'    <general name="{name}" joint="{name}" dyntype="filter" '
                         f'dynprm="{act.motor_lag_s:.6g}" gainprm="{kv}" biastype="affine" '
                         f'biasprm="0 0 {-kv}" {limits}/>')
        else:
            lines.append(f'    <velocity name="{name}" joint="{name}" kv="{act.wheel_kv_nms}" '
                         f'{limits}/>')
    lines += [
        "  </actuator>",
        "  <sensor>",
        '    <gyro name="imu_gyro" site="imu"/>',
        '    <accelerometer name="imu_accel" site="imu"/>',
        '    <framequat name="imu_quat" objtype="site" objname="imu"/>',
        "  </sensor>",
        "</mujoco>",
    ]
    return "\n".join(lines) + "\n", assets
