"""`harpia sim`'s payload seen by a plain pymavlink ground station on 127.0.0.1: the ground crew's
refill, a mission whose DO_SET_CAM_TRIGG_DIST fires CAMERA_FEEDBACK every trigger distance along
one leg, and whose DO_SET_SERVO runs the pump (SERVO_OUTPUT_RAW, TANK_L) along another only."""

from __future__ import annotations

import itertools
import math
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from harpia.schemas.geo import resolve_map
from harpia.services.vehicle.mavlink_common import MAV_CMD_GROUND_CREW, SPRAY_SERVO, TANK_VALUE
from harpia.testing import WAIT_S, free_udp_port, service_process
from pymavlink.dialects.v20 import common as mav

sys.path.insert(0, str(Path(__file__).parent))
from test_vehicle_mavlink import gcs, sim_args, upload_items

pytestmark = pytest.mark.integration
TRIGGER_M = 20.0
PAYLOAD_MSGS = ["CAMERA_FEEDBACK", "SERVO_OUTPUT_RAW", "GLOBAL_POSITION_INT", "NAMED_VALUE_FLOAT"]


def seg_dist(p: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
    (px, py), (ax, ay), (bx, by) = p, a, b
    t = max(0.0, min(1.0, ((px - ax) * (bx - ax) + (py - ay) * (by - ay)) / ((bx - ax) ** 2 + (by - ay) ** 2)))
    return math.hypot(px - ax - t * (bx - ax), py - ay - t * (by - ay))


def ack(c: Any, command: int) -> int:
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline:
        m = c.recv_match(type="COMMAND_ACK", blocking=True, timeout=1.0)
        if m is not None and m.command == command:
            return int(m.result)
    raise AssertionError(f"no COMMAND_ACK for {command}")


def test_camera_every_trigger_distance_and_the_pump_only_on_its_leg(tmp_path: Path) -> None:
    fm = resolve_map("farm")
    x, y = fm.bases["base_1"]
    a, b, c_, d = (x, y + 60), (x + 110, y + 60), (x + 110, y + 140), (x + 40, y + 140)  # A-B 110 m, B-C 80 m
    ll = {k: fm.to_wgs84(*p) for k, p in {"a": a, "b": b, "c": c_, "d": d}.items()}
    port = free_udp_port()
    with service_process(sim_args(port, None, 20.0, ("--stream-hz", "20")), tmp_path / "sim.log") as proc:
        c = gcs(port, None)
        try:
            assert c.wait_heartbeat(timeout=WAIT_S) is not None
            # the crew fills the tank (refused in the air; here on the ground)
            c.mav.command_long_send(1, 1, MAV_CMD_GROUND_CREW, 0, 40.0, 0, 0, 0, 0, 0, 0)
            assert ack(c, MAV_CMD_GROUND_CREW) == mav.MAV_RESULT_ACCEPTED
            m = c.recv_match(type="NAMED_VALUE_FLOAT", blocking=True, timeout=WAIT_S)
            assert m is not None and m.name == TANK_VALUE and m.value == 40.0

            def wp(k: str) -> tuple[int, float, float, float, tuple[float, ...]]:
                return (mav.MAV_CMD_NAV_WAYPOINT, ll[k][1], ll[k][0], 20.0, (0, 0, 0, 0))

            def do(cmd: int, *p: float) -> tuple[int, float, float, float, tuple[float, ...]]:
                return (cmd, 0.0, 0.0, 0.0, (*p, *[0.0] * (4 - len(p))))

            items = [
                (mav.MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 20.0, (0, 0, 0, 0)),
                do(mav.MAV_CMD_DO_CHANGE_SPEED, 1, 5, -1),
                wp("a"),
                do(mav.MAV_CMD_DO_SET_CAM_TRIGG_DIST, TRIGGER_M, 0, 1),
                wp("b"),
                do(mav.MAV_CMD_DO_SET_CAM_TRIGG_DIST, 0),
                do(mav.MAV_CMD_DO_SET_SERVO, SPRAY_SERVO, 1900),
                wp("c"),
                do(mav.MAV_CMD_DO_SET_SERVO, SPRAY_SERVO, 1100),
                wp("d"),
                (mav.MAV_CMD_NAV_LAND, 0.0, 0.0, 0.0, (0, 0, 0, 0)),
            ]
            assert upload_items(c, items) == mav.MAV_MISSION_ACCEPTED
            c.mav.command_long_send(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            c.mav.command_long_send(1, 1, mav.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0)
            seen: list[Any] = []
            last_reached, landed = False, False
            deadline = time.monotonic() + WAIT_S
            while time.monotonic() < deadline and not landed:
                m = c.recv_match(
                    type=[*PAYLOAD_MSGS, "MISSION_ITEM_REACHED", "EXTENDED_SYS_STATE"], blocking=True, timeout=1
                )
                if m is None:
                    continue
                if m.get_type() == "MISSION_ITEM_REACHED":
                    last_reached = last_reached or m.seq == len(items) - 1
                elif m.get_type() == "EXTENDED_SYS_STATE":
                    landed = last_reached and m.landed_state == mav.MAV_LANDED_STATE_ON_GROUND
                else:
                    seen.append(m)
            assert landed, "the mission did not end on the ground"
            assert proc.poll() is None
        finally:
            c.close()

    shots = [m for m in seen if m.get_type() == "CAMERA_FEEDBACK"]
    assert [m.img_idx for m in shots] == list(range(6)), [m.img_idx for m in shots]  # at 0, 20, ..., 100 m
    assert [m.completed_captures for m in shots] == list(range(1, 7))
    xy = [fm.to_local(m.lng / 1e7, m.lat / 1e7) for m in shots]
    assert math.dist(xy[0], a) < 0.6 and all(seg_dist(p, a, b) < 0.6 for p in xy)
    gaps = [math.dist(p, q) for p, q in itertools.pairwise(xy)]
    assert all(abs(g - TRIGGER_M) < 0.6 for g in gaps), gaps
    assert all(abs(m.alt_rel - 20.0) < 0.3 for m in shots) and all(abs(m.yaw - 90.0) < 2.0 for m in shots[1:])

    samples = []  # (servo 9 PWM, where the vehicle said it was just before)
    pos = (x, y)
    for m in seen:
        if m.get_type() == "GLOBAL_POSITION_INT":
            pos = fm.to_local(m.lon / 1e7, m.lat / 1e7)
        elif m.get_type() == "SERVO_OUTPUT_RAW":
            samples.append((getattr(m, f"servo{SPRAY_SERVO}_raw"), pos))
    on = [i for i, (pwm, _) in enumerate(samples) if pwm > 1500]
    assert len(on) > 5 and on == list(range(on[0], on[-1] + 1)), "the pump ran in one stretch"
    assert all(seg_dist(samples[i][1], b, c_) < 0.6 for i in on)
    assert math.dist(samples[on[0]][1], b) < 0.6  # switched on at B, reported from there
    assert math.dist(samples[on[-1] + 1][1], c_) < 0.6  # and off at C
    tanks = [m.value for m in seen if m.get_type() == "NAMED_VALUE_FLOAT" and m.name == TANK_VALUE]
    dose = 10.0 * 20.0 / 10_000.0  # the default profile: 10 l/ha over a 20 m swath
    assert abs((40.0 - tanks[-1]) - dose * 80.0) < dose, tanks[-1]
