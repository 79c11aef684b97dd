"""Planner benchmark: plan time and makespan per engine on the shipped farm and campus maps.

    python -m harpia.bench.planning [--out docs/bench/planning.md] [--tamer-cap S]
        [--kairos-cap S] [--no-external] [--repeats N]

Goals are chosen reproducibly among the goals *feasible* at each health (the feasibility
pre-check: from the best base with a full battery the drone can fly there, do it and reach
the nearest base with the reserve, from a base reachable from the start): the candidate list
is every take_image and pulverize goal of the map (agent A on odd-numbered regions, B on
even), in map order, filtered, then `numpy.random.default_rng(1000 * n + round(100 * health))`
picks n of them. A cell with fewer
feasible goals than n is reported as such. The fast engine runs every cell (median of
--repeats runs); TAMER (hard cap) and Kairos anytime run a shorter grid, side by side.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from harpia.bench.report import header
from harpia.schemas.drone import DroneProfile
from harpia.schemas.geo import resolve_map
from harpia.schemas.goals import Goal, MissionSpec
from harpia.schemas.planning import Plan, PlanningProblem
from harpia.services.mesh.outpaths import atomic_write_text, parse_check
from harpia.services.paths.table import distance_table
from harpia.services.planning.feasibility import need_pct, reachable_bases
from harpia.services.planning.problem import goal_task, instance, problem_from_mission
from harpia.services.planning.runtime import solve

MAPS = ("farm", "campus")
GOALS = (2, 4, 6, 8, 12)
HEALTHS = (1.0, 0.7, 0.5, 0.3)


@dataclass
class Cell:
    map_name: str
    n: int
    health: float
    engine: str
    ok: bool
    makespan_s: float
    plan_s: float
    cpu_s: float
    note: str = ""


def problem_for(map_name: str, n: int, health: float) -> tuple[PlanningProblem | None, int]:
    """The cell's problem (None when fewer than n goals are feasible) and the feasible count."""
    fmap = resolve_map(map_name)
    prof = DroneProfile()
    dists, cov = distance_table(fmap, prof)
    base = sorted(fmap.bases)[0]
    cands: list[Goal] = []
    for i, r in enumerate(fmap.regions):
        cands.append(Goal(action="take_image", region=r))
        cands.append(Goal(action="pulverize", region=r, agent="A" if i % 2 == 0 else "B"))
    probe = problem_from_mission(
        fmap, prof, MissionSpec(name="probe", start=base, end=base, goals=cands), health, dists, cov
    )
    inst = instance(probe)
    reach = reachable_bases(inst)
    feasible = [g for g in cands if need_pct(inst, goal_task(g, prof), reach)[0] <= 100.0]
    if len(feasible) < n:
        return None, len(feasible)
    rng = np.random.default_rng(1000 * n + round(100 * health))
    pick = sorted(int(k) for k in rng.choice(len(feasible), size=n, replace=False))
    goals = [feasible[k] for k in pick]
    end = reach[int(rng.integers(len(reach)))]
    spec = MissionSpec(name=f"bench-{map_name}-{n}-{health}", start=base, end=end, goals=goals)
    return problem_from_mission(fmap, prof, spec, health, dists, cov), len(feasible)


def run(p: PlanningProblem, engine: str, cap: float, repeats: int = 1) -> tuple[bool, float, float, float, str]:
    """(ok, makespan, median wall s, median CPU s of this process, note)."""
    times: list[float] = []
    cpus: list[float] = []
    r = None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        r = solve(p, engine, cap)
        times.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    assert r is not None
    wall, cpu = statistics.median(times), statistics.median(cpus)
    if isinstance(r, Plan):
        return True, r.makespan_s, wall, cpu, r.planner
    return False, 0.0, wall, cpu, f"{r.kind}: {r.reason}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m harpia.bench.planning")
    ap.add_argument("--out", default="docs/bench/planning.md")
    ap.add_argument("--tamer-cap", type=float, default=20.0)
    ap.add_argument("--kairos-cap", type=float, default=30.0)
    ap.add_argument("--no-external", action="store_true", help="fast engine only")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    parse_check(ap, args, files=["--out"])  # before the minutes of benchmark
    cells: list[Cell] = []
    feas: dict[tuple[str, float], int] = {}
    for m in MAPS:
        for h in HEALTHS:
            for n in GOALS:
                p, k = problem_for(m, n, h)
                feas[m, h] = k
                if p is None:
                    continue
                engines = [("fast", 30.0, args.repeats)]
                if not args.no_external and n <= 4 and h in (1.0, 0.5):
                    engines.append(("tamer", args.tamer_cap, 1))
                if not args.no_external and n <= 6 and h == 1.0:
                    engines.append(("kairos", args.kairos_cap, 1))
                for e, cap, reps in engines:
                    ok, span, wall, cpu, note = run(p, e, cap, reps)
                    cells.append(Cell(m, n, h, e, ok, span, wall, cpu, note))
                    print(
                        f"{m} n={n} h={h} {e}: ok={ok} makespan={span:.1f} s plan={wall:.3f} s {note}",
                        file=sys.stderr,
                        flush=True,
                    )
    write(args, cells, feas, sys.argv[1:] if argv is None else argv)
    return 0


def summary(cells: list[Cell]) -> list[str]:
    """Computed from the cells: validity, the engines' success, fast vs the best of the others."""
    out: list[str] = []
    for e in ("fast", "tamer", "kairos"):
        cs = [c for c in cells if c.engine == e]
        if cs:
            ok = [c for c in cs if c.ok]
            out.append(
                f"- {e}: {len(ok)}/{len(cs)} problems planned (every plan validated); failures: "
                + (", ".join(sorted({c.note.split(":")[0] for c in cs if not c.ok})) or "none")
            )
    ratios = []
    for c in cells:
        if c.engine != "fast" or not c.ok:
            continue
        others = [
            o.makespan_s
            for o in cells
            if o.engine != "fast" and o.ok and (o.map_name, o.n, o.health) == (c.map_name, c.n, c.health)
        ]
        if others:
            ratios.append(c.makespan_s / min(others))
    if ratios:
        out.append(
            f"- fast makespan / best of TAMER and Kairos on the {len(ratios)} problems either solved: "
            f"max {max(ratios):.3f}, median {statistics.median(ratios):.3f}"
        )
    return out


def write(
    args: argparse.Namespace, cells: list[Cell], feas: dict[tuple[str, float], int], argv: Sequence[str] = ()
) -> None:
    lines = [
        header("Task planning benchmark", ["python", "-m", "harpia.bench.planning", *argv]),
        f"Tamer cap {args.tamer_cap:g} s, kairos anytime {args.kairos_cap:g} s, "
        f"fast = median of {args.repeats} runs; every engine ran in the same run. "
        "Analysis (hand-written, not regenerated): [planning-analysis.md](planning-analysis.md).",
        "",
        "Plan time is wall time of `portfolio.solve` (problem reduction, search, exact re-timing, UP model build and "
        "validation; TAMER/Kairos include their subprocess start). Every plan listed was accepted by "
        "unified-planning's TimeTriggeredPlanValidator.",
        "",
        "Goals: chosen reproducibly among those feasible at each health (see the module docstring); "
        "feasible goals per map and health (of 2 per region): "
        + ", ".join(f"{m} h={h}: {k}" for (m, h), k in sorted(feas.items())),
        "",
        "| map | goals | health | engine | plan | makespan (s) | plan time (s) | fast CPU (s) | vs best makespan |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    best: dict[tuple[str, int, float], float] = {}
    for c in cells:
        if c.ok:
            k = (c.map_name, c.n, c.health)
            best[k] = min(best.get(k, c.makespan_s), c.makespan_s)
    for c in cells:
        b = best.get((c.map_name, c.n, c.health))
        ratio = f"{c.makespan_s / b:.3f}" if c.ok and b else "-"
        plan = "valid" if c.ok else c.note.replace("|", "/")
        cpu = f"{c.cpu_s:.3f}" if c.engine == "fast" else "-"
        lines.append(
            f"| {c.map_name} | {c.n} | {c.health} | {c.engine} | {plan} | "
            f"{c.makespan_s:.1f} | {c.plan_s:.3f} | {cpu} | {ratio} |"
            if c.ok
            else f"| {c.map_name} | {c.n} | {c.health} | {c.engine} | {plan} | - | {c.plan_s:.3f} | {cpu} | - |"
        )
    lines += [
        "",
        "## Fast engine: plan time by goal count (over the cells above)",
        "",
        "| goals | median wall (s) | max wall (s) | median CPU (s) | cells |",
        "|---|---|---|---|---|",
    ]
    for n in GOALS:
        fc = [c for c in cells if c.engine == "fast" and c.n == n and c.ok]
        if fc:
            ts, cs = [c.plan_s for c in fc], [c.cpu_s for c in fc]
            lines.append(
                f"| {n} | {statistics.median(ts):.3f} | {max(ts):.3f} | {statistics.median(cs):.3f} | {len(fc)} |"
            )
    lines += ["", "## Summary", "", *summary(cells)]
    atomic_write_text("--out", args.out, "\n".join(lines) + "\n")
    print(f"wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
