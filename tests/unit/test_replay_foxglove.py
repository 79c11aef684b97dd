"""The Foxglove channels: payloads checked against @foxglove/schemas' official JSON Schemas."""

from __future__ import annotations

import itertools
import json
from pathlib import Path
from typing import Any

import jsonschema
import pytest
from harpia.replay import foxglove as fx
from harpia.schemas.base import GeoPoint
from harpia.schemas.geo import resolve_map
from harpia.schemas.mission import LogMessage, MissionSummary
from harpia.schemas.paths import CoverageReply, DistanceReply, RouteReply
from harpia.schemas.telemetry import GeofenceViolation, Telemetry, VehicleEvent

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "foxglove"
NAMES = ("foxglove.LocationFix", "foxglove.GeoJSON", "foxglove.Log")


def official(name: str) -> dict[str, Any]:
    doc: dict[str, Any] = json.loads((FIXTURES / f"{name}.json").read_text())
    return doc


def check(channel: str, payload: bytes) -> dict[str, Any]:
    doc: dict[str, Any] = json.loads(payload)
    schema = official(fx.SCHEMA_OF[channel])
    jsonschema.validators.validator_for(schema).check_schema(schema)
    jsonschema.validate(doc, schema, format_checker=jsonschema.FormatChecker())
    return doc


def geo(payload: bytes) -> dict[str, Any]:
    inner: dict[str, Any] = json.loads(json.loads(payload)["geojson"])
    assert inner["type"] == "FeatureCollection"
    for f in inner["features"]:
        assert f["type"] == "Feature" and f["geometry"]["type"] in ("Point", "LineString", "Polygon")
    return inner


def tel(t: float, lon: float = -47.9, lat: float = -22.0, uav: str = "uav1") -> Telemetry:
    return Telemetry(uav=uav, lon=lon, lat=lat, alt_m=30.0, battery_pct=80.0, vx_mps=1.0, t=t)


@pytest.mark.parametrize("name", NAMES)
def test_recordings_embed_the_official_schemas(name: str) -> None:
    assert fx.schema(name) == official(name)


def test_location_fix_from_telemetry() -> None:
    d = fx.FoxgloveDeriver()
    out = d.on_message(tel(12.25), 12_250_000_000)
    (loc,) = [o for o in out if o[0] == fx.LOCATION]
    doc = check(fx.LOCATION, loc[2])
    assert doc["timestamp"] == {"sec": 12, "nsec": 250_000_000}
    assert (doc["latitude"], doc["longitude"], doc["altitude"]) == (-22.0, -47.9, 30.0)
    assert doc["frame_id"] == "uav1" and doc["velocity"] == {"x": 1.0, "y": 0.0, "z": 0.0}


def test_map_geojson_once_at_start() -> None:
    fm = resolve_map("farm")
    (ch, t, payload), *layers = fx.FoxgloveDeriver().start(fm.geojson)
    assert ch == fx.MAP and t == 0
    check(fx.MAP, payload)
    inner = geo(payload)
    kinds = {f["properties"]["kind"] for f in inner["features"]}
    assert kinds == {"boundary", "nfz", "region", "base"}
    assert len(inner["features"]) == len(fm.geojson["features"])
    assert fx.FoxgloveDeriver().start(None) == []
    # The same features again, one topic per kind, every feature on exactly one layer.
    assert [ch for ch, _, _ in layers] == list(fx.MAP_LAYERS.values())
    split: list[dict[str, object]] = []
    for ch, t, payload in layers:
        check(ch, payload)
        feats = geo(payload)["features"]
        assert t == 0 and {f["properties"]["kind"] for f in feats} == {
            k for k, topic in fx.MAP_LAYERS.items() if topic == ch
        }
        split.extend(feats)
    assert sorted(map(str, split)) == sorted(map(str, inner["features"]))


def test_routes_from_route_and_coverage_replies() -> None:
    d = fx.FoxgloveDeriver()
    wp = [GeoPoint(lon=-47.9, lat=-22.0), GeoPoint(lon=-47.89, lat=-22.01)]
    r1 = d.on_message(RouteReply(req_id=1, ok=True, planner="rrt", waypoints=wp, length_m=10.0, t=1.0), 10**9)
    r2 = d.on_message(CoverageReply(req_id=2, ok=True, region="r1", task="survey", waypoints=wp, t=2.0), 2 * 10**9)
    assert [o[0] for o in r1] == [fx.ROUTE] and [o[0] for o in r2] == [fx.ROUTE]
    check(fx.ROUTE, r2[0][2])
    inner = geo(r2[0][2])
    assert [f["properties"]["req_id"] for f in inner["features"]] == [1, 2]
    assert inner["features"][0]["geometry"]["coordinates"] == [[-47.9, -22.0], [-47.89, -22.01]]
    # No route to draw: failed replies, distance tables.
    assert d.on_message(RouteReply(req_id=3, ok=False, planner="rrt", reason="none"), 3 * 10**9) == []
    assert d.on_message(DistanceReply(req_id=4, ok=True), 3 * 10**9) == []


def test_routes_collection_is_bounded() -> None:
    d = fx.FoxgloveDeriver()
    wp = [GeoPoint(lon=-47.9, lat=-22.0), GeoPoint(lon=-47.89, lat=-22.01)]
    for i in range(fx.MAX_ROUTES + 5):
        out = d.on_message(RouteReply(req_id=i, ok=True, planner="hga", waypoints=wp), i)
    ids = [f["properties"]["req_id"] for f in geo(out[-1][2])["features"]]
    assert ids == list(range(5, fx.MAX_ROUTES + 5))


def test_track_every_30_s_of_sim_time_and_at_the_end() -> None:
    d = fx.FoxgloveDeriver()
    tracks: list[tuple[int, bytes]] = []
    for i in range(0, 1001):  # 100 s at 10 Hz, moving ~1.1 m per step
        t_ns = i * 100_000_000
        tracks += [(t, p) for ch, t, p in d.on_message(tel(i / 10, lon=-47.9 + i * 1e-5), t_ns) if ch == fx.TRACK]
    assert [t // 10**9 for t, _ in tracks] == [30, 60, 90]
    ((ch, t_end, last),) = d.finish()
    assert ch == fx.TRACK and t_end == 100 * 10**9
    check(fx.TRACK, last)
    (feat,) = geo(last)["features"]
    # A straight run is one segment from its first point to the latest (a 4-hour field survey
    # would otherwise republish every sample every 30 s: 43 MB against 1.8 MB measured).
    assert feat["geometry"] == {"type": "LineString", "coordinates": [[-47.9, -22.0], [-47.89, -22.0]]}
    assert geo(tracks[0][1])["features"][0]["geometry"]["coordinates"] == [[-47.9, -22.0], [-47.897, -22.0]]


def test_track_keeps_the_corners_of_a_lawnmower() -> None:
    d = fx.FoxgloveDeriver()
    pts = [(0, 0), (100, 0), (100, 20), (0, 20)]  # metres east, north: out, over, back
    t = 0
    for (x0, y0), (x1, y1) in itertools.pairwise(pts):
        for k in range(10):
            x, y = x0 + (x1 - x0) * k / 10, y0 + (y1 - y0) * k / 10
            d.on_message(tel(t / 10, lon=-47.9 + x / 103_000.0, lat=-22.0 + y / 111_320.0), t * 10**8)
            t += 1
    d.on_message(tel(t / 10, lon=-47.9, lat=-22.0 + 20 / 111_320.0), t * 10**8)
    (feat,) = geo(d.finish()[0][2])["features"]
    assert len(feat["geometry"]["coordinates"]) == 4  # the lawnmower's corners, nothing between


def test_track_thins_points_closer_than_the_step() -> None:
    d = fx.FoxgloveDeriver()
    for i in range(100):  # hovering: 1 mm apart
        d.on_message(tel(float(i), lon=-47.9 + i * 1e-8), i * 10**9)
    (feat,) = geo(d.finish()[0][2])["features"]
    assert feat["geometry"] == {"type": "Point", "coordinates": [-47.9, -22.0]}


def test_track_per_drone() -> None:
    d = fx.FoxgloveDeriver()
    for i in range(3):
        d.on_message(tel(float(i), lon=-47.9 + i * 1e-4, uav="a"), i)
        d.on_message(tel(float(i), lat=-22.0 + i * 1e-4, uav="b"), i)
    assert [f["properties"]["uav"] for f in geo(d.finish()[0][2])["features"]] == ["a", "b"]


def test_no_track_without_telemetry() -> None:
    d = fx.FoxgloveDeriver()
    d.on_message(LogMessage(level="info", service="s", text="x"), 0)
    assert d.finish() == []


@pytest.mark.parametrize(
    ("msg", "level", "name", "text"),
    [
        (LogMessage(level="warning", service="paths", text="no route", t=3.0), 3, "paths", "no route"),
        (LogMessage(level="debug", service="x", text="d", t=3.0), 1, "x", "d"),
        (VehicleEvent(kind="failsafe", text="rtl", t=3.0), 4, "vehicle/uav1", "failsafe: rtl"),
        (VehicleEvent(kind="info", text="armed", t=3.0), 2, "vehicle/uav1", "info: armed"),
        (GeofenceViolation(lon=-47.9, lat=-22.0, zone="nfz1", t=3.0), 4, "vehicle/uav1", "geofence violation: nfz1"),
        (
            MissionSummary(
                status="completed",
                goals_total=2,
                goals_achieved=2,
                replans=1,
                battery_min_pct=50.0,
                battery_final_pct=60.0,
                landed_at="base_1",
                nfz_violations=0,
                distance_m=10.0,
                mission_time_s=9.0,
                t=3.0,
            ),
            2,
            "mission",
            "mission completed: 2/2 goals",
        ),
    ],
)
def test_log_from_system_messages(msg: Any, level: int, name: str, text: str) -> None:
    ((ch, t, payload),) = fx.FoxgloveDeriver().on_message(msg, 3 * 10**9)
    assert ch == fx.LOG and t == 3 * 10**9
    doc = check(fx.LOG, payload)
    assert doc["level"] == level and doc["name"] == name and doc["message"].startswith(text)
    assert doc["timestamp"] == {"sec": 3, "nsec": 0}


def test_the_validator_rejects_a_wrong_payload() -> None:
    """The conformance check above can fail: a LocationFix missing its covariance is refused."""
    bad = json.dumps(
        {
            "timestamp": {"sec": 0, "nsec": 0},
            "frame_id": "",
            "latitude": 0,
            "longitude": 0,
            "altitude": 0,
            "position_covariance_type": 0,
        }
    ).encode()
    with pytest.raises(jsonschema.ValidationError, match="position_covariance"):
        check(fx.LOCATION, bad)
