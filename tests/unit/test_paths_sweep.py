"""Sweep choice: the kinematic time model, candidate directions, the direction choice, cell
decomposition and ordering, on real geometry."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import shapely
from harpia.schemas.motion import corner_speed
from harpia.services.paths import cells, choice, kinematics, order, sweep
from harpia.services.paths.coverage import long_side_angle
from shapely import affinity
from shapely.geometry import Polygon

V, A, S = 3.5, 2.5, 20.0  # cruise speed, max acceleration, spacing (the default sprayer)

RECT = shapely.box(0, 0, 400, 100)
TRAPEZOID = Polygon([(0, 0), (400, 0), (300, 150), (80, 150)])
L_SHAPE = Polygon([(0, 0), (300, 0), (300, 100), (100, 100), (100, 300), (0, 300)])
SKEWED_L = Polygon([(0, 0), (520, 40), (500, 160), (140, 150), (120, 420), (-20, 400)])


# --- the time model ----------------------------------------------------------------------
def test_straight_line_costs_nothing_extra() -> None:
    assert kinematics.polyline_time_s([(0, 0), (100, 0), (250, 0)], V, A) == pytest.approx(250 / V)
    assert kinematics.extra_time_s([(0, 0), (100, 0), (250, 0)], V, A) == pytest.approx(0.0, abs=1e-12)


def test_reversal_is_a_stop_and_a_right_angle_nearly_one() -> None:
    # A reversal is passed at CORNER_DV / 2 (a near stop): braking and starting again cost
    # (v - w)^2 / (a v) over flying through, v/a for a full stop.
    w = corner_speed(V, V, -1.0)
    assert w == pytest.approx(0.05)
    assert kinematics.extra_time_s([(0, 0), (100, 0), (0, 0)], V, A) == pytest.approx((V - w) ** 2 / (A * V))
    # Through a right angle at the vehicle's corner speed u (schemas/motion.py), as the
    # simulator's reference does: (v - u)^2 / (a v) in all.
    u = corner_speed(V, V, 0.0)
    assert 0.0 < u < 0.1
    assert kinematics.extra_time_s([(0, 0), (100, 0), (100, 100)], V, A) == pytest.approx((V - u) ** 2 / (A * V))
    # Too short to brake from cruise speed: it enters as fast as it can stop in 1 m, and leaves
    # as fast as it can reach in 1 m, each taking sqrt(2 / a).
    t = kinematics.polyline_time_s([(0, 0), (1, 0), (0, 0)], V, A)
    # (as if it stopped there: the reversal's 0.05 m/s shaves ~2 %)
    assert t == pytest.approx(2 * math.sqrt(2 / A), rel=0.03) and t < 2 * math.sqrt(2 / A)
    with pytest.raises(ValueError):
        kinematics.polyline_time_s([(0, 0), (1, 0)], 0.0, A)


def test_vertex_extras_add_up_and_sit_on_corners() -> None:
    pts = [(0.0, 0.0), (100.0, 0.0), (100.0, 0.0), (100.0, 20.0), (0.0, 20.0), (0.0, 40.0)]
    per = kinematics.vertex_extra_s(pts, V, A)
    assert len(per) == len(pts)
    assert sum(per) == pytest.approx(kinematics.extra_time_s(pts, V, A))
    assert per[0] == 0.0 and per[-1] == 0.0 and per[3] > 0.0


# --- directions --------------------------------------------------------------------------
def test_fold_is_a_half_turn_and_stable_near_pi() -> None:
    assert sweep.fold(math.pi - 1e-14) == 0.0
    assert sweep.fold(-0.25) == pytest.approx(math.pi - 0.25)
    assert sweep.fold(0.3 + math.pi) == pytest.approx(0.3)


def test_candidates_hold_every_edge_and_the_grid() -> None:
    rect = affinity.rotate(RECT, 31.0, origin=(0, 0))
    cands = sweep.candidate_angles(rect)
    assert cands == sorted(cands)
    for deg in (31.0, 121.0, 0.0, 5.0, 175.0):
        assert min(abs(c - math.radians(deg)) for c in cands) < 1e-9
    # The same polygon with its vertices in the other order or from another start: same list.
    rev = Polygon(list(rect.exterior.coords)[::-1])
    shifted = Polygon(list(rect.exterior.coords)[2:-1] + list(rect.exterior.coords)[:3])
    assert sweep.candidate_angles(rev) == cands == sweep.candidate_angles(shifted)


@pytest.mark.parametrize("field", [RECT, shapely.box(0, 0, 400, 205), TRAPEZOID, L_SHAPE, SKEWED_L])
def test_choice_beats_or_equals_the_long_side(field: Polygon) -> None:
    best = choice.choose(field, S, V, A, (0.0, 0.0))
    long_side = choice.evaluate(field, long_side_angle(field), S, V, A, (0.0, 0.0))
    assert best.parts and best.time_s <= long_side.time_s * (1 + 1e-9)


def test_long_side_is_not_always_fastest() -> None:
    # 205 m across needs 11 lines at 20 m; 400 m across needs 20 shorter ones, and the lines'
    # total length drops more than the 9 extra turns cost.
    field = shapely.box(0, 0, 400, 205)
    best = choice.choose(field, S, V, A, (0.0, 0.0))
    long_side = choice.evaluate(field, 0.0, S, V, A, (0.0, 0.0))
    assert best.angle == pytest.approx(math.pi / 2)
    assert best.time_s < long_side.time_s - 5.0  # ~6 s with the vehicle's near-stop corners


def test_thin_field_is_swept_along_its_length() -> None:
    field = affinity.rotate(shapely.box(0, 0, 600, 35), 23.0, origin=(0, 0))
    assert choice.choose(field, S, V, A, (0.0, 0.0)).angle == pytest.approx(math.radians(23.0))


@pytest.mark.parametrize("field", [RECT, TRAPEZOID, shapely.box(0, 0, 400, 205)])
@pytest.mark.parametrize("deg", [17.0, 63.0, 141.0, 270.0])
def test_rotated_copies_give_rotated_patterns(field: Polygon, deg: float) -> None:
    start = (-50.0, -40.0)
    base = choice.choose(field, S, V, A, start)
    rot = affinity.rotate(field, deg, origin=(0, 0))
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    turned = choice.choose(rot, S, V, A, (c * start[0] - s * start[1], s * start[0] + c * start[1]))
    assert sweep.fold(turned.angle - base.angle - math.radians(deg)) == pytest.approx(0.0, abs=1e-9)
    la = shapely.LineString(choice.polyline(base.parts)).length
    lb = shapely.LineString(choice.polyline(turned.parts)).length
    assert lb == pytest.approx(la, abs=1e-6)
    assert turned.time_s == pytest.approx(base.time_s, rel=1e-9)


# --- sweep lines -------------------------------------------------------------------------
def test_lines_reach_slanted_edges_under_the_whole_swath() -> None:
    sw = sweep.sweep(TRAPEZOID, 0.0, S)
    legs = sw.legs(0)
    band = shapely.union_all([shapely.LineString(leg).buffer(S / 2, cap_style="flat") for leg in legs])
    assert TRAPEZOID.difference(band).area < 1e-6 * TRAPEZOID.area
    # Clipped at the centre line instead, each slanted line end would leave a triangle.
    centre = shapely.intersection(shapely.MultiLineString([list(leg) for leg in legs]), TRAPEZOID)
    assert TRAPEZOID.difference(centre.buffer(S / 2, cap_style="flat")).area > 100.0
    ys = sorted({round(a[1], 9) for a, _ in legs})
    assert len(ys) == math.ceil(150 / S) and np.allclose(np.diff(ys), 150 / len(ys))


def test_legs_alternate_and_variants_mirror() -> None:
    sw = sweep.sweep(RECT, 0.0, S)
    legs = sw.legs(0)
    assert [b[0] > a[0] for a, b in legs] == [i % 2 == 0 for i in range(len(legs))]
    for v in range(4):
        all_legs = sw.legs(v)
        assert sw.ends(v) == (all_legs[0][0], all_legs[-1][1])
    assert sw.legs(1)[0][0][1] == pytest.approx(legs[-1][0][1])  # variant 1 starts at the top


def test_clip_leg_splits_at_a_hole_in_flight_order() -> None:
    free = shapely.box(0, 0, 100, 100).difference(shapely.box(40, -1, 60, 50))
    out = sweep.clip_leg((100.0, 25.0), (0.0, 25.0), free)
    assert [(round(a[0]), round(b[0])) for a, b in out] == [(100, 60), (40, 0)]
    assert sweep.clip_leg((10.0, 75.0), (90.0, 75.0), free) == [((10.0, 75.0), (90.0, 75.0))]


# --- cells -------------------------------------------------------------------------------
def test_convex_area_is_one_cell() -> None:
    assert cells.decompose(TRAPEZOID, 0.4) == [TRAPEZOID]


def test_a_hole_makes_four_cells_that_tile_the_area() -> None:
    area = shapely.box(-400, -300, 400, 300).difference(shapely.box(90, 40, 210, 160))
    for angle in (0.0, 0.3, math.pi / 2):
        parts = cells.decompose(area, angle)
        assert len(parts) == 4
        assert sum(p.area for p in parts) == pytest.approx(area.area)
        assert shapely.union_all(parts).symmetric_difference(area).area < 1e-9 * area.area  # snapped heights
        for p in parts:  # within a cell, every sweep line at that angle is one piece
            assert all(len(line) == 1 for line in sweep.sweep(p, angle, S).lines)


def test_monotone_l_is_one_cell_across_its_notch_three() -> None:
    assert len(cells.decompose(L_SHAPE, 0.0)) == 1
    assert len(cells.decompose(L_SHAPE, 3 * math.pi / 4)) == 3


# --- order -------------------------------------------------------------------------------
def test_order_is_the_exact_optimum_for_few_parts() -> None:
    rng = np.random.default_rng(7)
    parts = []
    for _ in range(5):
        a, b = rng.uniform(-500, 500, (2, 2))
        parts.append([((a[0], a[1]), (b[0], b[1])), ((b[0], b[1]), (a[0], a[1]))])
    start = (0.0, 0.0)

    def cost(seq: list[tuple[int, int]]) -> float:
        here, total = start, 0.0
        for i, v in seq:
            total += math.dist(here, parts[i][v][0])
            here = parts[i][v][1]
        return total + math.dist(here, start)

    brute = min(
        cost(list(zip(perm, vs, strict=True)))
        for perm in itertools.permutations(range(5))
        for vs in itertools.product(range(2), repeat=5)
    )
    got = order.order_parts(parts, start)
    assert sorted(i for i, _ in got) == list(range(5))
    assert cost(got) == pytest.approx(brute)


def test_many_parts_are_ordered_greedily_each_once() -> None:
    rng = np.random.default_rng(11)
    parts = [
        [((float(x), float(y)), (float(x) + 10, float(y)))] for x, y in rng.uniform(-500, 500, (order.EXACT_MAX + 4, 2))
    ]
    got = order.order_parts(parts, (0.0, 0.0))
    assert sorted(i for i, _ in got) == list(range(len(parts)))
    # Greedy: the first part is the one whose entry is nearest the start.
    assert got[0][0] == min(range(len(parts)), key=lambda i: math.dist((0.0, 0.0), parts[i][0][0]))
