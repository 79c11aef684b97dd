"""PFP: potential-field planning with the paper's chance constraint, done right.

The field (paper, eqs. 9–12) is PF(x) = AP(x) + RP(x): AP(x) = d(x, D) / d(O, D) attracts to the
destination; RP(x) = Σ_j Pr(x ∈ Z_j) repels, with the probability of collision under a position
error N(0, σ²) taken from the **signed distance to the polygon** Z_j (positive outside):
Pr = 1 − Φ(sd / σ). (The original used the largest signed distance to the lines through the
edges, which is right only for convex zones.) The boundary counts as one more obstacle (its
outside). A grid cell may be entered only if Pr ≤ δ (the chance constraint) and its clearance is
at least h/√2 (h: cell size), so that a move between neighbouring cell centres is collision-free.

Descent in a potential field stops in local minima. Here the descent is a best-first search on
PF (Barraquand & Latombe's "fill the basin" escape): the lowest cell of the frontier is expanded
next, so in a minimum the search spreads over its basin until it spills over, and it always
reaches the destination when the grid connects it. The grid path is then shortened with exact
segment checks (smooth.py) and validated. The repulsive grid depends only on the map, so it is
built once per collision model; a query computes AP and searches.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
import numpy.typing as npt
import shapely
from harpia.schemas.routing.collision import CollisionModel
from harpia.schemas.routing.raycast import FloatArray
from harpia.schemas.routing.route import XY, NoRoute, RouteResult
from harpia.schemas.routing.visgraph import finish, graph_for, search_ends
from harpia.services.paths.smooth import NO_CORNERS, refine
from scipy.special import ndtr

NAME = "pfp"
_NEIGH = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


class Field:
    """The repulsive potential and the admissible cells on a grid over the boundary's box."""

    def __init__(self, cm: CollisionModel, sigma_m: float, delta: float, cells: int) -> None:
        minx, miny, maxx, maxy = cm.boundary.bounds
        h = max(maxx - minx, maxy - miny) / cells
        self.h, self.x0, self.y0 = h, minx + h / 2, miny + h / 2
        self.nx = max(2, math.ceil((maxx - minx) / h))
        self.ny = max(2, math.ceil((maxy - miny) / h))
        gx = self.x0 + h * np.arange(self.nx)
        gy = self.y0 + h * np.arange(self.ny)
        X, Y = np.meshgrid(gx, gy, indexing="ij")
        pts = np.stack([X.ravel(), Y.ravel()], axis=1)
        rp = np.zeros(len(pts))
        clear = np.full(len(pts), np.inf)
        reach = 6.0 * sigma_m + h
        # The outside of the boundary: signed distance positive inside the field.
        inside_b = shapely.contains_xy(cm.boundary, pts[:, 0], pts[:, 1])
        geoms = shapely.points(pts)
        db = shapely.distance(cm.boundary.exterior, geoms)
        sd_b = np.where(inside_b, db, -db)
        rp += ndtr(-sd_b / sigma_m)
        clear = np.minimum(clear, sd_b)
        for z in cm.zone_parts:
            zx0, zy0, zx1, zy1 = z.bounds
            near = (pts[:, 0] > zx0 - reach) & (pts[:, 0] < zx1 + reach)
            near &= (pts[:, 1] > zy0 - reach) & (pts[:, 1] < zy1 + reach)
            idx = np.nonzero(near)[0]
            if len(idx) == 0:
                continue
            sub = pts[idx]
            d = shapely.distance(z.boundary, geoms[idx])
            sd = np.where(shapely.contains_xy(z, sub[:, 0], sub[:, 1]), -d, d)
            rp[idx] += ndtr(-sd / sigma_m)
            clear[idx] = np.minimum(clear[idx], sd)
        self.rp = rp.reshape(self.nx, self.ny)
        self.ok: npt.NDArray[np.bool_] = ((rp <= delta) & (clear >= h * math.sqrt(0.5) + 1e-6)).reshape(
            self.nx, self.ny
        )
        self.pts = pts

    def centre(self, i: int, j: int) -> XY:
        return (self.x0 + i * self.h, self.y0 + j * self.h)

    def attach(self, cm: CollisionModel, p: XY, k: int = 64) -> tuple[int, int] | None:
        """The nearest admissible cell whose centre p sees with a valid straight segment."""
        ok = self.ok.ravel()
        cand = np.nonzero(ok)[0]
        if len(cand) == 0:
            return None
        d2 = ((self.pts[cand] - np.asarray(p)) ** 2).sum(1)
        order = cand[np.argsort(d2)[:k]]
        vis = cm.segments_ok(np.broadcast_to(np.asarray(p, dtype=np.float64), (len(order), 2)), self.pts[order])
        hit = np.nonzero(vis)[0]
        if len(hit) == 0:
            return None
        flat = int(order[hit[0]])
        return flat // self.ny, flat % self.ny


_FIELDS: dict[tuple[tuple[str, float], float, float, int], Field] = {}


def field_for(cm: CollisionModel, sigma_m: float, delta: float, cells: int) -> Field:
    key = (cm.key, sigma_m, delta, cells)
    f = _FIELDS.get(key)
    if f is None:
        if len(_FIELDS) > 16:
            _FIELDS.clear()
        f = _FIELDS[key] = Field(cm, sigma_m, delta, cells)
    return f


def best_first(
    f: Field, start: tuple[int, int], goal: tuple[int, int], d_od: float, max_expand: int
) -> list[XY] | None:
    gx, gy = f.centre(*goal)
    scale = 1.0 / max(d_od, 1e-9)

    def pf(i: int, j: int) -> float:
        x, y = f.centre(i, j)
        return math.hypot(x - gx, y - gy) * scale + float(f.rp[i, j])

    parent: dict[tuple[int, int], tuple[int, int] | None] = {start: None}
    heap = [(pf(*start), start)]
    expanded = 0
    ok = f.ok
    while heap and expanded < max_expand:
        _, c = heapq.heappop(heap)
        expanded += 1
        if c == goal:
            out: list[XY] = []
            cur: tuple[int, int] | None = c
            while cur is not None:
                out.append(f.centre(*cur))
                cur = parent[cur]
            return out[::-1]
        for di, dj in _NEIGH:
            n = (c[0] + di, c[1] + dj)
            if 0 <= n[0] < f.nx and 0 <= n[1] < f.ny and n not in parent and ok[n]:
                parent[n] = c
                heapq.heappush(heap, (pf(*n), n))
    return None


def plan(
    cmodel: CollisionModel,
    origin_xy: XY,
    dest_xy: XY,
    rng: np.random.Generator | None = None,
    sigma_m: float = 2.5,
    delta: float = 0.05,
    cells: int = 300,
    max_expand: int = 200_000,
    use_corners: bool = True,
    **options: object,
) -> RouteResult:
    """rng unused: the field and the search are deterministic. use_corners=False: the grid path
    is shortened without snapping to visibility-graph corners (the benchmark's unseeded variant);
    the default snaps."""
    ends = search_ends(cmodel, origin_xy, dest_xy, NAME)
    if not isinstance(ends, tuple):
        return ends
    o, d, head, tail = ends
    f = field_for(cmodel, sigma_m, delta, cells)
    a, b = f.attach(cmodel, o), f.attach(cmodel, d)
    if a is None or b is None:
        which = "origin" if a is None else "destination"
        return NoRoute(f"pfp: no admissible grid cell in sight of the {which} (chance constraint {delta})", NAME)
    cells_path = best_first(f, a, b, math.dist(o, d), max_expand)
    if cells_path is None:
        return NoRoute("pfp: the destination is not reachable through cells meeting the chance constraint", NAME)
    corners: FloatArray = graph_for(cmodel).nodes if use_corners else NO_CORNERS
    path = refine(cmodel, [o, *cells_path, d], corners, elastic=True)
    return finish(cmodel, head, path, tail, NAME)
