"""Crash recovery: `kill -9` of any one service during a mission; the launcher restarts it, it
rebuilds its state from the recorder's history (services/mesh/recovery.py), and the mission
completes with no no-fly-zone violation and the reserve kept. The recording stays readable."""

from __future__ import annotations

import glob
import os
import signal
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from harpia.replay.reader import read_recording
from harpia.services.mesh.cli import ArgParser
from harpia.services.mission.cli import add_run_args, execute

MISSION = Path(__file__).resolve().parent.parent / "missions" / "campus_6goals.json"


def _killer(name: str, after_s: float, killed: list[int]) -> Any:
    def on_started(launcher: Any) -> None:
        def kill() -> None:
            time.sleep(after_s)
            pid = launcher.pids().get(name)
            if pid is not None:
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)

        threading.Thread(target=kill, daemon=True).start()

    return on_started


@pytest.mark.parametrize("name", ["mission", "vehicle", "planning", "fault", "paths", "goals", "recorder"])
def test_a_killed_service_is_restarted_and_the_mission_completes(tmp_path: Path, name: str) -> None:
    ap = ArgParser(prog="test")
    add_run_args(ap, demo=False)
    args = ap.parse_args(
        [
            "--map",
            "campus",
            "--mission",
            str(MISSION),
            "--health",
            "0.7",
            "--out",
            str(tmp_path),
            "--timeout",
            "120",
            "--quiet",
        ]
    )
    killed: list[int] = []
    s = execute(args, demo=False, on_started=_killer(name, 0.8, killed))
    assert killed, f"{name} was not running when the test meant to kill it"
    assert s["restarts"].get(name, 0) >= 1, s["restarts"]
    assert s["status"] == "completed", s["reason"]
    assert s["goals_achieved"] == s["goals_total"] == 6
    assert s["nfz_violations"] == 0 and float(s["battery_min_pct"]) >= 5.0
    parts = sorted(glob.glob(str(tmp_path / "*.mcap")))
    assert parts and all(read_recording(p).messages for p in parts)  # every part readable
