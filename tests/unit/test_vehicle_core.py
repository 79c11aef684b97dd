"""The vehicle core: protocol order, battery, wind, determinism, rejections, payload, failsafe."""

from __future__ import annotations

import dataclasses
import itertools
from typing import Any

import pytest
from harpia.schemas.drone import DEFAULT_PROFILE, DroneProfile
from harpia.schemas.geo import FarmMap, resolve_map
from harpia.schemas.telemetry import GeofenceViolation, Photo, Telemetry, VehicleEvent
from harpia.schemas.vehicle import (
    Arm,
    CapacityLoss,
    CleanCamera,
    CommandAck,
    CommandDone,
    FlyRoute,
    GeoPoint,
    Hold,
    Land,
    Recharge,
    RefillTank,
    ReturnToBase,
    Takeoff,
)
from harpia.services.mesh.capture import CaptureBus
from harpia.services.mesh.runner import Service
from harpia.services.vehicle import core as vcore
from harpia.services.vehicle.core import VehicleState, encode_all, make_core
from harpia.services.vehicle.wind import WindConfig

FARM = resolve_map("farm")


class Drone:
    """Drives the core like the mission manager would: one command at a time."""

    def __init__(self, fmap: FarmMap = FARM, profile: DroneProfile = DEFAULT_PROFILE, **kw: Any) -> None:
        self.fmap = fmap
        self.step, self.state = make_core(fmap, profile, kw.pop("health", 1.0), kw.pop("seed", 0), **kw)
        self.n = 0
        self.log: list[tuple[str, Any]] = []

    def send(self, cls: type, **kw: Any) -> list[tuple[str, Any]]:
        self.n += 1
        self.state, out = self.step(self.state, "vehicle/command", cls(cmd_id=self.n, **kw), 0.0)
        self.log.extend(out)
        return out

    def ok(self, cls: type, **kw: Any) -> list[tuple[str, Any]]:
        out = self.send(cls, **kw)
        done = out[-1][1]
        assert isinstance(done, CommandDone) and done.ok, done
        return out

    def geo(self, dx: float, dy: float, base: str = "base_1") -> GeoPoint:
        x, y = self.fmap.bases[base]
        lon, lat = self.fmap.to_wgs84(x + dx, y + dy)
        return GeoPoint(lon=lon, lat=lat)

    def airborne(self, alt: float = 30.0) -> None:
        self.ok(Arm)
        self.ok(Takeoff, alt_m=alt)

    def tel(self) -> Telemetry:
        return self.state.sim.telemetry()


def tels(out: list[tuple[str, Any]]) -> list[Telemetry]:
    return [m for _, m in out if isinstance(m, Telemetry)]


def test_protocol_order_and_rate() -> None:
    d = Drone()
    d.airborne()
    out = d.ok(FlyRoute, waypoints=[d.geo(0, 500)], speed_mps=5.0)
    assert out[0][0] == "vehicle/telemetry" and isinstance(out[0][1], Telemetry)
    assert out[1][0] == "vehicle/reply" and isinstance(out[1][1], CommandAck) and out[1][1].accepted
    assert isinstance(out[-2][1], Telemetry) and isinstance(out[-1][1], CommandDone)
    ts = [m.t for m in tels(out)]
    assert ts == sorted(ts)
    periodic = ts[1:-1]
    assert all(abs(b - a - 1.0) < 1e-9 for a, b in itertools.pairwise(periodic))
    assert out[-1][1].t == ts[-1] > out[0][1].t + 100  # 500 m at 5 m/s
    end = d.tel()
    x, y = d.fmap.to_local(end.lon, end.lat)
    bx, by = d.fmap.bases["base_1"]
    assert abs(x - bx) < 0.5 and abs(y - by - 500) < 0.5
    assert 499.0 < end.distance_m < 502.0


def test_still_air_drain_matches_profile_within_1pct() -> None:
    d = Drone()
    d.airborne()
    before = d.tel()
    out = d.ok(FlyRoute, waypoints=[d.geo(0, 2000), d.geo(0, 0)], speed_mps=DEFAULT_PROFILE.cruise_speed_mps)
    after = tels(out)[-1]
    rate = (before.battery_pct - after.battery_pct) / (after.t - before.t)
    assert rate == pytest.approx(DEFAULT_PROFILE.battery.discharge_pct_s, rel=0.01)
    assert after.t - before.t > 4000 / 3.5  # a 4 km flight: more than 19 minutes airborne


def test_health_scales_endurance() -> None:
    rates = {}
    for h in (1.0, 0.5):
        d = Drone(health=h)
        d.airborne()
        b0 = d.tel()
        out = d.ok(Hold, duration_s=600)
        b1 = tels(out)[-1]
        rates[h] = (b0.battery_pct - b1.battery_pct) / (b1.t - b0.t)
    assert rates[0.5] == pytest.approx(0.084, rel=0.01)
    assert rates[0.5] == pytest.approx(2 * rates[1.0], rel=1e-6)


def test_recharge_time_follows_profile_rate() -> None:
    d = Drone()
    d.airborne()
    d.ok(Hold, duration_s=500)
    d.ok(Land)
    low = d.tel()
    assert low.at_base == "base_1" and low.battery_pct < 80
    out = d.ok(Recharge, target_pct=100.0)
    full = tels(out)[-1]
    assert full.battery_pct == 100.0
    expect = (100.0 - low.battery_pct) / DEFAULT_PROFILE.battery.recharge_pct_s
    assert full.t - low.t == pytest.approx(expect, abs=0.1 + 1e-9)
    assert full.voltage_v == pytest.approx(4.2 * DEFAULT_PROFILE.battery.cells)


def _route_drain(**kw: Any) -> tuple[float, float]:
    d = Drone(**kw)
    d.airborne()
    b0 = d.tel()
    out = d.ok(FlyRoute, waypoints=[d.geo(0, 1500)], speed_mps=3.5)
    b1 = tels(out)[-1]
    return b0.battery_pct - b1.battery_pct, b1.t - b0.t


def test_headwind_raises_consumption_and_ground_speed_is_held() -> None:
    still, t_still = _route_drain()
    head, t_head = _route_drain(wind=WindConfig(mean_mps=5.0, dir_deg=0.0))  # from the north
    gusty, _ = _route_drain(wind=WindConfig(mean_mps=5.0, dir_deg=0.0, gust_mps=1.5), seed=3)
    assert head > still * 1.3
    assert gusty > still * 1.3
    assert t_head == pytest.approx(t_still, rel=0.02)  # the drone holds its ground speed


def test_same_seed_same_bytes_and_other_seed_differs() -> None:
    def run(seed: int) -> list[bytes]:
        d = Drone(seed=seed, wind=WindConfig(mean_mps=3.0, dir_deg=45.0, gust_mps=1.0))
        d.airborne()
        d.ok(FlyRoute, waypoints=[d.geo(0, 300), d.geo(200, 300)], speed_mps=6.0)
        d.ok(Land)
        return encode_all(d.log)

    a, b, c = run(7), run(7), run(8)
    assert a == b
    assert a != c


def test_rejections_leave_the_state_unchanged() -> None:
    d = Drone()
    out = d.send(Takeoff, alt_m=30)
    assert len(out) == 2 and out[1][1].accepted is False and "not armed" in out[1][1].reason
    assert "not airborne" in d.send(FlyRoute, waypoints=[d.geo(0, 100)], speed_mps=3.0)[1][1].reason
    assert "unknown agent" in d.send(RefillTank, agent="Z")[1][1].reason
    d.airborne()
    before = d.tel()
    cases = [
        (FlyRoute, {"waypoints": [d.geo(-2000, 0)], "speed_mps": 3.0}, "no-fly zone 'zone_p_1'"),
        (FlyRoute, {"waypoints": [d.geo(2000, 0)], "speed_mps": 3.0}, "leaves the boundary"),
        (FlyRoute, {"waypoints": [d.geo(0, 100)], "speed_mps": 30.0}, "above the profile's maximum"),
        (FlyRoute, {"waypoints": [], "speed_mps": 3.0}, "no waypoints"),
        (ReturnToBase, {"base": "nowhere", "waypoints": [], "speed_mps": 3.0}, "unknown base"),
        (Recharge, {}, "airborne"),
        (CleanCamera, {}, "airborne"),
        (Takeoff, {}, "already airborne"),
    ]
    for cls, kw, why in cases:
        out = d.send(cls, **kw)
        assert len(out) == 2, cls
        ack = out[1][1]
        assert isinstance(ack, CommandAck) and not ack.accepted and why in ack.reason, (cls, ack.reason)
    assert d.tel() == before


def test_not_at_a_base_rejects_ground_service() -> None:
    d = Drone()
    d.airborne()
    d.ok(FlyRoute, waypoints=[d.geo(0, 200)], speed_mps=5.0)
    d.ok(Land)
    assert d.tel().at_base == ""
    out = d.send(Recharge, target_pct=100)
    assert not out[1][1].accepted and "needs the vehicle at a base" in out[1][1].reason


def test_payload_spray_dirties_camera_and_survey_needs_clean() -> None:
    d = Drone()
    d.ok(RefillTank, agent="A")
    cap = DEFAULT_PROFILE.tank.capacity_l
    assert d.tel().tank_l == cap and d.tel().tank_agent == "A"
    d.airborne()
    out = d.ok(FlyRoute, waypoints=[d.geo(0, 100), d.geo(50, 100)], speed_mps=4.0, task="spray", spray_l_per_m=0.02)
    t = d.tel()
    # The way to the first waypoint does not spray; the 50 m segment does (0.02 l/m), give or
    # take the drone's tracking of the corner.
    assert t.tank_l == pytest.approx(cap - 1.0, abs=0.1) and not t.camera_clean and not t.sprayer_on
    on = [m for m in tels(out) if m.sprayer_on]
    assert on and all(m.tank_agent == "A" for m in on)
    done = d.send(FlyRoute, waypoints=[d.geo(0, 200)], speed_mps=4.0, task="survey")[-1][1]
    assert not done.ok and "camera dirty" in done.reason
    d.ok(ReturnToBase, base="base_1", waypoints=[d.geo(0, 0)], speed_mps=5.0)
    assert d.tel().at_base == "base_1"
    t0 = d.tel().t
    d.ok(CleanCamera)
    assert d.tel().camera_clean and d.tel().t - t0 == pytest.approx(DEFAULT_PROFILE.camera.clean_s)
    d.ok(Takeoff, alt_m=20)
    d.ok(FlyRoute, waypoints=[d.geo(0, 100)], speed_mps=4.0, task="survey")


def test_camera_fires_by_distance_on_working_segments_only() -> None:
    d = Drone()
    d.airborne()
    wps = [d.geo(0, 0), d.geo(0, 100), d.geo(40, 100), d.geo(40, 0)]
    out = d.ok(FlyRoute, waypoints=wps, speed_mps=4.0, task="survey", trigger_m=10.0, working=[True, False, True])
    photos = [m for _, m in out if isinstance(m, Photo)]
    # Two 100 m working lines at 10 m: a photo at the start of each and every 10 m after.
    assert 20 <= len(photos) <= 22, len(photos)
    assert [p.index for p in photos] == list(range(len(photos)))
    xs = [d.fmap.to_local(p.lon, p.lat)[0] - d.fmap.bases["base_1"][0] for p in photos]
    assert all(abs(x) < 3.0 or abs(x - 40.0) < 3.0 for x in xs), xs  # none on the connection
    # Framed along the line flown, the first photo of a line too (the velocity still points out
    # of the turn there): north on the first line, south on the second.
    north = [p for p, x in zip(photos, xs, strict=True) if abs(x) < 3.0]
    south = [p for p, x in zip(photos, xs, strict=True) if abs(x - 40.0) < 3.0]
    assert north and all(p.heading_deg == pytest.approx(0.0, abs=1e-6) for p in north)
    assert south and all(p.heading_deg == pytest.approx(180.0, abs=1e-6) for p in south)


def test_the_sprayer_stops_when_the_tank_runs_dry() -> None:
    d = Drone()
    d.ok(RefillTank, agent="B")
    d.airborne()
    per_m = DEFAULT_PROFILE.tank.capacity_l / 60.0  # the tank lasts 60 m
    done = d.send(FlyRoute, waypoints=[d.geo(0, 0), d.geo(0, 150)], speed_mps=4.0, task="spray", spray_l_per_m=per_m)
    assert not done[-1][1].ok and "ran dry" in done[-1][1].reason
    assert d.tel().tank_l == 0.0 and d.tel().tank_agent == "" and not d.tel().sprayer_on


def test_spray_with_empty_tank_fails() -> None:
    d = Drone()
    d.airborne()
    done = d.send(FlyRoute, waypoints=[d.geo(0, 50)], speed_mps=4.0, task="spray")[-1][1]
    assert not done.ok and "tank empty" in done.reason


def test_low_battery_failsafe_lands_where_it_is() -> None:
    d = Drone(faults=[CapacityLoss(t=0.0, pct=95.0)])
    d.airborne()
    out = d.send(FlyRoute, waypoints=[d.geo(0, 1500)], speed_mps=3.5)
    kinds = [m.kind for _, m in out if isinstance(m, VehicleEvent)]
    assert "failsafe" in kinds and "landed" in kinds
    done = out[-1][1]
    assert not done.ok and done.reason.startswith("failsafe")
    t = d.tel()
    assert t.alt_m == 0.0 and t.mode == "landed" and t.battery_pct > 0.0


def test_violation_when_wind_beats_the_drone() -> None:
    # 25 m/s from the east, above the 18 m/s maximum: a drone hovering 100 m east of zone_p_1
    # cannot hold its position and is blown into the zone; the simulator reports it once.
    fast = DroneProfile(max_speed_mps=6.0)
    d = Drone(profile=fast, wind=WindConfig(mean_mps=10.0, dir_deg=90.0))
    d.ok(Arm)
    d.send(Takeoff, alt_m=10)
    d.send(Hold, duration_s=400)
    v = [m for _, m in d.log if isinstance(m, GeofenceViolation)]
    assert v, "the drone should have been blown across a zone or the boundary"
    assert v[0].zone in ("zone_p_1", "zone_p_2", "boundary")


def _view(st: VehicleState) -> Any:
    """Everything a command can change, by value: the scalars, the body, the wind and GPS
    generators' states, the geofence's exact-test cache, the pending events."""
    sim = st.sim
    parts = {"fmap", "profile", "to_wgs84", "body", "wind", "fence", "rng_gps", "out", "reached", "faults"}
    scalars = {k: v for k, v in vars(sim).items() if k not in parts}
    w = sim.wind
    return (
        st.commands,
        scalars,
        dataclasses.astuple(sim.body),
        (w.ge, w.gn, w.me, w.mn, w.config, w.rng.getstate()),
        sim.rng_gps.getstate(),
        (sim.fence._budget, sim.fence._last),
        (list(sim.out), list(sim.reached), list(sim.faults)),
    )


def _gusty() -> Drone:
    d = Drone(wind=WindConfig(mean_mps=4.0, dir_deg=90.0, gust_mps=1.5), seed=7)
    d.airborne()
    return d


def test_a_command_flies_on_a_copy_and_the_old_state_can_fly_it_again() -> None:
    d = _gusty()
    before, snapshot = d.state, _view(d.state)
    cmd = FlyRoute(cmd_id=99, waypoints=[d.geo(0, 300)], speed_mps=5.0)
    first, out1 = d.step(before, "vehicle/command", cmd, 0.0)
    second, out2 = d.step(before, "vehicle/command", cmd, 0.0)
    assert first is not before and first.sim is not before.sim and first.commands == before.commands + 1
    assert _view(before) == snapshot  # the gusts drawn, the ticks flown: all on the copy
    assert encode_all(out1) == encode_all(out2) and _view(first) == _view(second)


def test_a_command_that_raises_halfway_leaves_the_runners_state_unchanged(monkeypatch: pytest.MonkeyPatch) -> None:
    d = _gusty()
    svc: Service[VehicleState] = Service(name="vehicle", inputs=["vehicle/command"], step=d.step, state=d.state)
    before, snapshot = svc.state, _view(svc.state)
    real, sims = vcore._telemetry, []

    def telemetry(sim: Any, out: Any) -> None:
        sims.append(sim)
        if len(sims) == 3:  # the first periodic sample: ticks flown, battery drawn, wind moved
            raise RuntimeError("telemetry broke")
        real(sim, out)

    monkeypatch.setattr(vcore, "_telemetry", telemetry)
    svc.handle(CaptureBus(uav="uav1"), "vehicle/command", FlyRoute(cmd_id=99, waypoints=[d.geo(0, 300)], speed_mps=5.0))
    assert svc.stats.errors == 1
    assert sims[-1].ticks > before.sim.ticks and sims[-1].battery_pct < before.sim.battery_pct  # halfway indeed
    assert svc.state is before and _view(before) == snapshot
