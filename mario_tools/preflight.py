"""Check a graph's node parameters before any process starts (no rclpy).

A node that refuses its parameters does so after the whole graph is up, with the reason in
its log; these checks run the same validators (the twin's :class:`TwinParams`, the route
parser) on the merged parameter files first, so ``mario drive --route rectangle:abc`` or
``mario launch sim --set twin.world=moon`` fails at once and names the accepted forms.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

# parameters the twin node declares beside TwinParams' fields (mario_sim.twin_node)
_TWIN_NODE_ONLY = frozenset({"use_sim_time", "wait_for_commands_s", "wait_for_listeners",
                             "wait_for_subscribers",
                             "lockstep", "lockstep_topics", "lockstep_max_wait_s",
                             "lockstep_max_lapses", "lockstep_resend_after_s",
                             "save_frame_path", "save_frame_at_s"})


def check_twin(params: Mapping[str, Any]) -> str | None:
    """The twin's own validation of its parameters; the reason it would refuse them, or None."""
    from mario_sim.errors import SimConfigError
    from mario_sim.twin import TwinParams

    values = {k: v for k, v in params.items() if k not in _TWIN_NODE_ONLY}
    try:
        TwinParams.from_mapping(values)
    except (SimConfigError, TypeError, ValueError) as err:
        return str(err)
    return None


def check_route(params: Mapping[str, Any]) -> str | None:
    """The route follower's route and speed; the reason it would refuse them, or None."""
    from mario_teleop.errors import RouteSpecError
    from mario_teleop.routes import parse_route

    spec = params.get("route", "")
    if not spec:
        return "parameter route is required, e.g. route:=rectangle:6x4"
    speed = params.get("speed_m_s", 0.5)
    try:
        if not (isinstance(speed, int | float) and 0.0 < float(speed) < 10.0):
            msg = f"speed_m_s must be in (0, 10) m/s, got {speed!r}"
            raise RouteSpecError(msg)
        parse_route(str(spec), float(speed))
    except RouteSpecError as err:
        return str(err)
    return None


# parameters the VO node declares beside VoParams' fields (mario_vo.vo_node)
_VO_NODE_ONLY = frozenset({"use_sim_time", "qos_overrides", "camera_in_base", "odom_frame_id",
                           "base_frame_id", "max_pending", "resume_from_topic"})


def check_vo(params: Mapping[str, Any]) -> str | None:
    """VO's own validation of its parameters (VoParams); the reason it would refuse them."""
    from mario_vo.errors import VoParamsError
    from mario_vo.params import VoParams

    values = {k: v for k, v in params.items() if k not in _VO_NODE_ONLY}
    try:
        VoParams.from_mapping(values)
    except (VoParamsError, TypeError, ValueError) as err:
        return str(err)
    return None


#: node registry name -> checker of its merged ros__parameters
CHECKS: dict[str, Callable[[Mapping[str, Any]], str | None]] = {
    "twin": check_twin,
    "route": check_route,
    "vo": check_vo,
}


def parameter_problems(spec: Any) -> list[str]:
    """What each node of a :class:`~mario_tools.launcher.LaunchSpec` would refuse at start."""
    found = []
    for node in spec.nodes:
        check = CHECKS.get(node.node or "")
        if check is None:
            continue
        try:
            params = node.parameter_yaml()["/**"]["ros__parameters"]
        except Exception:  # the launcher reports unreadable files itself
            continue
        reason = check(params)
        if reason:
            found.append(f"node {node.key!r}: {reason}")
    return found
