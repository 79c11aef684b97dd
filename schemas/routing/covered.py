"""Proof of coverage: how much of a region the photos, or the sprayed swath, really cover.

Pure geometry in the map's local frame (x east, y north, metres), fed as the flight goes and
asked at any time, so that the mission manager can use it live and the replay from a recording:

    covered fraction = area(covered ∩ (region − no-fly zones)) / area(region − no-fly zones)

`covered` is the union of the photos' footprints for a survey (`take_image`) and, for a spray
(`pulverize`), the union of the track flown with the sprayer on, buffered by half the swath with
flat caps, per agent: a region sprayed with agent A is not covered for a goal of agent B. The
no-fly zones are the map's raw polygons (not the planners' safety margin): what may not be flown
over is not asked to be covered, and nothing else is excused.

Incremental and cheap to feed: `photo()` and `spray()` only store; the unions are built when a
fraction or a geometry is asked, and what was already merged is kept, so asking after every
action costs the new data only. A spray piece grows while segments join end to start; a closed
piece is buffered once as one LineString (never as thousands of small rectangles). Everything
is deterministic: same calls in the same order, same geometry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import shapely
from harpia.schemas.drone import CameraProfile
from harpia.schemas.geo import FarmMap
from harpia.schemas.routing.route import XY
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

GoalKind = Literal["take_image", "pulverize"]

# A segment that starts within this of where the agent's open piece ends continues that piece.
JOIN_TOL_M = 1e-3
# Pieces are simplified before buffering: a straight line sampled every few metres becomes two
# points. 1 cm moves an edge of a 20 m swath by at most 0.05 % of its width.
SIMPLIFY_M = 0.01
# An open piece is closed (and buffered for good) after this many points, so that a sprayer
# left on for a whole sortie does not make every question re-buffer the whole track.
MAX_OPEN_POINTS = 512
# A photo counts for a region when its centre lies within this of it: the first and last photos
# of a survey line are taken on the region's edge, where float error can put them just outside.
PHOTO_TOL_M = 1.0
# Buffer resolution (segments per quarter circle) of the round joins where a piece turns.
_QUAD_SEGS = 8


def footprint(x: float, y: float, alt_m: float, heading_deg: float, camera: CameraProfile) -> Polygon:
    """A nadir photo's ground rectangle: `sensor × alt / focal` on each axis, the image's width
    across track and its top edge towards `heading_deg` (clockwise from north)."""
    hw = camera.sensor_w_mm * alt_m / camera.focal_mm / 2.0
    hh = camera.sensor_h_mm * alt_m / camera.focal_mm / 2.0
    return Polygon(_corners(np.array([[x, y, hw, hh, math.radians(heading_deg)]]))[0])


def _corners(rows: np.ndarray) -> np.ndarray:
    """(n, 5) rows of x, y, half width, half height, heading (rad) -> (n, 4, 2) corners."""
    x, y, hw, hh, th = (rows[:, i : i + 1] for i in range(5))
    # The image's up is the heading; its right is up turned 90° clockwise (ENU: x east, y north).
    ux, uy = np.sin(th), np.cos(th)
    rx, ry = uy, -ux
    su = np.array([[1.0, 1.0, -1.0, -1.0]])  # along up: top, top, bottom, bottom
    sr = np.array([[-1.0, 1.0, 1.0, -1.0]])  # along right: left, right, right, left
    cx = x + su * hh * ux + sr * hw * rx
    cy = y + su * hh * uy + sr * hw * ry
    return np.stack([cx, cy], axis=-1)


def _empty() -> BaseGeometry:
    return Polygon()


@dataclass
class _Swath:
    """One agent's sprayed area: closed pieces merged, pieces waiting, the piece being flown."""

    merged: BaseGeometry = field(default_factory=_empty)
    waiting: list[list[XY]] = field(default_factory=list)
    open: list[XY] = field(default_factory=list)
    length_m: float = 0.0

    def add(self, p: XY, q: XY) -> None:
        if self.open and math.dist(self.open[-1], p) <= JOIN_TOL_M:
            self.open.append(q)
            if len(self.open) >= MAX_OPEN_POINTS:
                # The next piece starts with the last segment again, so that the join at the
                # cut is drawn whole (two flat caps alone would leave a wedge on a turn).
                self.waiting.append(self.open)
                self.open = self.open[-2:]
        else:
            self.close()
            self.open = [p, q]
        self.length_m += math.dist(p, q)

    def close(self) -> None:
        if len(self.open) >= 2:
            self.waiting.append(self.open)
        self.open = []

    def geometry(self, half: float) -> BaseGeometry:
        if self.waiting:
            self.merged = _merge(self.merged, _buffer(self.waiting, half))
            self.waiting = []
        if len(self.open) >= 2:
            return shapely.union(self.merged, _buffer([self.open], half)[0])
        return self.merged


def _merge(merged: BaseGeometry, new: list[BaseGeometry]) -> BaseGeometry:
    # The new parts among themselves first (a cascaded union), then once with what was merged:
    # cheaper than putting the large merged area in the cascade with every small part.
    fresh = shapely.union_all(new)
    return fresh if merged.is_empty else shapely.union(merged, fresh)


def _buffer(pieces: list[list[XY]], half: float) -> list[BaseGeometry]:
    # Pieces of any number of points, in one call: flat coordinates and the piece of each.
    coords = np.array([pt for piece in pieces for pt in piece], dtype=float)
    which = np.repeat(np.arange(len(pieces)), [len(piece) for piece in pieces])
    lines = shapely.simplify(shapely.linestrings(coords, indices=which), SIMPLIFY_M)
    out = shapely.buffer(lines, half, quad_segs=_QUAD_SEGS, cap_style="flat", join_style="round")
    return [g for g in out.tolist() if not g.is_empty]


class CoverageMeter:
    """What the photos and the sprayer covered so far, and the fraction of each region that is.

    Feed: `photo(x, y, alt_m, heading_deg)`, `spray(agent, p, q, litres)`, `spray_off(agent)`
    (local frame, see `FarmMap.to_local`). Ask: `fraction(region, kind, agent)`, `covered_geometry(kind, agent,
    region)`, `target(region)`, `photos_in(region)`, `litres_in(region, agent)`; counters
    `photos` (every photo), `litres` (every litre reported), `sprayed_m` (per agent).
    """

    def __init__(self, fmap: FarmMap, camera: CameraProfile, swath_m: float) -> None:
        if not swath_m > 0.0:
            raise ValueError(f"swath_m {swath_m}: must be positive")
        self.fmap = fmap
        self.camera = camera
        self.swath_m = swath_m
        self._regions = list(fmap.regions)
        self._tree = shapely.STRtree([fmap.regions[r] for r in self._regions])
        self._nfz = shapely.union_all(list(fmap.nfz.values())) if fmap.nfz else None
        self._targets: dict[str, BaseGeometry] = {}
        self._kw = camera.sensor_w_mm / camera.focal_mm / 2.0  # half width per metre of altitude
        self._kh = camera.sensor_h_mm / camera.focal_mm / 2.0
        self._shots: list[tuple[float, float, float, float, float]] = []
        self._photos_merged: BaseGeometry = Polygon()
        self._photo_count: dict[str, int] = {}
        self._swaths: dict[str, _Swath] = {}
        self._litres: dict[tuple[str, str], float] = {}
        # Waiting to be credited to regions, in one vectorised query when next asked: a point
        # query per telemetry sample would cost more than all the rest of the feeding.
        self._drops: list[tuple[float, float, float, str]] = []
        self._counted = 0  # photos credited to regions so far (the first of self._shots not yet)
        self.photos = 0
        self.litres = 0.0

    # feeding ----------------------------------------------------------------------------------
    def photo(self, x: float, y: float, alt_m: float, heading_deg: float) -> None:
        """One photo, its centre at (x, y), `alt_m` above the ground, top edge to `heading_deg`."""
        a = max(0.0, alt_m)
        self._shots.append((x, y, self._kw * a, self._kh * a, math.radians(heading_deg)))
        self.photos += 1

    def spray(self, agent: str, p: XY, q: XY, litres: float = 0.0) -> None:
        """One track segment flown with the sprayer on (agent `agent` in the tank); `litres` it
        let out, credited to the regions under the segment's midpoint."""
        sw = self._swaths.get(agent)
        if sw is None:
            sw = self._swaths[agent] = _Swath()
        if p != q:  # a hover sprays a spot, not a swath: nothing a flat-capped buffer would draw
            sw.add(p, q)
        if litres > 0.0:
            self.litres += litres
            self._drops.append(((p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0, litres, agent))

    def spray_off(self, agent: str = "") -> None:
        """The sprayer stopped: the next segment starts a new piece even if it starts here.
        (`""`: every agent.)"""
        for a, sw in self._swaths.items():
            if not agent or a == agent:
                sw.close()

    # asking -----------------------------------------------------------------------------------
    def target(self, region: str) -> BaseGeometry:
        """What a goal over `region` must cover: the region minus the (raw) no-fly zones."""
        t = self._targets.get(region)
        if t is None:
            poly = self.fmap.regions[region]  # KeyError for an unknown region: a caller's bug
            t = self._targets[region] = poly if self._nfz is None else shapely.difference(poly, self._nfz)
        return t

    def covered_geometry(self, kind: GoalKind, agent: str = "", region: str | None = None) -> BaseGeometry:
        """The union of the photos' footprints (`take_image`) or of the swath sprayed with
        `agent` (`pulverize`; `""`: any agent), clipped to `target(region)` when given."""
        if kind == "take_image":
            g = self._photo_geometry()
        else:
            parts = [
                sw.geometry(self.swath_m / 2.0) for a, sw in sorted(self._swaths.items()) if not agent or a == agent
            ]
            g = parts[0] if len(parts) == 1 else shapely.union_all(parts) if parts else Polygon()
        return g if region is None else shapely.intersection(g, self.target(region))

    def fraction(self, region: str, goal_kind: GoalKind, agent: str = "") -> float:
        """Covered share of `target(region)`, in [0, 1]; 1.0 when there is nothing to cover."""
        t = self.target(region)
        if t.area <= 0.0:
            return 1.0
        return min(1.0, float(self.covered_geometry(goal_kind, agent, region).area) / float(t.area))

    def photos_in(self, region: str) -> int:
        """Photos whose centre lies in (or within PHOTO_TOL_M of) the region."""
        self._credit()
        return self._photo_count.get(region, 0)

    def litres_in(self, region: str, agent: str = "") -> float:
        """Litres let out over the region, nested regions included (`""`: any agent; region
        `""`: outside every region)."""
        self._credit()
        return sum(v for (r, a), v in self._litres.items() if r == region and (not agent or a == agent))

    def sprayed_m(self, agent: str = "") -> float:
        """Metres flown with the sprayer on (`""`: any agent)."""
        return sum(sw.length_m for a, sw in self._swaths.items() if not agent or a == agent)

    def agents(self) -> list[str]:
        return sorted(self._swaths)

    def _credit(self) -> None:
        """Credit the photos and litres fed since the last question to their regions."""
        fresh = self._shots[self._counted :]
        if fresh:
            pts = shapely.points([(s[0], s[1]) for s in fresh])
            _, idx = self._tree.query(pts, predicate="dwithin", distance=PHOTO_TOL_M)
            for i in idx.tolist():
                r = self._regions[i]
                self._photo_count[r] = self._photo_count.get(r, 0) + 1
            self._counted = len(self._shots)
        if self._drops:
            pts = shapely.points([(d[0], d[1]) for d in self._drops])
            # Regions may nest (a small field inside a large one): a drop counts for each
            # region it fell on, like a photo, and for "" when it fell on none.
            under: dict[int, list[int]] = {}
            for j, i in zip(*self._tree.query(pts, predicate="intersects").tolist(), strict=True):
                under.setdefault(j, []).append(i)
            for j, (_, _, litres, agent) in enumerate(self._drops):
                for r in [self._regions[i] for i in sorted(under[j])] if j in under else [""]:
                    self._litres[(r, agent)] = self._litres.get((r, agent), 0.0) + litres
            self._drops = []

    def _photo_geometry(self) -> BaseGeometry:
        self._credit()  # before the shots are merged away
        if self._shots:
            polys = shapely.polygons(_corners(np.array(self._shots, dtype=float)))
            self._photos_merged = _merge(self._photos_merged, polys.tolist())
            self._shots = []
            self._counted = 0
        return self._photos_merged
