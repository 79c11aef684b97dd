"""Boustrophedon cell decomposition (Choset's), for one sweep direction.

In the frame where sweep lines are horizontal, cut the area at the height of every vertex into
slabs; a slab's connected pieces are trapezoids. Two pieces of neighbouring slabs that touch
along a horizontal edge join one cell when each is the other's only neighbour across that edge:
so cells split exactly where a horizontal line's intersection with the area changes its number
of pieces (the critical points, where a no-fly zone's margin begins or ends, or a notch opens),
and within a cell every sweep line is one piece. A convex area is one cell without cutting.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

_Y_DIGITS = 7  # vertex heights equal to this many digits (0.1 µm) are one critical height
_TOUCH_M = 1e-6  # pieces sharing less edge than this only touch at a point


def is_convex(area: BaseGeometry) -> bool:
    if not isinstance(area, Polygon) or len(area.interiors) > 0:
        return False
    return bool(area.area >= area.convex_hull.area * (1.0 - 1e-9))


def polygons(geom: BaseGeometry) -> list[Polygon]:
    """The polygonal parts of a geometry with some area."""
    tiny = 1e-9 * max(1.0, float(geom.area))
    return [p for p in shapely.get_parts(geom) if isinstance(p, Polygon) and p.area > tiny]


def decompose(area: BaseGeometry, angle: float) -> list[Polygon]:
    """The cells of `area` for sweep lines at `angle`, bottom to top then left to right."""
    if isinstance(area, Polygon) and is_convex(area):
        return [area]
    rot = affinity.rotate(area, -angle, origin=(0.0, 0.0), use_radians=True)
    # Snap heights to _Y_DIGITS so that vertices a rounding apart share one cut exactly: a cut
    # 1e-8 below a vertex would leave the vertex's tip in the slab above, joining through a
    # sliver the two pieces that it separates (and then a cell would not be monotone).
    rot = shapely.make_valid(shapely.transform(rot, lambda c: np.column_stack([c[:, 0], np.round(c[:, 1], _Y_DIGITS)])))
    minx, miny, maxx, maxy = rot.bounds
    heights: set[float] = set()
    for poly in polygons(rot):
        for ring in (poly.exterior, *poly.interiors):
            heights.update(float(y) for _, y in ring.coords)
    levels = [miny, *sorted(h for h in heights if miny < h < maxy), maxy]
    slabs = shapely.box(minx - 1.0, levels[:-1], maxx + 1.0, levels[1:])
    pieces: list[list[Polygon]] = [polygons(g) for g in shapely.intersection(slabs, rot)]
    # Adjacency across each cut: piece (i, a) below, (i + 1, b) above.
    index: dict[tuple[int, int], int] = {}
    for i, row in enumerate(pieces):
        for a in range(len(row)):
            index[(i, a)] = len(index)
    up: dict[int, list[int]] = {k: [] for k in index.values()}
    down: dict[int, list[int]] = {k: [] for k in index.values()}
    for i in range(len(pieces) - 1):
        for a, p in enumerate(pieces[i]):
            for b, q in enumerate(pieces[i + 1]):
                if p.intersection(q).length > _TOUCH_M:
                    up[index[(i, a)]].append(index[(i + 1, b)])
                    down[index[(i + 1, b)]].append(index[(i, a)])
    parent = list(range(len(index)))

    def root(k: int) -> int:
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    for k, ups in up.items():
        if len(ups) == 1 and len(down[ups[0]]) == 1:
            parent[root(ups[0])] = root(k)
    groups: dict[int, list[Polygon]] = {}
    flat = [p for row in pieces for p in row]
    for k in range(len(flat)):
        groups.setdefault(root(k), []).append(flat[k])
    cells: list[tuple[float, float, Polygon]] = []
    for members in groups.values():
        merged = shapely.union_all(members)
        for cell in polygons(merged):
            b = cell.bounds
            back = affinity.rotate(cell, angle, origin=(0.0, 0.0), use_radians=True)
            cells.append((round(b[1], _Y_DIGITS), round(b[0], _Y_DIGITS), back))
    cells.sort(key=lambda t: (t[0], t[1]))
    return [c for _, _, c in cells]
