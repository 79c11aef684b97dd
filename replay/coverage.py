"""Proof of coverage from a recording alone: per coverage goal, the share of its region that the
photos or the sprayed swath cover (schemas/routing/covered.py), photos taken, litres sprayed.

`CoverageFeed` turns bus messages, in recorded order, into a `CoverageMeter` per drone. The
recorder's Foxglove deriver runs the same feed on the messages it records (`/foxglove/covered`)
and `harpia replay FILE --coverage` on the messages it reads, so the two agree by construction.

- Goals and drone profile: the latest `planning/problem` (its `mission.goals` holds every goal,
  achieved or not, after additions and removals); without one, the `mission` and `drone`
  metadata. A spray goal with no agent is the profile's first agent, as planning reads it.
- Photos: every `Photo` on `vehicle/telemetry`, footprint from the profile's camera.
- Spray: a segment between two consecutive `Telemetry` samples is sprayed when both samples say
  `sprayer_on` (with the same `tank_agent`): a sample says what the sprayer does at that point,
  so a segment with either end off is not known to be wet. The vehicle should therefore report a
  sample where it switches the sprayer (after switching on, before switching off).
- Litres: the drop of `tank_l` over such a segment, credited to the region under its midpoint.
  The tank's level is what really left the drone (a clogged nozzle, a dry tank or a pump that
  could not keep the dose show up in it), whereas swath length × rate only restates the plan;
  the dose achieved, litres per covered hectare, is then a check of the goal's rate.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import msgspec
import numpy as np
from harpia.replay.reader import Recording
from harpia.schemas.drone import DEFAULT_PROFILE, DroneProfile
from harpia.schemas.errors import InputError
from harpia.schemas.geo import FarmMap, map_from_geojson
from harpia.schemas.goals import Goal, MissionSpec
from harpia.schemas.planning import PlanningProblem
from harpia.schemas.routing.covered import CoverageMeter, GoalKind
from harpia.schemas.telemetry import Photo, Telemetry
from harpia.schemas.topics import PLANNING_PROBLEM, VEHICLE_TELEMETRY
from harpia.services.mesh.bus import DecodeFailure
from shapely.geometry.base import BaseGeometry

ACHIEVED = 0.99  # a goal is achieved when at least this share of its region is covered
# Areas of unions carry float noise (an exact tiling of footprints sums to 0.999999999999 of the
# region): shares this close to a printed tenth or to the threshold count as reaching it.
EPS = 1e-9
M2_PER_HA = 10_000.0
TOPICS = (PLANNING_PROBLEM, VEHICLE_TELEMETRY)


@dataclass(frozen=True)
class GoalCoverage:
    uav: str
    action: GoalKind
    region: str
    agent: str  # "" for a survey
    covered: float  # share of region − no-fly zones, in [0, 1]
    target_m2: float  # area of region − no-fly zones
    photos: int  # photos centred on the region
    litres: float  # litres of the goal's agent let out over the region
    achieved: bool

    def as_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "uav": self.uav,
            "action": self.action,
            "region": self.region,
            "agent": self.agent,
            "covered": self.covered,
            "covered_pct": percent(self.covered),
            "target_m2": round(self.target_m2, 1),
            "covered_m2": round(self.covered * self.target_m2, 1),
            "photos": self.photos,
            "litres": round(self.litres, 3),
            "achieved": self.achieved,
        }
        if self.action == "pulverize":
            ha = self.covered * self.target_m2 / M2_PER_HA
            d["l_per_ha"] = round(self.litres / ha, 3) if ha > 0.0 else 0.0
        return d


def percent(fraction: float) -> float:
    """A share as a percentage cut (not rounded) to one decimal, so that a goal short of the
    threshold never prints as reaching it (98.96 % is 98.9, not 99.0)."""
    return math.floor((fraction + EPS) * 1000.0) / 10.0


def is_achieved(fraction: float) -> bool:
    """Covered ≥ ACHIEVED, with the same float allowance as `percent` (so that what prints as
    99.0 % is achieved and what prints as 98.9 % is not)."""
    return fraction + EPS >= ACHIEVED


class _Shot(NamedTuple):
    lon: float
    lat: float
    alt_m: float
    heading_deg: float


class _Wet(NamedTuple):
    """A segment flown with the sprayer on, in WGS84 as received."""

    agent: str
    lon0: float
    lat0: float
    lon1: float
    lat1: float
    litres: float


_OFF = None  # the sprayer stopped: the next segment starts a new piece


@dataclass
class _Drone:
    profile: DroneProfile
    goals: list[Goal]
    meter: CoverageMeter | None = None
    last: Telemetry | None = None
    # Photos and segments not yet handed to the meter: converted to the local frame in one
    # vectorised call when next asked (a conversion per sample cost more than the recorder's
    # whole handling of it), then given to the meter in the order they came.
    todo: list[_Shot | _Wet | None] = field(default_factory=list)


class CoverageFeed:
    """A `CoverageMeter` per drone, fed from decoded bus messages in recorded order. Pure."""

    def __init__(self, fmap: FarmMap, profile: DroneProfile | None = None, goals: Sequence[Goal] = ()) -> None:
        self.fmap = fmap
        self._profile = profile or DEFAULT_PROFILE
        self._goals = list(goals)
        self._drones: dict[str, _Drone] = {}

    def expect(self, uav: str) -> None:
        """Report on this drone's goals even if it never sends a message."""
        self._drone(uav)

    def _drone(self, uav: str) -> _Drone:
        d = self._drones.get(uav)
        if d is None:
            d = self._drones[uav] = _Drone(self._profile, list(self._goals))
        return d

    def on_message(self, msg: Any) -> bool:
        """Take one message; True when it added coverage data (a photo or a sprayed segment)."""
        if isinstance(msg, Telemetry):
            return self._telemetry(msg)
        if isinstance(msg, Photo):
            d = self._drone(msg.uav)
            self._meter(d)
            d.todo.append(_Shot(msg.lon, msg.lat, msg.alt_m, msg.heading_deg))
            return True
        if isinstance(msg, PlanningProblem):
            d = self._drone(msg.uav)
            d.profile, d.goals = msg.profile, list(msg.mission.goals)
        return False

    def _telemetry(self, m: Telemetry) -> bool:
        d = self._drone(m.uav)
        prev, d.last = d.last, m
        if prev is None or not prev.sprayer_on:
            return False
        if not m.sprayer_on:
            d.todo.append(_OFF)
            return False
        if prev.tank_agent != m.tank_agent:
            return False
        self._meter(d)
        litres = max(0.0, prev.tank_l - m.tank_l)  # a refill never happens with the sprayer on
        d.todo.append(_Wet(m.tank_agent, prev.lon, prev.lat, m.lon, m.lat, litres))
        return True

    def _flush(self, d: _Drone) -> CoverageMeter:
        meter = self._meter(d)
        todo, d.todo = d.todo, []
        lons: list[float] = []
        lats: list[float] = []
        for e in todo:
            if isinstance(e, _Shot):
                lons.append(e.lon)
                lats.append(e.lat)
            elif isinstance(e, _Wet):
                lons += (e.lon0, e.lon1)
                lats += (e.lat0, e.lat1)
        if not lons:
            return meter
        xs, ys = self.fmap.frame.to_local_arrays(np.array(lons), np.array(lats))
        xy = iter(zip(xs.tolist(), ys.tolist(), strict=True))
        for e in todo:
            if isinstance(e, _Shot):
                meter.photo(*next(xy), e.alt_m, e.heading_deg)
            elif isinstance(e, _Wet):
                meter.spray(e.agent, next(xy), next(xy), e.litres)
            else:
                meter.spray_off()
        return meter

    def _meter(self, d: _Drone) -> CoverageMeter:
        # Built at the first datum, with the profile known by then (a problem precedes any
        # flight; a recording without one has the drone metadata's, else the defaults).
        if d.meter is None:
            d.meter = CoverageMeter(self.fmap, d.profile.camera, d.profile.tank.swath_m)
        return d.meter

    # results ----------------------------------------------------------------------------------
    def report(self) -> list[GoalCoverage]:
        """Every coverage goal of every drone (drones by name, goals in mission order)."""
        out: list[GoalCoverage] = []
        for uav, d in sorted(self._drones.items()):
            meter = self._flush(d)
            seen: set[tuple[str, str, str]] = set()
            for g in d.goals:
                agent = (g.agent or d.profile.tank.agents[0]) if g.action == "pulverize" else ""
                key = (g.action, g.region, agent)
                if key in seen or g.region not in self.fmap.regions:
                    continue
                seen.add(key)
                frac = meter.fraction(g.region, g.action, agent)
                out.append(
                    GoalCoverage(
                        uav=uav,
                        action=g.action,
                        region=g.region,
                        agent=agent,
                        covered=frac,
                        target_m2=float(meter.target(g.region).area),
                        photos=meter.photos_in(g.region),
                        litres=meter.litres_in(g.region, agent) if g.action == "pulverize" else 0.0,
                        achieved=is_achieved(frac),
                    )
                )
        return out

    def geometries(self) -> list[tuple[str, GoalKind, str, BaseGeometry]]:
        """(uav, kind, agent, covered area) of what each drone photographed and sprayed, per
        agent, unclipped (local frame); empty areas left out."""
        out: list[tuple[str, GoalKind, str, BaseGeometry]] = []
        for uav, d in sorted(self._drones.items()):
            if d.meter is None:
                continue
            meter = self._flush(d)
            parts: list[tuple[GoalKind, str]] = [("take_image", "")]
            parts += [("pulverize", a) for a in meter.agents()]
            for kind, agent in parts:
                g = meter.covered_geometry(kind, agent)
                if not g.is_empty:
                    out.append((uav, kind, agent, g))
        return out


# from a recording ---------------------------------------------------------------------------
def recording_map(rec: Recording) -> FarmMap:
    """The map a recording carries in its `map` metadata (the GeoJSON as it was on disk)."""
    meta = rec.metadata.get("map", {})
    raw = meta.get("geojson") or next((v for v in meta.values() if v.lstrip().startswith("{")), "")
    if not raw:
        raise InputError(f"{rec.path}: no map metadata")
    try:
        doc = json.loads(raw)
    except ValueError as e:
        raise InputError(f"{rec.path}: map metadata is not JSON: {e}") from None
    return map_from_geojson(doc, f"{rec.path}: map metadata")


def _metadata_defaults(rec: Recording) -> tuple[DroneProfile | None, list[Goal]]:
    """The drone profile and goals of the `drone` and `mission` metadata, for a recording
    without a planning problem (bad metadata is bad input: it is all there is to go on)."""
    profile: DroneProfile | None = None
    goals: list[Goal] = []
    try:
        if text := rec.metadata.get("drone", {}).get("json", ""):
            profile = msgspec.json.decode(text, type=DroneProfile)
        if text := rec.metadata.get("mission", {}).get("json", ""):
            goals = list(msgspec.json.decode(text, type=MissionSpec).goals)
    except (msgspec.ValidationError, msgspec.DecodeError) as e:
        raise InputError(f"{rec.path}: drone or mission metadata: {e}") from None
    return profile, goals


def feed_recording(rec: Recording, fmap: FarmMap | None = None) -> CoverageFeed:
    fmap = fmap or recording_map(rec)
    has_problem = next(rec.select([PLANNING_PROBLEM]), None) is not None
    profile, goals = (None, []) if has_problem else _metadata_defaults(rec)
    feed = CoverageFeed(fmap, profile, goals)
    if goals and (uav := rec.metadata.get("harpia", {}).get("uav", "")):
        feed.expect(uav)
    for m in rec.select(TOPICS):
        try:
            msg = m.message
        except DecodeFailure as e:  # bad input, exit 2: say which file
            raise InputError(f"{rec.path}: {e}") from None
        feed.on_message(msg)
    return feed


def coverage_report(rec: Recording) -> list[GoalCoverage]:
    return feed_recording(rec).report()


def format_table(rows: Iterable[GoalCoverage]) -> list[str]:
    head = ("uav", "action", "region", "agent", "covered", "photos", "litres", "achieved")
    body = [
        (
            r.uav,
            r.action,
            r.region,
            r.agent or "-",
            f"{percent(r.covered):.1f} %",
            str(r.photos),
            f"{r.litres:.2f}" if r.action == "pulverize" else "-",
            "yes" if r.achieved else "no",
        )
        for r in rows
    ]
    w = [max(len(x[i]) for x in [head, *body]) for i in range(len(head))]
    right = {4, 5, 6}  # numbers
    return [
        "  ".join(c.rjust(w[i]) if i in right else c.ljust(w[i]) for i, c in enumerate(row)).rstrip()
        for row in [head, *body]
    ]
