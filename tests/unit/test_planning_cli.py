"""`harpia plan`: JSON contract, exit statuses, --emit-pddl."""

from __future__ import annotations

import json
import re
from pathlib import Path

import jsonschema
import pytest
from harpia.commands.plan import main
from harpia.pddl import domain_text

CONTRACT = Path(__file__).parent.parent / "fixtures" / "contracts" / "plan-output.schema.json"
MISSION = {
    "name": "campus-two",
    "start": "base_1",
    "end": "base_2",
    "goals": [
        {"action": "take_image", "region": "region_1"},
        {"action": "pulverize", "region": "region_3", "agent": "B"},
    ],
}


def mission_file(tmp_path: Path, doc: object, name: str = "m.json") -> str:
    p = tmp_path / name
    p.write_text(json.dumps(doc))
    return str(p)


def test_json_plan_matches_the_contract(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["--map", "campus", "--mission", mission_file(tmp_path, MISSION), "--json"])
    out = capsys.readouterr().out
    assert rc == 0
    doc = json.loads(out)
    if CONTRACT.exists():
        jsonschema.validate(doc, json.loads(CONTRACT.read_text()))
    assert doc["planner"] == "fast" and doc["validated"] is True
    names = [a["name"] for a in doc["actions"]]
    assert names[0] in ("recharge_input", "go_to") and "pulverize_region" in names and names[-1] == "go_to_base"
    assert ["region_3", "B"] in [a["args"] for a in doc["actions"]]
    assert doc["actions"][-1]["args"][-1] == "base_2"


def test_infeasible_mission_exits_3_with_the_reason(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["--map", "campus", "--mission", mission_file(tmp_path, MISSION), "--health", "0.15"])
    err = capsys.readouterr().err
    assert rc == 3
    # The goal cannot be split into sorties either: even the pattern's first point is too far.
    assert re.search(r"infeasible: region_\d: (take_image|pulverize_region \(B\)).* needs [\d.]+ % battery", err), err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--health", "1.5"], "--health"),
        (["--mission", "/nonexistent/m.json"], "no such file"),
        (["--map", "nowhere"], "nowhere"),
        (["--engine", "popf"], "--engine"),
    ],
)
def test_bad_input_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], needle: str) -> None:
    base = {"--map": "campus", "--mission": mission_file(tmp_path, MISSION)}
    for i in range(0, len(args), 2):
        base[args[i]] = args[i + 1]
    argv = [x for kv in base.items() for x in kv]
    with pytest.raises(SystemExit) if args[0] == "--engine" else _nothing():
        rc = main(argv)
        assert rc == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_unknown_region_in_the_mission_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = {**MISSION, "goals": [{"action": "take_image", "region": "region_99"}]}
    assert main(["--map", "campus", "--mission", mission_file(tmp_path, bad)]) == 2
    assert "region_99" in capsys.readouterr().err


def test_emit_pddl_writes_the_domain_and_problem(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "pddl"
    assert main(["--map", "campus", "--mission", mission_file(tmp_path, MISSION), "--emit-pddl", str(out)]) == 0
    dom = (out / "domain.pddl").read_text()
    prob = (out / "problem.pddl").read_text()

    def norm(t: str) -> str:
        return " ".join(re.sub(r";[^\n]*", "", t).split())

    assert norm(dom) == norm(domain_text())
    assert "(:metric minimize (total-time))" in prob and "(pulverized region_3 b)" in prob.lower()
    assert "makespan" in capsys.readouterr().out


class _nothing:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: object) -> bool:
        return False


def test_problem_from_mission_starts_landed_full_and_empty() -> None:
    from harpia.schemas.drone import DroneProfile
    from harpia.schemas.errors import InputError
    from harpia.schemas.geo import resolve_map
    from harpia.schemas.missionfile import parse_mission
    from harpia.services.paths.table import distance_table
    from harpia.services.planning.problem import instance, problem_from_mission

    fmap, prof = resolve_map("campus"), DroneProfile()
    spec = parse_mission(MISSION, fmap, prof)
    dists, cov = distance_table(fmap, prof)
    p = problem_from_mission(fmap, prof, spec, 0.5, dists, cov)
    assert p.state.at == "base_1" and p.state.battery_pct == 100.0 and not p.state.airborne
    assert p.state.tank_agent == "" and p.state.tank_l == 0.0 and p.state.camera_clean
    assert p.discharge_pct_s == pytest.approx(prof.battery.discharge_pct_s / 0.5)
    assert p.bases == sorted(fmap.bases) and p.problem_id == "campus-two-0"
    inst = instance(p)
    assert inst.landed0 and inst.end == "base_2" and len(inst.tasks) == 2
    with pytest.raises(InputError, match="health"):
        problem_from_mission(fmap, prof, spec, 0.0, dists, cov)
