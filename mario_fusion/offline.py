"""Run the filter over recorded measurements, sampled like the node publishes. Pure.

API (what bag evaluation calls)::

    from mario_fusion.config import parse_params, load_params_file
    from mario_fusion.offline import run_filter

    config = parse_params(load_params_file("mario_fusion/config/wo_imu.yaml"))
    times_s, states, covariances = run_filter(config, records)

``records`` is an iterable of :class:`~mario_fusion.measurements.OdometryMeasurement`,
:class:`~mario_fusion.measurements.ImuMeasurement`,
:class:`~mario_fusion.measurements.PoseMeasurement` or
:class:`~mario_fusion.measurements.TwistMeasurement`, in arrival order (normally
stamp order; :func:`mario_fusion.bag_records.records_from_bag` yields them from a bag).
A record arrives at ``received_s`` if set, else at its stamp. The runner replays the
node's timer: ticks every 1/``frequency`` s from the first arrival; at each tick it calls
:meth:`FusionCore.update` with the tick time and samples the estimate, after the last
record one final update at the last arrival time. It returns

* ``times_s`` (N,): the estimate's stamp at each sample (the node's header stamp: the time
  of the last fused measurement, or the tick time after a sensor timeout prediction; it
  repeats when no measurement arrived between two ticks, as the node's does),
* ``states`` (N, 15): [x y z roll pitch yaw vx vy vz vroll vpitch vyaw ax ay az],
* ``covariances`` (N, 15, 15).

Samples before the filter is initialised are omitted. Pass ``core`` to inspect counters
(``core.stats``) afterwards.

:func:`output_records` turns the samples into the odometry records another filter would
receive from the node's topic (a chain of filters, e.g. the thesis's Filtered stage feeding
SVO + WO + IMU), with the same fields the node publishes.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
from numpy.typing import NDArray

from mario_fusion.config import FusionConfig
from mario_fusion.ekf import STATE_SIZE, VROLL, VX
from mario_fusion.fusion import FilterOutput, FusionCore
from mario_fusion.geometry import quaternion_from_rpy
from mario_fusion.measurements import AnyMeasurement, OdometryMeasurement


def run_filter(config: FusionConfig, measurements: Iterable[AnyMeasurement],
               core: FusionCore | None = None, tick_times_s: list[float] | None = None
               ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Filter ``measurements``: (times_s (N,), states (N, 15), covariances (N, 15, 15)).

    ``tick_times_s``, when given, gets each sample's tick time appended: when the node
    would have published it (a subscriber's arrival time)."""
    core = core if core is not None else FusionCore(config)
    period = 1.0 / config.frequency_hz
    times: list[float] = []
    states: list[NDArray[np.float64]] = []
    covs: list[NDArray[np.float64]] = []
    next_tick = math.nan
    last_arrival = math.nan

    def sample(out: FilterOutput | None, tick_s: float) -> None:
        if out is not None:
            times.append(out.stamp_s)
            states.append(out.state)
            covs.append(out.covariance)
            if tick_times_s is not None:
                tick_times_s.append(tick_s)

    for record in measurements:
        arrival = record.received_s if record.received_s is not None else record.stamp_s
        if math.isnan(next_tick):
            next_tick = arrival
        while next_tick < arrival:
            sample(core.update(next_tick), next_tick)
            next_tick += period
        core.add(record)
        last_arrival = arrival if math.isnan(last_arrival) else max(last_arrival, arrival)
    if not math.isnan(last_arrival):
        last_tick = max(last_arrival, next_tick - period)
        sample(core.update(last_tick), last_tick)
    if not times:
        return np.zeros(0), np.zeros((0, STATE_SIZE)), np.zeros((0, STATE_SIZE, STATE_SIZE))
    return np.array(times), np.array(states), np.array(covs)


def output_records(config: FusionConfig, sensor: str, times_s: NDArray[np.float64],
                   states: NDArray[np.float64], covariances: NDArray[np.float64],
                   received_s: Iterable[float] | None = None) -> list[OdometryMeasurement]:
    """:func:`run_filter`'s samples as the nav_msgs/Odometry the node publishes, one record
    each (``sensor``'s, arriving at ``received_s``, e.g. run_filter's tick times, else at
    its stamp): pose in the world frame with the state's pose covariance, twist in
    base_link with the state's velocity covariance
    (:func:`mario_fusion.ros_conversions.filtered_odometry_to_ros`, field for field)."""
    out = []
    arrivals = list(received_s) if received_s is not None else [None] * len(times_s)
    for t, s, P, arrival in zip(times_s, states, covariances, arrivals, strict=True):
        out.append(OdometryMeasurement(
            sensor, float(t), config.world_frame, config.base_link_frame_output,
            position_m=s[0:3].copy(), orientation_xyzw=quaternion_from_rpy(s[3], s[4], s[5]),
            pose_covariance=P[0:6, 0:6].copy(), linear_velocity_mps=s[VX:VX + 3].copy(),
            angular_velocity_radps=s[VROLL:VROLL + 3].copy(),
            twist_covariance=P[VX:VX + 6, VX:VX + 6].copy(), received_s=arrival))
    return out
