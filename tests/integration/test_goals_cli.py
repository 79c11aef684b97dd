"""`harpia goals add|remove` against a running mesh (real router, real goal manager and path
planner processes): accepted changes are forwarded to the mission manager, refusals are exit 2
in one line naming why."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from harpia.schemas.drone import DEFAULT_PROFILE
from harpia.schemas.geo import resolve_map
from harpia.schemas.goals import GoalAck, GoalAdd, MissionStart
from harpia.schemas.missionfile import load_mission
from harpia.schemas.topics import topic
from harpia.services.mesh.bus import receive_until
from harpia.services.mesh.zenoh_bus import ZenohBus
from harpia.testing import WAIT_S, harpia_cli, router, service_process

pytestmark = pytest.mark.integration
MISSION = Path(__file__).resolve().parent.parent / "missions" / "campus_2goals.json"


@pytest.fixture
def mesh() -> Iterator[str]:
    with router() as ep:
        common = ["--endpoint", ep, "--map", "campus", "--max-seconds", "120"]
        with (
            service_process(["-m", "harpia.services.paths.service", *common]),
            service_process(["-m", "harpia.services.goals.service", *common]),
        ):
            yield ep


def goals(ep: str, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "harpia", "goals", *args, "--endpoint", ep, "--timeout", "30"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


def test_goals_added_and_removed_in_flight(mesh: str) -> None:
    spec = load_mission(MISSION, resolve_map("campus"), DEFAULT_PROFILE)
    with ZenohBus(endpoint=mesh) as bus:
        bus.subscribe(topic("goals/accepted"))
        assert not bus.wait_for({"uav1/goals", "uav1/paths"}, timeout=WAIT_S)
        bus.publish(topic("goals/request"), MissionStart(mission=spec))
        acks: list[GoalAck] = []
        for m in receive_until(bus, WAIT_S):
            if isinstance(m, GoalAck):
                acks.append(m)
                break
        assert acks and acks[0].accepted, acks
        p = goals(mesh, "add", "--region", "region_5", "--action", "take_image", "--json")
        assert p.returncode == 0, p.stderr
        assert json.loads(p.stdout)["accepted"] is True
        # the mission manager hears of it on goals/accepted
        fwd = next((m for m in receive_until(bus, WAIT_S) if isinstance(m, GoalAdd)), None)
        assert fwd is not None and fwd.goal.region == "region_5"
    again = goals(mesh, "add", "--region", "region_5", "--action", "take_image")
    assert again.returncode == 2 and "already in the mission" in again.stderr
    assert len(again.stderr.strip().splitlines()) == 1 and "Traceback" not in again.stderr
    gone = goals(mesh, "remove", "--region", "region_1", "--action", "take_image")
    assert gone.returncode == 2 and "not in the mission" in gone.stderr
    bad = goals(mesh, "add", "--region", "region_99", "--action", "take_image")
    assert bad.returncode == 2 and "unknown region" in bad.stderr
    ok = goals(mesh, "remove", "--region", "region_3", "--action", "take_image")
    assert ok.returncode == 0 and "removed take_image region_3" in ok.stdout


def test_no_mesh_is_exit_4_in_one_line() -> None:
    p = harpia_cli(
        "goals",
        "add",
        "--region",
        "region_1",
        "--action",
        "take_image",
        "--endpoint",
        "tcp/127.0.0.1:9",
        "--timeout",
        "1",
        timeout=60,
    )
    assert p.returncode == 4 and "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1
