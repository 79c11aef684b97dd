"""The service runner: decode, core, stamp, publish; malformed input and core bugs do not stop it
(strict mode, used everywhere here but where that is the point, lets a core's exception out)."""

from __future__ import annotations

import signal
import threading
from typing import Any

import msgspec
import pytest
from harpia.schemas import topics as reg
from harpia.schemas.mission import LogMessage
from harpia.schemas.vehicle import Arm, CommandAck, Takeoff
from harpia.services.mesh.bus import decode_envelope
from harpia.services.mesh.memory import MemoryBus, MemoryHub
from harpia.services.mesh.runner import Service

CMD = reg.topic("vehicle/command")


def ack_core(state: int, topic_name: str, msg: Any, now: float) -> tuple[int, list[tuple[str, msgspec.Struct]]]:
    if msg.cmd_id == 13:
        raise RuntimeError("unlucky command")
    return state + 1, [("vehicle/reply", CommandAck(cmd_id=msg.cmd_id, accepted=True))]


def run_until_idle(svc: Service[Any], bus: MemoryBus) -> None:
    stop = threading.Event()
    svc.run(bus, max_seconds=5.0, idle=stop.set, stop=stop)


def setup(strict: bool = True) -> tuple[MemoryHub, MemoryBus, MemoryBus, Service[int]]:
    hub = MemoryHub()
    bus, watch = MemoryBus(hub), MemoryBus(hub)
    watch.subscribe(reg.topic("vehicle/reply"))
    watch.subscribe(reg.topic("log"))
    svc: Service[int] = Service(name="acker", inputs=["vehicle/command"], step=ack_core, state=0, strict=strict)
    bus.subscribe(CMD)  # run() subscribes too; subscribing first lets the test queue input
    return hub, bus, watch, svc


def decoded(watch: MemoryBus) -> list[Any]:
    return [decode_envelope(e)[1] for e in watch.drain()]


def test_replies_are_stamped_with_seq_uav_and_the_message_time() -> None:
    _, bus, watch, svc = setup()
    bus.publish_raw(CMD.key("uav1"), reg.encode(Arm(cmd_id=1, t=12.5)))
    bus.publish_raw(CMD.key("uav1"), reg.encode(Takeoff(cmd_id=2, t=3.0)))  # late: clock stays at 12.5
    run_until_idle(svc, bus)
    out = decoded(watch)
    assert [(m.cmd_id, m.seq, m.uav, m.t) for m in out] == [(1, 0, "uav1", 12.5), (2, 1, "uav1", 12.5)]
    assert svc.state == 2 and svc.stats.received == 2 and svc.stats.published == 2


def test_malformed_messages_are_logged_counted_and_dropped() -> None:
    _, bus, watch, svc = setup()
    bus.publish_raw(CMD.key("uav1"), b"{not json")
    bus.publish_raw(CMD.key("uav1"), b'{"type": "arm", "cmd_id": -4}')  # violates cmd_id >= 0
    bus.publish_raw(CMD.key("uav1"), reg.encode(Arm(cmd_id=7)))
    run_until_idle(svc, bus)
    out = decoded(watch)
    logs = [m for m in out if isinstance(m, LogMessage)]
    acks = [m for m in out if isinstance(m, CommandAck)]
    assert svc.stats.malformed == 2 and svc.stats.received == 3
    assert [a.cmd_id for a in acks] == [7]  # the good message after the bad ones is served
    assert len(logs) == 2 and all(m.level == "warning" and "malformed" in m.text for m in logs)
    assert "cmd_id" in logs[1].text  # the decode error names the field
    assert [m.seq for m in logs] == [0, 1] and logs[0].service == "acker"


def test_a_core_exception_is_logged_and_the_loop_goes_on() -> None:
    _, bus, watch, svc = setup(strict=False)
    for i in (12, 13, 14):
        bus.publish_raw(CMD.key("uav1"), reg.encode(Arm(cmd_id=i, seq=i + 100)))
    run_until_idle(svc, bus)
    out = decoded(watch)
    errors = [m for m in out if isinstance(m, LogMessage)]
    assert [m.cmd_id for m in out if isinstance(m, CommandAck)] == [12, 14]
    assert svc.stats.errors == 1 and svc.state == 2  # the failed step left the state as it was
    assert len(errors) == 1 and errors[0].level == "error" and "RuntimeError: unlucky command" in errors[0].text
    assert "vehicle/command seq 113 (Arm)" in errors[0].text  # the message that caused it


def test_strict_mode_lets_the_exception_out_and_keeps_the_state() -> None:
    _, bus, watch, svc = setup()
    svc.handle(bus, "vehicle/command", Arm(cmd_id=12))
    with pytest.raises(RuntimeError, match="unlucky command"):
        svc.handle(bus, "vehicle/command", Arm(cmd_id=13))
    assert svc.state == 1 and svc.stats.errors == 0
    assert [type(m).__name__ for m in decoded(watch)] == ["CommandAck"]  # no error log, no reply to 13


def test_run_declares_the_token_and_gives_signal_handlers_back() -> None:
    hub, bus, _, svc = setup()
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    run_until_idle(svc, bus)
    assert hub.tokens == {"uav1/acker"}
    assert {s: signal.getsignal(s) for s in before} == before


def test_max_seconds_bounds_an_idle_loop() -> None:
    _, bus, _, svc = setup()
    stats = svc.run(bus, max_seconds=0.2)
    assert stats.received == 0
