"""`harpia run --vehicle mavlink`: the whole mission flown through the MAVLink 2 bridge.

The mesh is the same but for the vehicle: the bridge flies `harpia sim` as a MAVLink vehicle
over loopback UDP, in wall-clock time sped up. The mission must come out as it does against the
simulator service (same goals, landed at a base, no no-fly-zone violation, about the same
distance), the recording must pass `harpia replay --check` for every service not fed by the live
vehicle, and the MAVLink simulator must be gone afterwards.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from harpia.testing import harpia_cli

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[2]
MISSION = str(ROOT / "tests" / "missions" / "campus_2goals.json")
SPEEDUP = "100"


def mavlink_sims() -> list[int]:
    """PIDs of `harpia sim` processes started with this test's speed-up."""
    pids = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            cmd = Path(f"/proc/{d}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"harpia.commands.sim" in cmd and b"--speedup" in cmd and SPEEDUP.encode() in cmd:
            pids.append(int(d))
    return pids


def fly(out: Path, *extra: str) -> dict[str, object]:
    p = harpia_cli("run", "--map", "campus", "--mission", MISSION, "--out", str(out), "--json", "--quiet", *extra)
    assert p.returncode == 0, p.stderr[-3000:]
    summary: dict[str, object] = json.loads(p.stdout)
    return summary


def test_mission_through_the_bridge_matches_the_simulator(tmp_path: Path) -> None:
    bridged = fly(tmp_path / "mav", "--vehicle", "mavlink", "--speedup", SPEEDUP)
    simulated = fly(tmp_path / "sim")
    for s in (bridged, simulated):
        assert s["status"] == "completed" and s["goals_achieved"] == s["goals_total"] == 2, s
        assert s["nfz_violations"] == 0 and s["landed_at"] == "base_1", s
    d_mav, d_sim = float(str(bridged["distance_m"])), float(str(simulated["distance_m"]))
    # The bridge's distance comes from position samples at 50 Hz wall while the vehicle runs 100x,
    # so it cuts corners and comes out shorter, more so under load: 1.9-3.6 % in six runs at load
    # average 2.4-5.7. 8 % keeps twice that margin; the README states the same bound.
    assert abs(d_mav - d_sim) / d_sim < 0.08, (d_mav, d_sim)
    assert not mavlink_sims(), "harpia sim left running"

    check = harpia_cli("replay", str(bridged["mcap"]), "--check", timeout=120.0)
    assert check.returncode == 0, check.stdout + check.stderr
    lines = check.stdout.splitlines()
    assert "uav1/mission   skipped: fed by a live vehicle through the MAVLink bridge" in lines
    assert any(line.startswith("uav1/planning") and "identical" in line for line in lines), lines
    assert lines[-1] == "replay check passed"


@pytest.mark.parametrize(
    ("extra", "fault"),
    [
        (("--vehicle", "mavlink", "--speedup", "0"), "--speedup 0.0: must be in [1, 500]"),
        (("--vehicle", "mavlink", "--secure", "x", "--endpoint", "tls/127.0.0.1:7447"), "not with --secure"),
        (("--vehicle", "plane"), "invalid choice: 'plane'"),
    ],
)
def test_bad_mavlink_options_are_refused_before_anything_starts(
    tmp_path: Path, extra: tuple[str, ...], fault: str
) -> None:
    p = harpia_cli("run", "--map", "campus", "--mission", MISSION, "--out", str(tmp_path), *extra, timeout=60.0)
    assert p.returncode == 2, p.stderr
    assert fault in p.stderr and "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1
    assert not list(tmp_path.glob("*.mcap"))
