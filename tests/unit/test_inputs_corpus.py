"""The bad-input corpus (tests/bad_inputs/, issue 8 item 3): every case is refused through the
real entry points with exit status 2 (or InputError) and one line naming the fault; no traceback.

The manifest tests/bad_inputs/cases.toml lists each case: file (or `generate`), kind, words.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest
from harpia.schemas import drone, geo, missionfile
from harpia.schemas.drone import DEFAULT_PROFILE, load_profile
from harpia.schemas.errors import InputError
from harpia.schemas.missionfile import load_mission

CORPUS = Path(__file__).resolve().parents[1] / "bad_inputs"
FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
MANIFEST = CORPUS / "cases.toml"
CASES: list[dict[str, Any]] = tomllib.loads(MANIFEST.read_text())["case"]
LIMITS = {"map": geo.MAX_MAP_BYTES, "mission": missionfile.MAX_MISSION_BYTES, "profile": drone.MAX_PROFILE_BYTES}
SUFFIX = {"map": ".geojson", "mission": ".json", "profile": ".json", "config": ".toml"}
GOOD_MISSION = FIXTURES / "missions" / "farm_mixed.json"


def case_id(c: dict[str, Any]) -> str:
    return str(c.get("file") or f"{c['kind']}_{c['generate']}")


def materialize(c: dict[str, Any], tmp: Path) -> Path:
    """The case's path: a corpus file, or one generated in `tmp` (too big to commit, or a FIFO)."""
    if "file" in c:
        return CORPUS / str(c["file"])
    p = tmp / f"{case_id(c)}{SUFFIX[c['kind']]}"
    if c["generate"] == "huge":
        limit = LIMITS[c["kind"]]
        body = b'{"name": "' + b"x" * (limit + 16) + b'"}'  # valid JSON, one object, over the limit
        p.write_bytes(body)
    elif c["generate"] == "fifo":
        os.mkfifo(p)
    else:
        raise AssertionError(f"unknown generator {c['generate']!r}")
    return p


def load(c: dict[str, Any], p: Path) -> object:
    """Run one case through its loader: the functions every CLI and service calls."""
    kind = c["kind"]
    if kind == "map":
        return geo.load_map(p)
    if kind == "mission":
        profile = load_profile(CORPUS / c["profile"]) if "profile" in c else DEFAULT_PROFILE
        return load_mission(p, geo.resolve_map(c.get("map", "farm")), profile)
    if kind == "profile":
        return load_profile(p)
    if kind == "config":
        from harpia.deploy.config import load_config

        return load_config(p)
    raise AssertionError(f"unknown kind {kind!r}")


def test_manifest_covers_the_corpus() -> None:
    listed = {c["file"] for c in CASES if "file" in c}
    present = {p.name for p in CORPUS.iterdir()} - {"cases.toml"}
    assert listed == present, (sorted(listed - present), sorted(present - listed))
    assert len(CASES) >= 30
    kinds = {c["kind"] for c in CASES}
    assert {"map", "mission", "profile"} <= kinds
    for c in CASES:
        assert c["kind"] in SUFFIX and c["words"], c
        assert ("file" in c) != ("generate" in c), c


@pytest.mark.parametrize("c", CASES, ids=[case_id(c) for c in CASES])
def test_loader_refuses_with_one_line(c: dict[str, Any], tmp_path: Path) -> None:
    p = materialize(c, tmp_path)
    with pytest.raises(InputError) as ei:
        load(c, p)
    msg = str(ei.value)
    assert "\n" not in msg and len(msg) < 400, msg
    assert msg.startswith(str(p)), msg  # names the file
    for w in c["words"]:
        assert w in msg, (w, msg)


def _run(args: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "harpia", *args], capture_output=True, text=True, timeout=120)


def _assert_clean(r: subprocess.CompletedProcess[str], c: dict[str, Any]) -> None:
    what = case_id(c)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, (what, r.returncode, r.stderr[-2000:])
    assert "Traceback" not in r.stderr, (what, r.stderr[-2000:])
    assert len(lines) == 1, (what, r.stderr[-2000:])
    for w in c["words"]:
        assert w in lines[0], (what, w, lines[0])


@pytest.mark.integration  # `python -m harpia` processes
def test_map_check_cli_refuses_every_map_case(tmp_path: Path) -> None:
    cases = [(c, materialize(c, tmp_path)) for c in CASES if c["kind"] == "map"]
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(lambda cp: _run(["map", "check", str(cp[1])]), cases))
    for (c, _), r in zip(cases, results, strict=True):
        _assert_clean(r, c)
        assert r.stdout == ""


# `harpia plan` imports the task planner (~2 s a process) before it reads its input, so only a
# few cases go through it; `harpia run` below takes every mission and profile case.
PLAN_SAMPLE = ["mission_unknown_region.json", "mission_non_utf8.json", "profile_inf.toml"]


@pytest.mark.integration  # `python -m harpia` processes
def test_plan_cli_refuses_mission_and_profile_cases(tmp_path: Path) -> None:
    by_file = {c.get("file"): c for c in CASES}
    jobs = []
    for f in PLAN_SAMPLE:
        c = by_file[f]
        jobs.append((c, _cli_args(c, materialize(c, tmp_path), "plan")))
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(lambda j: _run(j[1]), jobs))
    for (c, _), r in zip(jobs, results, strict=True):
        _assert_clean(r, c)


@pytest.mark.integration  # `python -m harpia` processes
def test_up_cli_refuses_every_config_case(tmp_path: Path) -> None:
    cases = [(c, materialize(c, tmp_path)) for c in CASES if c["kind"] == "config"]
    for c, p in cases:
        # Only a config the loader refuses goes to a real `harpia up`: an accepted one would start a mesh.
        with pytest.raises(InputError):
            load(c, p)
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(lambda cp: _run(["up", "--config", str(cp[1])]), cases))
    for (c, _), r in zip(cases, results, strict=True):
        _assert_clean(r, c)


def _cli_args(c: dict[str, Any], p: Path, cmd: str) -> list[str]:
    """`harpia run|plan` arguments that put the case's file in its place (a good mission otherwise)."""
    if c["kind"] == "mission":
        args = [cmd, "--map", c.get("map", "farm"), "--mission", str(p)]
        return args + (["--drone", str(CORPUS / c["profile"])] if "profile" in c else [])
    return [cmd, "--map", "farm", "--mission", str(GOOD_MISSION), "--drone", str(p)]


def test_run_cli_refuses_every_mission_and_profile_case(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # The `harpia` entry point's main() in this process (a process per case costs too much CPU on
    # a shared 2-core machine); test_plan_cli_... above runs real processes on a sample.
    from harpia.cli import main

    for c in CASES:
        if c["kind"] not in ("mission", "profile"):
            continue
        p = materialize(c, tmp_path)
        # Only input the loaders refuse goes to `harpia run`: accepted input would fly a mission.
        with pytest.raises(InputError):
            load(c, p)
        rc = main([*_cli_args(c, p, "run"), "--out", str(tmp_path / "runs"), "--timeout", "5"])
        out = capsys.readouterr()
        _assert_clean(subprocess.CompletedProcess([], rc, out.out, out.err), c)
    assert not (tmp_path / "runs").exists()  # refused before anything started
