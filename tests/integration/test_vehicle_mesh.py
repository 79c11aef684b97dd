"""The vehicle service in its own process, commanded over a real router on 127.0.0.1."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec
import pytest
from harpia.schemas import topics as reg
from harpia.schemas.geo import resolve_map
from harpia.schemas.mission import LogMessage
from harpia.schemas.telemetry import Telemetry, VehicleEvent
from harpia.schemas.vehicle import Arm, CommandAck, CommandDone, FlyRoute, GeoPoint, Land, Takeoff
from harpia.services.mesh.bus import decode_envelope
from harpia.services.mesh.zenoh_bus import ZenohBus
from harpia.testing import WAIT_S, router, service_process

pytestmark = pytest.mark.integration
FARM = resolve_map("farm")


def geo(dx: float, dy: float) -> GeoPoint:
    x, y = FARM.bases["base_1"]
    lon, lat = FARM.to_wgs84(x + dx, y + dy)
    return GeoPoint(lon=lon, lat=lat)


def short_flight() -> list[msgspec.Struct]:
    return [
        Arm(cmd_id=1),
        Takeoff(cmd_id=2, alt_m=20.0),
        FlyRoute(cmd_id=3, waypoints=[geo(0, 150), geo(80, 150)], speed_mps=6.0),
        Land(cmd_id=4),
    ]


def command(bus: ZenohBus, cmd: Any, timeout: float = WAIT_S) -> list[Any]:
    """Publish one command; everything received until its CommandDone (or a rejection)."""
    bus.publish(reg.topic("vehicle/command"), cmd)
    got: list[Any] = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        env = bus.recv(0.05)
        if env is None:
            continue
        if env.key.endswith("/vehicle/command"):
            continue  # our own command, echoed by the wildcard subscription
        msg = decode_envelope(env)[1]
        got.append(msg)
        if isinstance(msg, CommandDone) and msg.cmd_id == cmd.cmd_id:
            return got
        if isinstance(msg, CommandAck) and msg.cmd_id == cmd.cmd_id and not msg.accepted:
            return got
    raise AssertionError(f"no answer to {cmd!r} within {timeout} s; got {got[-3:]}")


@pytest.fixture
def mesh(tmp_path: Path) -> Iterator[tuple[str, Path]]:
    with router(log=tmp_path / "router.log") as ep:
        yield ep, tmp_path


def vehicle_args(ep: str, *extra: str) -> list[str]:
    return [
        "-m",
        "harpia.services.vehicle.service",
        "--endpoint",
        ep,
        "--map",
        "farm",
        "--max-seconds",
        "60",
        "--seed",
        "3",
        "--wind-mean",
        "2",
        "--wind-gust",
        "0.5",
        *extra,
    ]


def subscribed(bus: ZenohBus) -> ZenohBus:
    # One subscription for the vehicle's two output topics: callbacks of separate subscriptions
    # run on different Zenoh threads and may interleave; one subscriber keeps the sender's order.
    bus.subscribe_raw("harpia/uav1/vehicle/*")
    bus.subscribe(reg.topic("log"))
    return bus


def test_short_flight_over_the_mesh(mesh: tuple[str, Path]) -> None:
    ep, tmp = mesh
    with service_process(vehicle_args(ep), tmp / "vehicle.log"), ZenohBus(endpoint=ep) as bus:
        subscribed(bus)
        assert not bus.wait_for({"uav1/vehicle"}, timeout=WAIT_S), (tmp / "vehicle.log").read_text()
        seen: list[Any] = []
        for cmd in short_flight():
            out = command(bus, cmd)
            assert isinstance(out[0], Telemetry)
            ack = next(m for m in out if isinstance(m, CommandAck))
            assert ack.accepted, ack
            assert out[-1].ok, out[-1]
            seen += out
        final = [m for m in seen if isinstance(m, Telemetry)][-1]
        assert final.mode == "landed" and final.alt_m == 0.0 and final.battery_pct < 100.0
        assert final.distance_m > 220
        ts = [m.t for m in seen if isinstance(m, Telemetry)]
        assert ts == sorted(ts) and ts[-1] > 60  # simulated seconds, not wall seconds
        # the runner's stamps: per-topic sequence numbers without gaps (events share the topic)
        seqs = [m.seq for m in seen if isinstance(m, Telemetry | VehicleEvent)]
        assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
        assert any(isinstance(m, VehicleEvent) and m.kind == "landed" for m in seen)


def test_rejected_command_and_malformed_input_over_the_mesh(mesh: tuple[str, Path]) -> None:
    ep, tmp = mesh
    with service_process(vehicle_args(ep), tmp / "vehicle.log"), ZenohBus(endpoint=ep) as bus:
        subscribed(bus)
        assert not bus.wait_for({"uav1/vehicle"}, timeout=WAIT_S)
        bus.publish_raw("harpia/uav1/vehicle/command", b'{"type": "teleport", "cmd_id": 9}')
        out = command(bus, Takeoff(cmd_id=5, alt_m=10.0))
        ack = next(m for m in out if isinstance(m, CommandAck))
        assert not ack.accepted and ack.reason == "not armed"
        # The log line travels on its own subscription (another Zenoh thread): it may come
        # after the rejection, so wait for it (bounded) rather than expect it among `out`.
        logs = [m for m in out if isinstance(m, LogMessage)]
        deadline = time.monotonic() + WAIT_S
        while not any("malformed" in m.text for m in logs) and time.monotonic() < deadline:
            env = bus.recv(0.05)
            if env is not None and env.key.endswith("/log"):
                logs.append(decode_envelope(env)[1])
        assert any("malformed" in m.text for m in logs), logs
        # the service goes on
        assert command(bus, Arm(cmd_id=6))[-1].ok
