"""Exact shortest paths: the visibility graph of free space (buffered zones and the boundary).

A shortest path in a polygonal domain bends only at reflex vertices of free space (convex corners
of zones, concave corners of the boundary). The graph of those vertices, with an edge wherever the
whole segment lies in free space, is built once per collision model, and all-pairs shortest
distances are precomputed (scipy's Dijkstra). A query only tests which nodes the two endpoints
see and takes min over (i, j) of |o-i| + D[i, j] + |j-d|: a few numpy operations.

The boundary is handled explicitly: it is a ring of free space like any zone, so its concave
corners are nodes and no edge leaves it.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from harpia.schemas.routing.collision import CollisionModel
from harpia.schemas.routing.raycast import FloatArray, polygons_of
from harpia.schemas.routing.route import XY, NoRoute, Route, RouteResult, dedupe
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path
from shapely.geometry.polygon import orient

NAME = "visgraph"


def reflex_vertices(cmodel: CollisionModel) -> FloatArray:
    """Vertices of free space where its interior angle exceeds 180 degrees."""
    out: list[FloatArray] = []
    for poly in polygons_of(cmodel.free):
        poly = orient(poly, sign=1.0)  # exterior CCW, holes CW: interior on the left everywhere
        for ring in (poly.exterior, *poly.interiors):
            c = np.asarray(ring.coords, dtype=np.float64)[:-1, :2]
            if len(c) < 3:
                continue
            prev = np.roll(c, 1, axis=0)
            nxt = np.roll(c, -1, axis=0)
            u, v = c - prev, nxt - c
            cross = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
            # Right turn on a ring with the interior on the left = reflex for free space.
            scale = np.hypot(u[:, 0], u[:, 1]) * np.hypot(v[:, 0], v[:, 1])
            out.append(c[cross < -1e-12 * np.maximum(scale, 1e-300)])
    if not out:
        return np.zeros((0, 2))
    return np.unique(np.concatenate(out), axis=0)


class VisGraph:
    def __init__(self, cmodel: CollisionModel) -> None:
        self.cmodel = cmodel
        nodes = reflex_vertices(cmodel)
        self.nodes = nodes
        n = len(nodes)
        self.dist: FloatArray = np.zeros((n, n))
        self.pred: npt.NDArray[np.int32] = np.full((n, n), -9999, dtype=np.int32)
        if n == 0:
            return
        iu, ju = np.triu_indices(n, k=1)
        ok = cmodel.segments_ok(nodes[iu], nodes[ju])
        i, j = iu[ok], ju[ok]
        w = np.hypot(*(nodes[i] - nodes[j]).T)
        # Zero-length edges cannot occur (nodes are unique); csr drops explicit zeros otherwise.
        g = csr_matrix((np.concatenate([w, w]), (np.concatenate([i, j]), np.concatenate([j, i]))), shape=(n, n))
        self.n_edges = int(ok.sum())
        d, pred = shortest_path(g, method="D", directed=False, return_predecessors=True)
        self.dist = d
        self.pred = pred.astype(np.int32)

    def node_path(self, i: int, j: int) -> list[int]:
        path = [j]
        while path[-1] != i:
            k = int(self.pred[i, path[-1]])
            if k < 0:
                return []
            path.append(k)
        return path[::-1]

    def visible(self, p: XY) -> npt.NDArray[np.bool_]:
        if len(self.nodes) == 0:
            return np.zeros(0, dtype=bool)
        src = np.broadcast_to(np.asarray(p, dtype=np.float64), self.nodes.shape)
        return np.asarray(self.cmodel.segments_ok(src, self.nodes), dtype=bool)

    def shortest(self, o: XY, d: XY) -> list[XY] | None:
        """Shortest polyline between two free points, or None when d is unreachable from o."""
        if self.cmodel.segment_ok(o, d):
            return [o, d]
        vo, vd = self.visible(o), self.visible(d)
        io, jd = np.nonzero(vo)[0], np.nonzero(vd)[0]
        if len(io) == 0 or len(jd) == 0:
            return None
        co = np.hypot(*(self.nodes[io] - np.asarray(o)).T)
        cd = np.hypot(*(self.nodes[jd] - np.asarray(d)).T)
        total = co[:, None] + self.dist[np.ix_(io, jd)] + cd[None, :]
        k = int(np.argmin(total))
        if not math.isfinite(float(total.flat[k])):
            return None
        a, b = io[k // len(jd)], jd[k % len(jd)]
        mid = [(float(x), float(y)) for x, y in self.nodes[self.node_path(int(a), int(b))]]
        return [o, *mid, d]


_GRAPHS: dict[tuple[str, float], VisGraph] = {}


def graph_for(cmodel: CollisionModel) -> VisGraph:
    """The visibility graph of a collision model, built once per (map, margin) in the process."""
    g = _GRAPHS.get(cmodel.key)
    if g is None:
        if len(_GRAPHS) > 32:
            _GRAPHS.clear()
        g = _GRAPHS[cmodel.key] = VisGraph(cmodel)
    return g


def endpoints(cmodel: CollisionModel, origin: XY, dest: XY) -> tuple[XY, XY, list[XY], list[XY]] | NoRoute:
    """Free start and goal for a planner, with the escape legs to prepend/append, or why not.

    Every planner calls this first: it turns a start in a margin into its exit point (the
    explicit escape rule of collision.py) and names the reason when there is no route.
    """
    head: list[XY] = []
    tail: list[XY] = []
    o, d = (float(origin[0]), float(origin[1])), (float(dest[0]), float(dest[1]))
    for label, p in (("origin", o), ("destination", d)):
        w = cmodel.where(p)
        if w == "outside":
            return NoRoute(f"{label} is outside the boundary", "")
        if w == "zone":
            return NoRoute(f"{label} is inside no-fly zone {cmodel.zone_at(p) or '?'}", "")
        if w == "margin":
            e = cmodel.escape(p)
            if e is None:
                return NoRoute(f"{label} is within the {cmodel.margin_m:g} m margin of a zone with no way out", "")
            if label == "origin":
                head, o = [p], e
            else:
                tail, d = [p], e
    return o, d, head, tail


def plan(
    cmodel: CollisionModel, origin_xy: XY, dest_xy: XY, rng: np.random.Generator | None = None, **options: object
) -> RouteResult:
    """The exact shortest route (rng and options unused: the planner is deterministic)."""
    ends = endpoints(cmodel, origin_xy, dest_xy)
    if isinstance(ends, NoRoute):
        return NoRoute(ends.reason, NAME)
    o, d, head, tail = ends
    mid = graph_for(cmodel).shortest(o, d)
    if mid is None:
        return NoRoute("destination unreachable: no collision-free route between origin and destination", NAME)
    pts = dedupe([*head, *mid, *tail])
    if not cmodel.route_ok(pts):  # never hand out an invalid route, whatever happened above
        return NoRoute("internal check failed: the route found is not collision-free", NAME)
    return Route.of(pts, NAME)


def shortest_length(cmodel: CollisionModel, origin_xy: XY, dest_xy: XY) -> float:
    """The optimum every other planner is measured against (inf when there is no route)."""
    r = plan(cmodel, origin_xy, dest_xy)
    return r.length_m if isinstance(r, Route) else math.inf


def search_ends(
    cmodel: CollisionModel, origin: XY, dest: XY, name: str
) -> tuple[XY, XY, list[XY], list[XY]] | RouteResult:
    """What a search planner (rrt, hga, pfp) starts from: the free ends and escape legs, or, when
    there is nothing to search, the answer itself (no route, or the straight segment)."""
    ends = endpoints(cmodel, origin, dest)
    if isinstance(ends, NoRoute):
        return NoRoute(ends.reason, name)
    o, d, head, tail = ends
    if cmodel.segment_ok(o, d):
        return finish(cmodel, head, [o, d], tail, name)
    return ends


def finish(cmodel: CollisionModel, head: list[XY], mid: list[XY], tail: list[XY], name: str) -> RouteResult:
    """Escape legs + a planner's free path -> a Route, validated once more (never an invalid one)."""
    pts = dedupe([*head, *mid, *tail])
    if not cmodel.route_ok(pts):
        return NoRoute(f"{name} produced a route that is not collision-free (discarded)", name)
    return Route.of(pts, name)
