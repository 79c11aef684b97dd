"""Every registry type round-trips, tagged unions dispatch on `type`, every bound is enforced at
decode time and every decode error names the field path."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import msgspec
import msgspec.inspect as mi
import pytest
from harpia.schemas import topics as reg
from harpia.schemas.base import GeoPoint
from harpia.schemas.planning import PlanningProblem
from harpia.schemas.telemetry import Telemetry
from harpia.schemas.vehicle import FlyRoute
from hypothesis import HealthCheck, given, settings

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fixtures"))
from msgstrategies import bound_violations, minimal, strategy, struct_types

TOPIC_NAMES = [t.name for t in reg.TOPICS]
ARMS = [(t.name, s) for t in reg.TOPICS for s in struct_types(t.type)]


def _as_dict(msg: msgspec.Struct) -> dict[str, Any]:
    d = msgspec.json.decode(reg.encode(msg))
    assert isinstance(d, dict)
    return d


def _bytes(d: Any) -> bytes:
    return msgspec.json.encode(d)


@pytest.mark.parametrize("name", TOPIC_NAMES)
def test_every_topic_round_trips(name: str) -> None:
    t = reg.topic(name)

    @settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(msg=strategy(t.type))
    def check(msg: msgspec.Struct) -> None:
        back = reg.decode(t, reg.encode(msg))
        assert type(back) is type(msg)
        assert back == msg

    check()


@pytest.mark.parametrize(("name", "arm"), ARMS, ids=[f"{n}:{a.cls.__name__}" for n, a in ARMS])
def test_tagged_union_dispatches_on_type(name: str, arm: mi.StructType) -> None:
    t = reg.topic(name)
    msg = minimal(arm)
    d = _as_dict(msg)
    if arm.tag is not None:
        assert d["type"] == arm.tag
    assert type(reg.decode(t, _bytes(d))) is arm.cls
    if isinstance(mi.type_info(t.type), mi.UnionType):
        d["type"] = "no_such_kind"
        with pytest.raises(msgspec.ValidationError, match=r"Invalid value 'no_such_kind' - at `\$.type`"):
            reg.decode(t, _bytes(d))
        del d["type"]
        with pytest.raises(msgspec.ValidationError, match="missing required field `type`"):
            reg.decode(t, _bytes(d))


def _bound_cases() -> list[tuple[str, mi.StructType, str, Any]]:
    cases = []
    for name, arm in ARMS:
        for f in arm.fields:
            for bad in bound_violations(f.type):
                cases.append((name, arm, f.encode_name, bad))
    return cases


BOUND_CASES = _bound_cases()


@pytest.mark.parametrize(
    ("name", "arm", "field", "bad"),
    BOUND_CASES,
    ids=[f"{a.cls.__name__}.{f}={b!r:.20}" for _, a, f, b in BOUND_CASES],
)
def test_every_bound_is_enforced_and_named(name: str, arm: mi.StructType, field: str, bad: Any) -> None:
    d = _as_dict(minimal(arm))
    d[field] = bad
    with pytest.raises(msgspec.ValidationError) as ei:
        reg.decode(reg.topic(name), _bytes(d))
    assert str(ei.value).endswith(f"at `$.{field}`"), str(ei.value)


def test_there_are_bounds_to_check() -> None:
    # Guards the generic test above against silently checking nothing.
    fields = {(a.cls.__name__, f) for _, a, f, _ in BOUND_CASES}
    for must in [
        ("Telemetry", "lat"),
        ("Telemetry", "lon"),
        ("Telemetry", "battery_pct"),
        ("PlanningProblem", "health"),
        ("FaultDecision", "p_next"),
        ("RouteRequest", "battery_pct"),
    ]:
        assert must in fields, must


@pytest.mark.parametrize(
    ("field", "value", "words"),
    [
        ("lat", 90.000001, "<= 90.0"),
        ("lat", -90.5, ">= -90.0"),
        ("lon", 180.5, "<= 180.0"),
        ("lon", -181, ">= -180.0"),
        ("battery_pct", -0.1, ">= 0.0"),
        ("battery_pct", 100.01, "<= 100.0"),
        ("battery_pct", "full", "Expected `float`, got `str`"),
        ("lat", True, "Expected `float`, got `bool`"),
        ("lat", None, "Expected `float`, got `null`"),
        ("uav", "uav 1", "Expected `str` matching regex"),
        ("seq", -1, ">= 0"),
        ("seq", 1.5, "Expected `int`, got `float`"),
        ("t", -1.0, ">= 0.0"),
    ],
)
def test_telemetry_bounds(field: str, value: Any, words: str) -> None:
    d = _as_dict(Telemetry(lon=-50.0, lat=-12.0, alt_m=30.0, battery_pct=80.0))
    d[field] = value
    with pytest.raises(msgspec.ValidationError) as ei:
        reg.decode(reg.topic("vehicle/telemetry"), _bytes(d))
    assert words in str(ei.value)
    assert f"`$.{field}`" in str(ei.value)


def test_bounds_are_inclusive_where_documented() -> None:
    t = reg.topic("vehicle/telemetry")
    for lat, lon, batt in [(90.0, 180.0, 100.0), (-90.0, -180.0, 0.0)]:
        d = _as_dict(Telemetry(lon=lon, lat=lat, alt_m=0.0, battery_pct=batt))
        assert reg.decode(t, _bytes(d)).lat == lat


def test_nested_error_names_the_path() -> None:
    msg = FlyRoute(cmd_id=1, waypoints=[GeoPoint(lon=-50.0, lat=-12.0)], speed_mps=3.5)
    d = _as_dict(msg)
    d["waypoints"][0]["lat"] = 91.0
    with pytest.raises(msgspec.ValidationError, match=r"at `\$.waypoints\[0\].lat`"):
        reg.decode(reg.topic("vehicle/command"), _bytes(d))
    d["waypoints"] = [{"lon": -50.0, "lat": -12.0}, {"lon": -50.0}]
    with pytest.raises(msgspec.ValidationError, match=r"missing required field `lat` - at `\$.waypoints\[1\]`"):
        reg.decode(reg.topic("vehicle/command"), _bytes(d))


@pytest.mark.parametrize(
    ("health", "ok"), [(1.0, True), (0.3, True), (1e-9, True), (0.0, False), (1.01, False), (-1, False)]
)
def test_health_is_in_open_closed_unit_interval(health: float, ok: bool) -> None:
    d = _as_dict(minimal(PlanningProblem))
    d["health"] = health
    t = reg.topic("planning/problem")
    if ok:
        assert reg.decode(t, _bytes(d)).health == health
    else:
        with pytest.raises(msgspec.ValidationError, match=r"at `\$.health`"):
            reg.decode(t, _bytes(d))


def test_nested_profile_and_mission_errors_name_the_path() -> None:
    t = reg.topic("planning/problem")
    d = _as_dict(minimal(PlanningProblem))
    d["profile"] = {"battery": {"discharge_pct_s": -0.01}}
    with pytest.raises(msgspec.ValidationError, match=r"at `\$.profile.battery.discharge_pct_s`"):
        reg.decode(t, _bytes(d))
    d = _as_dict(minimal(PlanningProblem))
    d["mission"]["goals"] = [{"action": "fly_away", "region": "r"}]
    with pytest.raises(msgspec.ValidationError, match=r"at `\$.mission.goals\[0\].action`"):
        reg.decode(t, _bytes(d))
    d["mission"]["goals"] = []
    with pytest.raises(msgspec.ValidationError, match=r"length >= 1 - at `\$.mission.goals`"):
        reg.decode(t, _bytes(d))


def test_registry_keys_split_back() -> None:
    for t in reg.TOPICS:
        assert reg.split_key(t.key("uav7")) == ("uav7", t)
    assert reg.split_key("harpia/uav1/no/such/topic") is None
    assert reg.split_key("other/uav1/log") is None
    assert reg.split_key("harpia") is None
