"""Real processes, real Zenoh on 127.0.0.1: services in separate processes talk through the router."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from harpia.schemas import topics as reg
from harpia.schemas.errors import MeshError
from harpia.schemas.mission import LogMessage
from harpia.schemas.vehicle import Arm, CommandAck
from harpia.services.mesh.bus import decode_envelope
from harpia.services.mesh.zenoh_bus import ZenohBus
from harpia.testing import WAIT_S, endpoint, eventually, free_port, router, service_process, wait_routed

pytestmark = pytest.mark.integration


def echo_args(ep: str, name: str) -> list[str]:
    return ["-m", "harpia.testing.echo", "--name", name, "--endpoint", ep, "--max-seconds", "30"]


def collect(bus: ZenohBus, until: float) -> list[Any]:
    out = []
    while time.monotonic() < until:
        env = bus.recv(0.05)
        if env is not None:
            out.append(decode_envelope(env)[1])
    return out


@pytest.fixture
def mesh(tmp_path: Path) -> Iterator[tuple[str, Path]]:
    with router(log=tmp_path / "router.log") as ep:
        yield ep, tmp_path


def test_two_service_processes_exchange_messages_through_the_router(mesh: tuple[str, Path]) -> None:
    ep, tmp = mesh
    with (
        service_process(echo_args(ep, "echoA"), tmp / "a.log"),
        service_process(echo_args(ep, "echoB"), tmp / "b.log"),
        ZenohBus(endpoint=ep) as bus,
    ):
        bus.subscribe(reg.topic("vehicle/reply"))
        assert not bus.wait_for({"uav1/echoA", "uav1/echoB"}, timeout=WAIT_S)
        for i in range(20):
            bus.publish(reg.topic("vehicle/command"), Arm(cmd_id=i))
        got: list[CommandAck] = []
        deadline = time.monotonic() + WAIT_S  # ends at the 40th answer
        while len(got) < 40 and time.monotonic() < deadline:
            env = bus.recv(0.1)
            if env is not None:
                got.append(decode_envelope(env)[1])
        for name in ("echoA", "echoB"):
            # every command answered by each process, in order (BLOCK + reliable, one FIFO loop)
            assert [a.cmd_id for a in got if a.reason == name] == list(range(20))
            assert [a.seq for a in got if a.reason == name] == list(range(20))


def test_a_malformed_message_over_zenoh_is_logged_and_the_service_goes_on(mesh: tuple[str, Path]) -> None:
    ep, tmp = mesh
    with service_process(echo_args(ep, "echoM"), tmp / "m.log"), ZenohBus(endpoint=ep) as bus:
        bus.subscribe(reg.topic("vehicle/reply"))
        bus.subscribe(reg.topic("log"))
        assert not bus.wait_for({"uav1/echoM"}, timeout=WAIT_S)
        bus.publish_raw("harpia/uav1/vehicle/command", b'{"type": "warp_drive", "cmd_id": 1}')
        bus.publish(reg.topic("vehicle/command"), Arm(cmd_id=2))
        # Until the answer to the good command (the echo handles them in order, so the warning
        # for the malformed one comes first), then a little more for anything extra.
        out: list[Any] = []
        deadline = time.monotonic() + WAIT_S
        while not any(isinstance(m, CommandAck) for m in out) and time.monotonic() < deadline:
            out += collect(bus, time.monotonic() + 0.1)
        out += collect(bus, time.monotonic() + 0.3)
        logs = [m for m in out if isinstance(m, LogMessage)]
        assert [m.cmd_id for m in out if isinstance(m, CommandAck)] == [2]
        assert len(logs) == 1 and logs[0].level == "warning" and "malformed" in logs[0].text
        assert logs[0].service == "echoM"


def test_a_client_started_before_the_router_connects_once_it_is_up(tmp_path: Path) -> None:
    ep = endpoint(free_port())
    box: dict[str, Any] = {}

    def connect() -> None:
        try:
            box["bus"] = ZenohBus(endpoint=ep, connect_timeout_ms=8000)
        except MeshError as e:  # pragma: no cover - reported by the assert below
            box["error"] = e

    th = threading.Thread(target=connect)
    th.start()
    try:
        time.sleep(0.5)  # the client is retrying now
        assert "bus" not in box
        with (
            router(int(ep.rsplit(":", 1)[1]), tmp_path / "router.log"),
            service_process(echo_args(ep, "late"), tmp_path / "late.log"),
        ):
            th.join(timeout=9.0)
            assert "bus" in box, box.get("error")
            bus: ZenohBus = box["bus"]
            bus.subscribe(reg.topic("vehicle/reply"))
            assert not bus.wait_for({"uav1/late"}, timeout=WAIT_S)
            bus.publish(reg.topic("vehicle/command"), Arm(cmd_id=9))
            eventually(
                lambda: any(isinstance(m, CommandAck) for m in collect(bus, time.monotonic() + 0.2)),
                "the late client's command answered",
            )
    finally:
        th.join(timeout=9.0)
        if "bus" in box:
            box["bus"].close()


def test_liveliness_shows_a_service_coming_and_going(mesh: tuple[str, Path]) -> None:
    ep, tmp = mesh
    events: list[tuple[str, bool]] = []
    with ZenohBus(endpoint=ep) as bus:
        bus.watch_liveliness(lambda n, alive: events.append((n, alive)), "uav1/*")
        with service_process(echo_args(ep, "blink"), tmp / "blink.log") as p:
            eventually(lambda: ("uav1/blink", True) in events, "blink's token appearing")
            # A liveliness query is answered through the router: under load its replies can take
            # longer than the query's own window, so ask again (bounded) rather than once.
            eventually(lambda: "uav1/blink" in bus.live_services(timeout=2.0), "blink answering a liveliness query")
            p.kill()
            eventually(lambda: ("uav1/blink", False) in events, "blink's token going with its process")
        assert "uav1/blink" not in bus.live_services(timeout=0.5)


def test_own_publications_arrive_once_and_other_sessions_see_them(mesh: tuple[str, Path]) -> None:
    ep, _ = mesh
    with ZenohBus(endpoint=ep) as a, ZenohBus(endpoint=ep) as b:
        for bus in (a, b):
            bus.subscribe(reg.topic("vehicle/command"))
        wait_routed(a, reg.topic("vehicle/command").key("uav1"), "b's subscription reaching a")
        for i in range(5):
            a.publish(reg.topic("vehicle/command"), Arm(cmd_id=i))
        got_a = collect(a, time.monotonic() + 0.5)
        got_b: list[Any] = []
        deadline = time.monotonic() + WAIT_S  # until b has the five (then a little more: no sixth)
        while len(got_b) < 5 and time.monotonic() < deadline:
            got_b += collect(b, time.monotonic() + 0.1)
        got_b += collect(b, time.monotonic() + 0.3)
        assert [m.cmd_id for m in got_a] == list(range(5))  # like the MemoryBus: own messages, once
        assert [m.cmd_id for m in got_b] == list(range(5))
