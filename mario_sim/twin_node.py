"""The twin node: MuJoCo MARIO behind the same topics as the hardware driver.

Subscribes /joint_commands; publishes /joint_states, /imu/data, /ground_truth/odom,
/gps/fix, /clock and, with a camera preset, the rectified stereo pair with
camera_info. The twin is the clock: it runs as fast as it can
(``real_time_factor: 0``) or paced (``1.0`` = wall time).
"""

from __future__ import annotations

import sys
import time
from dataclasses import fields

import cv2
import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from rclpy._rclpy_pybind11 import RCLError
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, Imu, JointState, NavSatFix

from mario_sim import ros_conversions as conv
from mario_sim.conditions import CONDITION_FIELDS
from mario_sim.errors import LockstepStalledError, SimConfigError
from mario_sim.twin import Twin, TwinParams

_RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
# Commands: only the newest matters. A deeper queue, drained one message per tick, made
# the twin act on commands several periods old (50 ms of lag in velocity tracking).
_LATEST = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)


class TwinNode(Node):
    """Thin shell around :class:`mario_sim.twin.Twin`."""

    def __init__(self) -> None:
        # No parameter services: the twin reads its parameters once, and the services' wait
        # set entries made every spin of the hot loop several times slower.
        super().__init__("mario_twin", start_parameter_services=False)
        defaults = TwinParams()
        names = [f.name for f in fields(TwinParams) if f.name != "condition_overrides"]
        # dynamic typing: a YAML 0 for a double is taken (TwinParams.from_mapping types it)
        dyn = ParameterDescriptor(dynamic_typing=True)
        for name in names:
            self.declare_parameter(name, getattr(defaults, name), dyn)
        for name in CONDITION_FIELDS:  # NaN: the preset's value
            self.declare_parameter(name, float("nan"), dyn)
        self.declare_parameter("wait_for_commands_s", 0.0, dyn)
        # with wait_for_commands_s: also hold until this many nodes listen to ground truth
        # (a drive's route follower and its recorder), so nobody misses the start
        self.declare_parameter("wait_for_listeners", 0)
        # also hold until each TOPIC has N subscribers ("TOPIC:N"): fusion, VO, a recorder
        self.declare_parameter("wait_for_subscribers", [""])
        self.declare_parameter("lockstep", False)
        self.declare_parameter("lockstep_topics", ["/joint_commands:0.04"])
        self.declare_parameter("lockstep_max_wait_s", 2.0, dyn)
        # a stream that lapses (silent past lockstep_max_wait_s) more than this many times,
        # with fewer than 100 answers between lapses, stops the twin with an error instead of
        # crawling on (0: never)
        self.declare_parameter("lockstep_max_lapses", 0)
        # a stereo pair VO has not answered after this many wall seconds is sent again (a
        # best-effort image is lost to a reader that has not matched the twin yet); 0: never
        self.declare_parameter("lockstep_resend_after_s", 1.0, dyn)
        # one stereo pair written as a PNG (left | right) once sim time passes save_frame_at_s
        self.declare_parameter("save_frame_path", "")
        self.declare_parameter("save_frame_at_s", 5.0, dyn)
        values = {n: self.get_parameter(n).value for n in (*names, *CONDITION_FIELDS)}
        self.params = TwinParams.from_mapping(values)
        self.wait_for_commands_s = float(self.get_parameter("wait_for_commands_s").value)
        self.wait_for_listeners = int(self.get_parameter("wait_for_listeners").value)
        self.wait_for_subscribers = parse_topic_counts(
            [i for i in self.get_parameter("wait_for_subscribers").value if i])
        self.lockstep = bool(self.get_parameter("lockstep").value)
        self.lockstep_leads = parse_lockstep_topics(
            list(self.get_parameter("lockstep_topics").value))
        self.lockstep_max_wait_s = float(self.get_parameter("lockstep_max_wait_s").value)
        self.lockstep_max_lapses = int(self.get_parameter("lockstep_max_lapses").value)
        self.lockstep_resend_after_s = float(
            self.get_parameter("lockstep_resend_after_s").value)
        #: how often each lockstep stream lapsed since it last answered _LAPSE_FORGIVEN times
        #: in a row (a lapse under a load burst is forgiven; a stream losing samples is not)
        self.lockstep_lapses: dict[str, int] = {}
        self._answers_since_lapse: dict[str, int] = {}
        self.save_frame_path = str(self.get_parameter("save_frame_path").value)
        self.save_frame_at_s = float(self.get_parameter("save_frame_at_s").value)
        #: sim time each lockstep topic was last heard; None = not yet / lapsed
        self.last_heard_s: dict[str, float | None] = dict.fromkeys(
            self.lockstep_leads)
        self.twin = Twin(self.params)
        sensor = qos_profile_sensor_data
        self._pub_joints = self.create_publisher(JointState, "/joint_states", sensor)
        self._pub_imu = self.create_publisher(Imu, "/imu/data", qos_profile_sensor_data)
        self._pub_gt = self.create_publisher(Odometry, "/ground_truth/odom", _RELIABLE)
        self._pub_gps = self.create_publisher(NavSatFix, "/gps/fix", qos_profile_sensor_data)
        self._pub_clock = self.create_publisher(Clock, "/clock", 10)
        if self.twin.camera is not None:
            self._pub_img = {s: self.create_publisher(Image, f"/stereo/{s}/image_rect",
                                                      qos_profile_sensor_data)
                             for s in ("left", "right")}
            self._pub_info = {s: self.create_publisher(CameraInfo, f"/stereo/{s}/camera_info",
                                                       qos_profile_sensor_data)
                              for s in ("left", "right")}
        self._subs = [self.create_subscription(JointState, "/joint_commands", self._on_command,
                                               _LATEST)]
        if self.lockstep:
            for topic in self.lockstep_leads:
                if topic != "/joint_commands":
                    self._subs.append(self.create_subscription(
                        _LOCKSTEP_TYPES[topic], topic, lambda m, t=topic: self._heard(t, m),
                        _LATEST))
        self._refused = 0
        self.get_logger().info(
            f"twin up: world={self.params.world} conditions={self.params.conditions} "
            f"seed={self.params.seed} camera={self.params.camera} "
            f"rtf={'max' if self.params.real_time_factor == 0 else self.params.real_time_factor}")

    # Endpoints without rclpy's default QoS-event handlers (the "incompatible QoS / type"
    # warnings; the other endpoint of a mismatch still logs its own). Each endpoint's two
    # handlers are waitables that every executor wait walks in Python: with the twin's dozen
    # endpoints a wait cost ~0.8 ms of CPU against ~0.3 ms without, on the lockstep's
    # critical path (docs/sim.md, *Waits, waitables and a listener that batches*).
    def create_publisher(self, *args, **kwargs):
        kwargs.setdefault("event_callbacks", PublisherEventCallbacks(use_default_callbacks=False))
        return super().create_publisher(*args, **kwargs)

    def create_subscription(self, *args, **kwargs):
        kwargs.setdefault("event_callbacks",
                          SubscriptionEventCallbacks(use_default_callbacks=False))
        return super().create_subscription(*args, **kwargs)

    def _on_command(self, msg: JointState) -> None:
        try:
            steer, wheel = conv.joint_commands_from_msg(msg)
        except conv.CommandError as err:
            self._refused += 1
            self.get_logger().warning(f"refused joint command: {err}",
                                      throttle_duration_sec=1.0)
            return
        self.twin.command(steer, wheel)
        self._heard("/joint_commands", msg)

    def _heard(self, topic: str, msg=None) -> None:
        """Note a lockstep stream's answer: its header stamp (the sim time the sender
        computed it for; deterministic), else the sim time it arrived (unstamped /cmd_vel)."""
        if topic in self.last_heard_s:
            self._answers_since_lapse[topic] = self._answers_since_lapse.get(topic, 0) + 1
            stamp = getattr(getattr(msg, "header", None), "stamp", None)
            if stamp is not None:
                self.last_heard_s[topic] = stamp.sec + stamp.nanosec * 1e-9
            elif isinstance(msg, DiagnosticStatus):  # VO's report names its frame's stamp
                ns = next((kv.value for kv in msg.values if kv.key == "stamp_ns"), None)
                self.last_heard_s[topic] = int(ns) * 1e-9 if ns else self.twin.time_s
            else:
                self.last_heard_s[topic] = self.twin.time_s

    def take_pending(self) -> None:
        """Run the callbacks of messages already received, without an executor wait.

        An executor's zero-timeout wait yields the CPU; on a busy machine that cost
        milliseconds per 10 ms tick. Taking from the subscriptions directly costs
        microseconds.
        """
        for sub in self._subs:
            while True:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, sub.raw)
                if taken is None:
                    break
                sub.callback(taken[0])

    def matched_subscribers(self, topic: str) -> int:
        """Subscriptions matched to the twin's own publisher of ``topic`` (else the graph's
        count). The graph can list a reader before the writer has matched it; a best-effort
        sample sent in between (the first stereo pair) is lost to that reader."""
        for pub in self.publishers:
            if pub.topic_name == topic:
                return pub.get_subscription_count()
        return self.count_subscribers(topic)

    def publish(self, out) -> None:
        """Publish what one tick produced."""
        t = out.time_s
        p = self.params
        if out.joints is not None:
            self._pub_joints.publish(conv.joint_sample_to_msg(out.joints, t))
        if out.imu is not None:
            n = self.twin.imu.noise
            self._pub_imu.publish(conv.imu_sample_to_msg(
                out.imu, t, "imu_link", n.gyro_noise_rad_s, n.accel_noise_m_s2,
                (n.attitude_noise_rad, n.attitude_noise_rad, n.yaw_noise_rad + n.yaw_error_rad)))
        if out.ground_truth is not None:
            self._pub_gt.publish(conv.base_state_to_odometry(out.ground_truth, t))
        if out.gps is not None:
            self._pub_gps.publish(conv.navsat_fix_msg(out.gps, t, "base_link",
                                                      p.gps_horizontal_noise_m,
                                                      p.gps_vertical_noise_m, out.gps_reading))
        if out.stereo is not None and self.twin.camera is not None:
            self._publish_stereo(out)
            if self.save_frame_path and t >= self.save_frame_at_s:
                self._save_frame(out.stereo)
        # /clock last: a node whose timer fires on this tick has the tick's samples already
        # (one participant's messages arrive in order), so what it computes does not depend
        # on which of the two its executor happened to see first
        if out.clock:
            if self.lockstep:
                self._wait_before_clock(out)
            self._pub_clock.publish(Clock(clock=conv.time_to_stamp(t)))
        for note in out.notes:
            self.get_logger().warning(note)

    def _publish_stereo(self, out) -> float:
        """The tick's stereo pair, each image after its camera_info; returns its stamp (s)."""
        stamp = out.stereo_time_s if out.stereo_time_s is not None else out.time_s  # capture
        for side, image in zip(("left", "right"), out.stereo, strict=True):
            frame = f"{side}_camera_optical_frame"
            self._pub_info[side].publish(conv.camera_info_msg(
                self.twin.camera, stamp, frame, right=side == "right"))
            self._pub_img[side].publish(conv.image_to_msg(image, stamp, frame))
        return stamp

    def _save_frame(self, stereo: tuple[np.ndarray, np.ndarray]) -> None:
        """Write the pair side by side (what VO saw), once."""
        path, self.save_frame_path = self.save_frame_path, ""
        pair = np.hstack(stereo)
        if pair.ndim == 3:
            pair = cv2.cvtColor(pair, cv2.COLOR_RGB2BGR)
        if cv2.imwrite(path, pair):
            self.get_logger().info(f"stereo frame at t={self.twin.time_s:.1f} s saved to {path}")
        else:
            self.get_logger().warning(f"could not write the stereo frame to {path}")

    def _wait_before_clock(self, out) -> None:
        """Lockstep, lead 0: wait for the answers to this tick's samples (wheel odometry to
        /joint_states, VO's quality report to the stereo pair) before /clock, so that a
        node whose timer fires on the tick (fusion) has them whatever the scheduling."""
        def unanswered(topic: str) -> bool:  # answers carry the stamp of what they answer
            field = _ANSWERS[topic]
            stamp = out.stereo_time_s if field == "stereo" else out.time_s
            return self.last_heard_s[topic] < stamp - 1e-6

        due = [topic for topic, lead in self.lockstep_leads.items()
               if lead <= 0 and self.last_heard_s[topic] is not None
               and getattr(out, _ANSWERS[topic]) is not None and unanswered(topic)]
        start = time.monotonic()
        deadline = start + self.lockstep_max_wait_s
        resend = self.lockstep_resend_after_s
        resend_at = start + resend if resend > 0 and out.stereo is not None else float("inf")
        while due and rclpy.ok() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.005)
            due = [t for t in due if unanswered(t)]
            if time.monotonic() >= resend_at and any(_ANSWERS[t] == "stereo" for t in due):
                # the pair (or its camera_info) is best effort, and a reader drops what a
                # writer sends before the reader has matched it: send it again. VO drops a
                # repeat of a pair it had (mario_vo.pairing), so a slow VO costs nothing.
                stamp = self._publish_stereo(out)
                self.get_logger().warning(
                    f"lockstep: resent the stereo pair of t={stamp:.3f} s, unanswered on "
                    f"{[t for t in due if _ANSWERS[t] == 'stereo']} after "
                    f"{time.monotonic() - start:.1f} s wall")
                resend_at = time.monotonic() + resend
        for topic in due:
            self.lapse(topic)

    def lapse(self, topic: str) -> None:
        """A lockstep stream stayed silent past the wait: stop waiting for it, say so, and
        stop the twin (:class:`LockstepStalledError`) once it has done so too often."""
        self.last_heard_s[topic] = None
        if self._answers_since_lapse.get(topic, 0) >= _LAPSE_FORGIVEN:
            self.lockstep_lapses[topic] = 0
        self._answers_since_lapse[topic] = 0
        n = self.lockstep_lapses[topic] = self.lockstep_lapses.get(topic, 0) + 1
        self.get_logger().warning(f"lockstep: {topic} silent for {self.lockstep_max_wait_s} s "
                                  f"wall (lapse {n}); no longer waiting for it")
        if 0 < self.lockstep_max_lapses < n:
            msg = (f"lockstep: {topic} lapsed {n} times (lockstep_max_lapses "
                   f"{self.lockstep_max_lapses}): its node is not answering the twin's "
                   "samples (lost messages or a stalled consumer); stopping instead of "
                   "crawling")
            raise LockstepStalledError(msg)


def _wait_for_commands(node: TwinNode, executor: SingleThreadedExecutor) -> None:
    """Hold sim time at 0 until a /joint_commands publisher and ``wait_for_listeners``
    ground-truth listeners appear (or the wait runs out)."""
    deadline = time.monotonic() + node.wait_for_commands_s

    def ready() -> bool:
        return (node.count_publishers("/joint_commands") > 0 and
                node.matched_subscribers("/ground_truth/odom") >= node.wait_for_listeners and
                all(node.matched_subscribers(t) >= n
                    for t, n in node.wait_for_subscribers.items()))

    while time.monotonic() < deadline and not ready():
        node._pub_clock.publish(Clock(clock=conv.time_to_stamp(0.0)))
        executor.spin_once(timeout_sec=0.05)
    if node.wait_for_commands_s > 0 and not ready():
        missing = [t for t, n in node.wait_for_subscribers.items()
                   if node.matched_subscribers(t) < n]
        node.get_logger().warning(
            f"start gate: still waiting after {node.wait_for_commands_s:g} s (a "
            f"/joint_commands publisher: {node.count_publishers('/joint_commands') > 0}, "
            f"ground-truth listeners {node.matched_subscribers('/ground_truth/odom')} of "
            f"{node.wait_for_listeners}, topics short of subscribers: {missing or 'none'}); "
            "starting anyway")
    # a writer reports a reader matched before that reader has matched the writer back,
    # and a reader drops samples from writers it does not know yet: the CI run of 26f718e
    # still lost the first HD720 pair (t = 0.01 s) after the gate. Hold time at 0 a moment
    # longer for discovery's other half.
    settle = time.monotonic() + (_DISCOVERY_SETTLE_S if node.wait_for_commands_s > 0 else 0.0)
    while time.monotonic() < settle:
        node._pub_clock.publish(Clock(clock=conv.time_to_stamp(0.0)))
        executor.spin_once(timeout_sec=0.05)


#: wall seconds the start gate waits after every listener is matched (see above)
_DISCOVERY_SETTLE_S = 0.5


#: answers in a row after which a stream's earlier lapses no longer count
_LAPSE_FORGIVEN = 100
_LOCKSTEP_TYPES = {"/joint_commands": JointState, "/cmd_vel": Twist, "/vo/odom": Odometry,
                   "/route/cmd_vel_stamped": TwistStamped, "/wheel/odom": Odometry,
                   "/vo/quality": DiagnosticStatus, "/odometry/filtered": Odometry,
                   "/navsat/status": DiagnosticStatus, "/vo/drift_status": DiagnosticStatus}
#: lead-0 streams: the TickOutput field whose samples each one answers (navsat answers
#: every fix in lockstep, used or not; the drift corrector every VO frame, failed or not)
_ANSWERS = {"/wheel/odom": "joints", "/vo/quality": "stereo", "/navsat/status": "gps",
            "/vo/drift_status": "stereo"}


def parse_lockstep_topics(items: list[str]) -> dict[str, float]:
    """``["/joint_commands:0.04", "/cmd_vel:0.12"]`` → {topic: lead_s}."""
    leads = {}
    for item in items:
        topic, sep, lead = item.rpartition(":")
        if not sep or topic not in _LOCKSTEP_TYPES:
            msg = (f"lockstep_topics entry {item!r}: expected TOPIC:LEAD_S with TOPIC one of "
                   f"{sorted(_LOCKSTEP_TYPES)}")
            raise SimConfigError(msg)
        try:
            leads[topic] = float(lead)
        except ValueError:
            msg = f"lockstep_topics entry {item!r}: lead {lead!r} is not a number"
            raise SimConfigError(msg) from None
        if leads[topic] <= 0 and topic not in _ANSWERS:
            msg = (f"lockstep_topics entry {item!r}: lead 0 (answer before /clock) is for "
                   f"{sorted(_ANSWERS)} only")
            raise SimConfigError(msg)
    return leads


def parse_topic_counts(items: list[str]) -> dict[str, int]:
    """``["/imu/data:1"]`` → {topic: count} (wait_for_subscribers)."""
    counts = {}
    for item in items:
        topic, _, n = item.rpartition(":")
        if not topic.startswith("/") or not n.isdigit():
            msg = f"wait_for_subscribers entry {item!r}: expected /TOPIC:COUNT"
            raise SimConfigError(msg)
        counts[topic] = int(n)
    return counts


def lockstep_waiting_for(now_s: float, last_heard_s: dict[str, float | None],
                         leads_s: dict[str, float]) -> list[str]:
    """Lockstep rule: the topics sim time has run ``lead`` past since they were last heard.

    A topic not heard yet (or lapsed after a long silence) holds nothing: its publisher
    may not exist yet, or may be gone for good.
    """
    return [t for t, heard in last_heard_s.items()
            if heard is not None and leads_s[t] > 0 and now_s - heard >= leads_s[t] - 1e-6]


def _wait_for_controller(node: TwinNode, executor: SingleThreadedExecutor) -> None:
    """In lockstep, wait (wall time, bounded) for the command streams to catch up.

    Headless drives run the twin faster than real time; without this a busy CPU lets
    sim time run away from the controllers and their timeouts fire. A stream silent
    past ``lockstep_max_wait_s`` of wall time lapses (is no longer waited for until it
    is heard again): a dead controller cannot freeze the twin, whose watchdog then stops
    the wheels as the motor controllers would.
    """
    waiting = lockstep_waiting_for(node.twin.time_s, node.last_heard_s, node.lockstep_leads)
    if not waiting:
        return
    deadline = time.monotonic() + node.lockstep_max_wait_s
    before = {t: node.last_heard_s[t] for t in waiting}
    while rclpy.ok() and time.monotonic() < deadline:
        if all(node.last_heard_s[t] != before[t] for t in waiting):
            return
        executor.spin_once(timeout_sec=0.005)
    for t in waiting:
        if node.last_heard_s[t] == before[t]:
            node.lapse(t)


def run(node: TwinNode, executor: SingleThreadedExecutor) -> None:
    """The twin's loop: process commands, tick, publish, pace."""
    _wait_for_commands(node, executor)
    if node.lockstep:
        # Start every stream whose sender is up held from the first tick, not from its first
        # answer (the first ticks would run free for however long that took to arrive). The
        # clock leaves zero first: a node ignoring poses at time zero then takes the first one.
        for topic in ("/joint_commands", "/route/cmd_vel_stamped", "/wheel/odom",
                      "/vo/quality", "/navsat/status", "/vo/drift_status"):
            if topic in node.last_heard_s and node.count_publishers(topic) > 0:
                node.last_heard_s[topic] = 0.0
        node._pub_clock.publish(Clock(clock=conv.time_to_stamp(1e-9)))
    rtf = node.params.real_time_factor
    wall0, sim0 = time.monotonic(), node.twin.time_s
    while rclpy.ok():
        node.take_pending()
        if node.lockstep:
            _wait_for_controller(node, executor)
        node.publish(node.twin.tick())
        if rtf > 0:
            lag = wall0 + (node.twin.time_s - sim0) / rtf - time.monotonic()
            if lag > 0:
                time.sleep(lag)


def main(args: list[str] | None = None) -> int:
    """Entry point: ``python -m mario_sim.twin_node --ros-args --params-file twin.yaml``."""
    rclpy.init(args=args)
    node = None
    try:
        node = TwinNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        run(node, executor)
    except SimConfigError as err:
        print(f"mario twin: {err}", file=sys.stderr)
        return 2
    except LockstepStalledError as err:
        print(f"mario twin: {err}", file=sys.stderr)
        return 3
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        if node is None or node.context.ok():
            raise
        # a publish raced the signal handler's shutdown: that is a clean exit too
    finally:
        if node is not None:
            node.twin.close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
