"""Mission files (schemas/missionfile.py) and drone profiles (load_profile): good files load as
the contract says, bad ones are refused in one line naming the field."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import jsonschema
import pytest
from harpia.schemas.drone import DEFAULT_PROFILE, DroneProfile, load_profile
from harpia.schemas.errors import InputError
from harpia.schemas.geo import FarmMap, resolve_map
from harpia.schemas.goals import Goal
from harpia.schemas.missionfile import load_mission, parse_mission

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "tests" / "fixtures"
MISSION_SCHEMA = json.loads(
    (Path(__file__).parent.parent / "fixtures" / "contracts" / "mission.schema.json").read_text()
)
MISSIONS = sorted((FIXTURES / "missions").glob("*.json")) + sorted((ROOT / "maps").glob("*mission*.json"))


@pytest.fixture(scope="module")
def farm() -> FarmMap:
    return resolve_map("farm")


def good() -> dict[str, Any]:
    return {
        "name": "m",
        "start": "base_1",
        "end": "base_2",
        "goals": [{"action": "take_image", "region": "region_1"}, {"action": "pulverize", "region": "region_2"}],
    }


def refuse(doc: Any, fmap: FarmMap, profile: DroneProfile = DEFAULT_PROFILE) -> str:
    with pytest.raises(InputError) as ei:
        parse_mission(doc, fmap, profile, "mission.json")
    msg = str(ei.value)
    assert "\n" not in msg and msg.startswith("mission.json: "), msg
    return msg


@pytest.mark.parametrize("path", MISSIONS, ids=[p.name for p in MISSIONS])
def test_mission_fixtures_match_contract_and_load(path: Path) -> None:
    doc = json.loads(path.read_text())
    jsonschema.validate(doc, MISSION_SCHEMA)
    fmap = resolve_map("campus" if "campus" in path.name else "farm")
    spec = load_mission(path, fmap, DEFAULT_PROFILE)
    assert spec.goals and spec.start in fmap.bases and spec.end in fmap.bases
    assert all(g.region in fmap.regions for g in spec.goals)


def test_there_are_mission_fixtures() -> None:
    assert len(MISSIONS) >= 2


def test_loading_fills_default_agent_and_orders_events() -> None:
    spec = load_mission(FIXTURES / "missions" / "farm_mixed.json", resolve_map("farm"), DEFAULT_PROFILE)
    assert spec.goals[2] == Goal(action="pulverize", region="region_3", agent="B")
    assert spec.goals[3] == Goal(action="pulverize", region="region_4", agent="A")  # the first agent
    ev = load_mission(FIXTURES / "missions" / "campus_events.json", resolve_map("campus"), DEFAULT_PROFILE).events
    assert [e.at_s for e in ev] == [120.5, 300.0] and [e.op for e in ev] == ["remove", "add"]


@pytest.mark.parametrize(
    ("mutate", "words"),
    [
        (lambda d: d.update(start="hangar"), ["start: unknown base 'hangar'"]),
        (lambda d: d.update(end="region_1"), ["end: unknown base 'region_1'"]),
        (lambda d: d["goals"][0].update(region="region_99"), ["goals[0]: unknown region 'region_99'"]),
        (lambda d: d["goals"][1].update(agent="Z"), ["goals[1]: unknown agent 'Z'", "A, B"]),
        (lambda d: d["goals"][0].update(agent="A"), ["goals[0]: take_image takes no agent"]),
        (lambda d: d["goals"].append({"action": "take_image", "region": "region_1"}), ["goals[2]", "duplicate"]),
        (lambda d: d["goals"].append({"action": "pulverize", "region": "region_2", "agent": "A"}), ["goals[2]"]),
        (lambda d: d["goals"][0].update(action="take_picture"), ["$.goals[0].action", "'take_picture'"]),
        (lambda d: d["goals"][0].update(region=7), ["$.goals[0].region", "Expected `str`"]),
        (lambda d: d["goals"][0].update(region=""), ["$.goals[0].region", "length >= 1"]),
        (lambda d: d.update(goals=[]), ["$.goals", "length >= 1"]),
        (lambda d: d.update(goals={"action": "take_image"}), ["$.goals", "Expected `array`"]),
        (lambda d: d.pop("start"), ["missing required field `start`"]),
        (lambda d: d.update(name=None), ["$.name", "got `null`"]),
        (lambda d: d.update(speed=3), ["unknown key 'speed'", "`$`"]),
        (lambda d: d["goals"][0].update(agnet="A"), ["unknown key 'agnet'", "$.goals[0]"]),
        (
            lambda d: d.update(events=[{"at_s": 5, "op": "add", "goal": {"action": "take_image", "region": "r"}}]),
            ["events[0]: unknown region 'r'"],
        ),
        (
            lambda d: d.update(events=[{"at_s": -1, "op": "add", "goal": {"action": "take_image", "region": "r"}}]),
            ["$.events[0].at_s", ">= 0.0"],
        ),
        (
            lambda d: d.update(
                events=[{"at_s": 1, "op": "add", "goal": {"action": "take_image", "region": "x", "y": 1}}]
            ),
            ["unknown key 'y'", "$.events[0].goal"],
        ),
        (lambda d: d.update(events=[{"at": 1}]), ["unknown key 'at'", "$.events[0]"]),
    ],
)
def test_bad_missions(farm: FarmMap, mutate: Any, words: list[str]) -> None:
    d = good()
    mutate(d)
    msg = refuse(d, farm)
    for w in words:
        assert w in msg, (w, msg)


def test_non_object_missions(farm: FarmMap) -> None:
    for doc in [[], "mission", 3, None]:
        assert "Expected `object`" in refuse(doc, farm)


def test_mission_foreign_keys_allowed(farm: FarmMap) -> None:
    d = good()
    d["$schema"] = "mission.schema.json"
    d["description"] = "what the operator wants"
    assert parse_mission(d, farm, DEFAULT_PROFILE, "m").name == "m"


def test_mission_checked_against_the_profile(farm: FarmMap, tmp_path: Path) -> None:
    p = tmp_path / "p.toml"
    p.write_text('[tank]\nagents = ["C"]\n')
    prof = load_profile(p)
    d = good()
    spec = parse_mission(d, farm, prof, "m")
    assert spec.goals[1].agent == "C"
    d["goals"][1]["agent"] = "A"
    assert "unknown agent 'A'" in refuse(d, farm, prof)


def test_mission_file_faults(farm: FarmMap, tmp_path: Path) -> None:
    assert "no such file" in _refuse_file(tmp_path / "none.json", farm)
    assert "is a directory" in _refuse_file(tmp_path, farm)
    p = tmp_path / "m.json"
    p.write_bytes(b'{"name": "\xff"}')
    assert "not UTF-8" in _refuse_file(p, farm)
    p.write_text(json.dumps(good()) + "\n" + json.dumps(good()))
    assert "invalid JSON" in _refuse_file(p, farm)


def _refuse_file(p: Path, farm: FarmMap) -> str:
    with pytest.raises(InputError) as ei:
        load_mission(p, farm, DEFAULT_PROFILE)
    assert str(ei.value).startswith(str(p))
    return str(ei.value)


# --- drone profiles ---


def test_default_profile_is_the_originals_constants() -> None:
    p = load_profile(None)
    assert p is DEFAULT_PROFILE and load_profile("") is DEFAULT_PROFILE
    assert p.cruise_speed_mps == 3.5
    assert p.battery.discharge_pct_s == 0.042 and p.battery.recharge_pct_s == 2.142
    assert p.battery.capacity_pct == 100.0
    # The original's Mavic Pro camera (hardware.json): 6.17 x 4.55 mm sensor, 4000 x 3000 px.
    assert (p.camera.sensor_w_mm, p.camera.image_w_px, p.camera.image_h_px) == (6.17, 4000, 3000)
    assert (p.region_margin_pct, p.base_margin_pct, p.abort_pct) == (15.0, 5.0, 20.0)


def test_profile_json_and_toml_agree() -> None:
    a = load_profile(FIXTURES / "profiles" / "heavy_quad.json")
    b = load_profile(FIXTURES / "profiles" / "heavy_quad.toml")
    assert a == b
    assert a.tank.agents == ["A", "B", "C"] and a.battery.cells == 6 and a.cruise_speed_mps == 5.0
    assert a.camera.clean_s == DEFAULT_PROFILE.camera.clean_s  # unspecified keys keep the defaults


def test_profile_extension_is_case_insensitive(tmp_path: Path) -> None:
    p = tmp_path / "P.TOML"
    p.write_text("cruise_speed_mps = 4\n")
    assert load_profile(p).cruise_speed_mps == 4.0


def _refuse_profile(tmp_path: Path, name: str, text: str | bytes) -> str:
    p = tmp_path / name
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text)
    with pytest.raises(InputError) as ei:
        load_profile(p)
    msg = str(ei.value)
    assert "\n" not in msg and msg.startswith(str(p)), msg
    return msg


@pytest.mark.parametrize(
    ("name", "text", "words"),
    [
        ("a.json", '{"battery": {"discharge_pct_s": -1}}', ["$.battery.discharge_pct_s", "> 0.0"]),
        ("a.json", '{"battery": {"recharge_pct_s": 0}}', ["$.battery.recharge_pct_s"]),
        ("a.json", '{"cruise_speed_mps": 0}', ["$.cruise_speed_mps", "> 0.0"]),
        ("a.json", '{"cruise_speed_mps": 101}', ["$.cruise_speed_mps", "<= 100.0"]),
        ("a.json", '{"battery": {"capacity_pct": 100.5}}', ["$.battery.capacity_pct"]),
        ("a.json", '{"battery": {"cells": 0}}', ["$.battery.cells", ">= 1"]),
        ("a.json", '{"camera": {"side_overlap": 1.0}}', ["$.camera.side_overlap", "< 1.0"]),
        ("a.json", '{"camera": {"focal_mm": 0}}', ["$.camera.focal_mm", "> 0.0"]),
        ("a.json", '{"camera": {"min_alt_m": 200}}', ["camera.min_alt_m", "above camera.max_alt_m"]),
        ("a.json", '{"abort_pct": 100}', ["$.abort_pct", "< 100.0"]),
        ("a.json", '{"reserve_pct": -1}', ["$.reserve_pct", ">= 0.0"]),
        ("a.json", '{"tank": {"capacity_l": 0}}', ["$.tank.capacity_l"]),
        ("a.json", '{"tank": {"loads": 3}}', ["loads"]),
        ("a.json", '{"tank": {"agents": ["A", ""]}}', ["tank.agents[1]", "empty agent"]),
        ("a.json", '{"tank": {"agents": ["A", 1]}}', ["$.tank.agents[1]", "Expected `str`"]),
        ("a.json", '{"name": ""}', ["$.name"]),
        ("a.json", '{"cruise_speed_mps": true}', ["$.cruise_speed_mps", "got `bool`"]),
        ("a.json", '{"cruise_speed_mps": "3.5"}', ["$.cruise_speed_mps", "got `str`"]),
        ("a.json", '{"cruise_speed": 3.5}', ["unknown field `cruise_speed`"]),
        ("a.json", '{"battery": {"capacity": 100}}', ["unknown field `capacity`", "$.battery"]),
        ("a.json", '{"health": 0.5}', ["unknown field `health`"]),
        ("a.json", '{"cruise_speed_mps": NaN}', ["NaN"]),
        ("a.json", '{"cruise_speed_mps": 1e400}', ["out of range"]),
        ("a.json", '{"cruise_speed_mps": 3, "cruise_speed_mps": 4}', ["duplicate key 'cruise_speed_mps'"]),
        ("a.json", "[]", ["Expected `object`, got `array`"]),
        ("a.json", "", ["empty file"]),
        ("a.json", b"\xfe\xff{}", ["not UTF-8"]),
        ("a.toml", "[battery]\ndischarge_pct_s = inf\n", ["$.battery.discharge_pct_s", "not a finite number"]),
        ("a.toml", "[battery]\nrecharge_pct_s = -inf\n", ["$.battery.recharge_pct_s"]),
        ("a.toml", "max_accel_mps2 = nan\n", ["$.max_accel_mps2", "not a finite number"]),
        ("a.toml", "cruise_speed_mps = \n", ["invalid TOML"]),
        ("a.toml", 'cruise_speed_mps = "fast"\n', ["$.cruise_speed_mps"]),
        ("a.toml", "tank = [1, 2]\n", ["$.tank", "Expected `object`"]),
        ("a.toml", "[tank]\nagents = ['A', 'A']\n", ["tank.agents[1]", "duplicate agent 'A'"]),
        ("a.toml", "when = 2026-12-13T10:00:00\n", ["unknown field `when`"]),
        ("a.toml", "[battery]\ncells = 2026-12-13\n", ["$.battery.cells"]),
        ("a.toml", "   \n", ["empty file"]),
        ("a.toml", "cruise_speed_mps = 10\nmax_speed_mps = 5\n", ["max_speed_mps", "below cruise_speed_mps"]),
        ("a.toml", "abort_pct = 2\n", ["abort_pct 2.0 is below reserve_pct 5.0"]),
    ],
)
def test_bad_profiles(tmp_path: Path, name: str, text: str | bytes, words: list[str]) -> None:
    msg = _refuse_profile(tmp_path, name, text)
    for w in words:
        assert w in msg, (w, msg)


def test_profile_file_faults(tmp_path: Path) -> None:
    for p, words in [(tmp_path / "none.toml", "no such file"), (tmp_path, "is a directory")]:
        with pytest.raises(InputError, match=words):
            load_profile(p)
    big = tmp_path / "big.json"
    big.write_text('{"name": "' + "x" * 2_000_001 + '"}')
    with pytest.raises(InputError, match="too large"):
        load_profile(big)
