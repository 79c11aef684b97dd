"""Proof of coverage from a recording: `harpia replay FILE --coverage` (table, --json, bad files),
`--plot`, and the recorder's `/foxglove/covered` channel, on real MCAP files written by the
project's recorder from synthetic missions (a survey that tiles a field, a spray with a line
missing)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec
import numpy as np
import pytest
import shapely
from harpia.commands import replay as cli
from harpia.replay import foxglove as fx
from harpia.replay.coverage import coverage_report, percent
from harpia.replay.reader import read_recording
from harpia.replay.recorder import Recorder
from harpia.replay.writer import RecordingWriter, recording_metadata
from harpia.schemas.base import Message
from harpia.schemas.drone import DroneProfile, TankProfile
from harpia.schemas.goals import Goal, MissionSpec
from harpia.schemas.mission import MissionStatus, MissionSummary
from harpia.schemas.planning import DroneState, PlanningProblem
from harpia.schemas.telemetry import Photo, Telemetry
from harpia.schemas.topics import encode, topic
from harpia.services.mesh.bus import Envelope
from test_covered import CAMERA, FRAME, HOME, map_doc
from test_replay_foxglove import check, official

PROFILE = DroneProfile(camera=CAMERA, tank=TankProfile(swath_m=20.0, agents=["A", "B"]))
GOALS = [
    Goal(action="take_image", region="field"),
    Goal(action="pulverize", region="east", agent="B"),
    Goal(action="pulverize", region="field"),  # the default agent, A: never sprayed here
]
MISSION = MissionSpec(name="proof", start="home", end="home", goals=GOALS)
SPRAY_LINES_X = (260.0, 280.0, 300.0, 320.0, 340.0)  # over east (x 250..350), 20 m apart
LITRES_PER_STEP = 0.02
STEP_M = 5.0


def lonlat(x: float, y: float) -> tuple[float, float]:
    lon, lat = FRAME.to_wgs84(x, y)
    return float(lon), float(lat)


def tel(x: float, y: float, t: float, on: bool, tank_l: float, agent: str = "B") -> Telemetry:
    lon, lat = lonlat(x, y)
    return Telemetry(lon=lon, lat=lat, alt_m=5.0, battery_pct=90.0, tank_l=tank_l, tank_agent=agent, sprayer_on=on, t=t)


def mission_messages(skip_line: int | None = 2, agent: str = "B", problem: bool = True) -> Iterator[Message]:
    """A survey tiling the field exactly (5 lines of 20 photos, footprint 40 m across × 20 m
    along at 20 m), then a north-south spray of east, line `skip_line` flown with the sprayer off."""
    t = 0.0
    if problem:
        lon, lat = lonlat(*HOME)
        state = DroneState(at="home", lon=lon, lat=lat, battery_pct=100.0)
        yield PlanningProblem(problem_id="p1", map_name="test_field", mission=MISSION, profile=PROFILE, state=state)
    yield MissionStatus(state="flying", t=1.0)
    index = 0
    for i, y in enumerate((-80.0, -40.0, 0.0, 40.0, 80.0)):
        xs = [-190.0 + 20.0 * k for k in range(20)]
        for x in xs if i % 2 == 0 else xs[::-1]:
            t += 1.0
            lon, lat = lonlat(x, y)
            yield Photo(index=index, lon=lon, lat=lat, alt_m=20.0, heading_deg=90.0 if i % 2 == 0 else 270.0, t=t)
            index += 1
    yield MissionStatus(state="flying", action="pulverize_region", t=t + 1.0)
    tank = 40.0
    for i, x in enumerate(SPRAY_LINES_X):
        on = i != skip_line
        ys = [-100.0 + STEP_M * k for k in range(41)]
        for y in ys if i % 2 == 0 else ys[::-1]:
            t += 1.0
            yield tel(x, y, t, on, tank, agent)
            if on:
                tank -= LITRES_PER_STEP
        t += 1.0
        yield tel(x + 10.0, ys[-1] if i % 2 == 0 else ys[0], t, False, tank + LITRES_PER_STEP, agent)  # the turn
    yield MissionSummary(
        status="completed",
        goals_total=3,
        goals_achieved=1,
        replans=0,
        battery_min_pct=80.0,
        battery_final_pct=80.0,
        landed_at="home",
        nfz_violations=0,
        distance_m=1.0,
        mission_time_s=t,
        t=t + 1.0,
    )


KEYS = {
    PlanningProblem: topic("planning/problem").key("uav1"),
    MissionStatus: topic("mission/status").key("uav1"),
    MissionSummary: topic("mission/status").key("uav1"),
    Photo: topic("vehicle/telemetry").key("uav1"),
    Telemetry: topic("vehicle/telemetry").key("uav1"),
}


def record(path: Path, messages: Iterator[Message], metadata: dict[str, dict[str, str]] | None = None) -> Path:
    doc = map_doc()
    meta = metadata or recording_metadata(uav="uav1", seed=1, map_name="test_field", map_geojson=doc)
    with RecordingWriter(path, chunk_bytes=4096) as w:
        for name, data in meta.items():
            w.metadata(name, data)
        rec = Recorder(w, doc)
        for m in messages:
            rec.on_envelope(Envelope(KEYS[type(m)], encode(m)))
        assert rec.stats.malformed == 0
        rec.finish()
    return path


@pytest.fixture
def recording(tmp_path: Path) -> Path:
    return record(tmp_path / "proof.mcap", mission_messages())


def test_coverage_table(recording: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main([str(recording), "--coverage"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == f"{recording}: 3 coverage goals, 1 achieved (covered >= 99%)"
    assert out[1].split() == ["uav", "action", "region", "agent", "covered", "photos", "litres", "achieved"]
    rows = [line.split() for line in out[2:]]
    # 4 lines of 40 segments of 0.02 L each; the line flown dry leaves 20 m of 100 m bare.
    assert rows == [
        ["uav1", "take_image", "field", "-", "100.0", "%", "100", "-", "yes"],
        ["uav1", "pulverize", "east", "B", "80.0", "%", "0", "3.20", "no"],
        ["uav1", "pulverize", "field", "A", "0.0", "%", "100", "0.00", "no"],
    ]


def test_coverage_json(recording: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main([str(recording), "--coverage", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["complete"] is True and doc["threshold"] == 0.99
    survey, spray, _ = doc["goals"]
    assert survey["covered"] == pytest.approx(1.0, abs=1e-9) and survey["photos"] == 100
    assert survey["target_m2"] == pytest.approx(75_000.0)  # the field minus its pond
    assert spray["covered"] == pytest.approx(0.8, abs=1e-9) and spray["achieved"] is False
    assert spray["litres"] == pytest.approx(4 * 40 * LITRES_PER_STEP)
    assert spray["covered_m2"] == pytest.approx(16_000.0)
    assert spray["l_per_ha"] == pytest.approx(3.2 / 1.6)


def test_every_line_sprayed_is_achieved_and_another_agent_is_not(tmp_path: Path) -> None:
    full = coverage_report(read_recording(record(tmp_path / "full.mcap", mission_messages(skip_line=None))))
    assert full[1].covered >= 0.99 and full[1].achieved
    wrong = coverage_report(read_recording(record(tmp_path / "a.mcap", mission_messages(skip_line=None, agent="A"))))
    assert (wrong[1].agent, wrong[1].covered, wrong[1].litres, wrong[1].achieved) == ("B", 0.0, 0.0, False)


def test_goals_and_profile_from_metadata_without_a_problem(tmp_path: Path) -> None:
    meta = recording_metadata(
        uav="uav1",
        seed=1,
        map_name="test_field",
        map_geojson=map_doc(),
        mission_json=msgspec.json.encode(MISSION).decode(),
        drone_json=msgspec.json.encode(PROFILE).decode(),
    )
    rows = coverage_report(read_recording(record(tmp_path / "m.mcap", mission_messages(problem=False), meta)))
    assert [(r.action, r.region, r.agent) for r in rows] == [
        ("take_image", "field", ""),
        ("pulverize", "east", "B"),
        ("pulverize", "field", "A"),
    ]
    assert rows[0].covered == pytest.approx(1.0, abs=1e-9) and rows[1].covered == pytest.approx(0.8, abs=1e-9)


def test_percent_never_rounds_up_to_the_threshold() -> None:
    assert percent(0.98999) == 98.9 and percent(0.99) == 99.0 and percent(0.9999999999999) == 100.0


@pytest.mark.parametrize("content", [None, b"", b"garbage", b"\x89MCAP0\r\n" + b"\x00" * 40])
def test_bad_file_exits_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: bytes | None
) -> None:
    p = tmp_path / "x.mcap"
    if content is not None:
        p.write_bytes(content)
    assert cli.main([str(p), "--coverage"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "x.mcap" in err and "Traceback" not in err


def test_a_payload_that_does_not_decode_exits_2_naming_the_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    p = tmp_path / "bad.mcap"
    with RecordingWriter(p) as w:
        w.metadata("map", {"name": "test_field", "geojson": json.dumps(map_doc())})
        w.write_key(KEYS[Photo], 0, b'{"type": "photo", "index": -1, "lon": 0, "lat": 0, "alt_m": 1, "heading_deg": 0}')
    assert cli.main([str(p), "--coverage"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.mcap" in err[0] and "index" in err[0]


def test_no_map_metadata_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "nomap.mcap"
    with RecordingWriter(p) as w:
        w.metadata("harpia", {"uav": "uav1"})
    assert cli.main([str(p), "--coverage"]) == 2
    assert "no map metadata" in capsys.readouterr().err


@pytest.mark.parametrize("extra", [["--check"], ["--plot", "x.png"], ["--foxglove-layout", "x.json"]])
def test_coverage_goes_alone(recording: Path, capsys: pytest.CaptureFixture[str], extra: list[str]) -> None:
    with pytest.raises(SystemExit) as e:
        cli.main([str(recording), "--coverage", *extra])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--coverage excludes" in err[0]


def test_plot_draws_the_covered_area(recording: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("matplotlib")
    out = tmp_path / "plot.png"
    assert cli.main([str(recording), "--plot", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# the Foxglove channel -----------------------------------------------------------------------
def covered_messages(path: Path) -> list[tuple[int, bytes]]:
    return [(m.log_time_ns, m.payload) for m in read_recording(path).on_key(fx.COVERED)]


def _features(payload: bytes) -> list[dict[str, Any]]:
    inner: dict[str, Any] = json.loads(json.loads(payload)["geojson"])
    assert inner["type"] == "FeatureCollection"
    feats: list[dict[str, Any]] = inner["features"]
    return feats


def test_foxglove_covered_channel(recording: Path) -> None:
    msgs = covered_messages(recording)
    # After the survey (at the status that starts the spray) and at the summary; never at the
    # first status (nothing covered yet) nor again at the end (nothing new since the summary).
    assert [t // 10**9 for t, _ in msgs] == [101, 311]
    for _, payload in msgs:
        check(fx.COVERED, payload)
    first, last = (_features(p) for _, p in msgs)
    assert [(f["properties"]["task"], f["properties"]["agent"]) for f in first] == [("take_image", "")]
    assert [(f["properties"]["task"], f["properties"]["agent"]) for f in last] == [
        ("take_image", ""),
        ("pulverize", "B"),
    ]
    survey, spray = last
    assert survey["properties"]["area_m2"] == pytest.approx(80_000.0, rel=1e-9)
    assert spray["properties"]["area_m2"] == pytest.approx(4 * 20 * 200.0, rel=1e-9)
    # WGS84 positions: back in the local frame, the drawn spray is the 4 strips of east.
    geom = shapely.geometry.shape(spray["geometry"])
    local = shapely.transform(geom, lambda c: np.stack(FRAME.to_local_arrays(c[:, 0], c[:, 1]), axis=1))
    assert local.area == pytest.approx(16_000.0, rel=1e-3)
    assert local.bounds == pytest.approx((250.0, -100.0, 350.0, 100.0), abs=0.01)
    assert spray["geometry"]["type"] == "MultiPolygon"  # the dry line splits it
    assert official("foxglove.GeoJSON") == fx.schema(fx.SCHEMA_OF[fx.COVERED])


def test_foxglove_covered_is_deterministic(tmp_path: Path) -> None:
    a = covered_messages(record(tmp_path / "a.mcap", mission_messages()))
    b = covered_messages(record(tmp_path / "b.mcap", mission_messages()))
    assert a == b and len(a) == 2


def test_no_covered_channel_without_coverage(tmp_path: Path) -> None:
    p = record(tmp_path / "none.mcap", iter([MissionStatus(state="flying", t=1.0), tel(0.0, 0.0, 2.0, False, 0.0)]))
    assert covered_messages(p) == []
    assert fx.COVERED in read_recording(p).channels  # declared, like every Foxglove channel


def test_covered_published_at_the_end_when_no_status_follows() -> None:
    d = fx.FoxgloveDeriver()
    d.start(map_doc())
    lon, lat = lonlat(0.0, 50.0)
    d.on_message(Photo(index=0, lon=lon, lat=lat, alt_m=10.0, heading_deg=0.0, t=5.0), 5 * 10**9)
    ((ch, t, payload),) = d.finish()  # no telemetry: no track, only the covered area
    assert (ch, t) == (fx.COVERED, 5 * 10**9)
    check(fx.COVERED, payload)
    (feat,) = _features(payload)
    # The default camera at 10 m: 6.17 × 10 / 4.73 by 4.55 × 10 / 4.73 metres.
    assert feat["properties"]["area_m2"] == pytest.approx(round(61.7 / 4.73 * 45.5 / 4.73, 1))
    assert d.finish() == []  # nothing new since
