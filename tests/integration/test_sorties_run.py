"""Coverage in sorties end to end: real processes, real Zenoh on 127.0.0.1, real MCAP files.

farm_sorties.json asks for a survey of the farm's region_1 (69 ha: two batteries at health 1.0)
and a spray of region_8. The survey must fly in sorties, each resuming where the last stopped;
a cell lost in the middle of the first sortie sends the drone home early, and the next plan
resumes the pattern from there. Proof of coverage comes from the recording alone.
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import jsonschema
import pytest
from harpia.replay.reader import read_recording
from harpia.schemas.planning import Plan, PlanningProblem
from harpia.schemas.telemetry import Photo
from harpia.testing import harpia_cli

ROOT = Path(__file__).resolve().parent.parent
MISSION = ROOT / "missions" / "farm_sorties.json"
pytestmark = pytest.mark.integration
CONTRACT = json.loads((ROOT / "fixtures" / "contracts" / "run-summary.schema.json").read_text())


def _run(out: Path, *extra: str) -> dict[str, object]:
    p = harpia_cli("run", "--map", "farm", "--mission", str(MISSION), "--out", str(out), "--json", *extra)
    assert p.returncode == 0, p.stderr[-2000:]
    s: dict[str, object] = json.loads(p.stdout)
    jsonschema.validate(s, CONTRACT)
    return s


def _coverage(mcap: str) -> dict[str, float]:
    p = harpia_cli("replay", mcap, "--coverage", "--json")
    assert p.returncode == 0, p.stderr[-2000:]
    rows = json.loads(p.stdout)
    rows = rows["goals"] if isinstance(rows, dict) else rows
    return {f"{r['action']} {r['region']}": float(r["covered_pct"]) for r in rows}


@pytest.fixture(scope="module")
def plain(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    return _run(tmp_path_factory.mktemp("plain"))


@pytest.fixture(scope="module")
def cut_short(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    return _run(tmp_path_factory.mktemp("cut"), "--faults", str(ROOT / "faults" / "cell_lost_mid_survey.toml"))


def test_a_field_beyond_one_battery_is_flown_in_sorties_and_proven_covered(plain: dict[str, object]) -> None:
    assert plain["status"] == "completed" and plain["goals_achieved"] == plain["goals_total"] == 2
    assert plain["nfz_violations"] == 0 and plain["landed_at"] == "base_2"
    assert float(plain["battery_min_pct"]) >= 5.0  # type: ignore[arg-type]
    goals = {f"{g['goal']['action']} {g['goal']['region']}": g for g in plain["goals"]}  # type: ignore[attr-defined, index]
    survey = goals["take_image region_1"]
    assert survey["achieved"] and survey["covered_pct"] >= 99.0 and survey["sorties"] >= 2 and survey["photos"] > 50
    spray = goals["pulverize region_8"]
    assert spray["achieved"] and spray["covered_pct"] >= 99.0 and spray["litres"] > 0.0
    rec = read_recording(str(plain["mcap"]))
    plans = [m.message for m in rec.select(["planning/plan"]) if isinstance(m.message, Plan)]
    chunks = plans[0].chunks
    assert len(chunks) >= 2 and all(a.to_m == b.from_m for a, b in itertools.pairwise(chunks))
    # Every photo is recorded; those whose centre lies in the region (a line's first photo may be
    # taken a few metres before its start, where the drone lags its reference) count for it.
    photos = sum(isinstance(m.message, Photo) for m in rec.select(["vehicle/telemetry"]))
    assert survey["photos"] <= photos <= 1.15 * survey["photos"]
    # The recording alone says the same as the mission manager did.
    cov = _coverage(str(plain["mcap"]))
    assert cov["take_image region_1"] == pytest.approx(survey["covered_pct"], abs=0.1)
    assert cov["pulverize region_8"] == pytest.approx(spray["covered_pct"], abs=0.1)


def test_a_sortie_cut_short_resumes_where_it_stopped(cut_short: dict[str, object]) -> None:
    assert cut_short["status"] == "completed" and cut_short["goals_achieved"] == 2, cut_short["reason"]
    assert float(cut_short["battery_min_pct"]) >= 5.0  # type: ignore[arg-type]
    rec = read_recording(str(cut_short["mcap"]))
    problems = [m.message for m in rec.select(["planning/problem"]) if isinstance(m.message, PlanningProblem)]
    plans = [m.message for m in rec.select(["planning/plan"]) if isinstance(m.message, Plan)]
    replan = next(p for p in problems if p.progress)
    (prog,) = replan.progress
    assert prog.spec.region == "region_1" and 0.0 < prog.done_m < plans[0].chunks[0].to_m
    resumed = next(p for p in plans if p.problem_id == replan.problem_id)
    assert resumed.chunks[0].from_m == prog.done_m  # not from the start of the pattern
    assert _coverage(str(cut_short["mcap"]))["take_image region_1"] >= 99.0
