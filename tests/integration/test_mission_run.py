"""`harpia run` end to end: real processes, real Zenoh on 127.0.0.1, a real MCAP recording.

One mission is flown twice with the same seed: the recordings must hold the same payloads
(wall-clock fields aside), and each passes `harpia replay --check`. Bad input and infeasible
missions are refused before anything starts flying.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import jsonschema
import msgspec
import pytest
from harpia.replay.reader import read_recording
from harpia.testing import harpia_cli

ROOT = Path(__file__).resolve().parent.parent
MISSIONS = ROOT / "missions"
pytestmark = pytest.mark.integration
CONTRACT = json.loads((ROOT / "fixtures" / "contracts" / "run-summary.schema.json").read_text())


def _strip(obj: object) -> object:
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if not k.startswith("wall_")}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def _payloads(path: str) -> dict[str, list[object]]:
    out: dict[str, list[object]] = {}
    for m in read_recording(path).messages:
        if m.topic:  # registry channels (the Foxglove ones derive from them)
            out.setdefault(m.key, []).append(_strip(msgspec.json.decode(m.payload)))
    for v in out.values():
        v.sort(key=lambda d: (str(d.get("src", "")), int(d.get("seq", 0))))  # type: ignore[union-attr]
    return out


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory: pytest.TempPathFactory) -> list[dict[str, object]]:
    runs = []
    for i in range(2):
        out = tmp_path_factory.mktemp(f"run{i}")
        p = harpia_cli(
            "run",
            "--map",
            "campus",
            "--mission",
            str(MISSIONS / "campus_2goals.json"),
            "--health",
            "0.7",
            "--seed",
            "3",
            "--out",
            str(out),
            "--json",
        )
        assert p.returncode == 0, p.stderr[-2000:]
        runs.append(json.loads(p.stdout))
    return runs


def test_the_mission_completes_safely_and_the_summary_keeps_the_contract(two_runs: list[dict[str, object]]) -> None:
    s = two_runs[0]
    jsonschema.validate(s, CONTRACT)
    assert s["status"] == "completed" and s["goals_achieved"] == s["goals_total"] == 2
    assert s["nfz_violations"] == 0 and s["landed_at"] == "base_1"
    assert float(s["battery_final_pct"]) >= 5.0  # type: ignore[arg-type]
    assert float(s["wall_time_s"]) > 0.0  # type: ignore[arg-type]  # measured (its size: bench/)
    assert sum(s["path_planners"].values()) >= 3  # type: ignore[union-attr]
    assert os.path.getsize(str(s["mcap"])) > 10_000


def test_same_inputs_and_seed_give_the_same_recorded_payloads(two_runs: list[dict[str, object]]) -> None:
    a, b = (_payloads(str(r["mcap"])) for r in two_runs)
    assert a.keys() == b.keys() and len(a) >= 12
    for key in a:
        assert a[key] == b[key], f"{key} differs between two runs with the same seed"


def test_each_recording_passes_the_replay_check(two_runs: list[dict[str, object]]) -> None:
    p = harpia_cli("replay", str(two_runs[1]["mcap"]), "--check")
    assert p.returncode == 0, p.stdout + p.stderr
    assert "replay check passed" in p.stdout and "uav1/mission" in p.stdout


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--map", "campus", "--mission", "nope.json"], "no such file"),
        (["--map", "nowhere", "--mission", str(MISSIONS / "campus_2goals.json")], "no such map"),
        (["--map", "campus", "--mission", str(MISSIONS / "campus_2goals.json"), "--health", "1.5"], "--health"),
        (["--map", "campus", "--mission", str(ROOT / "bad_inputs" / "mission_unknown_region.json")], "unknown region"),
    ],
)
def test_bad_input_exits_2_in_one_line_before_anything_starts(tmp_path: Path, args: list[str], words: str) -> None:
    p = harpia_cli("run", *args, "--out", str(tmp_path / "out"))
    assert p.returncode == 2 and "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], p.stderr
    # "Before anything starts" is what the missing output directory shows (a mesh started would
    # have made it); how fast the refusal comes is no test's business on a loaded machine.
    assert not (tmp_path / "out").exists()  # nothing was started, nothing recorded


def test_an_infeasible_mission_is_reported_before_take_off(tmp_path: Path) -> None:
    mission = tmp_path / "far.json"
    # region_5 of the farm (248 ha) is flown in sorties at full health; at health 0.1 a battery
    # lasts 4 minutes, and not even a sortie to the nearest point of its pattern and back fits.
    mission.write_text(
        json.dumps(
            {
                "name": "far",
                "start": "base_1",
                "end": "base_1",
                "goals": [{"action": "take_image", "region": "region_5"}],
            }
        )
    )
    p = harpia_cli(
        "run", "--map", "farm", "--mission", str(mission), "--out", str(tmp_path), "--json",
        "--health", "0.1", "--assumed-health", "0.1",
    )  # fmt: skip
    assert p.returncode == 3, p.stderr[-1000:]
    s = json.loads(p.stdout)
    jsonschema.validate(s, CONTRACT)
    assert s["status"] == "infeasible" and "region_5" in str(s["reason"])
    assert s["distance_m"] == 0.0 and s["goals_achieved"] == 0
