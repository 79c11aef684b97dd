"""RRT: bidirectional rapidly-exploring random trees (RRT-Connect) with the paper's ray-casting
segment checks (RC_S), then informed refinement and shortcutting.

Each trial grows two trees (from origin and destination) until they connect; the path is then
shortened (shortcut, elastic band, snapping to free-space corners: smooth.py). After the first
solution of length c, later trials sample only the informed ellipse {x : |x-o| + |x-d| <= c}
(Gammell et al.'s informed subset): a trial can then only find a route around the zones that
is shorter, so the best of a few trials is near the optimum. Budgets are counts (trials,
iterations), not wall time, so that a seed always gives the same route.
"""

from __future__ import annotations

import math

import numpy as np
from harpia.schemas.routing.collision import CollisionModel
from harpia.schemas.routing.raycast import FloatArray
from harpia.schemas.routing.route import XY, NoRoute, RouteResult, polyline_length
from harpia.schemas.routing.visgraph import finish, graph_for, search_ends
from harpia.services.paths.smooth import NO_CORNERS, refine

NAME = "rrt"


class _Tree:
    def __init__(self, root: FloatArray, cap: int) -> None:
        self.pts = np.empty((cap, 2))
        self.parent = np.full(cap, -1, dtype=np.int64)
        self.pts[0] = root
        self.n = 1

    def add(self, p: FloatArray, parent: int) -> int:
        self.pts[self.n] = p
        self.parent[self.n] = parent
        self.n += 1
        return self.n - 1

    def nearest(self, p: FloatArray) -> int:
        d = self.pts[: self.n] - p
        return int(np.argmin((d * d).sum(1)))

    def branch(self, i: int) -> list[FloatArray]:
        out = []
        while i >= 0:
            out.append(self.pts[i])
            i = int(self.parent[i])
        return out  # node ... root


def _sampler(
    rng: np.random.Generator, o: FloatArray, d: FloatArray, bounds: tuple[float, float, float, float], cbest: float
) -> FloatArray:
    cmin = float(np.hypot(*(d - o)))
    if math.isfinite(cbest) and cbest > cmin + 1e-9:
        # Uniform in the ellipse with foci o, d and major axis cbest.
        r = math.sqrt(rng.random())
        a = rng.random() * 2.0 * math.pi
        x, y = r * math.cos(a) * cbest / 2.0, r * math.sin(a) * math.sqrt(cbest**2 - cmin**2) / 2.0
        u = (d - o) / max(cmin, 1e-12)
        return np.asarray((o + d) / 2.0 + x * u + y * np.array([-u[1], u[0]]))
    minx, miny, maxx, maxy = bounds
    return np.array([rng.uniform(minx, maxx), rng.uniform(miny, maxy)])


def rrt_connect(
    cm: CollisionModel,
    o: FloatArray,
    d: FloatArray,
    rng: np.random.Generator,
    step_m: float,
    max_iter: int,
    cbest: float = math.inf,
    goal_bias: float = 0.1,
    corners: FloatArray | None = None,
    corner_bias: float = 0.7,
) -> list[XY] | None:
    ta, tb = _Tree(o, max_iter + 2), _Tree(d, max_iter + 2)
    bounds = cm.boundary.bounds
    if corners is not None and len(corners) and math.isfinite(cbest):
        # Only corners inside the informed ellipse can lie on a shorter route.
        inside = np.hypot(*(corners - o).T) + np.hypot(*(corners - d).T) <= cbest
        corners = corners[inside]
    has_corners = corners is not None and len(corners) > 0
    forward = True  # ta grows from o
    for _ in range(max_iter):
        u = rng.random()
        if u < goal_bias:
            x = tb.pts[0]
        elif has_corners and u < goal_bias + corner_bias:
            # Obstacle-based sampling: free-space corners are where shortest routes bend.
            assert corners is not None
            x = corners[int(rng.integers(len(corners)))]
        else:
            x = _sampler(rng, o, d, bounds, cbest)
        i = ta.nearest(x)
        p = ta.pts[i]
        v = x - p
        dist = float(np.hypot(*v))
        if dist < 1e-9:
            continue
        new = x if dist <= step_m else p + v * (step_m / dist)
        if not cm.segment_ok((p[0], p[1]), (new[0], new[1])):
            ta, tb, forward = tb, ta, not forward
            continue
        k = ta.add(new, i)
        # Connect: the other tree tries the straight segment to the new node at once.
        j = tb.nearest(new)
        q = tb.pts[j]
        if cm.segment_ok((q[0], q[1]), (new[0], new[1])):
            a_half = ta.branch(k)[::-1]  # root(a) ... new
            b_half = tb.branch(j)  # q ... root(b)
            path = a_half + b_half if forward else (a_half + b_half)[::-1]
            return [(float(x_), float(y_)) for x_, y_ in path]
        ta, tb, forward = tb, ta, not forward
    return None


def plan(
    cmodel: CollisionModel,
    origin_xy: XY,
    dest_xy: XY,
    rng: np.random.Generator,
    trials: int = 8,
    patience: int = 2,
    max_iter: int = 1500,
    step_m: float | None = None,
    use_corners: bool = True,
    **options: object,
) -> RouteResult:
    """use_corners=False: no visibility-graph corners to sample or snap to (the benchmark's
    unseeded variant, like for like with OMPL); the default uses them."""
    ends = search_ends(cmodel, origin_xy, dest_xy, NAME)
    if not isinstance(ends, tuple):
        return ends
    o, d, head, tail = ends
    minx, miny, maxx, maxy = cmodel.boundary.bounds
    step = step_m if step_m is not None else max(math.hypot(maxx - minx, maxy - miny) / 12.0, 1.0)
    corners = graph_for(cmodel).nodes if use_corners else NO_CORNERS
    oa, da = np.asarray(o, dtype=np.float64), np.asarray(d, dtype=np.float64)
    best: list[XY] | None = None
    best_len = math.inf
    stale = 0
    for _ in range(trials):
        path = rrt_connect(cmodel, oa, da, rng, step, max_iter, best_len, corners=corners)
        if path is None:
            stale += 1
        else:
            path = refine(cmodel, path, corners)
            length = polyline_length(path)
            if length < best_len * (1.0 - 1e-6):
                best, best_len, stale = path, length, 0
            else:
                stale += 1
        if best is not None and stale >= patience:
            break  # trials stopped improving: the informed set holds no better way around
    if best is None:
        return NoRoute(
            f"rrt found no route in {trials} x {max_iter} iterations (the destination may be unreachable)", NAME
        )
    # A last pass with the elastic band: pulls the waypoints that no corner snap could place.
    best = refine(cmodel, best, corners, rounds=2, elastic=True)
    best[0], best[-1] = o, d
    return finish(cmodel, head, best, tail, NAME)
