"""Coverage patterns and the distance table."""

from __future__ import annotations

import math
from pathlib import Path

import msgspec
import pytest
import shapely
from harpia.schemas.drone import DEFAULT_PROFILE, DroneProfile
from harpia.schemas.errors import InputError
from harpia.schemas.geo import FarmMap, load_map, resolve_map
from harpia.schemas.motion import corner_speed
from harpia.schemas.planning import PatternSpec
from harpia.schemas.routing.collision import CollisionModel, collision_model
from harpia.schemas.routing.route import NoRoute, Route
from harpia.schemas.sensors import survey_geometry
from harpia.services.paths import assemble, quality
from harpia.services.paths.coverage import (
    Pattern,
    coverage,
    line_spacing,
    long_side_angle,
    pattern,
    ref_accel,
    turn_time_s,
    turn_times_s,
)
from harpia.services.paths.table import distance_table, distance_table_with
from shapely.geometry import LineString
from test_paths_maps import make_map
from test_paths_visgraph import independent_ok

MAPS = Path(__file__).resolve().parents[2] / "maps"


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
    pat = pattern(fmap, "field", task, DEFAULT_PROFILE, cm)  # type: ignore[arg-type]
    assert isinstance(pat, Pattern)
    if task == "spray":
        swath = LineString(r.points).buffer(spacing / 2 + 1e-6, cap_style="flat")
        uncovered = fmap.regions["field"].difference(swath).difference(cm.zones)
        # Everything outside the buffered zone lies within half a spacing of the pattern.
        assert uncovered.area < 1e-3 * region.area
        assert _sprayed(fmap, "field", pat) >= 0.99
    else:
        # Survey lines stop short of the edge by what the photos' footprint reaches beyond them.
        g = survey_geometry(DEFAULT_PROFILE)
        got = quality.goal_fraction(fmap, "field", pat.points, pat.working, DEFAULT_PROFILE.camera, SPRAY, g)
        assert got >= 0.99
    # Length from the pattern: about area / spacing plus the connections, not a constant.
    assert r.length_m > 0.8 * region.area / spacing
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


# --- sweep choice, cells, headland, coverage quality (issue 17) ----------------------------
SPRAY = DEFAULT_PROFILE.tank.swath_m


def _sprayed(fmap: FarmMap, region: str, pat: Pattern) -> float:
    """What the mission's coverage meter says the pattern sprays of region minus the raw zones."""
    return quality.goal_fraction(fmap, region, pat.points, pat.working, DEFAULT_PROFILE.camera, SPRAY)


def _cut_field() -> tuple[FarmMap, CollisionModel]:
    region = shapely.box(-400, -300, 400, 300)
    zone = shapely.box(100, 50, 200, 150)
    fmap = make_map([zone], [(-690, -690)], regions={"field": region})
    return fmap, CollisionModel(fmap, 10.0)


def test_cut_field_is_covered_cell_by_cell() -> None:
    fmap, cm = _cut_field()
    pat = pattern(fmap, "field", "spray", DEFAULT_PROFILE, cm)
    assert isinstance(pat, Pattern)
    assert pat.cells >= 3 and len(pat.cell_angles) == pat.cells
    assert cm.route_ok(pat.points) and independent_ok(cm, pat.points)
    area = fmap.regions["field"].intersection(cm.free)
    assert quality.fraction(quality.swath(pat.points, pat.working, SPRAY), area) >= 0.99
    assert _sprayed(fmap, "field", pat) >= 0.99  # the mission's meter: region minus the raw zone
    # Cell by cell: far fewer non-working metres than crossing the zone on every line.
    assert pat.length_m - pat.working_m < 0.1 * pat.length_m


def test_convex_uncut_field_is_one_cell() -> None:
    region = shapely.affinity.rotate(shapely.box(-300, -100, 300, 100), 25, origin=(0, 0))
    fmap = make_map([shapely.box(500, 500, 550, 550)], [(-690, -690)], regions={"field": region})
    pat = pattern(fmap, "field", "spray", DEFAULT_PROFILE, CollisionModel(fmap, 10.0))
    assert isinstance(pat, Pattern) and pat.cells == 1
    assert math.degrees(pat.angle_rad) == pytest.approx(25.0, abs=1e-6)


@pytest.mark.parametrize("passes", [1, 2])
def test_headland_passes_lie_inside_the_free_area(passes: int) -> None:
    fmap, cm = _cut_field()
    area = fmap.regions["field"].intersection(cm.free)
    runs, flown, interior, _ = assemble.headland_runs(area, SPRAY, passes, fmap.location("field"))
    assert flown == passes and len(runs) == 2 * passes  # the outer ring and the zone's, per pass
    inside = area.buffer(1e-6)
    for k, run in enumerate(runs):
        line = shapely.LineString(run)
        assert inside.covers(line)
        # On its offset, (k // 2 + 1/2) spacings in, but for the spikes into sharp corners.
        d = [area.boundary.distance(shapely.Point(p)) for p in run]
        assert max(d) == pytest.approx((k // 2 + 0.5) * SPRAY, abs=1e-6)
    assert interior.area == pytest.approx(area.buffer(-passes * SPRAY, join_style="mitre").area)
    spec = PatternSpec(region="field", task="spray", headland=passes)
    pat = pattern(fmap, "field", "spray", DEFAULT_PROFILE, cm, spec)
    assert isinstance(pat, Pattern) and pat.headland == passes
    assert cm.route_ok(pat.points) and independent_ok(cm, pat.points)
    assert quality.fraction(quality.swath(pat.points, pat.working, SPRAY), area) >= 0.99
    assert _sprayed(fmap, "field", pat) >= 0.99


@pytest.mark.parametrize("name", ["farm", "campus", "campus_field"])
@pytest.mark.parametrize("passes", [0, 1])
def test_spray_covers_every_shipped_region(name: str, passes: int) -> None:
    fmap = load_map(MAPS / f"{name}.geojson")
    cm = collision_model(fmap)
    for region in fmap.regions:
        spec = PatternSpec(region=region, task="spray", headland=passes)
        pat = pattern(fmap, region, "spray", DEFAULT_PROFILE, cm, spec)
        assert isinstance(pat, Pattern), (region, pat)
        got = _sprayed(fmap, region, pat)
        assert got >= 0.99, (region, passes, got)


@pytest.mark.parametrize("name", ["farm", "campus", "campus_field"])
def test_survey_photos_cover_every_shipped_region(name: str) -> None:
    fmap = load_map(MAPS / f"{name}.geojson")
    cm = collision_model(fmap)
    g = survey_geometry(DEFAULT_PROFILE)
    for region in fmap.regions:
        pat = pattern(fmap, region, "survey", DEFAULT_PROFILE, cm)
        assert isinstance(pat, Pattern), (region, pat)
        got = quality.goal_fraction(fmap, region, pat.points, pat.working, DEFAULT_PROFILE.camera, SPRAY, g)
        assert got >= 0.99, (region, got)


def test_pattern_is_the_same_twice() -> None:
    fmap = resolve_map("campus")
    cm = collision_model(fmap)
    for region in ("region_2", "region_3"):
        spec = PatternSpec(region=region, task="spray", headland=1)
        a = pattern(fmap, region, "spray", DEFAULT_PROFILE, cm, spec)
        b = pattern(fmap, region, "spray", DEFAULT_PROFILE, collision_model(resolve_map("campus")), spec)
        assert isinstance(a, Pattern) and a == b


def test_turn_time_counts_the_u_turns() -> None:
    region = shapely.box(0, 0, 400, 100)  # five 400 m lines, 20 m apart: four U-turns
    fmap = make_map([shapely.box(500, 500, 550, 550)], [(-690, -690)], regions={"field": region})
    pat = pattern(fmap, "field", "spray", DEFAULT_PROFILE, CollisionModel(fmap, 10.0))
    assert isinstance(pat, Pattern)
    v, a = DEFAULT_PROFILE.cruise_speed_mps, ref_accel(DEFAULT_PROFILE)
    per = turn_times_s(pat, DEFAULT_PROFILE, v)
    assert sum(per) == pytest.approx(turn_time_s(pat, DEFAULT_PROFILE, v))
    # Two right angles per U-turn, each passed at the vehicle's corner speed u (schemas/motion.py:
    # a near stop): braking and speeding up again cost (v - u)^2 / (a v) apiece.
    u = corner_speed(v, v, 0.0)
    assert u < 0.1
    assert turn_time_s(pat, DEFAULT_PROFILE, v) == pytest.approx(4 * 2 * (v - u) ** 2 / (a * v))
