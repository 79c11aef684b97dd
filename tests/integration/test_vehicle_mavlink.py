"""MAVLink 2 on 127.0.0.1: `harpia sim` as a vehicle, the bridge on the mesh, signing, bad input."""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

import socket
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from harpia.schemas.telemetry import Telemetry, VehicleEvent
from harpia.schemas.vehicle import (
    CommandAck,
    CommandDone,
    FlyRoute,
    Hold,
    Land,
    RefillTank,
    Takeoff,
)
from harpia.services.mesh.zenoh_bus import ZenohBus
from harpia.testing import WAIT_S, free_udp_port, router, service_process
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

sys.path.insert(0, str(Path(__file__).parent))
from test_vehicle_mesh import command, short_flight, subscribed

pytestmark = pytest.mark.integration
KEY = bytes(range(1, 33))


def sim_args(port: int, key: bytes | None, speedup: float = 40.0, extra: tuple[str, ...] = ()) -> list[str]:
    a = [
        "-m",
        "harpia.commands.sim",
        "--map",
        "farm",
        "--mavlink",
        f"udpout:127.0.0.1:{port}",
        "--speedup",
        str(speedup),
        "--max-seconds",
        "60",
        "--seed",
        "1",
        *extra,
    ]
    return a + (["--mavlink-key", key.hex()] if key else [])


@pytest.fixture
def signed_sim(tmp_path: Path) -> Iterator[tuple[int, Path]]:
    port = free_udp_port()
    with service_process(sim_args(port, KEY), tmp_path / "sim.log"):
        yield port, tmp_path


def bridge_args(ep: str, port: int, key: bytes | None, *extra: str) -> list[str]:
    a = [
        "-m",
        "harpia.services.vehicle.bridge",
        "--endpoint",
        ep,
        "--map",
        "farm",
        "--max-seconds",
        "60",
        "--mavlink",
        f"udpin:127.0.0.1:{port}",
        *extra,
    ]
    return a + (["--mavlink-key", key.hex()] if key else [])


def wait_link(bus: ZenohBus) -> list[Any]:
    """Command until the bridge hears the vehicle (before that it rejects: no link)."""
    seen: list[Any] = []
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline and not any(isinstance(m, Telemetry) for m in seen):
        seen += command(bus, RefillTank(cmd_id=100 + len(seen), agent="A"), timeout=WAIT_S)
        time.sleep(0.05)
    assert any(isinstance(m, Telemetry) for m in seen), "the bridge never heard the vehicle"
    return seen


def test_short_flight_through_the_bridge_with_signing(signed_sim: tuple[int, Path]) -> None:
    port, tmp = signed_sim
    with (
        router(log=tmp / "router.log") as ep,
        service_process(bridge_args(ep, port, KEY), tmp / "bridge.log"),
        ZenohBus(endpoint=ep) as bus,
    ):
        subscribed(bus)
        assert not bus.wait_for({"uav1/vehicle"}, timeout=WAIT_S), (tmp / "bridge.log").read_text()
        seen = wait_link(bus)
        for cmd in short_flight():
            out = command(bus, cmd, timeout=WAIT_S)
            ack = next(m for m in out if isinstance(m, CommandAck))
            assert ack.accepted, (ack, (tmp / "bridge.log").read_text()[-2000:])
            assert out[-1].ok, (out[-1], (tmp / "bridge.log").read_text()[-2000:])
            seen += out
        tels = [m for m in seen if isinstance(m, Telemetry)]
        assert tels[-1].mode == "landed" and tels[-1].alt_m == 0.0
        assert tels[-1].tank_l == 40.0 and tels[-1].tank_agent == "A"  # the refills reached the vehicle too
        assert tels[-1].distance_m > 200 and tels[-1].battery_pct < 100.0
        assert max(m.alt_m for m in tels) > 19.0
        # the same rejections as the simulated vehicle
        out = command(bus, FlyRoute(cmd_id=50, waypoints=[], speed_mps=3.0))
        assert "not airborne" in out[-1].reason
        out = command(bus, Takeoff(cmd_id=51, alt_m=10.0), timeout=WAIT_S)
        assert out[-1].ok
        out = command(bus, FlyRoute(cmd_id=52, waypoints=[], speed_mps=99.0))
        assert "above the profile's maximum" in out[-1].reason
        assert command(bus, Land(cmd_id=53), timeout=WAIT_S)[-1].ok


def gcs(port: int, key: bytes | None) -> Any:
    c = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=250, source_component=190)
    if key is not None:
        c.setup_signing(key, sign_outgoing=True)
    return c


def armed_within(c: Any, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        hb = c.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
        if hb is not None and hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED:
            return True
    return False


def test_unsigned_and_wrongly_signed_commands_are_ignored_and_logged(signed_sim: tuple[int, Path]) -> None:
    port, tmp = signed_sim
    listener = gcs(port, None)  # unsigned: reads the vehicle's signed stream, cannot command it
    try:
        assert listener.wait_heartbeat(timeout=WAIT_S) is not None
        peer = next(iter(listener.clients))  # the vehicle's address
        wrong = mavutil.mavlink_connection(f"udpout:{peer[0]}:{peer[1]}", source_system=251, source_component=190)
        wrong.setup_signing(bytes(32), sign_outgoing=True)  # signed, with the wrong key
        try:
            for sender in (listener, wrong):
                sender.mav.command_long_send(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
                assert listener.recv_match(type="COMMAND_ACK", blocking=True, timeout=1.0) is None
                assert not armed_within(listener, 1.2)
        finally:
            wrong.close()
    finally:
        listener.close()
    log = (tmp / "sim.log").read_text()
    assert log.count("Invalid signature") >= 2 or "2 bad packets" in log
    # with the key, the same command is obeyed
    c = gcs(port, KEY)
    try:
        assert c.wait_heartbeat(timeout=WAIT_S) is not None
        c.mav.command_long_send(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        ack = c.recv_match(type="COMMAND_ACK", blocking=True, timeout=WAIT_S)
        assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
        assert armed_within(c, 3.0)
    finally:
        c.close()


def test_bad_bytes_and_other_system_ids_are_ignored(tmp_path: Path) -> None:
    port = free_udp_port()
    with service_process(sim_args(port, None), tmp_path / "sim.log") as proc:
        c = gcs(port, None)
        try:
            assert c.wait_heartbeat(timeout=WAIT_S) is not None
            peer = next(iter(c.clients))
            raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                raw.bind(("127.0.0.1", 0))
                for junk in (b"\xfd\x09\x00\x00\x00garbage", b"\x00" * 300, bytes(range(256)), b"\xfe\xff"):
                    raw.sendto(junk, peer)
            finally:
                raw.close()
            c.mav.command_long_send(7, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            assert c.recv_match(type="COMMAND_ACK", blocking=True, timeout=1.0) is None
            assert not armed_within(c, 1.0)
            c.mav.command_long_send(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            ack = c.recv_match(type="COMMAND_ACK", blocking=True, timeout=WAIT_S)
            assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
            assert proc.poll() is None
        finally:
            c.close()
    log = (tmp_path / "sim.log").read_text()
    assert "for system 7" in log and "Traceback" not in log


def test_telemetry_dropout_does_not_crash_the_bridge(tmp_path: Path) -> None:
    port = free_udp_port()
    faults = tmp_path / "dropout.toml"
    faults.write_text('[[faults]]\nkind = "telemetry_dropout"\nt = 300.0\nduration_s = 100.0\n')
    sim = sim_args(port, None, 100.0, ("--faults", str(faults)))
    with (
        router(log=tmp_path / "router.log") as ep,
        service_process(sim, tmp_path / "sim.log"),
        service_process(bridge_args(ep, port, None, "--link-timeout", "0.4"), tmp_path / "bridge.log") as bridge,
        ZenohBus(endpoint=ep) as bus,
    ):
        subscribed(bus)
        assert not bus.wait_for({"uav1/vehicle"}, timeout=WAIT_S)
        seen = wait_link(bus)
        seen += command(bus, Hold(cmd_id=1, duration_s=350.0), timeout=WAIT_S)
        kinds = [m.kind for m in seen if isinstance(m, VehicleEvent)]
        assert "link_lost" in kinds and "link_restored" in kinds, (tmp_path / "bridge.log").read_text()
        assert isinstance(seen[-1], CommandDone) and seen[-1].ok
        assert bridge.poll() is None


def upload_items(c: Any, items: list[tuple[int, float, float, float, tuple[float, ...]]]) -> int:
    """The mission upload of a standard client; returns the MISSION_ACK type."""
    c.mav.mission_count_send(1, 1, len(items))
    for _ in range(len(items) + 1):
        m = c.recv_match(type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], blocking=True, timeout=WAIT_S)
        assert m is not None, "no answer to the mission upload"
        if m.get_type() == "MISSION_ACK":
            return int(m.type)
        cmd, lat, lon, alt, prm = items[m.seq]
        c.mav.mission_item_int_send(
            1, 1, m.seq, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, cmd, 0, 1, *prm, int(lat * 1e7), int(lon * 1e7), alt
        )
    raise AssertionError("upload did not end")


def test_mission_protocol_with_a_plain_pymavlink_client(tmp_path: Path) -> None:
    from harpia.schemas.geo import resolve_map

    fm = resolve_map("farm")
    x, y = fm.bases["base_1"]
    lon1, lat1 = fm.to_wgs84(x, y + 60)
    lon2, lat2 = fm.to_wgs84(x + 60, y + 60)
    port = free_udp_port()
    with service_process(sim_args(port, None, 50.0), tmp_path / "sim.log"):
        c = gcs(port, None)
        try:
            assert c.wait_heartbeat(timeout=WAIT_S) is not None
            # a leg through the no-fly zone west of base_1 is refused
            zx, zy = fm.nfz["zone_p_1"].representative_point().coords[0]
            zlon, zlat = fm.to_wgs84(zx, zy)
            bad = [
                (mav.MAV_CMD_NAV_WAYPOINT, lat1, lon1, 20.0, (0, 0, 0, 0)),
                (mav.MAV_CMD_NAV_WAYPOINT, zlat, zlon, 20.0, (0, 0, 0, 0)),
            ]
            assert upload_items(c, bad) == mav.MAV_MISSION_DENIED
            items = [
                (mav.MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 15.0, (0, 0, 0, 0)),
                (mav.MAV_CMD_DO_CHANGE_SPEED, 0.0, 0.0, 0.0, (1, 8, -1, 0)),
                (mav.MAV_CMD_NAV_WAYPOINT, lat1, lon1, 15.0, (0, 0, 0, 0)),
                (mav.MAV_CMD_NAV_WAYPOINT, lat2, lon2, 15.0, (0, 0, 0, 0)),
                (mav.MAV_CMD_NAV_LAND, 0.0, 0.0, 0.0, (0, 0, 0, 0)),
            ]
            assert upload_items(c, items) == mav.MAV_MISSION_ACCEPTED
            # download it back
            c.mav.mission_request_list_send(1, 1)
            cnt = c.recv_match(type="MISSION_COUNT", blocking=True, timeout=WAIT_S)
            assert cnt is not None and cnt.count == len(items)
            back = []
            for i in range(cnt.count):
                c.mav.mission_request_int_send(1, 1, i)
                it = c.recv_match(type="MISSION_ITEM_INT", blocking=True, timeout=WAIT_S)
                assert it is not None and it.seq == i
                back.append((it.command, it.x, it.y))
            c.mav.mission_ack_send(1, 1, mav.MAV_MISSION_ACCEPTED)
            assert [b[0] for b in back] == [i[0] for i in items]
            assert back[2][1:] == (int(lat1 * 1e7), int(lon1 * 1e7))
            # arm, start, watch the items being reached, landed at the end
            c.mav.command_long_send(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            c.mav.command_long_send(1, 1, mav.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0)
            reached: list[int] = []
            landed = False
            deadline = time.monotonic() + WAIT_S
            while time.monotonic() < deadline and not (landed and 4 in reached):
                m = c.recv_match(type=["MISSION_ITEM_REACHED", "EXTENDED_SYS_STATE"], blocking=True, timeout=1)
                if m is None:
                    continue
                if m.get_type() == "MISSION_ITEM_REACHED" and m.seq not in reached:
                    reached.append(m.seq)
                elif m.get_type() == "EXTENDED_SYS_STATE" and 4 in reached:
                    landed = m.landed_state == mav.MAV_LANDED_STATE_ON_GROUND
            assert reached == [0, 2, 3, 4] and landed
            pos = c.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=WAIT_S)
            assert pos is not None and pos.relative_alt == 0
            px, py = fm.to_local(pos.lon / 1e7, pos.lat / 1e7)
            assert abs(px - (x + 60)) < 1.0 and abs(py - (y + 60)) < 1.0
        finally:
            c.close()


def test_bridge_is_live_only_once_the_vehicle_is_heard(tmp_path: Path) -> None:
    """A mission must not start on a bridge with no vehicle behind it (its first command would be
    refused): the bridge's liveliness token waits for the link and a position."""
    port = free_udp_port()
    with (
        router(log=tmp_path / "router.log") as ep,
        service_process(bridge_args(ep, port, None), tmp_path / "bridge.log") as bridge,
        ZenohBus(endpoint=ep) as bus,
    ):
        assert bus.wait_for({"uav1/vehicle"}, timeout=3.0) == {"uav1/vehicle"}  # no vehicle yet: not live
        assert bridge.poll() is None
        with service_process(sim_args(port, None), tmp_path / "sim.log"):
            assert not bus.wait_for({"uav1/vehicle"}, timeout=WAIT_S), (tmp_path / "bridge.log").read_text()
    assert "waiting for the vehicle's link" in (tmp_path / "bridge.log").read_text()
