"""The twin's lockstep rule (pure): hold sim time when a command stream falls behind."""

from __future__ import annotations

import pytest

from mario_sim.errors import SimConfigError
from mario_sim.twin_node import lockstep_waiting_for, parse_lockstep_topics

LEADS = {"/joint_commands": 0.04, "/cmd_vel": 0.12}


@pytest.mark.parametrize(("now", "heard", "expected"), [
    (1.00, {"/joint_commands": None, "/cmd_vel": None}, []),          # nothing heard yet
    (1.00, {"/joint_commands": 0.99, "/cmd_vel": 0.95}, []),          # both fresh
    (1.00, {"/joint_commands": 0.96, "/cmd_vel": 0.95}, ["/joint_commands"]),
    (1.00, {"/joint_commands": 0.99, "/cmd_vel": 0.88}, ["/cmd_vel"]),
    (1.00, {"/joint_commands": 0.90, "/cmd_vel": 0.80}, ["/joint_commands", "/cmd_vel"]),
    (1.00, {"/joint_commands": 0.90, "/cmd_vel": None}, ["/joint_commands"]),  # lapsed
])
def test_waits_only_for_streams_that_fell_behind(now, heard, expected):
    assert lockstep_waiting_for(now, heard, LEADS) == expected


def test_topic_specs_parse_and_bad_ones_are_refused():
    assert parse_lockstep_topics(["/joint_commands:0.04", "/cmd_vel:0.12"]) == LEADS
    with pytest.raises(SimConfigError, match="TOPIC:LEAD_S"):
        parse_lockstep_topics(["/odom:0.1"])
    with pytest.raises(SimConfigError, match="not a number"):
        parse_lockstep_topics(["/cmd_vel:soon"])
