"""The exact planner: optimal, valid, and honest about "no route"."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import shapely
from harpia.schemas.geo import resolve_map
from harpia.schemas.routing import visgraph
from harpia.schemas.routing.collision import CollisionModel, collision_model
from harpia.schemas.routing.route import NoRoute, Route
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point
from test_paths_maps import free_pair, make_map, random_map


def independent_ok(cm: CollisionModel, pts: tuple[tuple[float, float], ...]) -> bool:
    """Shapely, on the map's own polygons: every leg outside each zone buffered by the margin
    (less 1 mm of float tolerance) and inside the boundary (plus 1 mm); the escape legs of ends
    in a margin only outside the unbuffered zones."""
    fm = cm.fmap
    fence = fm.boundary.buffer(1e-3)
    hard = [z.buffer(-1e-3) for z in fm.nfz.values()]
    soft = [
        z.buffer(cm.margin_m - 1e-3, join_style="mitre", mitre_limit=5.0) if cm.margin_m > 0 else z.buffer(-1e-3)
        for z in fm.nfz.values()
    ]
    for i, (p, q) in enumerate(itertools.pairwise(pts)):
        g = LineString([p, q]) if p != q else Point(p)
        if not fence.covers(g):
            return False
        escape = (i == 0 and any(s.contains(Point(p)) for s in soft)) or (
            i == len(pts) - 2 and any(s.contains(Point(q)) for s in soft)
        )
        for z in hard if escape else soft:
            if g.intersects(z):
                return False
    return True


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_routes_valid_and_no_shorter_than_straight(seed: int) -> None:
    fmap = random_map(seed)
    cm = CollisionModel(fmap, 10.0)
    rng = np.random.default_rng(seed)
    for _ in range(5):
        o, d = free_pair(fmap, rng, 10.0)
        r = visgraph.plan(cm, o, d)
        if isinstance(r, NoRoute):
            assert "unreachable" in r.reason
            continue
        assert r.points[0] == o and r.points[-1] == d
        assert cm.route_ok(r.points)
        assert independent_ok(cm, r.points)
        assert r.length_m >= math.dist(o, d) - 1e-9
        if cm.segment_ok(o, d):
            assert len(r.points) == 2


def test_straight_line_when_free() -> None:
    cm = CollisionModel(make_map([shapely.box(300, 300, 400, 400)], [(-690, -690)]), 10.0)
    r = visgraph.plan(cm, (-500.0, -500.0), (-100.0, 200.0))
    assert isinstance(r, Route) and len(r.points) == 2
    assert r.length_m == pytest.approx(math.dist((-500, -500), (-100, 200)))


def test_around_one_square_is_optimal() -> None:
    # A square 200 m wide centred on the line: the optimum goes over one buffered corner pair.
    cm = CollisionModel(make_map([shapely.box(-100, -100, 100, 100)], [(-690, -690)]), 10.0)
    r = visgraph.plan(cm, (-400.0, 0.0), (400.0, 0.0))
    assert isinstance(r, Route)
    # Mitred buffer: corners at (±110, ±110). Path: (-400,0) -> (-110,110) -> (110,110) -> (400,0).
    expect = 2 * math.hypot(290, 110) + 220
    assert r.length_m == pytest.approx(expect, abs=0.05)  # the map passes through WGS84


def test_enclosed_destination_has_no_route() -> None:
    ring = shapely.box(-300, -300, 300, 300).difference(shapely.box(-200, -200, 200, 200))
    # A ring zone as four overlapping bars (zones may overlap), closing a courtyard.
    bars = [
        shapely.box(-300, -300, 300, -200),
        shapely.box(-300, 200, 300, 300),
        shapely.box(-300, -300, -200, 300),
        shapely.box(200, -300, 300, 300),
    ]
    assert shapely.union_all(bars).equals(ring)
    cm = CollisionModel(make_map(bars, [(-690, -690)]), 10.0)
    r = visgraph.plan(cm, (-600.0, -600.0), (0.0, 0.0))
    assert isinstance(r, NoRoute) and "unreachable" in r.reason


def test_reasons_for_origin_in_zone_and_outside() -> None:
    cm = CollisionModel(make_map([shapely.box(-100, -100, 100, 100)], [(-690, -690)]), 10.0)
    r = visgraph.plan(cm, (0.0, 0.0), (400.0, 0.0))
    assert isinstance(r, NoRoute) and "origin is inside no-fly zone z0" in r.reason
    r = visgraph.plan(cm, (400.0, 0.0), (900.0, 0.0))
    assert isinstance(r, NoRoute) and "destination is outside the boundary" in r.reason
    # In the margin but not in the zone: leave by the escape leg.
    r = visgraph.plan(cm, (105.0, 0.0), (400.0, 0.0))
    assert isinstance(r, Route) and r.points[1] == pytest.approx((110.0, 0.0), abs=0.05)


def test_non_convex_boundary_is_respected() -> None:
    # An L-shaped field: the straight line from one arm to the other leaves the field.
    fence = shapely.Polygon([(-700, -700), (700, -700), (700, -300), (-300, -300), (-300, 700), (-700, 700)])
    cm = CollisionModel(make_map([], [(-690, -690)], boundary=fence), 0.0)
    r = visgraph.plan(cm, (600.0, -500.0), (-500.0, 600.0))
    assert isinstance(r, Route) and len(r.points) == 3 and r.points[1] == pytest.approx((-300.0, -300.0), abs=0.05)


@pytest.mark.parametrize("name", ["farm", "campus", "campus_field"])
def test_shipped_maps_all_pairs(name: str) -> None:
    fmap = resolve_map(name)
    cm = collision_model(fmap)
    for a, b in itertools.permutations(fmap.names(), 2):
        r = visgraph.plan(cm, fmap.location(a), fmap.location(b))
        assert isinstance(r, Route), (a, b, r)
        assert independent_ok(cm, r.points), (a, b)


def test_graph_is_cached_per_model() -> None:
    cm = collision_model(resolve_map("campus"))
    assert visgraph.graph_for(cm) is visgraph.graph_for(cm)
