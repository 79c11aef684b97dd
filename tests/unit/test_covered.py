"""The coverage meter (schemas/routing/covered.py): covered shares checked against areas computed
by hand, no-fly zones out of both sides of the fraction, spray per agent, photo footprints that
turn with the heading, litres and photos credited to regions, incremental = all at once."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import pytest
import shapely
from harpia.schemas.drone import CameraProfile
from harpia.schemas.frame import EnuFrame
from harpia.schemas.geo import FarmMap, map_from_geojson
from harpia.schemas.routing import covered
from harpia.schemas.routing.covered import CoverageMeter, GoalKind, footprint
from shapely.geometry import LineString, Polygon

# The map's own frame is the centre of its bounding box in degrees. A box symmetric in metres is
# not symmetric in latitude (the tangent plane curves away), so the boundary's north edge is
# moved by the few millimetres that make the map's frame this one: local coordinates below are
# then the map's to well under a micrometre.
FRAME = EnuFrame(-47.9, -22.0)


def _north_edge(x: float, south: float) -> float:
    want = 2 * FRAME.lat0 - FRAME.to_wgs84(x, south)[1]
    y = -south
    for _ in range(5):
        y += (want - FRAME.to_wgs84(x, y)[1]) * 110_000.0
    return y


BOUNDARY = shapely.box(-400, -300, 400, _north_edge(400.0, -300.0))
FIELD = shapely.box(-200, -100, 200, 100)  # 8 ha
EAST = shapely.box(250, -100, 350, 100)  # 2 ha
POND = shapely.box(-50, -25, 50, 25)  # a no-fly zone inside the field: 5000 m2
ISLET = shapely.box(-30, -10, -10, 10)  # a region wholly inside the pond
HOME = (-300.0, -200.0)
FIELD_FREE_M2 = 80_000.0 - 5_000.0
SWATH = 20.0
# A camera whose footprint at 100 m is 200 m across track, 100 m along.
CAMERA = CameraProfile(sensor_w_mm=20.0, sensor_h_mm=10.0, focal_mm=10.0)


def _ring(p: Polygon, frame: EnuFrame) -> list[list[float]]:
    xs, ys = (np.array(v) for v in p.exterior.xy)
    lon, lat = frame.to_wgs84_arrays(xs, ys)
    return [[a, b] for a, b in zip(lon.tolist(), lat.tolist(), strict=True)]


def _feature(kind: str, name: str, geometry: dict[str, Any]) -> dict[str, Any]:
    return {"type": "Feature", "properties": {"kind": kind, "name": name}, "geometry": geometry}


def _doc(frame: EnuFrame) -> dict[str, Any]:
    feats = [_feature("boundary", "fence", {"type": "Polygon", "coordinates": [_ring(BOUNDARY, frame)]})]
    for kind, name, poly in [("region", "field", FIELD), ("region", "east", EAST), ("region", "islet", ISLET)]:
        feats.append(_feature(kind, name, {"type": "Polygon", "coordinates": [_ring(poly, frame)]}))
    feats.append(_feature("nfz", "pond", {"type": "Polygon", "coordinates": [_ring(POND, frame)]}))
    feats.append(_feature("base", "home", {"type": "Point", "coordinates": list(frame.to_wgs84(*HOME))}))
    return {"type": "FeatureCollection", "name": "test_field", "features": feats}


def map_doc() -> dict[str, Any]:
    """The test map as GeoJSON (a new copy each time)."""
    return _doc(FRAME)


def field_map() -> FarmMap:
    fm = map_from_geojson(map_doc(), "test")
    assert (fm.frame.lon0, fm.frame.lat0) == pytest.approx((FRAME.lon0, FRAME.lat0), abs=1e-12)
    assert fm.regions["field"].bounds == pytest.approx(FIELD.bounds, abs=1e-6)
    return fm


def line_points(y: float, x0: float, x1: float, step: float = 3.5) -> list[tuple[float, float]]:
    """A sweep line sampled as telemetry would be, every `step` metres, both ends included."""
    n = max(1, math.ceil(abs(x1 - x0) / step))
    return [(x0 + (x1 - x0) * i / n, y) for i in range(n + 1)]


def lawnmower(
    meter: CoverageMeter, agent: str, skip: frozenset[int] = frozenset(), region: Polygon = FIELD
) -> list[float]:
    """Spray `region` (a box) line by line, `SWATH` apart, boustrophedon; lines in `skip` are
    not sprayed (flown with the sprayer off). Returns the lines' y."""
    minx, miny, maxx, maxy = region.bounds
    ys = [miny + SWATH / 2 + i * SWATH for i in range(round((maxy - miny) / SWATH))]
    for i, y in enumerate(ys):
        if i in skip:
            continue
        pts = line_points(y, minx, maxx) if i % 2 == 0 else line_points(y, maxx, minx)
        for p, q in itertools.pairwise(pts):
            meter.spray(agent, p, q, litres=0.01)
        meter.spray_off(agent)
    return ys


def meter() -> CoverageMeter:
    return CoverageMeter(field_map(), CAMERA, SWATH)


def test_target_is_region_minus_raw_no_fly_zones() -> None:
    m = meter()
    assert m.target("field").area == pytest.approx(FIELD_FREE_M2, rel=1e-9)
    assert m.target("east").area == pytest.approx(20_000.0, rel=1e-9)
    assert m.target("islet").is_empty
    assert m.fraction("islet", "take_image") == 1.0  # nothing to cover: nothing left uncovered
    assert m.fraction("field", "take_image") == 0.0 and m.fraction("field", "pulverize") == 0.0


def test_a_full_lawnmower_covers_the_field() -> None:
    m = meter()
    lawnmower(m, "A")
    assert m.fraction("field", "pulverize", "A") >= 0.99
    assert m.fraction("field", "pulverize", "A") == pytest.approx(1.0, abs=1e-6)
    assert m.fraction("field", "pulverize") == m.fraction("field", "pulverize", "A")  # "" = any agent
    assert m.fraction("east", "pulverize", "A") == 0.0
    # 10 lines of 400 m, each one LineString (not 115 rectangles): area = swath × length.
    assert m.sprayed_m("A") == pytest.approx(4000.0)
    assert m.covered_geometry("pulverize", "A").area == pytest.approx(80_000.0, rel=1e-6)


def test_lines_missing_give_the_share_computed_by_hand() -> None:
    m = meter()
    ys = lawnmower(m, "A", skip=frozenset({2, 5}))
    assert (ys[2], ys[5]) == (-50.0, 10.0)
    # Line 2 leaves y in [-60, -40] bare: 400 × 20, clear of the pond. Line 5 leaves [0, 20]:
    # 400 × 20 of which 100 × 20 is pond, not asked for.
    missing = 400 * 20 + (400 * 20 - 100 * 20)
    assert m.fraction("field", "pulverize", "A") == pytest.approx((FIELD_FREE_M2 - missing) / FIELD_FREE_M2, abs=1e-6)
    assert m.fraction("field", "pulverize", "A") < 0.99


def test_a_region_sprayed_with_another_agent_is_not_covered() -> None:
    m = meter()
    lawnmower(m, "A")
    assert m.fraction("field", "pulverize", "B") == 0.0
    lawnmower(m, "B", skip=frozenset(range(5)))  # the northern half with B
    assert m.fraction("field", "pulverize", "B") == pytest.approx((40_000.0 - 2_500.0) / FIELD_FREE_M2, abs=1e-6)
    assert m.fraction("field", "pulverize", "A") == pytest.approx(1.0, abs=1e-6)
    assert m.agents() == ["A", "B"]
    assert m.litres_in("field", "B") == pytest.approx(0.01 * 5 * 115)  # 5 lines of 115 segments
    assert m.litres_in("field") == pytest.approx(0.01 * 15 * 115)


def test_no_fly_zone_is_out_of_numerator_and_denominator() -> None:
    m = meter()
    # Only the pond, wetted: nothing of the target.
    for y in (-15.0, 5.0, 15.0):
        m.spray("A", (-50.0, y), (50.0, y))
        m.spray_off()
    assert m.fraction("field", "pulverize", "A") == pytest.approx(0.0, abs=1e-9)
    # Every line flown around the pond (sprayer off over it): still fully covered.
    m2 = meter()
    for y in (-90.0 + 20 * i for i in range(10)):
        if abs(y) + SWATH / 2 <= 25:  # lines whose swath across the pond is all pond
            for x0, x1 in ((-200.0, -50.0), (50.0, 200.0)):
                m2.spray("A", (x0, y), (x1, y))
                m2.spray_off()
        else:
            m2.spray("A", (-200.0, y), (200.0, y))
    assert m2.fraction("field", "pulverize", "A") == pytest.approx(1.0, abs=1e-6)
    # Counted against the whole field, the 100 m × 40 m left dry over the pond would show.
    whole_field = m2.covered_geometry("pulverize", "A").intersection(FIELD).area / FIELD.area
    assert whole_field == pytest.approx((80_000.0 - 100 * 40) / 80_000.0, abs=1e-6)


def test_photo_footprint_turns_with_the_heading() -> None:
    # Heading 0: the top edge to the north, the 200 m width east-west.
    assert footprint(0, 0, 100, 0, CAMERA).bounds == pytest.approx((-100, -50, 100, 50))
    assert footprint(0, 0, 100, 90, CAMERA).bounds == pytest.approx((-50, -100, 50, 100))
    assert footprint(0, 0, 100, 180, CAMERA).bounds == pytest.approx((-100, -50, 100, 50))
    f45 = footprint(10, 20, 100, 45, CAMERA)
    assert f45.area == pytest.approx(200 * 100)
    # The middle of the top edge lies 50 m from the centre towards the north-east.
    top = shapely.Point(10 + 50 / math.sqrt(2), 20 + 50 / math.sqrt(2))
    assert f45.exterior.distance(top) == pytest.approx(0.0, abs=1e-9)
    assert f45.exterior.distance(shapely.Point(10 + 50, 20 + 50)) > 1.0
    # On the 100 m × 200 m region east, the footprint covers half or all of it.
    for heading, share in ((0.0, 0.5), (90.0, 1.0), (270.0, 1.0)):
        m = meter()
        m.photo(300.0, 0.0, 100.0, heading)
        assert m.fraction("east", "take_image") == pytest.approx(share, abs=1e-9)
        assert m.fraction("east", "pulverize") == 0.0  # photos are no spray
    # Footprint ∝ altitude: at 50 m, 100 × 50.
    m = meter()
    m.photo(300.0, 0.0, 50.0, 0.0)
    assert m.fraction("east", "take_image") == pytest.approx(5_000.0 / 20_000.0, abs=1e-9)


def test_photos_counted_by_region_of_their_centre() -> None:
    m = meter()
    m.photo(0.0, 90.0, 10.0, 0.0)  # field
    m.photo(-200.5, 0.0, 10.0, 0.0)  # just outside the field's west edge: still its photo
    m.photo(300.0, 0.0, 10.0, 0.0)  # east
    m.photo(0.0, 250.0, 10.0, 0.0)  # in no region
    assert (m.photos, m.photos_in("field"), m.photos_in("east"), m.photos_in("islet")) == (4, 2, 1, 0)
    m.photo(-20.0, 0.0, 10.0, 0.0)  # on the islet, which lies in the field: counts for both
    assert (m.photos_in("field"), m.photos_in("islet")) == (3, 1)
    m.fraction("field", "take_image")  # merging the footprints keeps the counts
    m.photo(0.0, -90.0, 10.0, 0.0)
    assert m.photos_in("field") == 4


def test_litres_credited_where_they_fell() -> None:
    m = meter()
    m.spray("A", (0.0, 50.0), (10.0, 50.0), litres=0.5)
    m.spray("A", (300.0, 0.0), (300.0, 10.0), litres=0.25)
    m.spray("A", (0.0, 250.0), (10.0, 250.0), litres=0.125)  # outside every region
    m.spray("B", (10.0, 50.0), (20.0, 50.0), litres=1.0)
    assert m.litres_in("field", "A") == 0.5 and m.litres_in("east", "A") == 0.25
    assert m.litres_in("", "A") == 0.125 and m.litres_in("field") == 1.5 and m.litres == 1.875
    # The islet lies in the field (regions may nest): a drop on it counts for both.
    m.spray("B", (-20.0, 0.0), (-20.0, 2.0), litres=2.0)
    assert m.litres_in("islet", "B") == 2.0 and m.litres_in("field", "B") == 3.0 and m.litres_in("east") == 0.25


def test_asking_as_it_goes_equals_asking_at_the_end() -> None:
    live, once = meter(), meter()
    rng = np.random.default_rng(7)
    shots = rng.uniform(-200, 200, (300, 2))
    for i, (x, y) in enumerate(shots.tolist()):
        for mm in (live, once):
            mm.photo(x, y, 20.0, float(i * 7 % 360))
        if i % 37 == 0:
            live.fraction("field", "take_image")
    ys = lawnmower(live, "A", skip=frozenset({3}))
    for k in range(len(ys)):
        live.fraction("field", "pulverize", "A")
        if k == 4:
            break
    lawnmower(once, "A", skip=frozenset({3}))
    kinds: tuple[GoalKind, ...] = ("take_image", "pulverize")
    for kind in kinds:
        assert live.fraction("field", kind) == pytest.approx(once.fraction("field", kind), abs=1e-9)
    # Same calls in the same order: the very same geometry (no randomness, no clock).
    again = meter()
    for i, (x, y) in enumerate(shots.tolist()):
        again.photo(x, y, 20.0, float(i * 7 % 360))
    lawnmower(again, "A", skip=frozenset({3}))
    assert again.covered_geometry("take_image").wkb == once.covered_geometry("take_image").wkb
    assert again.covered_geometry("pulverize", "A").wkb == once.covered_geometry("pulverize", "A").wkb


def test_a_long_winding_piece_is_buffered_whole(monkeypatch: pytest.MonkeyPatch) -> None:
    """A sprayer left on through turns: cut into pieces of MAX_OPEN_POINTS, the union is still
    the buffer of the whole line (no wedge missing at a cut)."""
    monkeypatch.setattr(covered, "MAX_OPEN_POINTS", 7)
    pts = [(-190.0 + 13.0 * i, -60.0 + (45.0 if i % 2 else 0.0) + 0.5 * i) for i in range(29)]
    m = meter()
    for p, q in itertools.pairwise(pts):
        m.spray("A", p, q)
    whole = LineString(pts).buffer(SWATH / 2, quad_segs=covered._QUAD_SEGS, cap_style="flat", join_style="round")
    got = m.covered_geometry("pulverize", "A")
    assert got.symmetric_difference(whole).area < 1e-6 * whole.area
    # Without the shared segment at each cut, the outside of the turn there would be missing.
    cut = shapely.union_all(
        [
            LineString(pts[i : i + 7]).buffer(SWATH / 2, quad_segs=covered._QUAD_SEGS, cap_style="flat")
            for i in range(0, len(pts) - 1, 6)
        ]
    )
    assert whole.difference(cut).area > 1.0
    # Segments that do not join start a new piece: the gap between them stays dry.
    m2 = meter()
    m2.spray("A", (-200.0, 0.0), (-100.0, 0.0))
    m2.spray("A", (100.0, 0.0), (200.0, 0.0))
    assert m2.covered_geometry("pulverize", "A").area == pytest.approx(2 * 100 * SWATH)
    assert m2.sprayed_m() == pytest.approx(200.0)


def test_pieces_of_any_length_asked_at_once() -> None:
    m = meter()
    for y, step in ((-90.0, 400.0), (-70.0, 100.0), (-50.0, 3.5)):  # 2, 5 and 116 points
        for p, q in itertools.pairwise(line_points(y, -200.0, 200.0, step)):
            m.spray("A", p, q)
        m.spray_off()
    assert m.covered_geometry("pulverize", "A").area == pytest.approx(3 * 400 * SWATH)


def test_a_hover_with_the_sprayer_on_adds_no_swath() -> None:
    m = meter()
    m.spray("A", (0.0, 50.0), (0.0, 50.0), litres=0.2)
    assert m.covered_geometry("pulverize", "A").is_empty and m.litres_in("field", "A") == 0.2


def test_swath_must_be_positive() -> None:
    with pytest.raises(ValueError, match="swath"):
        CoverageMeter(field_map(), CAMERA, 0.0)
