"""navsat_transform + the filter over recorded data, as the two nodes would run it. Pure.

:func:`run_filter_with_gps` replays :func:`mario_fusion.offline.run_filter`'s timer with one
addition: each :class:`~mario_fusion.navsat.GpsFix` goes through a
:class:`~mario_fusion.navsat.NavsatTransform` fed with the filter's latest output (its yaw,
and its pose for the datum, as navsat_transform's ``odometry/filtered`` input) and becomes an
:class:`~mario_fusion.measurements.OdometryMeasurement` for ``gps_sensor`` (``/odometry/gps``).
Bad fixes are refused and counted exactly as the node refuses them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mario_fusion.bag_records import record_from_message
from mario_fusion.config import FusionConfig
from mario_fusion.errors import MeasurementError
from mario_fusion.fusion import FusionCore
from mario_fusion.measurements import AnyMeasurement, OdometryMeasurement
from mario_fusion.navsat import GpsFix, NavsatConfig, NavsatTransform, heading_from_imu_yaw


def fix_from_message(msg: Any) -> GpsFix:
    """A deserialised NavSatFix (rosbags or rclpy) → :class:`GpsFix`."""
    h = msg.header
    return GpsFix(stamp_s=float(h.stamp.sec) + 1e-9 * float(h.stamp.nanosec),
                  status=int(msg.status.status), latitude_deg=float(msg.latitude),
                  longitude_deg=float(msg.longitude), altitude_m=float(msg.altitude),
                  covariance_enu=np.asarray(msg.position_covariance,
                                            dtype=np.float64).reshape(3, 3),
                  covariance_type=int(msg.position_covariance_type), frame_id=h.frame_id)


def records_and_fixes_from_bag(path: str | Path, config: FusionConfig, fix_topic: str
                               ) -> Iterator[tuple[float, AnyMeasurement | GpsFix]]:
    """(arrival s, record or fix) in bag order for the config's sources and ``fix_topic``."""
    from rosbags.highlevel import AnyReader

    reader = AnyReader([Path(path)])
    reader.open()
    try:
        by_topic = {c.topic: [s for s in config.sensors
                              if s.topic.lstrip("/") == c.topic.lstrip("/")]
                    for c in reader.connections}
        conns = [c for c in reader.connections if by_topic[c.topic] or c.topic == fix_topic]
        for conn, t_ns, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            t = t_ns * 1e-9
            if conn.topic == fix_topic:
                yield t, fix_from_message(msg)
                continue
            for s in by_topic[conn.topic]:
                yield t, record_from_message(s.kind, s.name, msg, received_s=t)
    finally:
        reader.close()


def run_filter_with_gps(config: FusionConfig, navsat: NavsatConfig,
                        stream: Iterable[tuple[float, AnyMeasurement | GpsFix]],
                        gps_sensor: str | None, core: FusionCore | None = None
                        ) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                   NDArray[np.float64], dict[str, Any]]:
    """(times (N,), states (N, 15), gps positions (K, 3: t, x, y), info) for ``stream``.

    ``gps_sensor`` None runs the filter without GPS but still converts the fixes (with the
    same datum rule) so both tracks can be compared with them.
    """
    core = core if core is not None else FusionCore(config)
    nav = NavsatTransform(navsat)
    period = 1.0 / config.frequency_hz
    times: list[float] = []
    states: list[NDArray[np.float64]] = []
    gps_xy: list[tuple[float, float, float]] = []
    refused: dict[str, int] = {}
    first_fix_s = math.nan
    next_tick = math.nan
    for arrival, item in stream:
        if math.isnan(next_tick):
            next_tick = arrival
        while next_tick < arrival:
            out = core.update(next_tick)
            if out is not None:
                times.append(out.stamp_s)
                states.append(out.state)
            next_tick += period
        if not isinstance(item, GpsFix):
            core.add(item)
            continue
        out = core.output()
        if out is None:
            continue
        yaw = float(out.state[5])
        try:
            if not nav.ready:
                first_fix_s = item.stamp_s if math.isnan(first_fix_s) else first_fix_s
                if item.stamp_s - first_fix_s < navsat.delay_s:
                    continue
                nav.set_datum(item, heading_from_imu_yaw(yaw, navsat), out.state[0:3], yaw)
            g = nav.to_world(item, yaw)
        except MeasurementError as err:
            refused[err.reason] = refused.get(err.reason, 0) + 1
            continue
        gps_xy.append((g.stamp_s, float(g.position_m[0]), float(g.position_m[1])))
        if gps_sensor is not None:
            cov6 = np.eye(6) * 1e6
            cov6[:3, :3] = g.covariance
            core.add(OdometryMeasurement(gps_sensor, g.stamp_s, config.world_frame,
                                         config.base_link_frame, g.position_m,
                                         pose_covariance=cov6, received_s=arrival))
    info = {"refused": refused, "datum_time_s": nav.datum_time_s}
    return np.array(times), np.array(states), np.array(gps_xy).reshape(-1, 3), info


def _at(t: NDArray[np.float64], s: NDArray[np.float64], q: NDArray[np.float64]
        ) -> NDArray[np.float64]:
    return np.stack([np.interp(q, t, s[:, 0]), np.interp(q, t, s[:, 1])], axis=1)


def rigid_fit_2d(a: NDArray[np.float64], b: NDArray[np.float64]
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Rotation R (2, 2) and translation t (2,) minimising Σ‖R a + t − b‖² (Kabsch)."""
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    u, _, vt = np.linalg.svd((a - ca).T @ (b - cb))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1.0, d]) @ u.T
    return r, cb - r @ ca


def track_vs_fixes(times: NDArray[np.float64], states: NDArray[np.float64],
                   gps_xy: NDArray[np.float64]) -> dict[str, float]:
    """2-D distances of a track to the converted fixes: as is and after a rigid alignment."""
    q = gps_xy[:, 0]
    keep = (q >= times[0]) & (q <= times[-1])
    q, fixes = q[keep], gps_xy[keep, 1:3]
    track = _at(times, states, q)
    e = np.linalg.norm(track - fixes, axis=1)
    r, t = rigid_fit_2d(track, fixes)
    ea = np.linalg.norm(track @ r.T + t - fixes, axis=1)
    return {"rms_m": float(np.sqrt(np.mean(e ** 2))), "max_m": float(e.max()),
            "final_m": float(e[-1]), "aligned_rms_m": float(np.sqrt(np.mean(ea ** 2))),
            "aligned_max_m": float(ea.max())}


def heading_offset_rad(times: NDArray[np.float64], states: NDArray[np.float64],
                       gps_xy: NDArray[np.float64], window_s: float = 60.0) -> float:
    """The yaw_offset that turns the filter's heading into ENU: the rotation that aligns the
    track's first ``window_s`` with the fixes (heading from the GPS course, a calibration)."""
    q = gps_xy[:, 0]
    keep = (q >= times[0]) & (q <= min(times[-1], q[0] + window_s))
    r, _ = rigid_fit_2d(_at(times, states, q[keep]), gps_xy[keep, 1:3])
    return math.atan2(r[1, 0], r[0, 0])
