"""Measurement records from a ROS 1 or ROS 2 bag (rosbags), for the offline runner. Pure (no rclpy).

Each message on a topic that the config subscribes becomes the record of that source;
other topics are skipped. Records come in bag order (receive time), with ``received_s`` set
to the bag's receive time so latency replays as it happened.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from mario_fusion.config import FusionConfig, SensorKind
from mario_fusion.errors import FusionError
from mario_fusion.measurements import (
    AnyMeasurement,
    ImuMeasurement,
    OdometryMeasurement,
    PoseMeasurement,
    TwistMeasurement,
)


def _stamp(header: Any) -> float:
    return float(header.stamp.sec) + 1e-9 * float(header.stamp.nanosec)


def _vec(v: Any) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=np.float64)


def _quat(q: Any) -> np.ndarray:
    return np.array([q.x, q.y, q.z, q.w], dtype=np.float64)


def record_from_message(kind: SensorKind, sensor: str, msg: Any,
                        received_s: float | None = None) -> AnyMeasurement:
    """The record of a deserialised message (rosbags or rclpy objects have the same fields)."""
    h = msg.header
    if kind == SensorKind.ODOM:
        return OdometryMeasurement(
            sensor=sensor, stamp_s=_stamp(h), frame_id=h.frame_id,
            child_frame_id=msg.child_frame_id, position_m=_vec(msg.pose.pose.position),
            orientation_xyzw=_quat(msg.pose.pose.orientation),
            pose_covariance=np.asarray(msg.pose.covariance, dtype=np.float64).reshape(6, 6),
            linear_velocity_mps=_vec(msg.twist.twist.linear),
            angular_velocity_radps=_vec(msg.twist.twist.angular),
            twist_covariance=np.asarray(msg.twist.covariance, dtype=np.float64).reshape(6, 6),
            received_s=received_s)
    if kind == SensorKind.IMU:
        return ImuMeasurement(
            sensor=sensor, stamp_s=_stamp(h), frame_id=h.frame_id,
            orientation_xyzw=_quat(msg.orientation),
            orientation_covariance=np.asarray(msg.orientation_covariance,
                                              dtype=np.float64).reshape(3, 3),
            angular_velocity_radps=_vec(msg.angular_velocity),
            angular_velocity_covariance=np.asarray(msg.angular_velocity_covariance,
                                                   dtype=np.float64).reshape(3, 3),
            linear_acceleration_mps2=_vec(msg.linear_acceleration),
            linear_acceleration_covariance=np.asarray(msg.linear_acceleration_covariance,
                                                      dtype=np.float64).reshape(3, 3),
            received_s=received_s)
    if kind == SensorKind.POSE:
        return PoseMeasurement(
            sensor=sensor, stamp_s=_stamp(h), frame_id=h.frame_id,
            position_m=_vec(msg.pose.pose.position),
            orientation_xyzw=_quat(msg.pose.pose.orientation),
            covariance=np.asarray(msg.pose.covariance, dtype=np.float64).reshape(6, 6),
            received_s=received_s)
    return TwistMeasurement(
        sensor=sensor, stamp_s=_stamp(h), frame_id=h.frame_id,
        linear_velocity_mps=_vec(msg.twist.twist.linear),
        angular_velocity_radps=_vec(msg.twist.twist.angular),
        covariance=np.asarray(msg.twist.covariance, dtype=np.float64).reshape(6, 6),
        received_s=received_s)


def records_from_bag(path: str | Path, config: FusionConfig) -> Iterator[AnyMeasurement]:
    """Records for every configured source's messages in the bag at ``path``."""
    from rosbags.highlevel import AnyReader  # local: only bag reading needs it

    try:
        reader = AnyReader([Path(path)])
        reader.open()
    except Exception as err:  # rosbags raises several reader errors
        msg = f"could not open bag {path}: {err}"
        raise FusionError(msg) from None
    try:
        by_topic = {}
        for conn in reader.connections:
            sensors = [s for s in config.sensors if s.topic.lstrip("/") == conn.topic.lstrip("/")]
            if sensors:
                by_topic[conn.topic] = sensors
        conns = [c for c in reader.connections if c.topic in by_topic]
        for conn, t_ns, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            for s in by_topic[conn.topic]:
                yield record_from_message(s.kind, s.name, msg, received_s=t_ns * 1e-9)
    finally:
        reader.close()


def at_stamps(records: Iterable[AnyMeasurement]) -> list[AnyMeasurement]:
    """``records`` in stamp order, each arriving at its stamp (``received_s`` None).

    How the node in a lockstep drive saw them: a bag recorded under load has receive times
    seconds behind the stamps, which the drive's filter never saw.
    """
    return sorted((dataclasses.replace(r, received_s=None) for r in records),
                  key=lambda r: r.stamp_s)
