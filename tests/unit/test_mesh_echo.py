"""The echo service's core: every vehicle command answered with an ack naming the echo."""

from __future__ import annotations

from harpia.schemas.mission import LogMessage
from harpia.schemas.vehicle import Arm, CommandAck, Takeoff
from harpia.testing.echo import EchoState, step


def test_each_command_is_acknowledged_with_the_echo_name() -> None:
    s = EchoState(name="echo7")
    s, out = step(s, "vehicle/command", Arm(cmd_id=4), 0.0)
    s, out2 = step(s, "vehicle/command", Takeoff(cmd_id=5), 1.0)
    assert out == [("vehicle/reply", CommandAck(cmd_id=4, accepted=True, reason="echo7"))]
    assert isinstance(out2[0][1], CommandAck) and out2[0][1].cmd_id == 5
    assert s.echoed == 2


def test_other_topics_are_ignored() -> None:
    s = EchoState(name="e")
    s2, out = step(s, "log", LogMessage(level="info", service="x", text="y"), 0.0)
    assert out == [] and s2 == s
