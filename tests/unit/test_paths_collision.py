"""Collision model: the numpy ray casting against shapely, on random maps (hypothesis)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from harpia.schemas.geo import resolve_map
from harpia.schemas.routing.collision import CollisionModel, collision_model
from harpia.schemas.routing.raycast import INSIDE, ON_BOUNDARY, OUTSIDE, RayCaster
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, Polygon
from test_paths_maps import random_map

coord = st.floats(-600.0, 600.0, allow_nan=False)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), margin=st.sampled_from([0.0, 5.0, 20.0]))
def test_segments_agree_with_shapely(seed: int, margin: float) -> None:
    cm = CollisionModel(random_map(seed), margin)
    rng = np.random.default_rng(seed)
    p = rng.uniform(-600, 600, (300, 2))
    q = p + rng.normal(0, 250, (300, 2))
    fast = cm.segments_ok(p, q)
    exact = shapely.covers(cm.free, shapely.linestrings(np.stack([p, q], axis=1)))
    assert (fast == exact).all()
    # The one-segment path (plain Python on nearby edges) gives the same answers.
    single = [cm.segment_ok(tuple(a), tuple(b)) for a, b in zip(p[:100], q[:100], strict=True)]
    assert single == fast[:100].tolist()
    pts = rng.uniform(-600, 600, (300, 2))
    assert (cm.points_ok(pts) == shapely.covers(cm.free, shapely.points(pts))).all()


def test_touching_and_running_along_edges_is_allowed() -> None:
    rc = RayCaster(Polygon([(0, 0), (10, 0), (10, 10), (0, 10)]))
    out = np.asarray
    # Along an edge, through a vertex from outside, and ending on the boundary: all outside-or-on.
    assert rc.classify(out([(5, 5), (0, 5), (11, 5)])).tolist() == [INSIDE, ON_BOUNDARY, OUTSIDE]
    free = RayCaster(shapely.box(-100, -100, 100, 100).difference(shapely.box(0, 0, 10, 10)))
    ok = free.segments_within(
        out([(-5, 0), (-5, -5), (5, -5), (-5, 5), (0, 20)]),
        out([(20, 0), (5, 5), (5, 0), (15, 5), (20, 0)]),
    )
    # along the bottom edge: ok; diagonal into the square: no; up to the edge: ok; through: no;
    # passing exactly through the corner (10, 10) from outside: ok.
    assert ok.tolist() == [True, False, True, False, True]


def test_segment_entering_through_a_vertex_is_caught() -> None:
    free = RayCaster(shapely.box(-100, -100, 100, 100).difference(shapely.box(0, 0, 10, 10)))
    # From outside, through the corner (0, 0), into the interior: no edge is crossed properly.
    assert not free.segments_within(np.asarray([(-5, -5)]), np.asarray([(5, 5)]))[0]
    assert not free.segment_within(-5.0, -5.0, 5.0, 5.0)
    # Along the edge y = 0 from outside the square's span to inside it: on the boundary, valid.
    assert free.segment_within(-5.0, 0.0, 5.0, 0.0)
    assert free.segment_within(0.0, -5.0, 10.0, 5.0) is False


def test_overlapping_zones_are_unioned_and_buffered() -> None:
    fmap = random_map(3)
    cm = CollisionModel(fmap, 10.0)
    for z in fmap.nfz.values():
        c = z.representative_point()
        assert cm.where((c.x, c.y)) == "zone"
        # 5 m outside a zone: in its margin, not free.
        b = z.exterior.interpolate(0.3, normalized=True)
        far = shapely.Point(b.x, b.y)
        ring = far.buffer(5.0).exterior.coords
        out = [p for p in ring if not any(zz.buffer(4.9).contains(Point(p)) for zz in fmap.nfz.values())]
        for p in out[:3]:
            assert cm.where(p) in ("margin", "outside")


def test_escape_leg_from_a_base_beside_a_building() -> None:
    fmap = resolve_map("campus_field")
    cm = collision_model(fmap, 10.0)
    b = fmap.location("base_3")  # 0.5 m from a building
    assert cm.where(b) == "margin"
    e = cm.escape(b)
    assert e is not None and cm.point_ok(e)
    assert math.dist(b, e) <= 10.0 + 1e-6
    assert cm.route_ok([b, e])
    # The leg may not enter the building itself.
    z = next(iter(p for p in fmap.nfz.values() if p.distance(Point(b)) < 1.0))
    assert not LineString([b, e]).crosses(z)


def test_outside_and_inside_zone() -> None:
    fmap = resolve_map("farm")
    cm = collision_model(fmap)
    _, _, maxx, maxy = fmap.boundary.bounds
    assert cm.where((maxx + 100.0, maxy + 100.0)) == "outside"
    z = next(iter(fmap.nfz.values())).representative_point()
    assert cm.where((z.x, z.y)) == "zone"
    assert cm.zone_at((z.x, z.y)) in fmap.nfz


def test_bad_margin() -> None:
    from harpia.schemas.errors import InputError

    with pytest.raises(InputError, match="margin_m"):
        CollisionModel(resolve_map("farm"), -1.0)
