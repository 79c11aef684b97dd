"""Two drones on one router, each with its own 7 service processes: both missions complete, no
control message is lost (seq gaps, request/answer pairing) and no process is left. The loss
checker itself must see a message taken out of a real recording."""

from __future__ import annotations

from pathlib import Path

import pytest
from harpia.bench.fleet import check_recording, fleet_missions, run_fleet, summarize
from harpia.replay.reader import read_recording
from harpia.replay.writer import RecordingWriter

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def fleet(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    work = tmp_path_factory.mktemp("fleet")
    missions = fleet_missions(2, seed=1, maps=("campus",), goals=(2, 2))
    res = run_fleet(missions, str(work), timeout_s=60.0, start_timeout_s=40.0, batch=2)
    return {"res": res, "summary": summarize(res), "work": work}


def test_fleet_missions_are_reproducible() -> None:
    a = fleet_missions(4, seed=3)
    assert a == fleet_missions(4, seed=3)
    assert [d.uav for d in a] == ["uav1", "uav2", "uav3", "uav4"]
    assert [d.map for d in a] == ["campus", "farm", "campus", "farm"]
    assert all(2 <= len(d.mission["goals"]) <= 4 for d in a)
    assert a != fleet_missions(4, seed=4)


def test_two_drones_complete_on_one_router(fleet: dict[str, object]) -> None:
    s = fleet["summary"]
    assert isinstance(s, dict)
    assert s["drones_started"] == 2
    assert s["statuses"] == {"completed": 2}, s["statuses"]
    assert s["restarts"] == 0


def test_no_control_message_lost(fleet: dict[str, object]) -> None:
    s = fleet["summary"]
    assert isinstance(s, dict)
    assert s["control_messages"] > 50  # two whole missions' worth, not an empty recording
    assert s["seq_gaps"] == {} and s["unpaired"] == {}
    assert s["control_lost"] == 0
    assert s["recordings_complete"] is True
    # The observer saw every fault query answered, for both drones.
    assert s["latency"]["fault"]["n"] >= 2


def test_each_recording_holds_only_its_drone(fleet: dict[str, object]) -> None:
    res = fleet["res"]
    for r in res.results:  # type: ignore[attr-defined]
        rec = read_recording(r.mcap)
        assert rec.uavs() == [r.uav]


def test_no_process_left(fleet: dict[str, object]) -> None:
    assert fleet["res"].leftover == []  # type: ignore[attr-defined]


def test_checker_sees_a_dropped_command(fleet: dict[str, object], tmp_path: Path) -> None:
    res = fleet["res"]
    src = res.results[0].mcap  # type: ignore[attr-defined]
    rec = read_recording(src)
    cmds = [m for m in rec.messages if m.topic == "vehicle/command"]
    assert len(cmds) >= 3
    dropped = cmds[1]  # not the last: a gap in seq, and its ack no longer pairs with a command
    out = tmp_path / "doctored.mcap"
    with RecordingWriter(str(out)) as w:
        for m in rec.messages:
            if m.topic and m.index != dropped.index:
                w.write_key(m.key, m.log_time_ns, m.payload)
    rep = check_recording(str(out))
    assert rep.seq_gaps == {"vehicle/command@mission": 1}
    assert rep.control_lost == 1
    # Taking out the ack instead leaves the command unanswered.
    ack = next(m for m in rec.messages if m.topic == "vehicle/reply" and type(m.message).__name__ == "CommandAck")
    out2 = tmp_path / "doctored2.mcap"
    with RecordingWriter(str(out2)) as w:
        for m in rec.messages:
            if m.topic and m.index != ack.index:
                w.write_key(m.key, m.log_time_ns, m.payload)
    rep2 = check_recording(str(out2))
    assert rep2.unpaired.get("ack") == 1
    assert rep2.seq_gaps == {"vehicle/reply@vehicle": 1}
