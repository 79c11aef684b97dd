"""Link loss over MAVLink: the bridge noticing a silent vehicle, and `harpia sim`'s own failsafe."""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

import contextlib
import re
import signal
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from harpia.schemas import topics as reg
from harpia.schemas.geo import resolve_map
from harpia.schemas.telemetry import Telemetry, VehicleEvent
from harpia.schemas.vehicle import CommandAck, CommandDone, Hold
from harpia.services.mesh.bus import decode_envelope
from harpia.services.mesh.zenoh_bus import ZenohBus
from harpia.testing import WAIT_S, router, service_process
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

sys.path.insert(0, str(Path(__file__).parent))
from harpia.testing import free_udp_port
from test_vehicle_mavlink import bridge_args, sim_args, wait_link
from test_vehicle_mesh import subscribed

pytestmark = pytest.mark.integration
LINK_TIMEOUT_S = 0.5
GIVE_UP_S = 1.0


def collect(bus: ZenohBus, until: Any, timeout: float) -> list[Any]:
    """Vehicle messages until `until(msg)` holds (or the timeout: the caller asserts)."""
    got: list[Any] = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        env = bus.recv(0.05)
        if env is None or env.key.endswith("/vehicle/command"):
            continue
        msg = decode_envelope(env)[1]
        got.append((time.monotonic(), msg))
        if until(msg):
            break
    return got


@contextlib.contextmanager
def frozen(pid: int) -> Iterator[float]:
    """The process stopped (SIGSTOP) for the block; resumed even if the block fails."""
    os.kill(pid, signal.SIGSTOP)
    try:
        yield time.monotonic()
    finally:
        os.kill(pid, signal.SIGCONT)


def test_bridge_reports_a_silent_vehicle_and_its_return(tmp_path: Path) -> None:
    port = free_udp_port()
    extra = ("--link-timeout", str(LINK_TIMEOUT_S), "--link-give-up", str(GIVE_UP_S))
    with (
        router(log=tmp_path / "router.log") as ep,
        service_process(sim_args(port, None, 20.0), tmp_path / "sim.log") as sim,
        service_process(bridge_args(ep, port, None, *extra), tmp_path / "bridge.log") as bridge,
        ZenohBus(endpoint=ep) as bus,
    ):
        subscribed(bus)
        assert not bus.wait_for({"uav1/vehicle"}, timeout=WAIT_S), (tmp_path / "bridge.log").read_text()
        wait_link(bus)
        bus.publish(reg.topic("vehicle/command"), Hold(cmd_id=7, duration_s=5000.0))  # 250 s of wall time
        acks = collect(bus, lambda m: isinstance(m, CommandAck) and m.cmd_id == 7, WAIT_S)
        assert acks and isinstance(acks[-1][1], CommandAck) and acks[-1][1].accepted, acks
        assert not [m for _, m in acks if isinstance(m, VehicleEvent) and m.kind == "link_lost"], acks
        with frozen(sim.pid):
            got = collect(bus, lambda m: isinstance(m, CommandDone) and m.cmd_id == 7, WAIT_S)
        lost = [(t, m) for t, m in got if isinstance(m, VehicleEvent) and m.kind == "link_lost"]
        assert lost, (got, (tmp_path / "bridge.log").read_text()[-2000:])
        done = got[-1][1]
        assert isinstance(done, CommandDone) and not done.ok and done.reason.startswith("link lost for ")
        assert "failsafe" in done.reason
        # The order of events in place of wall-clock bounds (which a loaded machine stretches):
        # the loss was declared first, the give-up came after, and the bridge gave up only once
        # the link had been silent for the link timeout plus the give-up time by its own clock
        # (its message rounds to 0.1 s).
        assert got.index(lost[0]) < len(got) - 1
        silent = re.search(r"link lost for ([0-9.]+) s", done.reason)
        assert silent is not None and float(silent[1]) >= LINK_TIMEOUT_S + GIVE_UP_S - 0.05, done.reason
        assert not [m for _, m in got if isinstance(m, Telemetry) and _ > lost[0][0]]  # nothing from a dead link
        back = collect(bus, lambda m: isinstance(m, VehicleEvent) and m.kind == "link_restored", WAIT_S)
        assert back and isinstance(back[-1][1], VehicleEvent) and back[-1][1].kind == "link_restored", back
        assert sim.poll() is None and bridge.poll() is None
    assert "Traceback" not in (tmp_path / "bridge.log").read_text()


def gcs(port: int) -> Any:
    return mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=250, source_component=190)


def command(c: Any, cmd: int, *p: float) -> int:
    c.mav.command_long_send(1, 1, cmd, 0, *p, *[0.0] * (7 - len(p)))
    ack = c.recv_match(type="COMMAND_ACK", blocking=True, timeout=WAIT_S)
    assert ack is not None and ack.command == cmd
    return int(ack.result)


def test_sim_goes_silent_and_flies_home_on_its_own(tmp_path: Path) -> None:
    farm = resolve_map("farm")
    x, y = farm.bases["base_1"]
    faults = tmp_path / "link.toml"
    faults.write_text('[[faults]]\nkind = "link_loss"\nt = 400.0\nduration_s = 300.0\n')
    port = free_udp_port()
    args = sim_args(port, None, 100.0, ("--faults", str(faults)))
    with service_process(args, tmp_path / "sim.log") as sim:
        c = gcs(port)
        try:
            assert c.wait_heartbeat(timeout=WAIT_S) is not None
            assert command(c, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED
            assert command(c, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 20.0) == mav.MAV_RESULT_ACCEPTED
            lon, lat = farm.to_wgs84(x, y + 300.0)
            # Up at 20 m before it is sent on (in place of a 0.5 s sleep: 50 s simulated, if the
            # machine keeps up). Bounded in time and in messages (~10 a wall second).
            alt, deadline = 0, time.monotonic() + WAIT_S
            while alt < 19_000 and time.monotonic() < deadline:
                m = c.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=1.0)
                alt = m.relative_alt if m is not None else alt
            assert alt >= 19_000, f"the vehicle did not climb to 20 m (relative_alt {alt} mm)"
            assert command(c, mav.MAV_CMD_DO_REPOSITION, 8.0, 0, 0, 0, lat, lon, 20.0) == mav.MAV_RESULT_ACCEPTED
            # silence from t = 400 s to 700 s of the vehicle's clock (3 s of wall time)
            last_t, gap, texts = 0.0, 0.0, list[str]()
            deadline = time.monotonic() + WAIT_S
            while time.monotonic() < deadline and not any(t.startswith("failsafe") for t in texts):
                m = c.recv_match(type=["GLOBAL_POSITION_INT", "STATUSTEXT"], blocking=True, timeout=0.5)
                if m is None:
                    continue
                if m.get_type() == "STATUSTEXT":
                    texts.append(m.text)
                    continue
                t = m.time_boot_ms / 1000.0
                gap = max(gap, t - last_t) if last_t else 0.0
                last_t = t
            assert any(t.startswith("link_restored") for t in texts), texts
            assert any(t.startswith("failsafe: link lost for 300 s") for t in texts), texts
            # the first sample after the link came back: 300 s later, on the ground at base_1
            # (where the failsafe took it), not where it was sent
            pos = c.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=WAIT_S)
            assert pos is not None and pos.relative_alt == 0
            assert pos.time_boot_ms / 1000.0 - last_t >= 290.0 and gap < 100.0, (last_t, pos, gap)
            px, py = farm.to_local(pos.lon / 1e7, pos.lat / 1e7)
            assert abs(px - x) < 20.0 and abs(py - y) < 20.0
            assert sim.poll() is None
        finally:
            c.close()
    assert "Traceback" not in (tmp_path / "sim.log").read_text()
