"""`harpia replay FILE --foxglove-layout OUT.json`: the shipped layout, moved to the file's drone
and centred on its first position; a path that cannot be written is bad input (exit 2)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from harpia.commands import replay as cli
from harpia.replay.layout import shipped
from harpia.replay.recorder import Recorder
from harpia.replay.writer import RecordingWriter
from harpia.schemas.geo import resolve_map
from harpia.schemas.telemetry import Telemetry
from harpia.schemas.topics import encode, topic
from harpia.services.mesh.bus import Envelope


def _recording(path: Path, uav: str) -> Path:
    with RecordingWriter(path) as w:
        rec = Recorder(w, resolve_map("farm").geojson)
        for i in range(3):
            m = Telemetry(uav=uav, lon=-47.9 + i * 1e-4, lat=-22.0 - i * 1e-4, alt_m=0.0, battery_pct=100.0, t=i, seq=i)
            rec.on_envelope(Envelope(topic("vehicle/telemetry").key(uav), encode(m)))
        rec.finish()
    return path


def _paths(doc: object) -> list[str]:
    """Every string of the layout that names a bus topic."""
    if isinstance(doc, dict):
        return [p for v in doc.values() for p in _paths(v)]
    if isinstance(doc, list):
        return [p for v in doc for p in _paths(v)]
    return [doc] if isinstance(doc, str) and doc.startswith("harpia/") else []


def test_layout_follows_the_recordings_drone_and_start(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rec = _recording(tmp_path / "r.mcap", "uav7")
    out = tmp_path / "layout.json"
    assert cli.main([str(rec), "--foxglove-layout", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    doc = json.loads(out.read_text())
    shipped_paths = _paths(shipped())
    assert shipped_paths and all("harpia/uav1/" in p for p in shipped_paths)
    assert _paths(doc) == [p.replace("harpia/uav1/", "harpia/uav7/") for p in shipped_paths]
    assert doc["configById"]["map!harpia"]["center"] == {"lat": -22.0, "lon": -47.9}
    # Everything else is the shipped layout as it is.
    doc["configById"]["map!harpia"].pop("center")
    assert json.dumps(doc).replace("uav7", "uav1") == json.dumps(shipped())


def test_unwritable_layout_path_is_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rec = _recording(tmp_path / "r.mcap", "uav1")
    assert cli.main([str(rec), "--foxglove-layout", str(tmp_path / "no" / "dir.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--foxglove-layout" in err[0] and "No such file or directory" in err[0]
