"""The paper's ray-casting checks (RC_P for points, RC_S for segments), vectorised with numpy.

A `RayCaster` holds every edge of every ring of a (multi)polygon. Points are classified by the
even-odd rule (a horizontal ray crosses the rings an odd number of times iff the point is inside),
with a distance tolerance `eps` for "on the boundary". A whole segment lies in the closed set iff
(1) it crosses no edge *properly* (both edge ends strictly on opposite sides of the segment and
both segment ends strictly on opposite sides of the edge), and (2) splitting it at every ring
vertex that lies on it, the midpoint of every piece is inside or on the boundary. Between two such
split points a segment cannot change side, so this is exact up to `eps`: no point sampling, and a
segment may run along or touch the boundary (the set is closed).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int8]

INSIDE, ON_BOUNDARY, OUTSIDE = 1, 0, -1
_CHUNK = 400_000  # segments x edges per numpy block: bounds memory on big batches


def polygons_of(geom: BaseGeometry) -> list[Polygon]:
    if geom.is_empty:
        return []
    if isinstance(geom, Polygon):
        return [geom]
    if isinstance(geom, MultiPolygon):
        return list(geom.geoms)
    # A GeometryCollection from a boolean operation: keep its areal parts only.
    return [p for g in getattr(geom, "geoms", []) for p in polygons_of(g)]


def rings_of(geom: BaseGeometry) -> list[FloatArray]:
    """Every ring (exterior and holes) as a closed (n+1, 2) array."""
    out: list[FloatArray] = []
    for poly in polygons_of(geom):
        for ring in (poly.exterior, *poly.interiors):
            out.append(np.asarray(ring.coords, dtype=np.float64)[:, :2])
    return out


class RayCaster:
    """Point and whole-segment classification against the closed set `geom` (empty = nothing)."""

    def __init__(self, geom: BaseGeometry, eps: float = 1e-7) -> None:
        rings = rings_of(geom)
        self.eps = eps
        self.empty = not rings
        if rings:
            self.a: FloatArray = np.concatenate([r[:-1] for r in rings])
            self.b: FloatArray = np.concatenate([r[1:] for r in rings])
        else:
            self.a = np.zeros((0, 2))
            self.b = np.zeros((0, 2))
        d = self.b - self.a
        self.d = d
        self.len2 = np.maximum((d * d).sum(axis=1), 1e-300)
        self.len = np.sqrt(self.len2)
        self.verts = self.a  # every ring vertex once (rings are closed)
        self.edges: list[tuple[float, float, float, float, float]] = [
            (float(a[0]), float(a[1]), float(dd[0]), float(dd[1]), float(el))
            for a, dd, el in zip(self.a, d, self.len, strict=True)
        ]
        self.emin = np.minimum(self.a, self.b)
        self.emax = np.maximum(self.a, self.b)
        with np.errstate(divide="ignore", invalid="ignore"):
            # dx/dy of each edge for the ray crossing; horizontal edges never straddle a ray.
            self.slope_inv = np.where(d[:, 1] != 0.0, d[:, 0] / np.where(d[:, 1] != 0.0, d[:, 1], 1.0), 0.0)
        if rings:
            lo = np.minimum(self.a, self.b).min(axis=0)
            hi = np.maximum(self.a, self.b).max(axis=0)
            self.bbox = (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))
        else:
            self.bbox = (0.0, 0.0, 0.0, 0.0)

    # --- RC_P -----------------------------------------------------------------------------
    def classify(self, pts: FloatArray) -> IntArray:
        """INSIDE (1), ON_BOUNDARY (0) or OUTSIDE (-1) for each point of an (n, 2) array."""
        pts = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
        out = np.full(len(pts), OUTSIDE, dtype=np.int8)
        if self.empty or len(pts) == 0:
            return out
        step = max(1, _CHUNK // max(1, len(self.a)))
        for s in range(0, len(pts), step):
            out[s : s + step] = self._classify(pts[s : s + step])
        return out

    def _classify(self, pts: FloatArray) -> IntArray:
        px, py = pts[:, 0:1], pts[:, 1:2]
        ax, ay = self.a[:, 0], self.a[:, 1]
        bx, by = self.b[:, 0], self.b[:, 1]
        # Distance to each edge (for the "on the boundary" tolerance).
        t = ((px - ax) * self.d[:, 0] + (py - ay) * self.d[:, 1]) / self.len2
        t = np.clip(t, 0.0, 1.0)
        dx = px - (ax + t * self.d[:, 0])
        dy = py - (ay + t * self.d[:, 1])
        on = (dx * dx + dy * dy).min(axis=1) <= self.eps * self.eps
        # Even-odd rule with a ray towards +x.
        straddle = (ay > py) != (by > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            xcross = ax + (py - ay) * (bx - ax) / (by - ay)
        crossings = (straddle & (px < xcross)).sum(axis=1)
        res = np.where(crossings % 2 == 1, INSIDE, OUTSIDE).astype(np.int8)
        res[on] = ON_BOUNDARY
        return res

    # --- RC_S -----------------------------------------------------------------------------
    def segments_within(self, p: FloatArray, q: FloatArray) -> BoolArray:
        """For each segment p[i]-q[i]: does the whole segment lie in the closed set?"""
        p = np.asarray(p, dtype=np.float64).reshape(-1, 2)
        q = np.asarray(q, dtype=np.float64).reshape(-1, 2)
        n = len(p)
        if self.empty:
            return np.zeros(n, dtype=bool)
        ok = np.ones(n, dtype=bool)
        step = max(1, _CHUNK // max(1, len(self.a)))
        for s in range(0, n, step):
            ok[s : s + step] = self._segments_within(p[s : s + step], q[s : s + step])
        return ok

    def segment_within(self, px: float, py: float, qx: float, qy: float) -> bool:
        """One segment: the same test as `segments_within`, with the per-edge work in plain
        Python on the few edges near the segment (numpy's per-call cost dominates for one)."""
        if self.empty:
            return False
        eps = self.eps
        lox, hix = (px, qx) if px <= qx else (qx, px)
        loy, hiy = (py, qy) if py <= qy else (qy, py)
        m = (self.emax[:, 0] >= lox - eps) & (self.emin[:, 0] <= hix + eps)
        m &= (self.emax[:, 1] >= loy - eps) & (self.emin[:, 1] <= hiy + eps)
        sx, sy = qx - px, qy - py
        ll = max(math.hypot(sx, sy), 1e-12)
        mx, my = px + 0.5 * sx, py + 0.5 * sy
        edges = self.edges
        on_edge = False
        for e in np.flatnonzero(m).tolist():
            ax, ay, dx, dy, el = edges[e]
            bx, by = ax + dx, ay + dy
            d1 = (sx * (ay - py) - sy * (ax - px)) / ll
            d2 = (sx * (by - py) - sy * (bx - px)) / ll
            d3 = (dx * (py - ay) - dy * (px - ax)) / el
            d4 = (dx * (qy - ay) - dy * (qx - ax)) / el
            if d1 * d2 < 0 and d3 * d4 < 0 and min(abs(d1), abs(d2)) > eps and min(abs(d3), abs(d4)) > eps:
                return False
            vt = ((ax - px) * sx + (ay - py) * sy) / (ll * ll)
            if abs(d1) <= eps and eps / ll < vt < 1.0 - eps / ll:
                # A vertex on the segment: the general path splits it there.
                return bool(self.segments_within(np.array([[px, py]]), np.array([[qx, qy]]))[0])
            t = min(1.0, max(0.0, ((mx - ax) * dx + (my - ay) * dy) / (el * el)))
            if math.hypot(mx - ax - t * dx, my - ay - t * dy) <= eps:
                on_edge = True
        if on_edge:
            return True  # midpoint on the boundary, no crossing, no split: the segment runs along an edge
        return bool(self._parity_inside(np.array([[mx, my]]))[0])

    def _parity_inside(self, pts: FloatArray) -> BoolArray:
        """Even-odd rule only (no boundary tolerance): a ray towards +x."""
        px, py = pts[:, 0:1], pts[:, 1:2]
        ay, by = self.a[:, 1], self.b[:, 1]
        straddle = (ay > py) != (by > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            xcross = self.a[:, 0] + (py - ay) * self.slope_inv
        return np.asarray((straddle & (px < xcross)).sum(axis=1) % 2 == 1)

    def _segments_within(self, p: FloatArray, q: FloatArray) -> BoolArray:
        eps = self.eps
        n = len(p)
        seg = q - p
        slen = np.maximum(np.hypot(seg[:, 0], seg[:, 1]), 1e-12)
        lo = np.minimum(p, q) - eps
        hi = np.maximum(p, q) + eps
        # Only (segment, edge) pairs whose bounding boxes overlap can cross or touch.
        m = (
            (self.emax[:, 0] >= lo[:, 0:1])
            & (self.emin[:, 0] <= hi[:, 0:1])
            & (self.emax[:, 1] >= lo[:, 1:2])
            & (self.emin[:, 1] <= hi[:, 1:2])
        )
        si, ei = np.nonzero(m)
        ok = np.ones(n, dtype=bool)
        split = np.zeros(n, dtype=bool)
        mids = p + 0.5 * seg
        on = np.zeros(n, dtype=bool)
        if len(si):
            pp, ss, ll = p[si], seg[si], slen[si]
            a, dd, el = self.a[ei], self.d[ei], self.len[ei]
            b = a + dd
            # Signed distances of the edge ends from the segment's line, and of the segment
            # ends from the edge's line.
            d1 = (ss[:, 0] * (a[:, 1] - pp[:, 1]) - ss[:, 1] * (a[:, 0] - pp[:, 0])) / ll
            d2 = (ss[:, 0] * (b[:, 1] - pp[:, 1]) - ss[:, 1] * (b[:, 0] - pp[:, 0])) / ll
            d3 = (dd[:, 0] * (pp[:, 1] - a[:, 1]) - dd[:, 1] * (pp[:, 0] - a[:, 0])) / el
            qq = pp + ss
            d4 = (dd[:, 0] * (qq[:, 1] - a[:, 1]) - dd[:, 1] * (qq[:, 0] - a[:, 0])) / el
            proper = (
                (d1 * d2 < 0)
                & (d3 * d4 < 0)
                & (np.minimum(np.abs(d1), np.abs(d2)) > eps)
                & (np.minimum(np.abs(d3), np.abs(d4)) > eps)
            )
            ok[si[proper]] = False
            # Ring vertices (each edge's first end) on the open segment split it into pieces.
            vt = ((a[:, 0] - pp[:, 0]) * ss[:, 0] + (a[:, 1] - pp[:, 1]) * ss[:, 1]) / (ll * ll)
            tol = eps / ll
            touch = (np.abs(d1) <= eps) & (vt > tol) & (vt < 1.0 - tol)
            split[si[touch]] = True
            # The midpoint's distance to nearby edges: "on the boundary" within eps.
            mm = mids[si]
            t = np.clip(((mm[:, 0] - a[:, 0]) * dd[:, 0] + (mm[:, 1] - a[:, 1]) * dd[:, 1]) / (el * el), 0.0, 1.0)
            ex = mm[:, 0] - (a[:, 0] + t * dd[:, 0])
            ey = mm[:, 1] - (a[:, 1] + t * dd[:, 1])
            on[si[ex * ex + ey * ey <= eps * eps]] = True
            vts = (si, vt, touch)
        simple = ok & ~split & ~on
        if simple.any():
            ok[simple] = self._parity_inside(mids[simple])
        for i in np.nonzero(ok & split)[0]:
            sel = (vts[0] == i) & vts[2]
            ts = np.unique(np.concatenate(([0.0, 1.0], vts[1][sel])))
            tm = 0.5 * (ts[:-1] + ts[1:])
            pts = p[i] + tm[:, None] * seg[i]
            ok[i] = bool((self.classify(pts) != OUTSIDE).all())
        return ok
