"""The in-memory bus: same delivery semantics as the Zenoh one (key expressions, per-uav keys)."""

from __future__ import annotations

from harpia.schemas import topics as reg
from harpia.schemas.mission import LogMessage
from harpia.schemas.vehicle import Arm
from harpia.services.mesh.bus import decode_envelope
from harpia.services.mesh.memory import MemoryBus, MemoryHub


def test_publish_reaches_subscribers_of_the_same_uav_only() -> None:
    hub = MemoryHub()
    a, b, other = MemoryBus(hub, "uav1"), MemoryBus(hub, "uav1"), MemoryBus(hub, "uav2")
    for bus in (b, other):
        bus.subscribe(reg.topic("vehicle/command"))
    a.publish(reg.topic("vehicle/command"), Arm(cmd_id=3))
    env = b.recv(0)
    assert env is not None and env.key == "harpia/uav1/vehicle/command"
    t, msg = decode_envelope(env)
    assert t.name == "vehicle/command" and isinstance(msg, Arm) and msg.cmd_id == 3
    assert other.recv(0) is None
    assert a.recv(0) is None  # not subscribed


def test_wildcards_match_like_zenoh() -> None:
    hub = MemoryHub()
    one, many, pub = MemoryBus(hub), MemoryBus(hub), MemoryBus(hub)
    one.subscribe_raw("harpia/*/log")
    many.subscribe_raw("harpia/uav1/**")
    pub.publish(reg.topic("log"), LogMessage(level="info", service="x", text="hi"))
    pub.publish(reg.topic("vehicle/command"), Arm(cmd_id=1))
    pub.publish_raw("harpia/uav7/log", b"{}")
    assert [e.key for e in one.drain()] == ["harpia/uav1/log", "harpia/uav7/log"]
    assert [e.key for e in many.drain()] == ["harpia/uav1/log", "harpia/uav1/vehicle/command"]


def test_delivery_keeps_publish_order() -> None:
    hub = MemoryHub()
    sub, pub = MemoryBus(hub), MemoryBus(hub)
    sub.subscribe(reg.topic("vehicle/command"))
    for i in range(50):
        pub.publish(reg.topic("vehicle/command"), Arm(cmd_id=i))
    ids = [decode_envelope(e)[1].cmd_id for e in sub.drain()]
    assert ids == list(range(50))


def test_close_stops_delivery_and_tokens_are_recorded() -> None:
    hub = MemoryHub()
    sub, pub = MemoryBus(hub), MemoryBus(hub)
    sub.subscribe(reg.topic("log"))
    sub.declare_token("uav1/echo")
    sub.close()
    sub.close()  # twice is harmless
    pub.publish(reg.topic("log"), LogMessage(level="info", service="x", text="hi"))
    assert sub.recv(0) is None
    assert hub.tokens == {"uav1/echo"}
