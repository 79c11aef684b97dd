"""Coverage patterns and the distance table."""

from __future__ import annotations

import math

import msgspec
import pytest
import shapely
from harpia.schemas.drone import DEFAULT_PROFILE, DroneProfile
from harpia.schemas.errors import InputError
from harpia.schemas.geo import resolve_map
from harpia.schemas.routing.collision import CollisionModel, collision_model
from harpia.schemas.routing.route import NoRoute, Route
from harpia.schemas.sensors import survey_geometry
from harpia.services.paths.coverage import coverage, line_spacing, long_side_angle
from harpia.services.paths.table import distance_table, distance_table_with
from shapely.geometry import LineString
from test_paths_maps import make_map
from test_paths_visgraph import independent_ok


def test_spacing_follows_camera_and_swath() -> None:
    cam = DEFAULT_PROFILE.camera
    g = survey_geometry(DEFAULT_PROFILE)
    # The footprint across track at the survey altitude, less the side overlap.
    assert g.spacing_m == pytest.approx(cam.sensor_w_mm * g.alt_m / cam.focal_mm * (1 - cam.side_overlap))
    assert line_spacing(DEFAULT_PROFILE, "survey") == pytest.approx(g.spacing_m)
    assert line_spacing(DEFAULT_PROFILE, "spray") == DEFAULT_PROFILE.tank.swath_m
    fine = msgspec.structs.replace(DEFAULT_PROFILE, camera=msgspec.structs.replace(cam, gsd_cm=cam.gsd_cm / 2))
    assert line_spacing(fine, "survey") == pytest.approx(g.spacing_m / 2)
    with pytest.raises(InputError, match="task"):
        line_spacing(DEFAULT_PROFILE, "paint")  # type: ignore[arg-type]


def test_lines_follow_long_side() -> None:
    rect = shapely.affinity.rotate(shapely.box(0, 0, 400, 100), 30, origin=(0, 0))
    assert math.degrees(long_side_angle(rect)) % 180 == pytest.approx(30.0, abs=1e-6)


@pytest.mark.parametrize("task", ["survey", "spray"])
def test_pattern_covers_region_and_avoids_zone(task: str) -> None:
    region = shapely.box(-400, -300, 400, 300)
    zone = shapely.box(100, 50, 200, 150)  # inside the field, off its centre (the tour starts there)
    fmap = make_map([zone], [(-690, -690)], regions={"field": region})
    cm = CollisionModel(fmap, 10.0)
    r = coverage(fmap, "field", task, DEFAULT_PROFILE, cm)
    assert isinstance(r, Route)
    home = fmap.location("field")
    assert r.points[0] == home and r.points[-1] == home
    assert cm.route_ok(r.points) and independent_ok(cm, r.points)
    spacing = line_spacing(DEFAULT_PROFILE, task)
    swath = LineString(r.points).buffer(spacing / 2 + 1e-6, cap_style="flat")
    uncovered = fmap.regions["field"].difference(swath).difference(cm.zones)
    # Everything outside the buffered zone lies within half a spacing of the pattern.
    assert uncovered.area < 1e-3 * region.area
    # Length from the pattern: about area / spacing plus the connections, not a constant.
    assert r.length_m > region.area / spacing
    assert r.length_m == pytest.approx(sum(math.dist(a, b) for a, b in zip(r.points, r.points[1:], strict=False)))


def test_region_under_a_zone_has_no_pattern() -> None:
    region = shapely.box(0, 0, 50, 50)
    fmap = make_map([shapely.box(-20, -20, 80, 80)], [(-690, -690)], regions={"field": region})
    r = coverage(fmap, "field", "survey", DEFAULT_PROFILE, CollisionModel(fmap, 10.0))
    assert isinstance(r, NoRoute)


def test_unknown_region() -> None:
    fmap = resolve_map("farm")
    with pytest.raises(InputError, match="nope"):
        coverage(fmap, "nope", "survey", DEFAULT_PROFILE, collision_model(fmap))


@pytest.mark.parametrize("name", ["farm", "campus", "campus_field"])
def test_shipped_regions(name: str) -> None:
    fmap = resolve_map(name)
    cm = collision_model(fmap)
    for region in fmap.regions:
        for task in ("survey", "spray"):
            r = coverage(fmap, region, task, DEFAULT_PROFILE, cm)
            assert isinstance(r, Route), (region, task, r)
            assert cm.route_ok(r.points)


def test_distance_table_symmetric_and_complete() -> None:
    fmap = resolve_map("campus")
    dists, costs = distance_table(fmap, DEFAULT_PROFILE)
    names = fmap.names()
    table = {(d.a, d.b): d.m for d in dists}
    assert len(table) == len(names) * (len(names) - 1)
    for (a, b), m in table.items():
        assert table[(b, a)] == m
        assert m >= math.dist(fmap.location(a), fmap.location(b)) - 1e-6
    assert sorted(c.region for c in costs) == sorted(fmap.regions)
    assert all(c.spray_m > 0 and c.survey_m > 0 for c in costs)
    assert distance_table(fmap, DEFAULT_PROFILE)[0] == dists  # cached, and a copy each time


def test_distance_table_with_here() -> None:
    fmap = resolve_map("campus")
    here = fmap.location("base_1")
    dists, _ = distance_table_with(fmap, DEFAULT_PROFILE, {"here": (here[0] + 1.0, here[1])})
    table = {(d.a, d.b): d.m for d in dists}
    assert table[("here", "base_1")] == pytest.approx(1.0, abs=1e-6)
    assert all(("here", n) in table and (n, "here") in table for n in fmap.names())
    with pytest.raises(InputError, match="base_1"):
        distance_table_with(fmap, DEFAULT_PROFILE, {"base_1": here})


def test_profile_changes_the_coverage_cost() -> None:
    fmap = resolve_map("campus")
    wide = DroneProfile(tank=msgspec.structs.replace(DEFAULT_PROFILE.tank, swath_m=40.0))
    a = {c.region: c.spray_m for c in distance_table(fmap, DEFAULT_PROFILE)[1]}
    b = {c.region: c.spray_m for c in distance_table(fmap, wide)[1]}
    assert all(b[k] < a[k] for k in a if a[k] > 500)
