"""The paths core on the in-memory bus path: requests in, replies out; and the CLI."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import jsonschema
import pytest
from harpia.commands.path import main as cli_main
from harpia.schemas.base import GeoPoint
from harpia.schemas.drone import DEFAULT_PROFILE
from harpia.schemas.geo import resolve_map
from harpia.schemas.paths import (
    CoverageReply,
    CoverageRequest,
    DistanceReply,
    DistanceRequest,
    RouteReply,
    RouteRequest,
)
from harpia.schemas.topics import decode, encode, topic
from harpia.services.paths.core import make_core
from harpia.services.paths.selector_file import load_selector

CONTRACT = Path(__file__).parent.parent / "fixtures" / "contracts" / "path-output.schema.json"


@pytest.fixture(scope="module")
def core():  # type: ignore[no-untyped-def]
    fmap = resolve_map("campus")
    step, state = make_core(fmap, DEFAULT_PROFILE, 0, selector=load_selector())
    return fmap, step, state


def geo(fmap, name: str) -> GeoPoint:  # type: ignore[no-untyped-def]
    lon, lat = fmap.to_wgs84(*fmap.location(name))
    return GeoPoint(lon=lon, lat=lat)


def test_route_request(core) -> None:  # type: ignore[no-untyped-def]
    fmap, step, st = core
    req = RouteRequest(req_id=7, origin=geo(fmap, "base_1"), dest=geo(fmap, "region_3"), planner="visgraph")
    st2, out = step(st, "paths/request", req, 0.0)
    assert st2.answered == st.answered + 1 and len(out) == 1
    name, rep = out[0]
    assert name == "paths/reply" and isinstance(rep, RouteReply)
    assert rep.ok and rep.req_id == 7 and rep.planner == "visgraph"
    assert rep.waypoints[0] == req.origin and rep.waypoints[-1] == req.dest
    # The reply travels: it round-trips through the topic's decoder.
    assert decode(topic("paths/reply"), encode(rep)) == rep
    pts = [fmap.to_local(w.lon, w.lat) for w in rep.waypoints]
    assert rep.length_m == pytest.approx(sum(math.dist(a, b) for a, b in itertools.pairwise(pts)), abs=1e-3)


def test_auto_names_the_planner_used(core) -> None:  # type: ignore[no-untyped-def]
    fmap, step, st = core
    req = RouteRequest(req_id=1, origin=geo(fmap, "base_1"), dest=geo(fmap, "base_3"))
    _, [(_, rep)] = step(st, "paths/request", req, 0.0)
    assert rep.ok and rep.planner in ("visgraph", "rrt", "hga", "pfp")


def test_no_route_reasons(core) -> None:  # type: ignore[no-untyped-def]
    fmap, step, st = core
    z = fmap.nfz["cidade"].representative_point()
    inside = GeoPoint(*fmap.to_wgs84(z.x, z.y))
    far = GeoPoint(lon=-40.0, lat=-20.0)
    for o, d, why in (
        (inside, geo(fmap, "base_1"), "origin is inside no-fly zone cidade"),
        (geo(fmap, "base_1"), far, "destination is outside the boundary"),
    ):
        _, [(_, rep)] = step(st, "paths/request", RouteRequest(req_id=2, origin=o, dest=d, planner="visgraph"), 0.0)
        assert not rep.ok and why in rep.reason and rep.waypoints == []


def test_deterministic_payloads(core) -> None:  # type: ignore[no-untyped-def]
    fmap, step, st = core
    req = RouteRequest(req_id=3, origin=geo(fmap, "base_2"), dest=geo(fmap, "region_5"), seed=42)
    a = step(st, "paths/request", req, 0.0)[1][0][1]
    b = step(st, "paths/request", req, 0.0)[1][0][1]
    # The core reads no clock: wall_time_s is the shell's to fill.
    assert a == b and a.wall_time_s == 0.0


def test_the_shell_times_the_step_and_hands_the_core_its_selector(core) -> None:  # type: ignore[no-untyped-def]
    from harpia.services.mesh.shell import ServiceContext, common_parser
    from harpia.services.paths.service import build
    from msgspec.structs import replace

    fmap, step, st = core
    shell_step, shell_st = build(ServiceContext(common_parser("test").parse_args(["--map", "campus"])))
    assert shell_st.selector is not None and shell_st.selector.classes == st.selector.classes
    req = RouteRequest(req_id=3, origin=geo(fmap, "base_2"), dest=geo(fmap, "region_5"), seed=42)
    timed = shell_step(shell_st, "paths/request", req, 0.0)[1][0][1]
    bare = step(st, "paths/request", req, 0.0)[1][0][1]
    assert timed.wall_time_s > 0.0 and replace(timed, wall_time_s=0.0) == bare


def test_coverage_and_distances(core) -> None:  # type: ignore[no-untyped-def]
    fmap, step, st = core
    _, [(_, rep)] = step(st, "paths/request", CoverageRequest(req_id=4, region="region_1", task="spray"), 0.0)
    assert isinstance(rep, CoverageReply) and rep.ok and rep.length_m > 1000
    _, [(_, bad)] = step(st, "paths/request", CoverageRequest(req_id=5, region="nope", task="spray"), 0.0)
    assert not bad.ok and "nope" in bad.reason
    here = geo(fmap, "base_1")
    req = DistanceRequest(req_id=6, names=["base_1", "region_2"], extra=[here])
    _, [(_, d)] = step(st, "paths/request", req, 0.0)
    assert isinstance(d, DistanceReply) and d.ok
    pairs = {(x.a, x.b) for x in d.distances}
    names = ("base_1", "region_2", "here_0")
    assert pairs == {(a, b) for a in names for b in names if a != b}
    assert [c.region for c in d.coverage] == ["region_2"]
    _, [(_, d2)] = step(st, "paths/request", DistanceRequest(req_id=8, names=["atlantis"]), 0.0)
    assert not d2.ok and "atlantis" in d2.reason


def test_other_topics_ignored(core) -> None:  # type: ignore[no-untyped-def]
    _, step, st = core
    assert step(st, "paths/reply", object(), 0.0) == (st, [])


def test_cli_json_validates(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main(["--map", "campus", "--from", "base_1", "--to", "region_3", "--planner", "visgraph", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    jsonschema.validate(out, json.loads(CONTRACT.read_text()))
    assert out["planner"] == "visgraph" and out["time_s"] == pytest.approx(out["length_m"] / 3.5, abs=0.01)
    fmap = resolve_map("campus")
    lon, lat = fmap.to_wgs84(*fmap.location("base_2"))
    assert cli_main(["--map", "campus", f"--from={lon},{lat}", "--to", "base_1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["waypoints"][0] == pytest.approx([lon, lat])
    assert cli_main(["--map", "campus", "--coverage", "region_2", "--task", "spray", "--json"]) == 0
    jsonschema.validate(json.loads(capsys.readouterr().out), json.loads(CONTRACT.read_text()))


@pytest.mark.parametrize(
    ("argv", "code", "text"),
    [
        (["--map", "campus", "--from", "base_1", "--to", "atlantis"], 2, "atlantis"),
        (["--map", "campus", "--from", "base_1"], 2, "--to"),
        (["--map", "campus", "--from=1,2,3", "--to", "base_1"], 2, "lon,lat"),
        (["--map", "nomap", "--from", "base_1", "--to", "base_2"], 2, "nomap"),
        (["--map", "campus", "--from=-40.0,-20.0", "--to", "base_1"], 3, "outside the boundary"),
        (["--map", "campus", "--coverage", "nope"], 2, "nope"),
    ],
)
def test_cli_exit_codes(argv: list[str], code: int, text: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main(argv) == code
    err = capsys.readouterr().err
    assert text in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
