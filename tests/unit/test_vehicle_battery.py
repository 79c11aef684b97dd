"""Battery model: voltage curve and its inverse, effort, health; reference tracking limits."""

from __future__ import annotations

import itertools

import pytest
from harpia.schemas.drone import DEFAULT_PROFILE
from harpia.schemas.geo import resolve_map
from harpia.services.vehicle import battery
from harpia.services.vehicle.dynamics import Body, Reference, integrate
from harpia.services.vehicle.geofence import Geofence
from hypothesis import given
from hypothesis import strategies as st
from shapely.geometry import LineString, Point


@given(st.floats(min_value=0.0, max_value=100.0))
def test_voltage_inverse_round_trip(soc: float) -> None:
    v = battery.voltage(soc, 4)
    assert 12.0 <= v <= 16.8
    assert battery.soc_from_voltage(v, 4) == pytest.approx(soc, abs=1e-9)


def test_voltage_is_monotonic_and_clamped() -> None:
    vs = [battery.cell_voltage(s) for s in range(0, 101)]
    assert all(b > a for a, b in itertools.pairwise(vs))
    assert battery.cell_voltage(-5) == 3.0 and battery.cell_voltage(150) == 4.2
    assert battery.soc_from_voltage(5.0, 1) == 100.0 and battery.soc_from_voltage(2.0, 1) == 0.0


def test_effort_is_one_at_or_below_cruise_and_grows_with_speed_and_climb() -> None:
    p = DEFAULT_PROFILE
    assert battery.effort(p, 0.0, 0.0) == 1.0
    assert battery.effort(p, p.cruise_speed_mps, 0.0) == 1.0
    assert battery.effort(p, p.cruise_speed_mps + 5.0, 0.0) == pytest.approx(1.0 + 0.02 * 25)
    assert battery.effort(p, 0.0, p.climb_speed_mps) == pytest.approx(1.25)
    assert battery.base_rate(p, 0.5) == pytest.approx(0.084)


def test_speed_and_acceleration_limits_hold() -> None:
    b = Body(0.0, 0.0, 10.0)
    for _ in range(200):
        integrate(b, 100.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.5, 18.0, 3.0, 0.1)
    assert b.vx == pytest.approx(18.0)  # airspeed clamp
    b2 = Body(0.0, 0.0, 10.0)
    integrate(b2, 100.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.5, 18.0, 3.0, 0.1)
    assert b2.vx == pytest.approx(0.25)  # one tick of the acceleration limit
    # holding ground speed in a 5 m/s headwind takes 8.5 m/s of airspeed: within the limit
    b3 = Body(0.0, 0.0, 10.0, vx=3.5)
    integrate(b3, 0.0, 0.0, 0.0, -5.0, 0.0, 0.0, 0.0, 2.5, 18.0, 3.0, 0.1)
    assert b3.vx == pytest.approx(3.5)


def test_reference_reaches_every_point_and_stops_at_corners() -> None:
    ref = Reference([(0, 0, 10), (100, 0, 10), (100, 50, 10)], [5.0, 5.0], 1.25)
    speeds_at_corner = []
    for _ in range(2000):
        ref.advance(0.1, 0.0)
        (x, y, _), (vx, vy, _), _ = ref.point()
        if abs(x - 100) < 0.3 and y < 0.3:
            speeds_at_corner.append(abs(vx) + abs(vy))
        if ref.done:
            break
    assert ref.done and ref.reached() == [1, 2]
    assert min(speeds_at_corner) < 0.2


def test_route_check_allows_touching_a_zone_but_not_crossing_it() -> None:
    fm = resolve_map("farm")
    fence = Geofence(fm)
    z = fm.nfz["zone_p_1"]
    others = [o for n, o in fm.nfz.items() if n != "zone_p_1"]
    ring = list(z.exterior.coords)
    # an edge of the zone that no other (overlapping) zone covers
    v0, v1 = next(
        (a, b) for a, b in itertools.pairwise(ring) if not any(o.intersects(LineString([a, b])) for o in others)
    )
    assert fence.route_problem([v0, v1]) == ""  # along an edge
    c = z.representative_point()
    assert "zone_p_1" in fence.route_problem([v0, (c.x, c.y)])
    assert fence.violation(c.x, c.y) == "zone_p_1"
    assert fence.violation(v0[0], v0[1]) == ""  # on the zone's edge: touching is allowed
    minx, _, _, _ = fm.boundary.bounds
    assert fence.violation(minx - 10.0, 0.0) == "boundary"


def test_tracking_stays_within_centimetres_of_the_route_in_still_air() -> None:
    # Routes may run along a no-fly zone's edge: the drone must not cut corners into it.
    from harpia.schemas.vehicle import Arm, FlyRoute, GeoPoint, Takeoff
    from harpia.services.vehicle.commands import plan
    from harpia.services.vehicle.core import make_core

    fm = resolve_map("farm")
    step, st = make_core(fm, DEFAULT_PROFILE, 1.0, 0)
    for c in (Arm(cmd_id=1), Takeoff(cmd_id=2, alt_m=20.0)):
        st, _ = step(st, "vehicle/command", c, 0.0)
    x, y = fm.bases["base_1"]
    pts = [(x, y), (x, y + 150), (x + 20, y + 150), (x + 20, y), (x + 40, y), (x + 43, y + 40), (x + 44, y + 80)]
    line = LineString(pts)
    wps = [GeoPoint(lon=lo, lat=la) for lo, la in (fm.to_wgs84(px, py) for px, py in pts[1:])]
    sim = st.sim
    for speed in (3.5, 12.0):
        reason, act = plan(sim, FlyRoute(cmd_id=3, waypoints=wps, speed_mps=speed))
        assert not reason and act is not None
        sim.start(act)
        worst = 0.0
        for _ in range(20_000):
            res = sim.tick()
            worst = max(worst, line.distance(Point(sim.body.px, sim.body.py)))
            if res is not None:
                break
        assert res == (True, "")
        assert worst < 0.03, worst
        back = [GeoPoint(lon=lo, lat=la) for lo, la in (fm.to_wgs84(px, py) for px, py in reversed(pts[:-1]))]
        reason, act = plan(sim, FlyRoute(cmd_id=4, waypoints=back, speed_mps=speed))
        assert not reason and act is not None
        sim.start(act)
        back_res = None
        for _ in range(20_000):  # bounded: the way back is as long as the way out
            back_res = sim.tick()
            if back_res is not None:
                break
        assert back_res == (True, "")
