"""Random maps for the path-planning tests: overlapping rotated squares and non-convex polygons."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import shapely
from harpia.schemas.frame import EnuFrame
from harpia.schemas.geo import FarmMap, map_from_geojson
from shapely import affinity
from shapely.geometry import Polygon

FRAME = EnuFrame(-47.9, -22.0)
HALF = 700.0


def _ring(poly: Polygon) -> list[list[float]]:
    xs, ys = np.asarray(poly.exterior.coords).T
    lon, lat = FRAME.to_wgs84_arrays(xs, ys)
    ring = [[float(a), float(b)] for a, b in zip(lon, lat, strict=True)]
    ring[-1] = ring[0]
    return ring


def _feature(kind: str, name: str, geom: dict[str, Any]) -> dict[str, Any]:
    return {"type": "Feature", "properties": {"kind": kind, "name": name}, "geometry": geom}


def star(cx: float, cy: float, r: float, rot: float) -> Polygon:
    k = 5
    pts = []
    for i in range(2 * k):
        rr = r if i % 2 == 0 else r * 0.4
        a = rot + i * math.pi / k
        pts.append((cx + rr * math.cos(a), cy + rr * math.sin(a)))
    return Polygon(pts)


def u_shape(cx: float, cy: float, s: float, rot: float) -> Polygon:
    u = Polygon([(-s, -s), (s, -s), (s, s), (s / 2, s), (s / 2, -s / 2), (-s / 2, -s / 2), (-s / 2, s), (-s, s)])
    return affinity.translate(affinity.rotate(u, rot, origin=(0, 0), use_radians=True), cx, cy)


def zones(seed: int, n: int = 8) -> list[Polygon]:
    rng = np.random.default_rng(seed)
    out: list[Polygon] = []
    for i in range(n):
        cx, cy = rng.uniform(-500, 500, 2)
        rot = float(rng.uniform(0, math.pi))
        kind = i % 4
        if kind <= 1:
            s = float(rng.uniform(40, 140))
            sq = shapely.box(-s, -s, s, s)
            out.append(affinity.translate(affinity.rotate(sq, rot, origin=(0, 0), use_radians=True), cx, cy))
        elif kind == 2:
            out.append(star(cx, cy, float(rng.uniform(60, 160)), rot))
        else:
            out.append(u_shape(cx, cy, float(rng.uniform(50, 120)), rot))
    return out


def make_map(
    polys: list[Polygon],
    bases: list[tuple[float, float]],
    boundary: Polygon | None = None,
    regions: dict[str, Polygon] | None = None,
) -> FarmMap:
    b = boundary if boundary is not None else shapely.box(-HALF, -HALF, HALF, HALF)
    feats = [_feature("boundary", "fence", {"type": "Polygon", "coordinates": [_ring(b)]})]
    for i, z in enumerate(polys):
        feats.append(_feature("nfz", f"z{i}", {"type": "Polygon", "coordinates": [_ring(z)]}))
    for name, r in (regions or {}).items():
        feats.append(_feature("region", name, {"type": "Polygon", "coordinates": [_ring(r)]}))
    for i, (x, y) in enumerate(bases):
        lon, lat = FRAME.to_wgs84(x, y)
        feats.append(_feature("base", f"b{i}", {"type": "Point", "coordinates": [lon, lat]}))
    return map_from_geojson({"type": "FeatureCollection", "name": "random", "features": feats}, "random")


def random_map(seed: int, n: int = 8) -> FarmMap:
    zs = zones(seed, n)
    # A base where no zone is: the corner is clear of every zone centre's reach (|c| <= 500 + r).
    return make_map(zs, [(-690.0, -690.0)])


XY = tuple[float, float]


def free_pair(fmap: FarmMap, rng: np.random.Generator, margin: float, dist: float | None = None) -> tuple[XY, XY]:
    """Two random points in free space (optionally about `dist` apart)."""
    from harpia.schemas.routing.collision import collision_model

    cm = collision_model(fmap, margin)
    for _ in range(1000):
        p = tuple(rng.uniform(-HALF + 1, HALF - 1, 2))
        if dist is None:
            q = tuple(rng.uniform(-HALF + 1, HALF - 1, 2))
        else:
            a = rng.uniform(0, 2 * math.pi)
            q = (p[0] + dist * math.cos(a), p[1] + dist * math.sin(a))
        if cm.point_ok(p) and cm.point_ok(q):
            return (float(p[0]), float(p[1])), (float(q[0]), float(q[1]))
    raise AssertionError("no free pair found")
