"""Foxglove's well-known channels, derived from bus messages (JSON with the official schemas).

`/foxglove/location` (foxglove.LocationFix) from each Telemetry, `/foxglove/map` (foxglove.GeoJSON)
once at the start, and the same features split by kind on `/foxglove/map/<kind>` (Foxglove's Map
panel colours by topic, not by feature, so no-fly zones need a topic of their own to stand out),
`/foxglove/route` (foxglove.GeoJSON) from every planned route or coverage
pattern on `paths/reply`, `/foxglove/track` (foxglove.GeoJSON, the flown LineString) every
TRACK_PERIOD_S of sim time and at the end, `/foxglove/covered` (foxglove.GeoJSON, the area the
photos and the sprayer covered, replay/coverage.py) at each `mission/status` message after new
photos or spraying and at the end, `/foxglove/log` (foxglove.Log) from log lines, vehicle
events, geofence violations and the mission summary. The schemas are the ones @foxglove/schemas
ships (vendored in foxglove_schemas/; tests compare them with tests/fixtures/foxglove/).

`FoxgloveDeriver` is pure: messages in, (channel, log_time_ns, payload) out; no I/O, no clock.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from functools import cache
from importlib import resources
from typing import Any

import msgspec
import numpy as np
import shapely
from harpia.replay.coverage import CoverageFeed
from harpia.schemas.errors import InputError
from harpia.schemas.geo import FarmMap, map_from_geojson
from harpia.schemas.mission import LogMessage, MissionStatus, MissionSummary
from harpia.schemas.paths import CoverageReply, RouteReply
from harpia.schemas.telemetry import GeofenceViolation, Telemetry, VehicleEvent
from shapely.geometry import mapping

LOCATION = "/foxglove/location"
MAP = "/foxglove/map"
ROUTE = "/foxglove/route"
TRACK = "/foxglove/track"
COVERED = "/foxglove/covered"
LOG = "/foxglove/log"
# One layer per kind of map feature, in drawing order (later layers are drawn on top).
MAP_LAYERS: dict[str, str] = {
    "boundary": MAP + "/boundary",
    "region": MAP + "/regions",
    "nfz": MAP + "/no_fly_zones",
    "base": MAP + "/bases",
}

SCHEMA_OF: dict[str, str] = {
    LOCATION: "foxglove.LocationFix",
    MAP: "foxglove.GeoJSON",
    **{layer: "foxglove.GeoJSON" for layer in MAP_LAYERS.values()},
    ROUTE: "foxglove.GeoJSON",
    TRACK: "foxglove.GeoJSON",
    COVERED: "foxglove.GeoJSON",
    LOG: "foxglove.Log",
}

TRACK_PERIOD_S = 30.0
# A track point closer than this to the previous one adds nothing visible on a farm-sized map,
# and keeps the republished LineString small on long missions.
TRACK_MIN_STEP_M = 0.5
MAX_ROUTES = 50  # the /foxglove/route collection keeps the latest routes only

# foxglove.LogLevel
_LEVEL = {"debug": 1, "info": 2, "warning": 3, "error": 4}
_EVENT_LEVEL = {"fault": 3, "failsafe": 4, "low_battery": 3, "link_lost": 3}

# Feature styling for the Map panel (Leaflet path options; ignored by viewers that do not use them).
_STYLE: dict[str, dict[str, Any]] = {
    "boundary": {"color": "#3366ff", "weight": 2, "fillOpacity": 0.0},
    "nfz": {"color": "#e03030", "weight": 2, "fillColor": "#e03030", "fillOpacity": 0.3},
    "region": {"color": "#2ca02c", "weight": 2, "fillColor": "#2ca02c", "fillOpacity": 0.2},
    "base": {"color": "#ff9900", "weight": 3},
}
_ROUTE_STYLE = {"color": "#ff00ff", "weight": 3, "opacity": 0.9}
_OLD_ROUTE_STYLE = {"color": "#aa66aa", "weight": 1, "opacity": 0.5}
_TRACK_STYLE = {"color": "#00bcd4", "weight": 3, "opacity": 1.0}
_COVERED_STYLE = {
    "take_image": {"color": "#1565c0", "weight": 1, "fillColor": "#42a5f5", "fillOpacity": 0.35},
    "pulverize": {"color": "#6a1b9a", "weight": 1, "fillColor": "#ab47bc", "fillOpacity": 0.35},
}
# The covered area is drawn simplified by this much (m): a viewer needs no centimetres, and a
# 250 ha survey's union of footprints would otherwise republish tens of thousands of vertices.
COVERED_DRAW_TOL_M = 0.25

_enc = msgspec.json.Encoder()


@cache
def schema(name: str) -> dict[str, Any]:
    """The official JSON Schema of a Foxglove type (e.g. "foxglove.LocationFix")."""
    text = resources.files("harpia.replay").joinpath("foxglove_schemas", f"{name}.json").read_text("utf-8")
    doc: dict[str, Any] = json.loads(text)
    return doc


def _stamp(t_ns: int) -> dict[str, int]:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def _geojson(doc: Mapping[str, Any]) -> bytes:
    return _enc.encode({"geojson": json.dumps(doc, separators=(",", ":"), allow_nan=False)})


def _styled(feature: Mapping[str, Any]) -> dict[str, Any]:
    props = dict(feature.get("properties") or {})
    style = _STYLE.get(str(props.get("kind", "")))
    if style is not None:
        props["style"] = style
    return {**feature, "properties": props}


def map_payload(map_geojson: Mapping[str, Any]) -> bytes:
    """foxglove.GeoJSON of the map file, with a Map-panel style per kind of feature."""
    feats = [_styled(f) for f in map_geojson.get("features", [])]
    return _geojson({"type": "FeatureCollection", "features": feats})


def map_layer_payloads(map_geojson: Mapping[str, Any]) -> list[tuple[str, bytes]]:
    """The map's features split by kind, one foxglove.GeoJSON per `MAP_LAYERS` topic (kinds the
    map does not have are left out)."""
    feats = [_styled(f) for f in map_geojson.get("features", [])]
    out = []
    for kind, topic in MAP_LAYERS.items():
        mine = [f for f in feats if f["properties"].get("kind") == kind]
        if mine:
            out.append((topic, _geojson({"type": "FeatureCollection", "features": mine})))
    return out


def location_payload(m: Telemetry, t_ns: int) -> bytes:
    return _enc.encode(
        {
            "timestamp": _stamp(t_ns),
            "frame_id": m.uav,
            "latitude": m.lat,
            "longitude": m.lon,
            "altitude": m.alt_m,
            "position_covariance": [0.0] * 9,
            "position_covariance_type": 0,
            "velocity": {"x": m.vx_mps, "y": m.vy_mps, "z": m.vz_mps},
        }
    )


def log_payload(t_ns: int, level: int, name: str, text: str) -> bytes:
    return _enc.encode(
        {"timestamp": _stamp(t_ns), "level": level, "message": text, "name": name, "file": "", "line": 0}
    )


def _off_line_m(a: tuple[float, float], m: tuple[float, float], b: tuple[float, float]) -> float:
    """How far m lies from the line a-b (metres, equirectangular), or from a when a and b meet."""
    k = math.cos(math.radians(a[1])) * 111_320.0
    ax, ay, mx, my, bx, by = a[0] * k, a[1] * 111_320.0, m[0] * k, m[1] * 111_320.0, b[0] * k, b[1] * 111_320.0
    dx, dy = bx - ax, by - ay
    n = math.hypot(dx, dy)
    if n == 0.0:
        return math.hypot(mx - ax, my - ay)
    # Beyond b (the drone turned back) is off the run whatever the cross-track distance.
    if (mx - ax) * dx + (my - ay) * dy > n * n:
        return math.inf
    return abs((mx - ax) * dy - (my - ay) * dx) / n


def _metres(a: tuple[float, float], b: tuple[float, float]) -> float:
    """Equirectangular distance: exact enough to thin a track at metre scale."""
    k = math.cos(math.radians((a[1] + b[1]) / 2.0))
    return 111_320.0 * math.hypot((a[0] - b[0]) * k, a[1] - b[1])


Out = list[tuple[str, int, bytes]]


class FoxgloveDeriver:
    """Turns decoded bus messages into Foxglove channel payloads, in the order they arrive."""

    def __init__(self) -> None:
        self.track: dict[str, list[tuple[float, float]]] = {}
        self._track_dirty = False
        self._next_track_ns: int | None = None
        self._last_ns = 0
        self._routes: list[dict[str, Any]] = []
        self._map: FarmMap | None = None
        self.coverage: CoverageFeed | None = None
        self._covered_dirty = False

    def start(self, map_geojson: Mapping[str, Any] | None, t_ns: int = 0) -> Out:
        if map_geojson is None:
            return []
        try:
            self._map = map_from_geojson(map_geojson, "map")
            self.coverage = CoverageFeed(self._map)
        except InputError:  # a map the recorder could not load: drawn as it is, no coverage
            self._map = self.coverage = None
        layers = [(topic, t_ns, payload) for topic, payload in map_layer_payloads(map_geojson)]
        return [(MAP, t_ns, map_payload(map_geojson)), *layers]

    def on_message(self, msg: Any, t_ns: int) -> Out:
        self._last_ns = max(self._last_ns, t_ns)
        out: Out = []
        if isinstance(msg, Telemetry):
            out.append((LOCATION, t_ns, location_payload(msg, t_ns)))
            self._add_track_point(msg.uav, (msg.lon, msg.lat))
        elif isinstance(msg, LogMessage):
            out.append((LOG, t_ns, log_payload(t_ns, _LEVEL.get(msg.level, 0), msg.service, msg.text)))
        elif isinstance(msg, VehicleEvent):
            text = f"{msg.kind}: {msg.text}"
            out.append((LOG, t_ns, log_payload(t_ns, _EVENT_LEVEL.get(msg.kind, 2), f"vehicle/{msg.uav}", text)))
        elif isinstance(msg, GeofenceViolation):
            text = f"geofence violation: {msg.zone} at {msg.lon:.6f},{msg.lat:.6f}"
            out.append((LOG, t_ns, log_payload(t_ns, 4, f"vehicle/{msg.uav}", text)))
        elif isinstance(msg, MissionSummary):
            text = f"mission {msg.status}: {msg.goals_achieved}/{msg.goals_total} goals, {msg.replans} replans"
            out.append((LOG, t_ns, log_payload(t_ns, 2 if msg.status == "completed" else 3, "mission", text)))
        elif isinstance(msg, RouteReply | CoverageReply) and msg.ok and len(msg.waypoints) >= 2:
            out.append((ROUTE, t_ns, self._route_payload(msg)))
        if self.coverage is not None:
            self._covered_dirty |= self.coverage.on_message(msg)
            # At action boundaries, from recorded messages only: the same recording always
            # derives the same channel (never on a wall-clock period).
            if self._covered_dirty and isinstance(msg, MissionStatus | MissionSummary):
                out.append((COVERED, t_ns, self.covered_payload()))
        out.extend(self._maybe_track(t_ns))
        return out

    def finish(self) -> Out:
        """The final track and covered area, stamped at the latest time seen."""
        out: Out = [(TRACK, self._last_ns, self.track_payload())] if self.track else []
        if self._covered_dirty:
            out.append((COVERED, self._last_ns, self.covered_payload()))
        return out

    # covered area -----------------------------------------------------------------------------
    def covered_payload(self) -> bytes:
        """foxglove.GeoJSON of what each drone photographed and sprayed (per agent), WGS84."""
        self._covered_dirty = False
        feats: list[dict[str, Any]] = []
        if self.coverage is None or self._map is None:
            return _geojson({"type": "FeatureCollection", "features": feats})
        frame = self._map.frame

        def wgs84(xy: Any) -> Any:
            lon, lat = frame.to_wgs84_arrays(xy[:, 0], xy[:, 1])
            return np.round(np.stack([lon, lat], axis=1), 8)  # ~1 mm: shorter text, same picture

        for uav, kind, agent, geom in self.coverage.geometries():
            drawn = shapely.transform(geom.simplify(COVERED_DRAW_TOL_M), wgs84)
            props = {"kind": "covered", "task": kind, "agent": agent, "uav": uav, "area_m2": round(geom.area, 1)}
            props["style"] = _COVERED_STYLE[kind]
            feats.append({"type": "Feature", "properties": props, "geometry": mapping(drawn)})
        return _geojson({"type": "FeatureCollection", "features": feats})

    # routes -----------------------------------------------------------------------------------
    def _route_payload(self, msg: RouteReply | CoverageReply) -> bytes:
        if isinstance(msg, RouteReply):
            props: dict[str, Any] = {"kind": "route", "planner": msg.planner, "req_id": msg.req_id}
        else:
            props = {"kind": msg.task, "region": msg.region, "req_id": msg.req_id}
        props["length_m"] = msg.length_m
        coords = [[p.lon, p.lat] for p in msg.waypoints]
        self._routes.append(
            {"type": "Feature", "properties": props, "geometry": {"type": "LineString", "coordinates": coords}}
        )
        del self._routes[:-MAX_ROUTES]
        feats = [
            {
                **f,
                "properties": {
                    **f["properties"],
                    "style": _ROUTE_STYLE if i == len(self._routes) - 1 else _OLD_ROUTE_STYLE,
                },
            }
            for i, f in enumerate(self._routes)
        ]
        return _geojson({"type": "FeatureCollection", "features": feats})

    # track ------------------------------------------------------------------------------------
    def _add_track_point(self, uav: str, p: tuple[float, float]) -> None:
        pts = self.track.setdefault(uav, [])
        if not pts or _metres(pts[-1], p) >= TRACK_MIN_STEP_M:
            if len(pts) >= 2 and _off_line_m(pts[-2], pts[-1], p) < TRACK_MIN_STEP_M:
                pts[-1] = p  # still on the same straight run: extend it (the republished track stays small)
            else:
                pts.append(p)
            self._track_dirty = True

    def _maybe_track(self, t_ns: int) -> Out:
        if self._next_track_ns is None:
            if not self.track:
                return []
            self._next_track_ns = t_ns + round(TRACK_PERIOD_S * 1e9)
            return []
        if t_ns < self._next_track_ns or not self._track_dirty:
            return []
        self._next_track_ns = t_ns + round(TRACK_PERIOD_S * 1e9)
        self._track_dirty = False
        return [(TRACK, t_ns, self.track_payload())]

    def track_payload(self) -> bytes:
        feats = []
        for uav, pts in sorted(self.track.items()):
            # A LineString needs two positions; a drone that has not moved is drawn as a point.
            geom: dict[str, Any] = (
                {"type": "LineString", "coordinates": [list(p) for p in pts]}
                if len(pts) >= 2
                else {"type": "Point", "coordinates": list(pts[0])}
            )
            feats.append(
                {
                    "type": "Feature",
                    "properties": {"kind": "track", "uav": uav, "style": _TRACK_STYLE},
                    "geometry": geom,
                }
            )
        return _geojson({"type": "FeatureCollection", "features": feats})
