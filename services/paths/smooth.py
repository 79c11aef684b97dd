"""Path improvement shared by the sampling, genetic and potential-field planners.

All moves keep every segment valid (whole-segment checks), so a valid path stays valid:
- `shortcut`: from each waypoint jump to the farthest later waypoint it sees;
- `pull`: move each interior waypoint towards the chord of its neighbours as far as the segments
  stay free (a batched bisection: the elastic band);
- `snap`: replace an interior waypoint by a free-space corner inside the triangle it spans with
  its neighbours when that is shorter (a taut string bends at corners: this lands on them
  exactly instead of creeping towards them).
They never change the homotopy class much; which way around the zones a route goes is the
planner's choice. `refine` alternates them until the length stops improving.
"""

from __future__ import annotations

import numpy as np
from harpia.schemas.routing.collision import CollisionModel
from harpia.schemas.routing.raycast import BoolArray, FloatArray
from harpia.schemas.routing.route import XY, polyline_length

# What the search planners get for corners when asked to run without the visibility graph's
# (`use_corners=False`): every corner move (sampling, seeding, snapping) then finds nothing to do.
NO_CORNERS: FloatArray = np.empty((0, 2), dtype=np.float64)


def cross2(u: FloatArray, v: FloatArray) -> FloatArray:
    return np.asarray(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0])


def _arr(pts: list[XY] | FloatArray) -> FloatArray:
    return np.asarray(pts, dtype=np.float64).reshape(-1, 2)


def shortcut(cm: CollisionModel, pts: FloatArray) -> FloatArray:
    out = [pts[0]]
    i, n = 0, len(pts)
    while i < n - 1:
        src = np.broadcast_to(pts[i], (n - i - 1, 2))
        vis = cm.segments_ok(src, pts[i + 1 :])
        js = np.nonzero(vis)[0]
        j = i + 1 + int(js[-1]) if len(js) else i + 1  # i -> i+1 is valid in a valid path
        out.append(pts[j])
        i = j
    return _arr(out)


def _both_ok(cm: CollisionModel, a: FloatArray, q: FloatArray, c: FloatArray) -> BoolArray:
    """Segments a-q and q-c both valid, in one batched check."""
    ok = cm.segments_ok(np.concatenate([a, q]), np.concatenate([q, c]))
    k = len(a)
    return np.asarray(ok[:k] & ok[k:])


def pull(cm: CollisionModel, pts: FloatArray, steps: int = 6) -> FloatArray:
    """One elastic-band pass over odd then even interior waypoints (neighbours held fixed)."""
    p = pts.copy()
    n = len(p)
    if n < 3:
        return p
    for parity in (1, 2):
        idx = np.arange(parity, n - 1, 2)
        if len(idx) == 0:
            continue
        a, b, c = p[idx - 1], p[idx], p[idx + 1]
        ab = c - a
        t = np.clip(((b - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-18), 0.0, 1.0)
        target = a + t[:, None] * ab
        lo = np.zeros(len(idx))
        hi = np.ones(len(idx))
        for _ in range(steps):
            mid = 0.5 * (lo + hi)
            q = b + mid[:, None] * (target - b)
            ok = _both_ok(cm, a, q, c)
            lo = np.where(ok, mid, lo)
            hi = np.where(ok, hi, mid)
        # hi = 1 may be valid outright: try it (the waypoint then lies on the chord).
        full = _both_ok(cm, a, target, c)
        lo = np.where(full, 1.0, lo)
        p[idx] = b + lo[:, None] * (target - b)
    return p


def snap(cm: CollisionModel, pts: FloatArray, corners: FloatArray) -> FloatArray:
    if len(corners) == 0 or len(pts) < 3:
        return pts
    p = pts.copy()
    for k in range(1, len(p) - 1):
        a, b, c = p[k - 1], p[k], p[k + 1]
        # Corners inside the triangle (a, b, c), by barycentric signs (either orientation).
        d1 = cross2(b - a, corners - a)
        d2 = cross2(c - b, corners - b)
        d3 = cross2(a - c, corners - c)
        inside = ((d1 >= 0) & (d2 >= 0) & (d3 >= 0)) | ((d1 <= 0) & (d2 <= 0) & (d3 <= 0))
        cand = corners[inside]
        if len(cand) == 0:
            continue
        cost = np.hypot(*(cand - a).T) + np.hypot(*(cand - c).T)
        order = np.argsort(cost)[:8]
        cand, cost = cand[order], cost[order]
        now = float(np.hypot(*(b - a)) + np.hypot(*(c - b)))
        ok = _both_ok(cm, np.broadcast_to(a, cand.shape), cand, np.broadcast_to(c, cand.shape))
        good = np.nonzero(ok & (cost < now - 1e-9))[0]
        if len(good):
            p[k] = cand[good[0]]
    return p


def subdivide(pts: FloatArray) -> FloatArray:
    mids = 0.5 * (pts[:-1] + pts[1:])
    out = np.empty((2 * len(pts) - 1, 2))
    out[0::2] = pts
    out[1::2] = mids
    return out


def refine(
    cm: CollisionModel, pts: list[XY] | FloatArray, corners: FloatArray, rounds: int = 6, elastic: bool = False
) -> list[XY]:
    """Shorten a valid path; returns a valid path no longer than the input.

    Each round snaps waypoints to corners, subdivides (new waypoints where the path may bend),
    snaps again and shortcuts; `elastic` adds an elastic-band pass (for paths far from corners).
    """
    p = shortcut(cm, _arr(pts))
    best = polyline_length([(float(x), float(y)) for x, y in p])
    for _ in range(rounds):
        q = subdivide(snap(cm, p, corners))
        if elastic:
            q = pull(cm, q)
        q = shortcut(cm, snap(cm, q, corners))
        length = polyline_length([(float(x), float(y)) for x, y in q])
        if length >= best - 1e-6 * max(1.0, best):
            if length < best:
                p, best = q, length
            break
        p, best = q, length
    return [(float(x), float(y)) for x, y in p]
