"""Writer/reader round trip, metadata, truncation (a file cut anywhere), bad files."""

from __future__ import annotations

import io
import json
import os
from pathlib import Path

import pytest
from harpia.replay import writer as writer_module
from harpia.replay.reader import read_recording
from harpia.replay.writer import RecordingWriter, recording_metadata, registry_schema, time_ns
from harpia.schemas.errors import InputError
from harpia.schemas.mission import LogMessage
from harpia.schemas.telemetry import Telemetry
from harpia.schemas.topics import encode, topic
from mcap.reader import make_reader

TEL = topic("vehicle/telemetry")
LOG = topic("log")


def _tel(i: int, t: float) -> bytes:
    payload: bytes = encode(Telemetry(lon=-47.9 + i * 1e-6, lat=-22.0, alt_m=30.0, battery_pct=90.0, t=t, seq=i))
    return payload


def _write(path: Path, n: int, chunk_bytes: int = 4096) -> list[tuple[str, int, bytes]]:
    """n telemetry messages plus a log line every 10, with ties and a time going backwards."""
    sent: list[tuple[str, int, bytes]] = []
    with RecordingWriter(path, chunk_bytes=chunk_bytes) as w:
        for name, data in recording_metadata(uav="uav1", seed=7, extra={"run": "unit"}).items():
            w.metadata(name, data)
        for i in range(n):
            t = (i // 2) * 0.1  # pairs of equal times
            if i == 5:
                t = 0.0  # a late arrival: earlier sim time than what came before
            item = (TEL.key("uav1"), time_ns(t), _tel(i, t))
            w.write_key(*item)
            sent.append(item)
            if i % 10 == 0:
                log = (LOG.key("uav1"), time_ns(t), encode(LogMessage(level="info", service="u", text=str(i), t=t)))
                w.write_key(*log)
                sent.append(log)
    return sent


def test_round_trip_keeps_bytes_times_and_order(tmp_path: Path) -> None:
    sent = _write(tmp_path / "a.mcap", 300)
    rec = read_recording(tmp_path / "a.mcap")
    assert rec.complete and rec.truncation == ""
    assert len(rec.messages) == len(sent)
    # Sorted by log time; equal times keep write order (a stable sort of what was sent).
    order = sorted(range(len(sent)), key=lambda i: (sent[i][1], i))
    assert [(r.key, r.log_time_ns, r.payload) for r in rec.messages] == [sent[i] for i in order]
    assert [r.index for r in rec.messages] == order
    first = rec.messages[0]
    assert first.topic in ("vehicle/telemetry", "log") and first.uav == "uav1"
    tel = next(rec.select(["vehicle/telemetry"]))
    assert isinstance(tel.message, Telemetry) and tel.message.t == tel.t
    assert all(r.topic == "log" for r in rec.select(["log"], uav="uav1"))
    assert list(rec.select(["log"], uav="uav2")) == []


def test_channels_carry_registry_json_schemas(tmp_path: Path) -> None:
    _write(tmp_path / "a.mcap", 20)
    rec = read_recording(tmp_path / "a.mcap")
    ch = rec.channels[TEL.key("uav1")]
    assert ch.message_encoding == "json" and ch.schema_encoding == "jsonschema"
    assert json.loads(ch.schema) == registry_schema(TEL)
    assert ch.schema_name == "harpia.vehicle.telemetry"
    assert ch.metadata == {"uav": "uav1", "topic": "vehicle/telemetry"}


def test_metadata_records(tmp_path: Path) -> None:
    _write(tmp_path / "a.mcap", 5)
    rec = read_recording(tmp_path / "a.mcap")
    head = rec.metadata["harpia"]
    assert head["seed"] == "7" and head["uav"] == "uav1" and head["run"] == "unit"
    from importlib.metadata import version

    assert head["version"] == version("harpia")


def test_recording_metadata_holds_map_mission_drone() -> None:
    gj = {"type": "FeatureCollection", "features": []}
    m = recording_metadata(
        uav="u", seed=1, map_name="m", map_geojson=gj, mission_json='{"a": 1}', drone_json="{}", health=0.5
    )
    assert json.loads(m["map"]["geojson"]) == gj and m["map"]["name"] == "m"
    assert m["mission"]["json"] == '{"a": 1}' and m["drone"]["json"] == "{}"
    assert m["harpia"]["health"] == "0.5"
    with pytest.raises(InputError, match="seed"):
        recording_metadata(uav="u", seed=1, extra={"seed": "2"})


def test_the_mcap_library_reads_it_and_its_statistics_count_everything(tmp_path: Path) -> None:
    sent = _write(tmp_path / "a.mcap", 200)
    with open(tmp_path / "a.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == len(sent)
        assert summary.statistics.chunk_count > 5  # small chunks
        assert all(c.compression == "zstd" for c in summary.chunk_indexes)
        got = [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages(log_time_order=False)]
    assert sorted(got) == sorted(sent)


def test_fast_chunks_are_byte_identical_to_mcaps_own(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    fast = tmp_path / "fast.mcap"
    w = RecordingWriter(io.BytesIO())
    assert type(w._mcap._Writer__chunk_builder).__name__ == "_FastChunkBuilder"
    w.close()
    _write(fast, 500, chunk_bytes=3000)
    monkeypatch.setattr(writer_module, "FAST_CHUNKS", False)
    stock = tmp_path / "stock.mcap"
    _write(stock, 500, chunk_bytes=3000)
    assert fast.read_bytes() == stock.read_bytes()


def test_time_is_explicit_sim_time() -> None:
    assert time_ns(1.5) == 1_500_000_000 and time_ns(0.0) == 0 and time_ns(-1.0) == 0


def test_a_file_cut_anywhere_reads_up_to_its_last_complete_chunk(tmp_path: Path) -> None:
    sent = _write(tmp_path / "a.mcap", 400, chunk_bytes=2048)
    data = (tmp_path / "a.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    previous = 0
    for size in [*range(8, len(data), max(1, len(data) // 97)), len(data) - 1]:
        cut.write_bytes(data[:size])
        rec = read_recording(cut)
        assert not rec.complete and rec.truncation
        # Whole chunks only: what is read is exactly the first k messages written.
        assert sorted(r.index for r in rec.messages) == list(range(len(rec.messages)))
        assert len(rec.messages) >= previous
        previous = len(rec.messages)
        if rec.messages:  # metadata is written before the first message
            assert rec.metadata["harpia"]["seed"] == "7"
    # Cutting only the summary away loses no message.
    assert previous == len(sent)


def test_flush_completes_a_chunk_on_demand(tmp_path: Path) -> None:
    buf = io.BytesIO()
    w = RecordingWriter(buf, chunk_bytes=1 << 20)
    w.write_key(TEL.key("uav1"), 0, _tel(0, 0.0))
    assert w.pending
    w.flush()
    assert not w.pending
    (tmp_path / "p.mcap").write_bytes(buf.getvalue())  # the file as a kill -9 would leave it
    rec = read_recording(tmp_path / "p.mcap")
    assert not rec.complete and len(rec.messages) == 1
    assert w.close() == 1


def test_malformed_channel(tmp_path: Path) -> None:
    with RecordingWriter(tmp_path / "m.mcap") as w:
        w.write_malformed("harpia/uav1/log", 5, b'{"level": 3', "truncated JSON")
    rec = read_recording(tmp_path / "m.mcap")
    (m,) = rec.on_key("/harpia/malformed")
    assert m.topic == "" and m.message == {
        "key": "harpia/uav1/log",
        "reason": "truncated JSON",
        "payload": '{"level": 3',
        "size": 11,
    }


@pytest.mark.parametrize("content", [None, b"", b"not an mcap file at all", b"\x89MCAP0\r"])
def test_bad_files_raise_input_error(tmp_path: Path, content: bytes | None) -> None:
    p = tmp_path / "bad.mcap"
    if content is not None:
        p.write_bytes(content)
    with pytest.raises(InputError, match=r"bad\.mcap: (no such file|empty file|not an MCAP file)"):
        read_recording(p)


def test_directory_is_not_a_recording(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="directory"):
        read_recording(tmp_path)


def test_unwritable_output_is_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="cannot write"):
        RecordingWriter(os.path.join(tmp_path, "missing", "x.mcap"))
