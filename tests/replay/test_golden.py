"""Golden recordings: every service core, re-run on its recorded inputs, gives what it gave.

tests/golden/ holds real recordings of `harpia run` (regenerated on purpose by
tools/make_golden.sh when behaviour changes): a 2-goal mission at health 1.0, a 6-goal mission at
health 0.5 with a replan, and a mission with a goal added and one removed in flight.
"""

from __future__ import annotations

import dataclasses
import io
from pathlib import Path

import msgspec
import pytest
from harpia.replay.check import SERVICES, check_service, run_check
from harpia.replay.reader import read_recording

GOLDEN = sorted(Path(__file__).parent.parent.joinpath("golden").glob("*.mcap"))


def test_the_golden_set_is_there() -> None:
    names = {p.stem for p in GOLDEN}
    assert {"campus_2goals_h1.0", "campus_6goals_h0.5", "campus_goal_changes_h1.0"} <= names


@pytest.mark.parametrize("path", GOLDEN, ids=[p.stem for p in GOLDEN])
def test_replay_check_passes(path: Path) -> None:
    out = io.StringIO()
    assert run_check(str(path), out=out) == 0, out.getvalue()
    text = out.getvalue()
    for name in SERVICES:
        assert f"uav1/{name}" in text  # every service was checked, not skipped


def _summary(path: Path) -> dict[str, object]:
    rec = read_recording(path)
    got = [m for m in rec.messages if m.topic == "mission/status" and b'"mission_summary"' in m.payload]
    assert len(got) == 1
    return msgspec.json.decode(got[0].payload)  # type: ignore[no-any-return]


def test_golden_missions_did_what_they_were_recorded_for() -> None:
    s2 = _summary(GOLDEN[0].parent / "campus_2goals_h1.0.mcap")
    assert s2["status"] == "completed" and s2["goals_achieved"] == 2 and s2["nfz_violations"] == 0
    s6 = _summary(GOLDEN[0].parent / "campus_6goals_h0.5.mcap")
    assert s6["status"] == "completed" and s6["goals_achieved"] == 6 and s6["replans"] >= 1
    assert s6["battery_min_pct"] >= 5.0  # type: ignore[operator]
    sc = _summary(GOLDEN[0].parent / "campus_goal_changes_h1.0.mcap")
    # 3 goals, region_3 added at t=100 s and region_4 removed at t=300 s: still 3, all achieved
    assert sc["status"] == "completed" and sc["goals_total"] == 3 and sc["goals_achieved"] == 3
    assert sc["replans"] >= 2  # type: ignore[operator]


def test_a_tampered_recording_fails_the_check() -> None:
    """The checker can fail: change one recorded output and it names topic, seq and field."""
    rec = read_recording(GOLDEN[0].parent / "campus_2goals_h1.0.mcap")
    from harpia.replay.check import _service_argv

    argv = _service_argv(rec)
    i = next(i for i, m in enumerate(rec.messages) if m.topic == "fault/decision")
    victim = rec.messages[i]
    rec.messages[i] = dataclasses.replace(victim, payload=victim.payload.replace(b'"continue"', b'"replan"', 1))
    _n, diff = check_service(rec, "fault", argv["fault"], "uav1")
    assert diff is not None and diff.topic == "fault/decision" and diff.field == "$.decision"


def test_plot_draws_a_golden_mission(tmp_path: Path) -> None:
    from harpia.replay.plot import plot

    out = plot(read_recording(GOLDEN[0].parent / "campus_6goals_h0.5.mcap"), str(tmp_path / "m.png"))
    data = Path(out).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
