"""`harpia plan`: the task plan of a mission only (no flight).

    harpia plan --map M --mission F [--uav U] [--health H] [--drone P]
                [--engine fast|tamer|kairos|auto] [--time-cap S] [--json] [--emit-pddl DIR]

Route lengths come from the paths service's distance table (obstacle-aware). `--json` prints
{"actions": [{"name", "args", "start_s", "duration_s", ...}], "makespan_s", "plan_time_s",
"planner", "validated"}. `--emit-pddl DIR` writes DIR/domain.pddl and DIR/problem.pddl of the
same model. Exit 2 on bad input, 3 when the mission is infeasible or no plan is found.
"""

from __future__ import annotations

import os
import sys
import warnings
from collections.abc import Sequence
from typing import Any

from harpia.schemas.drone import load_profile
from harpia.schemas.errors import HarpiaError, InputError, NoSolution
from harpia.schemas.geo import resolve_map
from harpia.schemas.missionfile import load_mission
from harpia.schemas.planning import Plan, PlanningProblem
from harpia.services.mesh.argparsing import ArgParser, guarded, print_json
from harpia.services.mesh.outpaths import atomic_path, check_outputs, make_out_dir
from harpia.services.planning.portfolio import ENGINES
from harpia.services.planning.problem import problem_from_mission
from harpia.services.planning.runtime import solve


def parser(prog: str) -> ArgParser:
    ap = ArgParser(prog=prog, description="The task plan of a mission (no flight).")
    ap.add_argument("--map", required=True, help="map file or shipped map name (farm, campus, campus_field)")
    ap.add_argument("--mission", required=True, help="mission file (JSON)")
    ap.add_argument("--uav", default="uav1", help="drone id")
    ap.add_argument("--health", type=float, default=1.0, help="battery health in (0, 1]")
    ap.add_argument("--drone", default=None, help="drone profile (JSON or TOML); default: embedded")
    ap.add_argument(
        "--engine", default="auto", choices=list(ENGINES), help="task planner (default auto: fast, then TAMER)"
    )
    ap.add_argument("--time-cap", type=float, default=30.0, help="hard cap for TAMER/Kairos (s)")
    ap.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    ap.add_argument("--emit-pddl", metavar="DIR", help="write DIR/domain.pddl and DIR/problem.pddl")
    return ap


def build_problem(args: Any) -> PlanningProblem:
    from harpia.schemas.routing.collision import collision_model
    from harpia.schemas.sensors import mission_patterns
    from harpia.services.paths import patterns
    from harpia.services.paths.table import MARGIN_M, distance_table

    if not 0.0 < args.health <= 1.0:
        raise InputError(f"--health {args.health}: must be in (0, 1]")
    if not args.time_cap > 0.0:
        raise InputError(f"--time-cap {args.time_cap}: must be > 0")
    fmap = resolve_map(args.map)
    profile = load_profile(args.drone)
    mission = load_mission(args.mission, fmap, profile)
    dists, cov = distance_table(fmap, profile, regions=[g.region for g in mission.goals])
    pats = patterns.costs(fmap, profile, collision_model(fmap, MARGIN_M), mission_patterns(mission))
    return problem_from_mission(fmap, profile, mission, args.health, dists, cov, uav=args.uav, patterns=pats)


def emit_pddl(problem: PlanningProblem, out_dir: str) -> list[str]:
    from harpia.services.planning.model import build
    from harpia.services.planning.problem import instance
    from unified_planning.io import PDDLWriter

    make_out_dir("--emit-pddl", out_dir)
    writer = PDDLWriter(build(instance(problem)).problem)
    paths = [os.path.join(out_dir, "domain.pddl"), os.path.join(out_dir, "problem.pddl")]
    with warnings.catch_warnings():
        # Route lengths with 16 significant digits print rounded to the writer's precision:
        # exact to ~1e-12 m, fine for inspection (the planner never reads these files).
        warnings.filterwarnings("ignore", message="The PDDL printer cannot exactly represent")
        # Each file whole or not at all (a full disk leaves no half-written PDDL).
        with atomic_path("--emit-pddl", paths[0]) as tmp:
            writer.write_domain(tmp)
        with atomic_path("--emit-pddl", paths[1]) as tmp:
            writer.write_problem(tmp)
    return paths


def plan_json(plan: Plan) -> dict[str, Any]:
    return {
        "actions": [
            {
                "name": a.name,
                "args": a.args,
                "start_s": a.start_s,
                "duration_s": a.duration_s,
                "battery_before_pct": a.battery_before_pct,
                "battery_after_pct": a.battery_after_pct,
            }
            for a in plan.actions
        ],
        "makespan_s": plan.makespan_s,
        "plan_time_s": plan.wall_plan_time_s,
        "planner": plan.planner,
        "validated": plan.validated,
        # The sorties a coverage goal is split into: where each starts and ends on its pattern.
        "chunks": [
            {
                "name": c.name,
                "region": c.spec.region,
                "task": c.spec.task,
                "agent": c.agent,
                "from_m": round(c.from_m, 3),
                "to_m": round(c.to_m, 3),
                "litres": round(c.litres, 3),
                "entry": [c.entry_lon, c.entry_lat],
                "exit": [c.exit_lon, c.exit_lat],
            }
            for c in plan.chunks
        ],
    }


def _run(args: Any) -> int:
    check_outputs(args, dirs=["--emit-pddl"])  # before building the problem (distance table)
    problem = build_problem(args)
    if args.emit_pddl:
        for p in emit_pddl(problem, args.emit_pddl):
            print(f"wrote {p}", file=sys.stderr)
    reply = solve(problem, args.engine, args.time_cap)
    if not isinstance(reply, Plan):
        if reply.kind == "invalid_input":
            raise InputError(reply.reason)
        if reply.kind == "error":
            raise HarpiaError(reply.reason)
        raise NoSolution(f"{reply.kind}: {reply.reason}")
    if args.json:
        print_json(plan_json(reply))
        return 0
    print(
        f"plan of {problem.mission.name} by {reply.planner} (validated): {len(reply.actions)} actions, "
        f"makespan {reply.makespan_s:.1f} s, planned in {reply.wall_plan_time_s:.3f} s"
    )
    for a in reply.actions:
        print(
            f"  {a.start_s:9.2f}  {a.name:<17} {' '.join(a.args):<24} {a.duration_s:8.2f} s  "
            f"battery {a.battery_before_pct:5.1f} -> {a.battery_after_pct:5.1f} %"
        )
    for c in reply.chunks:
        litres = f", {c.litres:.1f} l" if c.spec.task == "spray" else ""
        print(f"  sortie {c.name}: pattern {c.from_m:.0f}..{c.to_m:.0f} m of {c.spec.task} {c.spec.region}{litres}")
    return 0


def main(argv: Sequence[str] | None = None, prog: str = "harpia plan") -> int:
    args = parser(prog).parse_args(list(argv) if argv is not None else None)
    return int(guarded(prog, lambda: _run(args)))


if __name__ == "__main__":
    sys.exit(main())
