"""HGA: a hybrid genetic algorithm for routes (after de Moura Souza & Toledo, CEC 2020, as the
Harpia paper uses it), vectorised with numpy.

An individual is a fixed number of intermediate waypoints between origin and destination. The
whole population is evaluated in one batched ray-casting call: fitness = length + a penalty per
segment that enters a zone or leaves the boundary. Tournament selection, uniform crossover per
waypoint, Gaussian mutation with a shrinking step, a "corner" mutation that moves a waypoint
onto a free-space corner (where shortest routes bend), and elitism. The hybrid part is a local
search on the best feasible individual (shortcut, corner snapping: smooth.py) every few
generations and at the end; its result re-enters the population. Counts, not wall time, bound
the search, so a seed always gives the same route.
"""

from __future__ import annotations

import math

import numpy as np
from harpia.schemas.routing.collision import CollisionModel
from harpia.schemas.routing.raycast import FloatArray
from harpia.schemas.routing.route import XY, NoRoute, RouteResult, polyline_length
from harpia.schemas.routing.visgraph import finish, graph_for, search_ends
from harpia.services.paths.smooth import NO_CORNERS, refine

NAME = "hga"


def _resample(path: list[XY], k: int) -> FloatArray:
    """A path as exactly k intermediate waypoints: every vertex kept (some repeated) when it has
    at most k, else k of them (the individual may then be infeasible: the GA repairs or drops it)."""
    inner = np.asarray(path[1:-1], dtype=np.float64).reshape(-1, 2)
    if len(inner) == 0:
        inner = np.asarray([path[0]], dtype=np.float64)
    m = len(inner)
    idx = (np.arange(k) * m) // k if m <= k else np.linspace(0, m - 1, k).round().astype(int)
    picked: FloatArray = inner[idx]
    return picked


def greedy_walk(
    cm: CollisionModel, o: FloatArray, d: FloatArray, corners: FloatArray, rng: np.random.Generator, steps: int
) -> list[XY] | None:
    """A randomised greedy walk over visible corners towards d: a feasible individual, or None."""
    cur = o
    path: list[XY] = [(float(o[0]), float(o[1]))]
    used = np.zeros(len(corners), dtype=bool)
    temp = 0.1 * float(np.hypot(*(d - o))) + 1.0
    for _ in range(steps):
        if cm.segment_ok((float(cur[0]), float(cur[1])), (float(d[0]), float(d[1]))):
            path.append((float(d[0]), float(d[1])))
            return path
        vis = cm.segments_ok(np.broadcast_to(cur, corners.shape), corners) & ~used
        idx = np.nonzero(vis)[0]
        if len(idx) == 0:
            return None
        cost = np.hypot(*(corners[idx] - cur).T) + np.hypot(*(corners[idx] - d).T)
        w = np.exp(-(cost - cost.min()) / temp)
        j = int(idx[rng.choice(len(idx), p=w / w.sum())])
        used[j] = True
        cur = corners[j]
        path.append((float(cur[0]), float(cur[1])))
    return None


def evaluate(
    cm: CollisionModel, pop: FloatArray, o: FloatArray, d: FloatArray, penalty: float
) -> tuple[FloatArray, FloatArray]:
    """Fitness (lower is better) and the number of invalid segments of each individual."""
    n, k, _ = pop.shape
    full = np.concatenate([np.broadcast_to(o, (n, 1, 2)), pop, np.broadcast_to(d, (n, 1, 2))], axis=1)
    a, b = full[:, :-1].reshape(-1, 2), full[:, 1:].reshape(-1, 2)
    seg = np.hypot(*(b - a).T).reshape(n, k + 1)
    bad = (~cm.segments_ok(a, b)).reshape(n, k + 1).sum(1).astype(np.float64)
    return seg.sum(1) + penalty * bad, bad


def plan(
    cmodel: CollisionModel,
    origin_xy: XY,
    dest_xy: XY,
    rng: np.random.Generator,
    population: int = 48,
    waypoints: int = 6,
    generations: int = 40,
    local_every: int = 5,
    local_top: int = 4,
    seeded: float = 0.4,
    use_corners: bool = True,
    **options: object,
) -> RouteResult:
    """use_corners=False: no visibility-graph corners for the initial population, the greedy
    walks, the mutation jumps or the snapping (the benchmark's unseeded variant, like for like
    with OMPL); the default uses them."""
    ends = search_ends(cmodel, origin_xy, dest_xy, NAME)
    if not isinstance(ends, tuple):
        return ends
    o_xy, d_xy, head, tail = ends
    o, d = np.asarray(o_xy, dtype=np.float64), np.asarray(d_xy, dtype=np.float64)
    corners = graph_for(cmodel).nodes if use_corners else NO_CORNERS
    minx, miny, maxx, maxy = cmodel.boundary.bounds
    span = max(maxx - minx, maxy - miny)
    penalty = 2.0 * span
    k, n = waypoints, population

    # Initial population: half uniform over the field, half on random corners, each sorted
    # along the origin -> destination axis (no needless zigzags).
    pop = np.column_stack([rng.uniform(minx, maxx, n * k), rng.uniform(miny, maxy, n * k)]).reshape(n, k, 2)
    if len(corners):
        half = n // 2
        pop[:half] = corners[rng.integers(len(corners), size=(half, k))]
    axis = (d - o) / max(float(np.hypot(*(d - o))), 1e-9)
    order = np.argsort(((pop - o) @ axis), axis=1)
    pop = np.take_along_axis(pop, order[:, :, None], axis=1)
    best_path: list[XY] | None = None
    best_len = math.inf
    # The hybrid start: a share of the population from randomised greedy corner walks
    # (feasible by construction, in varied ways around the zones).
    for i in range(n // 2, n // 2 + int(n * seeded)):
        walk = greedy_walk(cmodel, o, d, corners, rng, 3 * k) if len(corners) else None
        if walk is not None:
            pop[i] = _resample(walk, k)
            if len(walk) - 2 > k:  # too long for the genome: keep it whole as a candidate
                walk = refine(cmodel, walk, corners)
                if polyline_length(walk) < best_len:
                    best_path, best_len = walk, polyline_length(walk)

    fit, bad = evaluate(cmodel, pop, o, d, penalty)
    for g in range(generations):
        # Hybrid step: local search on the best feasible individual.
        feasible = np.nonzero(bad == 0)[0]
        if len(feasible) and (g % local_every == 0 or g == generations - 1):
            # The few best feasible individuals: distinct ways around the zones, each made taut.
            for i in feasible[np.argsort(fit[feasible])[:local_top]]:
                path = refine(cmodel, [o_xy, *map(tuple, pop[i]), d_xy], corners)
                length = polyline_length(path)
                if length < best_len:
                    best_path, best_len = path, length
                pop[i] = _resample(path, k)
                fit[i], bad[i] = length, 0.0
        elite = np.argsort(fit)[:2]
        # Tournament selection of 2 n parents.
        c1, c2 = rng.integers(n, size=(2, n)), rng.integers(n, size=(2, n))
        pa = np.where(fit[c1[0]] < fit[c1[1]], c1[0], c1[1])
        pb = np.where(fit[c2[0]] < fit[c2[1]], c2[0], c2[1])
        mask = rng.random((n, k, 1)) < 0.5
        child = np.where(mask, pop[pa], pop[pb])
        # Mutation: Gaussian with a shrinking step, and jumps onto corners.
        step = span * 0.1 * (1.0 - g / generations) + 1.0
        mut = rng.random((n, k)) < 0.2
        child = child + mut[:, :, None] * rng.normal(0.0, step, (n, k, 2))
        if len(corners):
            jump = rng.random((n, k)) < 0.05
            child[jump] = corners[rng.integers(len(corners), size=int(jump.sum()))]
        child[:, :, 0] = np.clip(child[:, :, 0], minx, maxx)
        child[:, :, 1] = np.clip(child[:, :, 1], miny, maxy)
        child[:2] = pop[elite]
        pop = child
        fit, bad = evaluate(cmodel, pop, o, d, penalty)
    feasible = np.nonzero(bad == 0)[0]
    for i in feasible[np.argsort(fit[feasible])[:local_top]]:
        path = refine(cmodel, [o_xy, *map(tuple, pop[i]), d_xy], corners)
        length = polyline_length(path)
        if length < best_len:
            best_path, best_len = path, length
    if best_path is None:
        return NoRoute(f"hga: no collision-free individual after {generations} generations of {n}", NAME)
    return finish(cmodel, head, best_path, tail, NAME)
