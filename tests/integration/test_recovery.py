"""Crash recovery: `kill -9` of any one service during a mission; the launcher restarts it, it
rebuilds its state from the recorder's history (services/mesh/recovery.py), and the mission
completes with no no-fly-zone violation and the reserve kept. The recording stays readable."""

from __future__ import annotations

import glob
import os
import signal
import threading
from pathlib import Path
from typing import Any

import pytest
from harpia.commands.run import add_run_args, execute
from harpia.replay.reader import read_recording
from harpia.schemas import topics as reg
from harpia.schemas.mission import MissionSummary
from harpia.schemas.telemetry import Telemetry
from harpia.services.mesh.argparsing import ArgParser
from harpia.services.mesh.bus import receive_until
from harpia.services.mesh.zenoh_bus import ZenohBus
from harpia.testing import WAIT_S

pytestmark = pytest.mark.integration

MISSION = Path(__file__).resolve().parent.parent / "missions" / "campus_6goals.json"
# The kill comes after this many airborne telemetry messages (one per simulated second; the
# mission flies ~2,700): on an observed point of the flight, not at a wall time that a loaded
# machine may reach before take-off or after landing.
AIRBORNE_BEFORE_KILL = 30


class Killer:
    """Watches the mission on the bus; SIGKILLs service `name` once the drone has been airborne
    for AIRBORNE_BEFORE_KILL telemetry messages. Bounded by WAIT_S; its session closes either way."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.killed: list[int] = []
        self.airborne = 0
        self.summary_first = False  # the mission ended before the kill: the kill proves nothing
        self.error = ""
        self.thread: threading.Thread | None = None

    def on_started(self, launcher: Any) -> None:
        self.thread = threading.Thread(target=self._watch, args=(launcher,), daemon=True)
        self.thread.start()

    def _watch(self, launcher: Any) -> None:
        try:
            with ZenohBus(endpoint=launcher.config.mesh.endpoint) as bus:
                bus.subscribe(reg.topic("vehicle/telemetry"))
                bus.subscribe(reg.topic("mission/status"))
                for msg in receive_until(bus, WAIT_S, poll=0.05):
                    if isinstance(msg, MissionSummary):
                        self.summary_first = True
                        return
                    if isinstance(msg, Telemetry) and msg.alt_m > 1.0:
                        self.airborne += 1
                        if self.airborne >= AIRBORNE_BEFORE_KILL:
                            pid = launcher.pids().get(self.name)
                            if pid is None:
                                self.error = f"{self.name} had no process when the kill was due"
                                return
                            os.kill(pid, signal.SIGKILL)
                            self.killed.append(pid)
                            return
                self.error = f"only {self.airborne} airborne telemetry messages within {WAIT_S:g} s"
        except Exception as e:  # reported by the test's asserts (a thread's exception is lost)
            self.error = f"{type(e).__name__}: {e}"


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
    killer = Killer(name)
    s = execute(args, demo=False, on_started=killer.on_started)
    assert killer.thread is not None
    killer.thread.join(timeout=WAIT_S)  # it ended at the kill; bounded all the same
    assert not killer.thread.is_alive(), "the watcher thread did not end"
    assert not killer.summary_first, f"the mission ended before {name} was killed"
    assert killer.killed, f"{name} was not killed: {killer.error}"
    assert s["restarts"].get(name, 0) >= 1, s["restarts"]
    assert s["status"] == "completed", s["reason"]
    assert s["goals_achieved"] == s["goals_total"] == 6
    assert s["nfz_violations"] == 0 and float(s["battery_min_pct"]) >= 5.0
    parts = sorted(glob.glob(str(tmp_path / "*.mcap")))
    assert parts and all(read_recording(p).messages for p in parts)  # every part readable
