"""Link loss on the vehicle core: short losses delay, long ones trigger the return-to-base failsafe."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from harpia.schemas.drone import DEFAULT_PROFILE
from harpia.schemas.errors import InputError
from harpia.schemas.geo import FarmMap, resolve_map
from harpia.schemas.routing.collision import collision_model
from harpia.schemas.routing.route import Route
from harpia.schemas.routing.visgraph import plan
from harpia.schemas.telemetry import GeofenceViolation, Telemetry, VehicleEvent
from harpia.schemas.vehicle import (
    Arm,
    CommandAck,
    CommandDone,
    FlyRoute,
    GeoPoint,
    Hold,
    LinkLoss,
    Recharge,
    Takeoff,
)
from harpia.services.vehicle import simulator as sim_mod
from harpia.services.vehicle.core import VehicleState, encode_all, make_core
from harpia.services.vehicle.fault_file import load_scenario
from harpia.services.vehicle.wind import WindConfig

FARM = resolve_map("farm")
CAMPUS = resolve_map("campus")
# On the campus, by route the nearest base from here is base_1, although base_2 is nearer in a
# straight line, and the straight line to base_1 crosses the building bloco_didatico.
SPOT = (-339.0, -112.0)


def geo(fmap: FarmMap, x: float, y: float) -> GeoPoint:
    lon, lat = fmap.to_wgs84(x, y)
    return GeoPoint(lon=lon, lat=lat)


def run(fmap: FarmMap, faults: list[Any], cmds: list[Any], **kw: Any) -> tuple[list[Any], VehicleState]:
    step, state = make_core(fmap, DEFAULT_PROFILE, 1.0, 3, faults=faults, **kw)
    out: list[tuple[str, Any]] = []
    for c in cmds:
        state, o = step(state, "vehicle/command", c, 0.0)
        out += o
    return out, state


def farm_flight() -> list[Any]:
    x, y = FARM.bases["base_1"]
    wps = [geo(FARM, x, y + 150), geo(FARM, x + 80, y + 150), geo(FARM, x + 80, y + 400)]
    return [Arm(cmd_id=1), Takeoff(cmd_id=2, alt_m=20.0), FlyRoute(cmd_id=3, waypoints=wps, speed_mps=5.0)]


def msgs(out: list[tuple[str, Any]]) -> list[Any]:
    return [m for _, m in out]


def done(out: list[tuple[str, Any]], cmd_id: int) -> CommandDone:
    return next(m for m in msgs(out) if isinstance(m, CommandDone) and m.cmd_id == cmd_id)


def test_scenario_file_with_a_link_loss(tmp_path: Path) -> None:
    f = tmp_path / "s.toml"
    f.write_text('[[faults]]\nkind = "link_loss"\nt = 300\nduration_s = 120\n')
    assert load_scenario(f).faults == [LinkLoss(t=300.0, duration_s=120.0)]
    f.write_text('[[faults]]\nkind = "link_loss"\nt = 300\nduration_s = 0\n')
    with pytest.raises(InputError, match="duration_s"):
        load_scenario(f)
    with pytest.raises(InputError, match="--link-timeout"):
        make_core(FARM, DEFAULT_PROFILE, 1.0, 0, link_timeout_s=0.0)


def test_short_loss_delays_but_loses_nothing() -> None:
    ref, _ = run(FARM, [], farm_flight())
    out, st = run(FARM, [LinkLoss(t=40.0, duration_s=5.0)], farm_flight())
    # nothing is sent while the link is down; it comes back with an event and a fresh sample
    assert not [m for m in msgs(out) if 40.0 < m.t < 45.0]
    kinds = [(m.t, m.kind) for m in msgs(out) if isinstance(m, VehicleEvent)]
    assert (45.0, "link_restored") in kinds and "failsafe" not in [k for _, k in kinds]
    # the flight itself is not affected: same completion, same final state
    assert done(out, 3) == done(ref, 3) and done(out, 3).ok
    tel = [m for m in msgs(out) if isinstance(m, Telemetry)]
    assert tel[-1] == [m for m in msgs(ref) if isinstance(m, Telemetry)][-1]
    assert st.sim.link_commands_lost == 0


def test_loss_past_the_end_of_a_command_delays_its_done() -> None:
    ref, _ = run(FARM, [], farm_flight())
    t_end = done(ref, 3).t
    out, st = run(FARM, [LinkLoss(t=t_end - 2.0, duration_s=8.0)], farm_flight())
    d = done(out, 3)
    assert d.ok and d.t == pytest.approx(t_end + 6.0)  # held back until the link came back
    assert st.sim.airborne and not st.sim.at_base()  # hovered at the end of the route, no failsafe
    last = msgs(out)[-3:]
    assert isinstance(last[0], Telemetry) and isinstance(last[1], Telemetry) and last[2] is d


def campus_to_spot() -> list[Any]:
    x, y = CAMPUS.bases["base_2"]
    r = plan(collision_model(CAMPUS), (x, y), SPOT)
    assert isinstance(r, Route)
    wps = [geo(CAMPUS, px, py) for px, py in r.points[1:]]
    return [
        Arm(cmd_id=1),
        Takeoff(cmd_id=2, alt_m=30.0),
        FlyRoute(cmd_id=3, waypoints=wps, speed_mps=5.0),
        Hold(cmd_id=4, duration_s=300.0),
    ]


def failsafe_run(duration_s: float, seed_wind: bool = False) -> tuple[list[Any], VehicleState, float]:
    cmds = campus_to_spot()
    wind = WindConfig(2.0, 45.0, 0.5) if seed_wind else None
    ref, _ = run(CAMPUS, [], cmds[:3], start_base="base_2", wind=wind)
    t0 = done(ref, 3).t + 1.0
    out, st = run(CAMPUS, [LinkLoss(t=t0, duration_s=duration_s)], cmds, start_base="base_2", wind=wind)
    return out, st, t0


def test_long_loss_returns_to_the_nearest_base_by_a_clear_route() -> None:
    fence = sim_mod.Geofence(CAMPUS)
    bx, by = CAMPUS.bases["base_1"]
    assert fence.route_problem([SPOT, (bx, by)])  # flying straight home would cross a building
    out, st, t0 = failsafe_run(250.0)
    d = done(out, 4)
    assert not d.ok and d.reason == "link lost for 250 s: failsafe return to base_1"
    assert st.sim.at_base() == "base_1" and not st.sim.airborne
    assert st.sim.violations == 0 and not [m for m in msgs(out) if isinstance(m, GeofenceViolation)]
    # what the mission manager gets when the link comes back, in this order
    after = msgs(out)[[m.t for m in msgs(out)].index(t0 + 250.0) :]
    assert [type(m).__name__ for m in after] == [
        "VehicleEvent",
        "VehicleEvent",
        "Telemetry",
        "Telemetry",
        "CommandDone",
    ]
    assert after[0].kind == "link_restored" and after[1].kind == "failsafe" and "base_1" in after[1].text
    assert after[2].at_base == "base_1" and after[2].mode == "landed"
    assert not [m for m in msgs(out) if t0 < m.t < t0 + 250.0]  # silence while the link was down
    # the failsafe fired after the timeout (10 s) and flew ~418 m at cruise speed before landing
    assert st.sim.ticks / 10 > t0 + 10 + 418 / DEFAULT_PROFILE.cruise_speed_mps


def test_link_back_during_the_return_lets_it_finish() -> None:
    out, st, t0 = failsafe_run(40.0)
    d = done(out, 4)
    assert not d.ok and d.reason == "link lost for 40 s: failsafe return to base_1"
    ev = [m for m in msgs(out) if isinstance(m, VehicleEvent)]
    restored = next(m for m in ev if m.kind == "link_restored")
    assert restored.t == t0 + 40.0
    landed = next(m for m in ev if m.kind == "landed" and m.t > t0)
    assert landed.text == "landed at base_1" and d.t >= landed.t > restored.t
    tel = [m for m in msgs(out) if isinstance(m, Telemetry) and m.t > t0]
    assert tel and all(m.mode == "rtl" for m in tel[:-2])  # telemetry of the return, once the link is back
    assert st.sim.violations == 0


def test_no_route_lands_in_place(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sim_mod, "nearest_base_route", lambda *a: "test: no route")
    out, st, _ = failsafe_run(250.0)
    d = done(out, 4)
    assert d.reason == "link lost for 250 s: failsafe landing in place (no route to a base: test: no route)"
    assert not st.sim.airborne and st.sim.at_base() == ""
    assert abs(st.sim.body.px - SPOT[0]) < 2.0 and abs(st.sim.body.py - SPOT[1]) < 2.0


def test_on_the_ground_nothing_is_aborted() -> None:
    cmds = [
        Arm(cmd_id=1),
        Takeoff(cmd_id=2, alt_m=10.0),
        FlyRoute(cmd_id=3, waypoints=[geo(FARM, *FARM.bases["base_1"])], speed_mps=3.0),
    ]
    from harpia.schemas.vehicle import Land

    out, st = run(FARM, [LinkLoss(t=60.0, duration_s=30.0)], [*cmds, Land(cmd_id=4), Recharge(cmd_id=5)])
    d = done(out, 5)
    assert d.ok and st.sim.battery_pct == pytest.approx(100.0)
    assert "failsafe" not in [m.kind for m in msgs(out) if isinstance(m, VehicleEvent)]


def test_seeded_runs_are_identical() -> None:
    a, _, _ = failsafe_run(250.0, seed_wind=True)
    b, _, _ = failsafe_run(250.0, seed_wind=True)
    assert encode_all(a) == encode_all(b)
    assert any(isinstance(m, CommandAck) for m in msgs(a))
