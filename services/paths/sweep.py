"""Sweep lines over one cell in one direction, and the candidate directions.

In a frame rotated by -angle the lines are horizontal: `n = ceil(height / spacing)` of them,
`d = height / n <= spacing` apart, the outer ones d/2 from the cell's bottom and top, so each
line owns the band `y ± d/2` and the bands tile the cell. A line's ends are not where its centre
crosses the boundary but the x-extent of the cell inside its band: with a flat-capped swath,
stopping at the centre's crossing leaves a triangle unsprayed at every slanted edge
(spacing² tan(slant) / 8 per line end); reaching the band's extent covers it.

Directions are folded into [0, pi) (a direction and its opposite are one sweep) and rounded, so
a direction computed from a polygon's edges does not depend on the order in which a GEOS
release returns the polygon's vertices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from harpia.schemas.routing.route import XY
from shapely import affinity
from shapely.geometry.base import BaseGeometry

GRID_DEG = 5.0  # the uniform directions tried besides the edges
_ANGLE_DIGITS = 12  # folded angles equal to this many digits are one candidate
_FOLD_TO_ZERO = 1e-9  # within this of pi is a horizontal direction that rounding pushed below 0
_MIN_PIECE_M = 1e-3  # pieces shorter than this are tangencies, not lines to fly
_MIN_EDGE_M = 1e-6

Piece = tuple[float, float, float]  # (y, x0, x1) in the rotated frame, x0 < x1


def fold(angle: float) -> float:
    """The direction in [0, pi), rounded; values a rounding below pi fold to 0."""
    theta = angle % math.pi
    return 0.0 if math.pi - theta < _FOLD_TO_ZERO else round(theta, _ANGLE_DIGITS)


def edge_angles(geom: BaseGeometry) -> list[float]:
    """The folded directions of every edge of a polygonal geometry, sorted, unique."""
    out: set[float] = set()
    for poly in shapely.get_parts(geom):
        if poly.geom_type != "Polygon":
            continue
        for ring in (poly.exterior, *poly.interiors):
            c = np.asarray(ring.coords)[:, :2]
            d = np.diff(c, axis=0)
            for dx, dy in d[np.hypot(d[:, 0], d[:, 1]) > _MIN_EDGE_M]:
                out.add(fold(math.atan2(float(dy), float(dx))))
    return sorted(out)


def candidate_angles(geom: BaseGeometry) -> list[float]:
    """Every edge direction plus a uniform grid, sorted (the order is the tie-break)."""
    grid = {fold(math.radians(k * GRID_DEG)) for k in range(round(180.0 / GRID_DEG))}
    return sorted(grid | set(edge_angles(geom)))


def _merge(intervals: list[tuple[float, float]]) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []
    for a, b in sorted(intervals):
        if out and a <= out[-1][1] + _MIN_PIECE_M:
            out[-1] = (out[-1][0], max(out[-1][1], b))
        else:
            out.append((a, b))
    return out


@dataclass(frozen=True)
class Sweep:
    """One cell's lines in one direction: per line (bottom to top), its pieces."""

    angle: float
    spacing_m: float  # the requested spacing (lines are at most this far apart)
    lines: tuple[tuple[Piece, ...], ...]

    @property
    def working_m(self) -> float:
        return sum(x1 - x0 for line in self.lines for _, x0, x1 in line)

    def legs(self, variant: int = 0) -> list[tuple[XY, XY]]:
        """The working legs in flight order, in the map frame. Variant bit 0: start at the top
        line; bit 1: fly the first line right to left."""
        rows = list(reversed(self.lines)) if variant & 1 else list(self.lines)
        c, s = math.cos(self.angle), math.sin(self.angle)
        out: list[tuple[XY, XY]] = []
        flip = bool(variant & 2)
        for row in rows:
            pieces = [(y, b, a) for y, a, b in reversed(row)] if flip else list(row)
            for y, a, b in pieces:
                out.append(((c * a - s * y, s * a + c * y), (c * b - s * y, s * b + c * y)))
            flip = not flip
        return out

    def ends(self, variant: int) -> tuple[XY, XY]:
        """(entry, exit) of the variant, without building every leg."""
        c, s = math.cos(self.angle), math.sin(self.angle)
        first, last = (self.lines[-1], self.lines[0]) if variant & 1 else (self.lines[0], self.lines[-1])
        flip_first = bool(variant & 2)
        flip_last = flip_first != ((len(self.lines) - 1) % 2 == 1)
        y0, a0, b0 = first[-1] if flip_first else first[0]
        y1, a1, b1 = last[0] if flip_last else last[-1]
        x0 = b0 if flip_first else a0
        x1 = a1 if flip_last else b1
        return (c * x0 - s * y0, s * x0 + c * y0), (c * x1 - s * y1, s * x1 + c * y1)


def sweep(cell: BaseGeometry, angle: float, spacing: float) -> Sweep:
    """The lines over `cell` at `angle`, each reaching the extent of the cell in its band."""
    rot = affinity.rotate(cell, -angle, origin=(0.0, 0.0), use_radians=True)
    minx, miny, maxx, maxy = rot.bounds
    height = maxy - miny
    n = max(1, math.ceil(height / spacing - 1e-9))
    d = height / n
    ys = miny + d / 2.0 + np.arange(n) * d
    bands = shapely.box(minx - 1.0, ys - d / 2.0, maxx + 1.0, ys + d / 2.0)
    cuts = shapely.intersection(bands, rot)
    parts, owner = shapely.get_parts(cuts, return_index=True)
    tiny = 1e-9 * max(1.0, float(rot.area))
    ok = (shapely.get_type_id(parts) == 3) & (shapely.area(parts) > tiny)  # 3: Polygon
    box = shapely.bounds(parts)
    per_line: list[list[tuple[float, float]]] = [[] for _ in range(n)]
    for k in np.flatnonzero(ok):
        per_line[int(owner[k])].append((float(box[k, 0]), float(box[k, 2])))
    lines: list[tuple[Piece, ...]] = []
    for y, iv in zip(ys, per_line, strict=True):
        pieces = tuple((float(y), a, b) for a, b in _merge(iv) if b - a > _MIN_PIECE_M)
        if pieces:
            lines.append(pieces)
    return Sweep(angle, spacing, tuple(lines))


def clip_leg(a: XY, b: XY, free: BaseGeometry) -> list[tuple[XY, XY]]:
    """The parts of leg a→b inside `free`, in the leg's direction (an extended line end may
    leave free space: beyond the map's boundary or into a no-fly zone's margin). The parts'
    ends are GEOS's own intersection points, which lie on free space's boundary."""
    line = shapely.LineString([a, b])
    if free.covers(line):
        return [(a, b)]
    spans: list[tuple[float, XY, XY]] = []
    for part in shapely.get_parts(shapely.intersection(line, free)):
        if part.geom_type == "LineString" and part.length > _MIN_PIECE_M:
            c = np.asarray(part.coords)[:, :2]
            p, q = (float(c[0, 0]), float(c[0, 1])), (float(c[-1, 0]), float(c[-1, 1]))
            tp, tq = line.project(shapely.Point(p)), line.project(shapely.Point(q))
            spans.append((tp, p, q) if tp <= tq else (tq, q, p))
    return [(p, q) for _, p, q in sorted(spans)]
