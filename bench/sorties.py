"""Sorties benchmark (issue 17): every region plannable, missions flown with sorties, plan time.

    python -m harpia.bench.sorties [--out docs/bench/sorties.md] [--quick] [--seeds N]
        [--parts 1,2,3] [--repeats N] [--runs-dir DIR] [--timeout S]

Part 1 plans every region of every shipped map alone, for a survey (take_image) and a spray
(pulverize, agent A), from and back to the base nearest the region (route length of the
distance table), at health 1.0, with the real planner in this process (the problem is built as
`harpia plan` builds it: distance table, the goal's pattern costs, `problem_from_mission`, then
`runtime.solve`). Part 2 flies missions over the whole mesh (`harpia run`'s own code: every
service a process) at health 1.0/0.7/0.5/0.3 with `--assumed-health 1.0`, so that the system
must find a weaker battery in flight: the paper's Table 3 scenarios (bench/table3.py's list,
seeds and generator) with goals drawn from ALL the map's regions, the 6-goal campus mission
(tests/missions/campus_6goals.json) and a 6-goal farm mission (FARM6). A dropped goal is then
planned alone, from the mission's start to its end on a full battery, at the run's real health: if
that plan exists, a split into sorties makes it feasible and the drop counts against the target.
Part 3 times the planning of 6-goal farm missions with at least one goal split into sorties, in
fresh `harpia plan` processes and warm in this one.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import numpy as np
from harpia.bench.report import REPO, header
from harpia.schemas.drone import DroneProfile
from harpia.schemas.geo import FarmMap, resolve_map
from harpia.schemas.planning import Distance, Plan, PlanningProblem, RegionCost
from harpia.services.mesh.outpaths import atomic_write_text, parse_check

MAPS = ("farm", "campus", "campus_field")
HEALTHS = (1.0, 0.7, 0.5, 0.3)
COVERAGE_MIN_PCT = 99.0
BATTERY_MIN_PCT = 5.0
PLAN_TARGET_S = 0.5
PLAN_CAP_S = 30.0
SUBPROCESS_TIMEOUT_S = 120.0
SLOW_S = 3.0  # part 3: a mission whose first warm solve takes longer is timed once warm, once fresh
PLAN_MISSIONS = 5  # part 3: 6-goal farm missions drawn (plus FARM6)

# The 6-goal farm mission of part 2: two large field surveys split into sorties (region_1: 69 ha,
# region_3: 138 ha), a spray that needs two tank loads (region_9) and one that does not (region_8),
# two small surveys.
FARM6: dict[str, Any] = {
    "name": "farm6-sorties",
    "start": "base_2",
    "end": "base_2",
    "goals": [
        {"action": "take_image", "region": "region_1"},
        {"action": "take_image", "region": "region_3"},
        {"action": "pulverize", "region": "region_9", "agent": "A"},
        {"action": "pulverize", "region": "region_8", "agent": "A"},
        {"action": "take_image", "region": "region_10"},
        {"action": "take_image", "region": "region_12"},
    ],
}


# --- planning one goal alone ----------------------------------------------------------------


@dataclass(frozen=True)
class MapTables:
    fmap: FarmMap
    profile: DroneProfile
    dists: list[Distance]
    cover: list[RegionCost]
    d: dict[tuple[str, str], float]


@cache
def tables(map_name: str) -> MapTables:
    from harpia.services.paths.table import distance_table

    fmap = resolve_map(map_name)
    prof = DroneProfile()
    dists, cover = distance_table(fmap, prof)
    d: dict[tuple[str, str], float] = {}
    for x in dists:
        d[x.a, x.b] = x.m
        d.setdefault((x.b, x.a), x.m)
    return MapTables(fmap, prof, dists, cover, d)


def nearest_base(bases: Iterable[str], region: str, d: dict[tuple[str, str], float]) -> str:
    """The base with the shortest route to the region (ties: the first name in order)."""
    return min(sorted(bases), key=lambda b: (d.get((b, region), float("inf")), b))


def build(map_name: str, mission: dict[str, Any], health: float) -> PlanningProblem:
    """The problem `harpia plan` would build for this mission (cli/commands/plan.py)."""
    from harpia.schemas.missionfile import parse_mission
    from harpia.schemas.routing.collision import collision_model
    from harpia.schemas.sensors import mission_patterns
    from harpia.services.paths import patterns
    from harpia.services.paths.table import MARGIN_M
    from harpia.services.planning.problem import problem_from_mission

    t = tables(map_name)
    spec = parse_mission(mission, t.fmap, t.profile, mission["name"])
    pats = patterns.costs(t.fmap, t.profile, collision_model(t.fmap, MARGIN_M), mission_patterns(spec))
    return problem_from_mission(t.fmap, t.profile, spec, health, t.dists, t.cover, patterns=pats)


def goal_dict(action: str, region: str, agent: str = "") -> dict[str, Any]:
    g: dict[str, Any] = {"action": action, "region": region}
    if agent:
        g["agent"] = agent
    return g


def alone_mission(region: str, goal: dict[str, Any], base: str) -> dict[str, Any]:
    return {"name": f"alone-{goal['action']}-{region}", "start": base, "end": base, "goals": [goal]}


@dataclass
class Alone:
    map_name: str
    region: str
    area_ha: float
    action: str
    base: str
    health: float
    feasible: bool
    reason: str = ""
    sorties: int = 0
    recharges: int = 0
    refills: int = 0
    makespan_s: float = 0.0
    build_s: float = 0.0
    plan_s: float = 0.0


def plan_alone(map_name: str, goal: dict[str, Any], health: float = 1.0, ends: tuple[str, str] | None = None) -> Alone:
    """The goal planned alone on a full battery, from and back to the base nearest its region,
    or from ends[0] to ends[1] (a flown mission's start and end)."""
    from harpia.services.planning.runtime import solve

    t = tables(map_name)
    region = str(goal["region"])
    base = nearest_base(t.fmap.bases, region, t.d)
    area = t.fmap.regions[region].area / 1e4
    mission = alone_mission(region, goal, base)
    if ends is not None:
        base = ends[0]
        mission.update(start=ends[0], end=ends[1])
    t0 = time.perf_counter()
    problem = build(map_name, mission, health)
    build_s = time.perf_counter() - t0
    reply = solve(problem, "auto", PLAN_CAP_S)
    out = Alone(map_name, region, area, str(goal["action"]), base, health, isinstance(reply, Plan), build_s=build_s)
    out.plan_s = reply.wall_plan_time_s
    if isinstance(reply, Plan):
        out.sorties = max(1, len(reply.chunks))
        out.recharges = sum(a.name == "recharge_battery" for a in reply.actions)
        out.refills = sum(a.name == "recharge_input" for a in reply.actions)
        out.makespan_s = reply.makespan_s
    else:
        out.reason = f"{reply.kind}: {reply.reason}"
    return out


def part1(maps: Sequence[str]) -> list[Alone]:
    rows = []
    for m in maps:
        for r in sorted(tables(m).fmap.regions, key=_region_order):
            for g in (goal_dict("take_image", r), goal_dict("pulverize", r, "A")):
                a = plan_alone(m, g)
                rows.append(a)
                say(
                    f"part 1 {m} {r} {a.action}: {'ok' if a.feasible else 'REFUSED'} sorties {a.sorties} "
                    f"plan {a.plan_s:.3f} s {a.reason}"
                )
    return rows


def _region_order(name: str) -> tuple[int, str]:
    tail = name.rsplit("_", 1)[-1]
    return (int(tail), name) if tail.isdigit() else (1 << 30, name)


# --- missions flown ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Flight:
    label: str
    map_name: str
    health: float
    seed: int
    mission: dict[str, Any]


def all_regions(map_name: str) -> list[str]:
    return sorted(resolve_map(map_name).regions)


def table3_flights(seeds: int, goal_counts: Sequence[int] = (2, 4, 6)) -> list[Flight]:
    """bench/table3.py's scenarios and generator, goals drawn from every region of the map."""
    from harpia.bench.table3 import mission_for, scenarios

    out = []
    for sc in scenarios():
        if sc.goals not in goal_counts:
            continue
        regions = all_regions(sc.map)
        for seed in range(seeds):
            mission = mission_for(sc, seed, regions)
            out.append(Flight(f"table3 {sc.map} g{sc.goals}", sc.map, sc.health / 100, seed, mission))
    return out


def six_goal_flights() -> list[Flight]:
    with open(REPO / "tests" / "missions" / "campus_6goals.json") as f:
        campus6: dict[str, Any] = json.load(f)
    out = []
    for h in HEALTHS:
        out.append(Flight("campus 6 goals", "campus", h, 0, campus6))
        out.append(Flight("farm 6 goals (FARM6)", "farm", h, 0, FARM6))
    return out


@dataclass
class Flown:
    flight: Flight
    summary: dict[str, Any] = field(default_factory=dict)
    error: str = ""
    # dropped goal -> the plan of it alone at the real health ("" when that plan exists)
    dropped_alone: list[tuple[str, Alone]] = field(default_factory=list)


def fly(fl: Flight, runs_dir: str, timeout: float) -> Flown:
    from harpia.bench.table3 import Scenario
    from harpia.bench.table3 import fly as t3fly

    sc = Scenario(round(fl.health * 100), fl.map_name, len(fl.mission["goals"]))
    try:
        s = t3fly(sc, fl.seed, fl.mission, runs_dir, timeout, extra=["--assumed-health", "1.0"])
    except Exception as e:  # a mesh that did not answer, a refused mission: reported as such
        return Flown(fl, error=f"{type(e).__name__}: {e}")
    out = Flown(fl, s)
    for d in s.get("dropped_goals", []):
        g = d["goal"]
        ends = (str(fl.mission["start"]), str(fl.mission["end"]))
        out.dropped_alone.append((goal_text(g), plan_alone(fl.map_name, g, fl.health, ends)))
    return out


def goal_text(g: dict[str, Any]) -> str:
    return f"{g['action']} {g['region']}" + (f" {g['agent']}" if g.get("agent") else "")


@dataclass(frozen=True)
class Checks:
    """The issue's targets on one flown mission's summary."""

    coverage_min_pct: float | None  # over achieved goals
    coverage_ok: bool
    battery_ok: bool
    nfz_ok: bool
    wrongly_dropped: int  # dropped for the battery although the goal alone is feasible at the real health
    short_dropped: int  # flown, but dropped because the proof of coverage stayed under 99 %


def coverage_short(reason: str) -> bool:
    """A drop because the flown pattern's proof of coverage stayed under the threshold
    (mission/covering.py's reason: "... covered 98.6 % < 99 %")."""
    return " covered " in f" {reason}" and "% <" in reason


def checks(summary: dict[str, Any], alone_feasible: Sequence[bool]) -> Checks:
    """alone_feasible: per dropped goal (summary order), whether it is feasible planned alone."""
    cov = [float(g["covered_pct"]) for g in summary.get("goals", []) if g.get("achieved")]
    cmin = min(cov) if cov else None
    short = [coverage_short(str(d.get("reason", ""))) for d in summary.get("dropped_goals", [])]
    return Checks(
        coverage_min_pct=cmin,
        coverage_ok=cmin is None or cmin >= COVERAGE_MIN_PCT,
        battery_ok=float(summary.get("battery_min_pct", 0.0)) >= BATTERY_MIN_PCT,
        nfz_ok=int(summary.get("nfz_violations", 1)) == 0,
        wrongly_dropped=sum(bool(x) and not sh for x, sh in zip(alone_feasible, short, strict=False)),
        short_dropped=sum(short),
    )


def part2(flights: Sequence[Flight], runs_dir: str, timeout: float) -> list[Flown]:
    out = []
    for fl in flights:
        r = fly(fl, runs_dir, timeout)
        s = r.summary
        say(
            f"part 2 {fl.label} h{fl.health:g} s{fl.seed}: "
            + (r.error or f"{s['status']} {s['goals_achieved']}/{s['goals_total']} wall {s['wall_time_s']:.1f} s")
        )
        out.append(r)
    return out


# --- planning time ----------------------------------------------------------------------------


def farm_goal_pool() -> list[dict[str, Any]]:
    regions = sorted(resolve_map("farm").regions, key=_region_order)
    return [g for r in regions for g in (goal_dict("take_image", r), goal_dict("pulverize", r, "A"))]


def draw_six(pool: Sequence[dict[str, Any]], split: set[str], bases: Iterable[str], n: int) -> list[dict[str, Any]]:
    """n 6-goal missions, each with at least one goal in `split` (goal_text), drawn with
    default_rng([seed, 6]) for seed = 0, 1, ... (draws without a split goal are skipped;
    at most 50 n draws)."""
    out: list[dict[str, Any]] = []
    bs = sorted(bases)
    for seed in range(50 * n):
        if len(out) == n:
            break
        rng = np.random.default_rng([seed, 6])
        pick = sorted(int(k) for k in rng.choice(len(pool), size=6, replace=False))
        goals = [pool[k] for k in pick]
        if not any(goal_text(g) in split for g in goals):
            continue
        base = bs[int(rng.integers(len(bs)))]
        out.append({"name": f"plan6-s{seed}", "start": base, "end": base, "goals": goals})
    return out


@dataclass
class Timing:
    mission: dict[str, Any]
    split_goals: list[str]
    chunks: int
    feasible: bool
    warm_s: list[float]
    fresh_s: list[float]  # the solve inside each fresh process (its plan_time_s)
    fresh_proc_s: list[float]  # the whole `harpia plan` process
    note: str = ""


def time_warm(mission: dict[str, Any], repeats: int) -> tuple[bool, int, list[float], str]:
    """Solves of the mission in this process after the warm-up problem; one only when the first
    takes longer than SLOW_S (the run's time budget)."""
    from harpia.services.planning.runtime import solve
    from harpia.services.planning.warmup import warmup_problem

    solve(warmup_problem(), "auto", PLAN_CAP_S)  # as the planning service does before going live
    problem = build("farm", mission, 1.0)
    out: list[float] = []
    ok, chunks, note = False, 0, ""
    for _ in range(repeats):
        if out and out[0] > SLOW_S:
            break
        r = solve(problem, "auto", PLAN_CAP_S)
        out.append(r.wall_plan_time_s)
        ok = isinstance(r, Plan)
        chunks = len(r.chunks) if isinstance(r, Plan) else 0
        note = r.planner if isinstance(r, Plan) else f"{r.kind}: {r.reason}"
    return ok, chunks, out, note


def time_fresh(mission: dict[str, Any], repeats: int) -> tuple[list[float], list[float], str]:
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump(mission, f)
        path = f.name
    inner: list[float] = []
    whole: list[float] = []
    err = ""
    try:
        cmd = [sys.executable, "-m", "harpia.cli", "plan", "--map", "farm", "--mission", path, "--json"]
        for _ in range(repeats):
            t0 = time.perf_counter()
            try:
                p = subprocess.run(cmd, capture_output=True, text=True, timeout=SUBPROCESS_TIMEOUT_S, check=False)
            except subprocess.TimeoutExpired:  # run() kills the child on timeout
                err = f"timeout after {SUBPROCESS_TIMEOUT_S:g} s"
                continue
            whole.append(time.perf_counter() - t0)
            if p.returncode != 0:
                err = f"exit {p.returncode}: {p.stderr.strip()[-200:]}"
                continue
            inner.append(float(json.loads(p.stdout)["plan_time_s"]))
    finally:
        os.unlink(path)
    return inner, whole, err


def part3(split: set[str], n_missions: int, repeats: int) -> list[Timing]:
    missions = [FARM6, *draw_six(farm_goal_pool(), split, tables("farm").fmap.bases, n_missions)]
    out = []
    for m in missions:
        ok, chunks, warm, note = time_warm(m, repeats)
        fresh, whole, err = time_fresh(m, len(warm))
        sg = [goal_text(g) for g in m["goals"] if goal_text(g) in split]
        out.append(Timing(m, sg, chunks, ok, warm, fresh, whole, err or note))
        say(
            f"part 3 {m['name']}: chunks {chunks} warm median {_med(warm):.3f} s "
            f"fresh median {_med(fresh):.3f} s {note}"
        )
    return out


def _med(xs: Sequence[float]) -> float:
    return statistics.median(xs) if xs else float("nan")


# --- the report -------------------------------------------------------------------------------


def mark(ok: bool) -> str:
    return "PASS" if ok else "MISSED"


def _cell(s: str) -> str:
    return s.replace("|", "/").replace("\n", " ")


def report_part1(rows: list[Alone]) -> list[str]:
    refused = [r for r in rows if not r.feasible]
    split = [r for r in rows if r.feasible and r.sorties > 1]
    lines = [
        "## 1. Every region planned alone (health 1.0, from and back to the nearest base)",
        "",
        f"- goals planned: {len(rows)} ({len({(r.map_name, r.region) for r in rows})} regions x survey, spray A); "
        f"refused: **{len(refused)}** (target 0: {mark(not refused)}); split into sorties: {len(split)}",
        f"- plan time (solve) median {_med([r.plan_s for r in rows]):.3f} s, "
        f"max {max((r.plan_s for r in rows), default=0.0):.3f} s; problem build (patterns) max "
        f"{max((r.build_s for r in rows), default=0.0):.3f} s",
        "",
        "| map | region | area (ha) | task | base | feasible | sorties | recharges | refills | makespan (s) "
        "| build (s) | plan (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        feas = "yes" if r.feasible else f"no: {_cell(r.reason)}"
        lines.append(
            f"| {r.map_name} | {r.region} | {r.area_ha:.1f} | {r.action} | {r.base} | {feas} | {r.sorties} | "
            f"{r.recharges} | {r.refills} | {r.makespan_s:.0f} | {r.build_s:.3f} | {r.plan_s:.3f} |"
        )
    return [*lines, ""]


def _drop_class(reason: str, feasible_alone: bool) -> str:
    if coverage_short(reason):
        return "COVERAGE SHORT"
    return "FEASIBLE alone" if feasible_alone else "infeasible alone"


def report_part2(flown: list[Flown], subset: str) -> list[str]:
    ok_runs = [f for f in flown if not f.error]
    cs = [checks(f.summary, [a.feasible for _, a in f.dropped_alone]) for f in ok_runs]
    covs = [c.coverage_min_pct for c in cs if c.coverage_min_pct is not None]
    bmin = min((float(f.summary["battery_min_pct"]) for f in ok_runs), default=float("nan"))
    nfz = sum(int(f.summary["nfz_violations"]) for f in ok_runs)
    dropped = sum(len(f.dropped_alone) for f in ok_runs)
    wrong = sum(c.wrongly_dropped for c in cs)
    short = sum(c.short_dropped for c in cs)
    achieved = sum(int(f.summary["goals_achieved"]) for f in ok_runs)
    total = sum(int(f.summary["goals_total"]) for f in ok_runs)
    statuses: dict[str, int] = {}
    for f in flown:
        k = "error" if f.error else str(f.summary["status"])
        statuses[k] = statuses.get(k, 0) + 1
    lines = [
        "## 2. Missions flown over the mesh (`--health H --assumed-health 1.0`)",
        "",
        f"Subset: {subset}. Table 3 goals: bench/table3.py's `mission_for` (take_image goals, seeded by "
        "seed, health, goal count and map) over every region of the map, not only those one battery covers. "
        "A dropped goal is planned alone (the mission's start and end, a full battery, the run's real health); "
        "if that plan exists the drop counts as *wrong* (a split into sorties makes it feasible). "
        "The reason shown is the summary's `dropped_goals[].reason`.",
        "",
        f"- missions: {len(flown)} (" + ", ".join(f"{k} {v}" for k, v in sorted(statuses.items())) + ")",
        f"- goals achieved {achieved}/{total}; dropped {dropped}: flown but under 99 % coverage **{short}** "
        f"(target 0: {mark(short == 0)}); dropped for the battery {dropped - short}, of which feasible alone "
        f"at the real health **{wrong}** (target 0: {mark(wrong == 0)})",
        f"- lowest coverage of an achieved goal: {min(covs):.2f} % (target >= 99 %: "
        f"{mark(all(c.coverage_ok for c in cs))})"
        if covs
        else "- no goal achieved",
        f"- lowest battery in flight: {bmin:.1f} % (target >= 5 %: {mark(all(c.battery_ok for c in cs))})",
        f"- no-fly-zone violations: {nfz} (target 0: {mark(nfz == 0)})",
        f"- runs that failed to give a summary: {len(flown) - len(ok_runs)} (target 0: "
        f"{mark(len(ok_runs) == len(flown))})",
        "",
        "| mission | health | seed | status | goals | dropped (reason; planned alone at this health) | coverage min % "
        "| sorties | battery min % | NFZ | mission (min) | wall (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for f, c in zip(ok_runs, cs, strict=True):
        s = f.summary
        drops = "; ".join(
            f"{g}: {_cell(d['reason'])} ({_drop_class(d['reason'], a.feasible)})"
            for (g, a), d in zip(f.dropped_alone, s["dropped_goals"], strict=True)
        )
        sorties = sum(int(g.get("sorties", 0)) for g in s.get("goals", []))
        cov = "-" if c.coverage_min_pct is None else f"{c.coverage_min_pct:.2f}"
        lines.append(
            f"| {f.flight.label} | {f.flight.health:g} | {f.flight.seed} | {s['status']} | "
            f"{s['goals_achieved']}/{s['goals_total']} | {drops or '-'} | {cov} | {sorties} | "
            f"{float(s['battery_min_pct']):.1f} | {s['nfz_violations']} | {float(s['mission_time_s']) / 60:.1f} | "
            f"{float(s['wall_time_s']):.1f} |"
        )
    for f in flown:
        if f.error:
            lines.append(
                f"| {f.flight.label} | {f.flight.health:g} | {f.flight.seed} | error: {_cell(f.error[:200])} "
                "| - | - | - | - | - | - | - | - |"
            )
    lines += ["", "Goals of each mission:", ""]
    seen: set[str] = set()
    for f in flown:
        name = str(f.flight.mission["name"])
        if name in seen:
            continue
        seen.add(name)
        gs = ", ".join(goal_text(g) for g in f.flight.mission["goals"])
        lines.append(f"- `{name}` ({f.flight.map_name}, {f.flight.mission['start']}): {gs}")
    return [*lines, ""]


def report_part3(ts: list[Timing], repeats: int) -> list[str]:
    full = [t for t in ts if len(t.warm_s) >= repeats and len(t.fresh_s) >= repeats]
    met = [t for t in full if max([*t.warm_s, *t.fresh_s]) <= PLAN_TARGET_S]
    warm = [x for t in full for x in t.warm_s]
    fresh = [x for t in full for x in t.fresh_s]
    lines = [
        "## 3. Planning time of 6-goal farm missions with sorties",
        "",
        f"FARM6 and {len(ts) - 1} missions drawn from the farm's 24 goals (survey and spray A per region) "
        "with `default_rng([seed, 6])`, kept when at least one goal is split into sorties when planned alone "
        f"(part 1), start = end = a seeded base. {repeats} repeats each, except a mission whose first warm "
        f"solve takes more than {SLOW_S:g} s: timed once warm and once fresh (the run's time budget). "
        "*Warm*: `runtime.solve` in this process after the planning service's warm-up problem "
        "(wall_plan_time_s). *Fresh*: one `python -m harpia.cli plan --json` process per repeat, its "
        "`plan_time_s` (the solve inside it) and the whole process's wall time. Problem building (distance "
        "table, patterns: the goals and paths services' work in a mission) is in neither plan time.",
        "",
        f"- missions with every solve <= {PLAN_TARGET_S} s (warm and fresh, {repeats} repeats each): "
        f"**{len(met)} / {len(ts)}** (target: all; {mark(len(met) == len(ts))})",
        f"- over the {len(full)} missions timed {repeats} times: warm median {_med(warm):.3f} s, max "
        f"{max(warm, default=float('nan')):.3f} s; fresh median {_med(fresh):.3f} s, max "
        f"{max(fresh, default=float('nan')):.3f} s",
        f"- timed once (first solve > {SLOW_S:g} s): "
        + (
            ", ".join(f"{t.mission['name']} ({t.chunks} chunks, {t.warm_s[0]:.1f} s)" for t in ts if t not in full)
            or "none"
        ),
        "",
        "| mission | goals split alone | chunks in plan | plan | solves | warm median / max (s) "
        "| fresh median / max (s) | fresh process median (s) | <= 0.5 s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for t in ts:
        worst = max([*t.warm_s, *t.fresh_s], default=float("inf"))
        lines.append(
            f"| {t.mission['name']} | {', '.join(t.split_goals)} | {t.chunks} | "
            f"{'valid' if t.feasible else 'none'} ({_cell(t.note)}) | {len(t.warm_s)} + {len(t.fresh_s)} | "
            f"{_med(t.warm_s):.3f} / {max(t.warm_s, default=float('nan')):.3f} | "
            f"{_med(t.fresh_s):.3f} / {max(t.fresh_s, default=float('nan')):.3f} | "
            f"{_med(t.fresh_proc_s):.2f} | {mark(worst <= PLAN_TARGET_S)} |"
        )
    lines += ["", "Goals of each mission:", ""]
    for t in ts:
        gs = ", ".join(goal_text(g) for g in t.mission["goals"])
        lines.append(f"- `{t.mission['name']}` ({t.mission['start']}): {gs}")
    return [*lines, ""]


def say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m harpia.bench.sorties")
    ap.add_argument("--out", default="docs/bench/sorties.md")
    ap.add_argument(
        "--quick", action="store_true", help="part 2: Table 3 on the farm and the 6-goal missions; part 3: 2 draws"
    )
    ap.add_argument("--seeds", type=int, default=1, help="seeds per Table 3 scenario (part 2)")
    ap.add_argument("--parts", default="1,2,3", help="which parts to run, e.g. 1,3")
    ap.add_argument("--repeats", type=int, default=5, help="part 3: repeats per mission")
    ap.add_argument("--runs-dir", default=os.path.join(tempfile.gettempdir(), "harpia-sorties"))
    ap.add_argument("--timeout", type=float, default=300.0, help="wall-clock limit of one mission (s)")
    args = ap.parse_args(argv)
    parts = {p.strip() for p in args.parts.split(",") if p.strip()}
    if not parts <= {"1", "2", "3"} or not parts:
        ap.error(f"--parts {args.parts!r}: a list of 1, 2, 3")
    if args.seeds < 1 or args.repeats < 1:
        ap.error("--seeds and --repeats must be >= 1")
    parse_check(ap, args, files=["--out"], dirs=["--runs-dir"])
    t0 = time.monotonic()
    argv_shown = ["python", "-m", "harpia.bench.sorties", *(sys.argv[1:] if argv is None else argv)]
    body: list[str] = []
    rows: list[Alone] = []
    if "1" in parts or "3" in parts:
        rows = part1(MAPS if "1" in parts else ("farm",))
    if "1" in parts:
        body += report_part1(rows)
    if "2" in parts:
        if args.quick:
            flights = [*(f for f in table3_flights(1) if f.map_name == "farm"), *six_goal_flights()]
            subset = (
                "--quick: the 9 Table 3 farm scenarios (seed 0; the campus ones left out) "
                "and the 6-goal campus and FARM6 missions at the 4 healths, seed 0"
            )
        else:
            flights = [*table3_flights(args.seeds), *six_goal_flights()]
            subset = (
                f"all 21 Table 3 scenarios x {args.seeds} seed(s) (seeds 0..{args.seeds - 1}), "
                "and the 6-goal campus and FARM6 missions at the 4 healths, seed 0"
            )
        body += report_part2(part2(flights, args.runs_dir, args.timeout), subset)
    if "3" in parts:
        split = {f"{r.action} {r.region}" + (" A" if r.action == "pulverize" else "") for r in rows if r.sorties > 1}
        n = 2 if args.quick else PLAN_MISSIONS
        body += report_part3(part3(split, n, args.repeats), args.repeats)
    wall = time.monotonic() - t0
    lines = [
        header("Sorties: every region, missions with sorties, planning time (issue 17)", argv_shown),
        f"Parts run: {', '.join(sorted(parts))}; {wall / 60:.1f} min wall. Drone: the embedded default profile. "
        "Analysis (hand-written, not regenerated): [sorties-analysis.md](sorties-analysis.md).",
        "",
        *body,
    ]
    atomic_write_text("--out", args.out, "\n".join(lines))
    say(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
