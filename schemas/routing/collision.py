"""The collision model every planner shares: buffered no-fly zones and the boundary.

Free space is `boundary − ⋃(zone ⊕ margin)`, a closed set: a route may touch a buffered zone's
edge or the boundary but never enter a buffered zone's interior or leave the boundary. Zones are
buffered with mitred joins: the buffer keeps the zone's vertex count (a small visibility graph)
and contains the round buffer, so the margin is never less than `margin_m`.

Endpoints inside a margin. A base or region point may lie within `margin_m` of a zone without
being in it (a base beside a building). Such a point may be left — and reached — by its *escape
leg*: the straight segment to the nearest point of free space. The escape leg is checked against
the unbuffered zones and the boundary, and may be no longer than `ESCAPE_FACTOR × margin_m`.
A point inside an unbuffered zone, or outside the boundary, has no route.
"""

from __future__ import annotations

import hashlib
import itertools
import math
from collections.abc import Sequence
from typing import Literal

import numpy as np
import shapely
from harpia.schemas.geo import FarmMap
from harpia.schemas.routing.raycast import OUTSIDE, BoolArray, FloatArray, RayCaster, polygons_of
from harpia.schemas.routing.route import XY
from shapely.geometry import LineString, Point
from shapely.geometry.base import BaseGeometry
from shapely.ops import nearest_points, unary_union

MITRE_LIMIT = 5.0
# An escape leg leaves a mitred margin: at most mitre_limit × margin from the zone.
ESCAPE_FACTOR = MITRE_LIMIT
Where = Literal["free", "margin", "zone", "outside"]


def map_key(fmap: FarmMap) -> str:
    """A digest of the geometry that matters for routes (boundary and zones)."""
    h = hashlib.sha1(fmap.boundary.wkb)
    for name in sorted(fmap.nfz):
        h.update(name.encode())
        h.update(fmap.nfz[name].wkb)
    return h.hexdigest()


class CollisionModel:
    def __init__(self, fmap: FarmMap, margin_m: float = 10.0) -> None:
        if not math.isfinite(margin_m) or margin_m < 0.0:
            from harpia.schemas.errors import InputError

            raise InputError(f"margin_m {margin_m}: must be a finite number >= 0")
        self.fmap = fmap
        self.margin_m = float(margin_m)
        self.key = (map_key(fmap), self.margin_m)
        zones = list(fmap.nfz.values())
        self.raw_zones: BaseGeometry = unary_union(zones) if zones else shapely.Polygon()
        if zones and margin_m > 0:
            self.zones: BaseGeometry = unary_union(
                [z.buffer(margin_m, join_style="mitre", mitre_limit=MITRE_LIMIT) for z in zones]
            )
        else:
            self.zones = self.raw_zones
        self.boundary = fmap.boundary
        self.free: BaseGeometry = shapely.make_valid(self.boundary.difference(self.zones))
        self.hard_free: BaseGeometry = shapely.make_valid(self.boundary.difference(self.raw_zones))
        self.rc = RayCaster(self.free)
        self.rc_hard = RayCaster(self.hard_free)
        self.rc_boundary = RayCaster(self.boundary)
        self.rc_raw = RayCaster(self.raw_zones)
        # Zones as separate polygons (the KNN feature "obstacles crossed" counts these).
        self.zone_parts = polygons_of(self.zones)
        shapely.prepare(self.free)
        shapely.prepare(self.hard_free)

    # --- points -----------------------------------------------------------------------------
    def point_ok(self, p: XY) -> bool:
        return bool(self.rc.classify(np.asarray([p]))[0] != OUTSIDE)

    def points_ok(self, pts: FloatArray) -> FloatArray:
        return np.asarray(self.rc.classify(pts) != OUTSIDE)

    def where(self, p: XY) -> Where:
        """free, margin (inside a buffered zone only), zone (inside a real zone) or outside."""
        if self.point_ok(p):
            return "free"
        if self.rc_boundary.classify(np.asarray([p]))[0] == OUTSIDE:
            return "outside"
        if self.rc_raw.classify(np.asarray([p]))[0] == 1:
            return "zone"
        return "margin"

    def zone_at(self, p: XY) -> str:
        """The name of the (unbuffered) zone containing p, or ''."""
        pt = Point(p)
        for name, z in self.fmap.nfz.items():
            if z.contains(pt):
                return str(name)
        return ""

    def escape(self, p: XY) -> XY | None:
        """For a point in a margin: the exit point of its escape leg (None when there is none)."""
        if self.free.is_empty:
            return None
        _, e = nearest_points(Point(p), self.free)
        exit_xy = (float(e.x), float(e.y))
        if self.escape_leg_ok(p, exit_xy):
            return exit_xy
        return None

    def escape_leg_ok(self, p: XY, e: XY) -> bool:
        if not self.point_ok(e) or math.dist(p, e) > ESCAPE_FACTOR * self.margin_m + 1e-6:
            return False
        return bool(self.rc_hard.segments_within(np.asarray([p]), np.asarray([e]))[0])

    # --- segments ---------------------------------------------------------------------------
    def segment_ok(self, p: XY, q: XY) -> bool:
        return bool(self.rc.segment_within(float(p[0]), float(p[1]), float(q[0]), float(q[1])))

    def segments_ok(self, p: FloatArray, q: FloatArray) -> BoolArray:
        return np.asarray(self.rc.segments_within(p, q))

    def segment_ok_exact(self, p: XY, q: XY) -> bool:
        """The same question answered by shapely (GEOS), for tests and cross-checks."""
        if p == q:
            return bool(self.free.covers(Point(p)))
        return bool(self.free.covers(LineString([p, q])))

    def route_ok(self, points: Sequence[XY]) -> bool:
        """Every leg valid; the first and last leg may be escape legs out of (into) a margin."""
        if len(points) < 2:
            return False
        pts = [(float(x), float(y)) for x, y in points]
        legs = list(itertools.pairwise(pts))
        checked = [False] * len(legs)
        if not self.point_ok(pts[0]):
            if not self.escape_leg_ok(pts[0], pts[1]):
                return False
            checked[0] = True
        if not self.point_ok(pts[-1]):
            if len(legs) == 1 and checked[0]:
                return False  # both ends in a margin need an escape leg each
            if not self.escape_leg_ok(pts[-1], pts[-2]):
                return False
            checked[-1] = True
        rest = [leg for leg, c in zip(legs, checked, strict=True) if not c]
        if not rest:
            return True
        p = np.asarray([a for a, _ in rest])
        q = np.asarray([b for _, b in rest])
        return bool(self.segments_ok(p, q).all())

    def crossings(self, p: XY, q: XY) -> int:
        """How many (buffered) zones the straight segment p-q enters: the selector's feature."""
        line = LineString([p, q]) if p != q else Point(p)
        return sum(1 for z in self.zone_parts if line.relate_pattern(z, "T********"))


_MODELS: dict[tuple[str, float], CollisionModel] = {}


def collision_model(fmap: FarmMap, margin_m: float = 10.0) -> CollisionModel:
    """One model per (map geometry, margin) in the process."""
    key = (map_key(fmap), float(margin_m))
    m = _MODELS.get(key)
    if m is None:
        if len(_MODELS) > 32:
            _MODELS.clear()
        m = _MODELS[key] = CollisionModel(fmap, margin_m)
    return m
