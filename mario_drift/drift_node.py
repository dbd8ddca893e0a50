"""ROS 2 node ``drift_corrector``: /vo/odom + /vo/quality -> /vo/odom_corrected (thesis 7.3).

A thin shell around :class:`mario_drift.corrector.DriftCorrector`: pairs each VO pose with
the quality of the same image stamp (``stamp_ns``), scales that frame's translation by the
model's drift ratio before it chains, and republishes the pose with the VO's orientation,
covariance and stamp. A pose whose quality never comes (a later frame's quality arrived
first) is chained unscaled. Inputs outside the model's training range are clipped, and
counted on /vo/drift_status (``clipped``), which also carries the ratios applied.

Parameters: ``model_file`` (path; empty = the model shipped in mario_drift/models).
No model file or a corrupt one: the node says why and exits 2 before subscribing.
Run: ``python -m mario_drift.drift_node --ros-args -p model_file:=MODEL.json``.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from mario_drift.corrector import DriftCorrector
from mario_drift.errors import DriftError, ModelFileError
from mario_drift.model import load_model

NODE_NAME = "drift_corrector"
_RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
_STANDARD_PARAMS = ("use_sim_time", "qos_overrides")
_MAX_PENDING = 32


def _stamp_ns(msg: Odometry) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def quality_features(msg: DiagnosticStatus, names: Sequence[str]
                     ) -> tuple[int | None, np.ndarray | None]:
    """(stamp_ns, features in ``names`` order) of a /vo/quality message; features None for
    a failed frame or a missing / non-numeric value; stamp None without ``stamp_ns``."""
    kv = {k.key: k.value for k in msg.values}
    try:
        stamp = int(kv["stamp_ns"])
    except (KeyError, ValueError):
        return None, None
    if kv.get("failed", "false").lower() in ("true", "1"):
        return stamp, None
    try:
        feats = np.array([float(kv[n]) for n in names])
    except (KeyError, ValueError):
        return stamp, None
    return stamp, feats if np.all(np.isfinite(feats)) else None


class DriftCorrectorNode(Node):
    """The corrector node; raises DriftError when its model or parameters are unusable."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.declare_parameter("model_file", "")
        given = {name.split(".")[0] for name in self._parameter_overrides}
        unknown = sorted(given - {"model_file", *_STANDARD_PARAMS})
        if unknown:
            msg = f"unknown parameters {unknown}; known: ['model_file']"
            raise DriftError(msg)
        path = str(self.get_parameter("model_file").value)
        self.model = load_model(path or None)
        self.corrector = DriftCorrector(self.model)
        self._odom: dict[int, Odometry] = {}
        self._quality: dict[int, np.ndarray | None] = {}
        self._last_ns = -1
        self._pub = self.create_publisher(Odometry, "/vo/odom_corrected", _RELIABLE)
        self._pub_status = self.create_publisher(DiagnosticStatus, "/vo/drift_status", _RELIABLE)
        self.create_subscription(Odometry, "/vo/odom", self._on_odom, _RELIABLE)
        self.create_subscription(DiagnosticStatus, "/vo/quality", self._on_quality, _RELIABLE)
        prov = self.model.provenance
        self.get_logger().info(
            f"drift corrector ready: {self.model.kind} model, target {self.model.target}, "
            f"inputs {list(self.model.inputs)}, from {path or 'the shipped default'}"
            f" ({prov.get('samples', '?')} training samples)")

    def _on_odom(self, msg: Odometry) -> None:
        stamp = _stamp_ns(msg)
        if stamp <= self._last_ns:
            return
        self._odom[stamp] = msg
        self._flush()

    def _on_quality(self, msg: DiagnosticStatus) -> None:
        stamp, feats = quality_features(msg, self.model.inputs)
        if stamp is None or stamp <= self._last_ns:
            return
        kv = {k.key: k.value for k in msg.values}
        if feats is None and kv.get("failed", "false").lower() in ("true", "1") \
                and "initialising" not in kv.get("reason", "") and stamp not in self._odom:
            # VO publishes no odometry for a failed frame: answer it on the status topic
            # anyway, so every stereo pair gets one answer (the lockstep twin waits for it)
            self._status(stamp, DiagnosticStatus.OK, "VO frame failed: nothing to correct",
                         [("vo_failed", "true")])
            return
        self._quality[stamp] = feats
        self._flush()

    def _status(self, stamp_ns: int, level: bytes, message: str,
                values: list[tuple[str, str]]) -> None:
        st = DiagnosticStatus(name=NODE_NAME, hardware_id="stereo_camera", level=level,
                              message=message)
        st.values = [KeyValue(key=k, value=v) for k, v in (("stamp_ns", str(stamp_ns)),
                                                            *values)]
        self._pub_status.publish(st)

    def _flush(self) -> None:
        for stamp in sorted(self._odom):
            if stamp in self._quality:
                self._process(self._odom.pop(stamp), self._quality.pop(stamp))
            elif any(q > stamp for q in self._quality) or len(self._odom) > _MAX_PENDING:
                self._process(self._odom.pop(stamp), None)  # its quality is not coming
            else:
                break
        for q in [q for q in self._quality if q <= self._last_ns]:
            del self._quality[q]
        while len(self._quality) > _MAX_PENDING:
            del self._quality[min(self._quality)]

    def _process(self, msg: Odometry, feats: np.ndarray | None) -> None:
        self._last_ns = _stamp_ns(msg)
        p = msg.pose.pose.position
        out = self.corrector.step(np.array([p.x, p.y, p.z]), feats)
        if not np.all(np.isfinite(out.xyz)):
            self.get_logger().error("non-finite corrected pose; chain restarted")
            self.corrector.reset()
            return
        msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = (
            float(v) for v in out.xyz)
        lin = msg.twist.twist.linear
        lin.x, lin.y, lin.z = (float(lin.x * out.ratio_xy), float(lin.y * out.ratio_xy),
                               float(lin.z * out.ratio_z))
        self._pub.publish(msg)
        self._status(
            self._last_ns,
            DiagnosticStatus.WARN if out.clipped or out.uncorrected else DiagnosticStatus.OK,
            "inputs outside the training range (clipped)" if out.clipped else
            "no quality for this frame (unscaled)" if out.uncorrected else "ok",
            [("ratio_xy", f"{out.ratio_xy:.6f}"), ("ratio_z", f"{out.ratio_z:.6f}"),
             ("clipped", str(out.clipped).lower()),
             ("uncorrected", str(out.uncorrected).lower()),
             ("clipped_frames", str(self.corrector.clipped_frames)),
             ("frames", str(self.corrector.frames))])


def main(args: Sequence[str] | None = None) -> int:
    """Run the node until Ctrl-C or an external shutdown; exit 2 when it cannot start."""
    rclpy.init(args=args)
    node: DriftCorrectorNode | None = None
    code = 0
    try:
        node = DriftCorrectorNode()
        rclpy.spin(node)
    except (ModelFileError, DriftError) as err:
        rclpy.logging.get_logger(NODE_NAME).fatal(f"cannot start: {err}")
        print(f"{NODE_NAME}: cannot start: {err}", file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        if node is None or node.context.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
