"""Headland passes: rings along the inside of the free area's boundary, before the sweep.

Pass k (1-based) follows the boundary of `area` offset inwards by (k - 1/2) spacing, so the
passes' swaths tile a band k spacings wide along every edge, no-fly-zone margins included (a
ring per hole); the sweep then covers what is left, `area` offset inwards by k spacings. Offsets
use round joins: at a reflex corner the pass keeps its distance to the boundary (a mitred
corner would leave the corner's inner wedge under-sprayed); the interior uses mitred ones. Rings are oriented
counter-clockwise (holes clockwise) whatever the GEOS release returns.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import shapely
from harpia.schemas.routing.route import XY
from harpia.services.paths.cells import polygons
from shapely.geometry import LinearRing, Polygon
from shapely.geometry.base import BaseGeometry

Ring = tuple[XY, ...]  # closed: first == last
SPIKE_BELOW_DEG = 135.0  # corners sharper than this get a spike (a right angle leaves 21 % of s²/4)
CUT_INSET_M = 0.05  # a cut-edge pass runs this far inside free space's boundary


def _ring(r: LinearRing, ccw: bool) -> Ring:
    pts = [(float(x), float(y)) for x, y, *_ in r.coords]
    if r.is_ccw != ccw:
        pts.reverse()
    return tuple(pts)


def passes(area: BaseGeometry, spacing: float, count: int) -> tuple[list[list[Ring]], BaseGeometry]:
    """Per pass (outermost first) its rings, and the interior left to sweep (maybe empty)."""
    out: list[list[Ring]] = []
    for k in range(1, count + 1):
        off = shapely.make_valid(area.buffer(-(k - 0.5) * spacing))
        rings: list[Ring] = []
        for poly in polygons(off):
            rings.append(_ring(poly.exterior, True))
            rings.extend(_ring(h, False) for h in poly.interiors)
        if not rings:
            break
        out.append(rings)
    # The interior with mitred joins: its reflex corners stay corners, not arcs of 8 vertices
    # each, which would add a candidate direction and a cell cut per vertex to the sweep's
    # choice; the mitre lies on the area's side, so the interior stays inside the area.
    interior = shapely.make_valid(area.buffer(-len(out) * spacing, join_style="mitre")) if out else area
    return out, shapely.MultiPolygon(polygons(interior)) if polygons(interior) else Polygon()


def start_at(ring: Ring, p: XY) -> Ring:
    """The same closed ring, starting (and ending) at its point nearest to p."""
    line = shapely.LineString(ring)
    t = line.project(shapely.Point(p))
    q = line.interpolate(t)
    qxy = (float(q.x), float(q.y))
    acc = 0.0
    for i in range(len(ring) - 1):
        a, b = ring[i], ring[i + 1]
        seg = ((b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2) ** 0.5
        if acc + seg >= t:
            body = [qxy, *ring[i + 1 :], *ring[1 : i + 1], qxy]
            return tuple(q for j, q in enumerate(body) if j == 0 or q != body[j - 1])
        acc += seg
    return ring


def spiked(
    ring: Ring,
    spacing: float,
    ok: Callable[[XY, XY], bool] = lambda p, q: True,
    max_interior_deg: float = SPIKE_BELOW_DEG,
) -> list[XY]:
    """The ring with a spike into each sharp convex corner: an inward offset's corner C sits
    (spacing/2) / sin(b/2) from the area's vertex (b the corner's interior angle), so the swath
    along the two legs leaves the corner's tip unsprayed; flying from C towards the vertex until
    it is spacing/2 away, and back, covers it. Counter-clockwise rings turn left at convex
    corners (clockwise hole rings turn right at theirs: the same test on the cross product's
    sign relative to the ring's orientation). A spike that `ok` refuses (it would leave free
    space: a corner narrower than the ring suggests) is left out."""
    pts = list(ring[:-1])
    n = len(pts)
    if n < 3:
        return list(ring)
    ccw = shapely.LinearRing(ring).is_ccw
    half = spacing / 2.0
    limit = math.radians(180.0 - max_interior_deg)  # heading change above which to spike
    out: list[XY] = []
    for i in range(n + 1):
        c = pts[i % n]
        out.append(c)
        a, b = pts[(i - 1) % n], pts[(i + 1) % n]
        ux, uy = c[0] - a[0], c[1] - a[1]
        vx, vy = b[0] - c[0], b[1] - c[1]
        lu, lv = math.hypot(ux, uy), math.hypot(vx, vy)
        if lu <= 1e-9 or lv <= 1e-9:
            continue
        ux, uy, vx, vy = ux / lu, uy / lu, vx / lv, vy / lv
        cross = ux * vy - uy * vx
        turn = math.atan2(cross, ux * vx + uy * vy)
        convex = cross > 0.0 if ccw else cross < 0.0
        if not convex or abs(turn) <= limit:
            continue
        bx, by = ux - vx, uy - vy  # outward along the bisector
        lb = math.hypot(bx, by)
        reach = half / max(math.cos(abs(turn) / 2.0), 1e-6) - half
        tip = (c[0] + bx / lb * reach, c[1] + by / lb * reach)
        if ok(c, tip):
            out.extend([tip, c])
    return out


def cut_edges(area: BaseGeometry, region: BaseGeometry, inset: float = CUT_INSET_M) -> list[list[XY]]:
    """The parts of the area's boundary that are not the region's (no-fly-zone margins, the
    map's boundary), moved `inset` inwards so that a pass along them stays in free space."""
    inner = area.buffer(-inset, join_style="mitre")
    if inner.is_empty:
        return []
    near_cut = area.boundary.difference(region.boundary.buffer(inset * 4.0)).buffer(inset * 2.0)
    lines = shapely.line_merge(shapely.intersection(inner.boundary, near_cut))
    out: list[list[XY]] = []
    for g in shapely.get_parts(lines):
        if g.geom_type == "LineString" and g.length > spacing_floor(inset):
            out.append([(float(x), float(y)) for x, y, *_ in g.coords])
    return out


def spacing_floor(inset: float) -> float:
    return 10.0 * inset  # shorter bits are the inset's own corner rounding, not an edge
