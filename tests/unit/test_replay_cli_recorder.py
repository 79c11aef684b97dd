"""`harpia replay FILE` (table, --json, truncated files, bad files, the --check hook) and the
recorder's loop state fed envelopes directly (no Zenoh)."""

from __future__ import annotations

import json
from pathlib import Path

import msgspec
import pytest
from harpia.commands import replay as cli
from harpia.replay import foxglove as fx
from harpia.replay.reader import read_recording
from harpia.replay.recorder import Recorder
from harpia.replay.recorder import main as recorder_main
from harpia.replay.writer import MALFORMED_TOPIC, RecordingWriter
from harpia.schemas.drone import DroneProfile, load_profile
from harpia.schemas.geo import resolve_map
from harpia.schemas.mission import LogMessage
from harpia.schemas.telemetry import Telemetry
from harpia.schemas.topics import encode, topic
from harpia.services.mesh.bus import Envelope

TEL = topic("vehicle/telemetry").key("uav1")
LOG = topic("log").key("uav1")


def _record(path: Path, n: int) -> Recorder:
    fm = resolve_map("farm")
    with RecordingWriter(path, chunk_bytes=2048) as w:
        w.metadata("harpia", {"seed": "4", "version": "v"})
        rec = Recorder(w, fm.geojson)
        for i in range(n):
            m = Telemetry(lon=-47.9 + i * 1e-5, lat=-22.0, alt_m=30.0, battery_pct=99.0 - i * 0.1, t=i * 1.0, seq=i)
            rec.on_envelope(Envelope(TEL, encode(m)))
        rec.on_envelope(Envelope(LOG, encode(LogMessage(level="error", service="s", text="boom", t=n / 2))))
        rec.on_envelope(Envelope(LOG, b'{"type": "log", "level": "loud"}'))
        rec.on_envelope(Envelope(LOG, b"\xff\xfe"))
        rec.finish()
    return rec


def test_recorder_writes_bytes_as_received_and_derives_foxglove(tmp_path: Path) -> None:
    rec = _record(tmp_path / "r.mcap", 100)
    r = read_recording(tmp_path / "r.mcap")
    c = r.counts()
    assert c[TEL] == 100 and c[LOG] == 1 and c[MALFORMED_TOPIC] == 2
    assert c[fx.LOCATION] == 100 and c[fx.MAP] == 1 and c[fx.LOG] == 1
    assert c[fx.TRACK] == 4  # at 30, 60, 90 s and the final one
    assert rec.stats.received == 103 and rec.stats.malformed == 2
    assert rec.w.written == sum(c.values())
    assert [m.payload for m in r.on_key(TEL)] == [
        encode(Telemetry(lon=-47.9 + i * 1e-5, lat=-22.0, alt_m=30.0, battery_pct=99.0 - i * 0.1, t=i * 1.0, seq=i))
        for i in range(100)
    ]
    bad = [m.message for m in r.on_key(MALFORMED_TOPIC)]
    assert [b["key"] for b in bad] == [LOG, LOG] and "level" in bad[0]["reason"]
    assert bad[1]["size"] == 2
    # Stamped with the latest sim time seen (no trustworthy `t` in a bad payload).
    assert {m.log_time_ns for m in r.on_key(MALFORMED_TOPIC)} == {99 * 10**9}


def test_replay_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _record(tmp_path / "r.mcap", 50)
    assert cli.main([str(tmp_path / "r.mcap")]) == 0
    out = capsys.readouterr().out
    assert "TRUNCATED" not in out
    line = next(x for x in out.splitlines() if x.startswith(TEL))
    assert line.split()[1:] == ["50", "0.000", "49.000", "1.000"]
    assert "seed 4" in out


def test_replay_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _record(tmp_path / "r.mcap", 50)
    assert cli.main([str(tmp_path / "r.mcap"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["complete"] is True and doc["uavs"] == ["uav1"]
    row = next(c for c in doc["channels"] if c["key"] == TEL)
    assert row == {
        "key": TEL,
        "topic": "vehicle/telemetry",
        "count": 50,
        "first_s": 0.0,
        "last_s": 49.0,
        "rate_hz": 1.0,
    }
    assert doc["messages"] == sum(c["count"] for c in doc["channels"])
    assert next(c for c in doc["channels"] if c["key"] == fx.ROUTE)["count"] == 0


def test_replay_says_when_truncated(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _record(tmp_path / "r.mcap", 400)
    data = (tmp_path / "r.mcap").read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    assert cli.main([str(tmp_path / "cut.mcap")]) == 0
    assert "TRUNCATED" in capsys.readouterr().out
    assert cli.main([str(tmp_path / "cut.mcap"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["complete"] is False and doc["messages"] > 0


@pytest.mark.parametrize("content", [None, b"", b"garbage"])
def test_replay_bad_file_exits_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: bytes | None
) -> None:
    p = tmp_path / "x.mcap"
    if content is not None:
        p.write_bytes(content)
    assert cli.main([str(p)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "x.mcap" in err and "Traceback" not in err


def test_check_passes_its_options_on(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from harpia.replay import check

    calls: list[tuple[str, bool, float | None]] = []

    def run_check(path: str, exact: bool = False, tolerance: float | None = None) -> int:
        calls.append((path, exact, tolerance))
        return 7

    monkeypatch.setattr(check, "run_check", run_check)
    _record(tmp_path / "r.mcap", 5)
    f = str(tmp_path / "r.mcap")
    assert cli.main([f, "--check"]) == 7
    assert cli.main([f, "--check", "--exact"]) == 7
    assert cli.main([f, "--check", "--tolerance", "1e-6"]) == 7
    assert calls == [(f, False, None), (f, True, None), (f, False, 1e-6)]


@pytest.mark.parametrize("extra", [["--exact"], ["--tolerance", "1e-6"], ["--check", "--exact", "--tolerance", "1e-6"]])
def test_check_options_misused_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str]) -> None:
    _record(tmp_path / "r.mcap", 5)
    with pytest.raises(SystemExit) as e:
        cli.main([str(tmp_path / "r.mcap"), *extra])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "--exact" in err and "Traceback" not in err


@pytest.mark.parametrize(
    ("extra", "fault"),
    [
        (["--map", "no_such_map"], "no_such_map"),
        (["--drone", "/nonexistent/d.json"], "d.json"),
        (["--health", "0"], "--health"),
        (["--meta", "novalue"], "KEY=VALUE"),
        (["--meta", "seed=3"], "reserved"),
        (["--meta-record", "x=/nonexistent.json"], "nonexistent.json"),
        (["--meta-record", 'x={"a": 1}'], "JSON object of strings"),
        (["--meta-record", "harpia={}"], "reserved"),
    ],
)
def test_recorder_bad_options_exit_2_before_connecting(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], fault: str
) -> None:
    out = tmp_path / "o.mcap"
    rc = recorder_main(["--out", str(out), "--endpoint", "tcp/127.0.0.1:9", *extra])
    err = capsys.readouterr().err
    assert rc == 2 and fault in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_recorder_metadata_from_its_options(tmp_path: Path) -> None:
    from harpia.replay.recorder import build_metadata, parser

    fixtures = Path(__file__).resolve().parents[1] / "fixtures"
    services = tmp_path / "services.json"
    services.write_text(json.dumps({"paths": '["--uav", "uav1"]'}))
    args = parser().parse_args(
        [
            "--out", str(tmp_path / "o.mcap"),
            "--map", "farm",
            "--mission", str(fixtures / "missions" / "farm_mixed.json"),
            "--drone", str(fixtures / "profiles" / "heavy_quad.json"),
            "--seed", "9",
            "--health", "0.7",
            "--meta", "scenario=farm-4",
            "--meta-record", f"harpia.services={services}",
            "--meta-record", 'inline={"a": "1"}',
        ]
    )  # fmt: skip
    meta, geojson = build_metadata(args)
    assert meta["harpia"]["seed"] == "9" and meta["harpia"]["health"] == "0.7"
    assert meta["harpia"]["scenario"] == "farm-4"
    assert json.loads(meta["map"]["geojson"]) == geojson and meta["map"]["name"]
    assert json.loads(meta["mission"]["json"])["name"].startswith("farm")
    # The full profile (defaults included), as the services will have loaded it.
    want = load_profile(str(fixtures / "profiles" / "heavy_quad.json"))
    assert msgspec.json.decode(meta["drone"]["json"], type=DroneProfile) == want
    assert meta["harpia.services"] == {"paths": '["--uav", "uav1"]'}
    assert meta["inline"] == {"a": "1"}


def test_recorder_rejects_a_mission_naming_unknown_regions(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "m.json"
    bad.write_text(
        json.dumps(
            {"name": "x", "start": "base_1", "end": "base_1", "goals": [{"action": "take_image", "region": "nowhere"}]}
        )
    )
    assert recorder_main(["--out", str(tmp_path / "o.mcap"), "--mission", str(bad)]) == 2
    assert "nowhere" in capsys.readouterr().err


def test_default_output_names_the_drone_and_the_utc_time() -> None:
    import re

    from harpia.replay.recorder import default_out

    assert re.fullmatch(r"recordings/uav7-\d{8}T\d{6}Z\.mcap", default_out("uav7"))
