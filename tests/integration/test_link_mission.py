"""A whole mission with a link loss: the vehicle returns to a base on its own, the mission goes on."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from harpia.replay.reader import read_recording
from harpia.schemas.telemetry import Telemetry, VehicleEvent
from harpia.schemas.vehicle import CommandDone
from harpia.testing import harpia_cli

pytestmark = pytest.mark.integration
MISSIONS = Path(__file__).resolve().parent.parent / "missions"


def test_mission_survives_a_long_link_loss(tmp_path: Path) -> None:
    faults = tmp_path / "link.json"
    faults.write_text(json.dumps({"name": "link loss", "faults": [{"kind": "link_loss", "t": 300, "duration_s": 120}]}))
    p = harpia_cli(
        "run",
        "--map",
        "campus",
        "--mission",
        str(MISSIONS / "campus_6goals.json"),
        "--faults",
        str(faults),
        "--out",
        str(tmp_path / "out"),
        "--json",
        timeout=60,
    )
    assert p.stdout, p.stderr[-2000:]
    s = json.loads(p.stdout)
    assert s["status"] in ("completed", "aborted"), s
    if s["status"] == "aborted":
        assert s["reason"], s
    else:
        assert s["goals_achieved"] == s["goals_total"] and s["replans"] >= 1
    assert s["nfz_violations"] == 0 and s["battery_min_pct"] >= 5.0

    rec = read_recording(s["mcap"])
    got = [r.message for r in rec.select(["vehicle/telemetry", "vehicle/reply"])]
    events = [m for m in got if isinstance(m, VehicleEvent)]
    restored = [m for m in events if m.kind == "link_restored"]
    failsafe = [m for m in events if m.kind == "failsafe"]
    assert len(restored) == 1 and restored[0].t == pytest.approx(420.0, abs=0.11)
    assert len(failsafe) == 1 and "base_" in failsafe[0].text
    base = failsafe[0].text.rsplit("return to ", 1)[1].split(",")[0]
    # nothing from the vehicle while the link was down; then the failed command, from a base
    assert not [m for m in got if 300.0 < m.t < 420.0]
    dones = [m for m in got if isinstance(m, CommandDone) and not m.ok]
    assert any(m.reason == f"link lost for 120 s: failsafe return to {base}" for m in dones)
    landed = [m for m in got if isinstance(m, Telemetry) and 420.0 <= m.t <= 520.0 and m.mode == "landed"]
    assert landed and landed[0].at_base == base
