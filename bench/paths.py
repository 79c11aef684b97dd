"""`python -m harpia.bench.paths`: the route planners side by side, with OMPL.

Scenarios: every base/region pair of the shipped maps, and random fields of 20 overlapping
rotated squares with start and goal about 1 km apart. Per planner: time per route (median, p90),
length / visibility-graph optimum (median, max), valid routes (by CollisionModel.route_ok) and
honest "no route" answers. rrt, hga and pfp by default use the visibility graph's corners
(sampling, initial population, snapping); on the random fields they also run unseeded
(`use_corners=False`), the like-for-like comparison with OMPL, which has no such help. OMPL's
planners (RRTConnect + path simplifier, RRT*, InformedRRT*, BIT* at 0.05 / 0.2 / 1 s) get the
same collision model (a motion validator calling the same whole-segment check). Everything runs
in one process, one after the other, so ratios are fair even on a shared machine. Writes
docs/bench/paths.md.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from harpia.bench.report import header
from harpia.schemas.drone import DEFAULT_PROFILE
from harpia.schemas.frame import EnuFrame
from harpia.schemas.geo import FarmMap, map_from_geojson, resolve_map
from harpia.schemas.routing import visgraph
from harpia.schemas.routing.collision import CollisionModel, collision_model
from harpia.schemas.routing.route import XY, Route
from harpia.services.mesh.outpaths import atomic_write_text, parse_check
from harpia.services.paths import planners
from shapely import affinity

OURS = ("visgraph", "rrt", "hga", "pfp")
# The search planners again without the visibility graph's corners: the figures to set beside
# OMPL's and the original's, neither of which had an exact planner to borrow corners from.
UNSEEDED = ("rrt", "hga", "pfp")
# The original Harpia's wall time per route (s) and PFP's share of feasible routes, quoted from
# its own logs (its machine, not this one; never measured here).
ORIGINAL_S = {"hga": (124.0, 133.0), "rrt": (1.5, 2.1), "pfp": (44.0, 63.0)}
ORIGINAL_PFP_FEASIBLE = "36–40 %"
OMPL_BUDGETS = (0.05, 0.2, 1.0)
REPO = Path(__file__).resolve().parent.parent  # bench/ -> the project root


def square_field(seed: int, n: int = 20, half: float = 700.0) -> FarmMap:
    """n overlapping rotated squares (30–90 m half side) in a 1.4 km field."""
    rng = np.random.default_rng(seed)
    frame = EnuFrame(-47.9, -22.0)

    def ring(poly: shapely.Polygon) -> list[list[float]]:
        xs, ys = np.asarray(poly.exterior.coords).T
        lon, lat = frame.to_wgs84_arrays(xs, ys)
        r = [[float(a), float(b)] for a, b in zip(lon, lat, strict=True)]
        r[-1] = r[0]
        return r

    feats: list[dict[str, Any]] = [
        {
            "type": "Feature",
            "properties": {"kind": "boundary", "name": "fence"},
            "geometry": {"type": "Polygon", "coordinates": [ring(shapely.box(-half, -half, half, half))]},
        }
    ]
    for i in range(n):
        s = rng.uniform(30, 90)
        sq = affinity.rotate(shapely.box(-s, -s, s, s), rng.uniform(0, 90), origin=(0, 0))
        z = affinity.translate(sq, *rng.uniform(-450, 450, 2))
        feats.append(
            {
                "type": "Feature",
                "properties": {"kind": "nfz", "name": f"z{i}"},
                "geometry": {"type": "Polygon", "coordinates": [ring(z)]},
            }
        )
    lon, lat = frame.to_wgs84(-half + 5, -half + 5)
    feats.append(
        {
            "type": "Feature",
            "properties": {"kind": "base", "name": "b0"},
            "geometry": {"type": "Point", "coordinates": [lon, lat]},
        }
    )
    return map_from_geojson({"type": "FeatureCollection", "name": f"squares-{seed}", "features": feats})


def field_pair(cm: CollisionModel, rng: np.random.Generator, dist: float = 1000.0) -> tuple[XY, XY]:
    minx, miny, maxx, maxy = cm.boundary.bounds
    for _ in range(10_000):
        p = (float(rng.uniform(minx, maxx)), float(rng.uniform(miny, maxy)))
        a = rng.uniform(0, 2 * math.pi)
        q = (p[0] + dist * math.cos(a), p[1] + dist * math.sin(a))
        if cm.point_ok(p) and cm.point_ok(q) and not cm.segment_ok(p, q):
            return p, q
    raise RuntimeError("no blocked free pair found")


class Tally:
    def __init__(self) -> None:
        self.times: list[float] = []
        self.cpu: list[float] = []
        self.ratios: list[float] = []
        self.valid = 0
        self.invalid = 0
        self.noroute = 0

    def add(
        self, t: float, pts: list[XY] | None, length: float, opt: float, cm: CollisionModel, cpu: float = math.nan
    ) -> None:
        self.times.append(t)
        self.cpu.append(cpu)
        if pts is None:
            self.noroute += 1
        elif cm.route_ok(pts):
            self.valid += 1
            self.ratios.append(length / opt if opt > 0 else 1.0)
        else:
            self.invalid += 1

    def row(self, name: str) -> str:
        n = len(self.times)
        t = np.asarray(self.times) * 1e3
        c = np.asarray(self.cpu) * 1e3
        r = np.asarray(self.ratios) if self.ratios else np.asarray([math.nan])
        return (
            f"| {name} | {n} | {np.median(t):.1f} | {np.percentile(t, 90):.1f} | {np.median(c):.1f} | "
            f"{np.median(r):.4f} | "
            f"{np.max(r):.4f} | {100.0 * self.valid / max(n, 1):.1f} % | {self.invalid} | {self.noroute} |"
        )


HEADER = [
    "| planner | routes | median ms | p90 ms | median CPU ms | median length/opt | max length/opt | valid | invalid "
    "| no route |",
    "|---|---|---|---|---|---|---|---|---|---|",
]


def run_ours(
    cm: CollisionModel, o: XY, d: XY, opt: float, seed: int, tallies: dict[str, Tally], unseeded: bool = False
) -> None:
    """Each planner on the pair, same seed; with `unseeded`, also rrt/hga/pfp without corners."""
    runs = [(name, name, True) for name in OURS]
    if unseeded:
        runs += [(f"{name} unseeded", name, False) for name in UNSEEDED]
    for label, name, seeded in runs:
        opts = {} if seeded else {"use_corners": False}
        t0, c0 = time.perf_counter(), time.process_time()
        r = planners.run(name, cm, o, d, np.random.default_rng(seed), **opts)
        dt, dc = time.perf_counter() - t0, time.process_time() - c0
        pts = list(r.points) if isinstance(r, Route) else None
        tallies[label].add(dt, pts, r.length_m if isinstance(r, Route) else 0.0, opt, cm, dc)


def ompl_runner(cm: CollisionModel) -> Any:
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_ERROR)
    space = ob.RealVectorStateSpace(2)
    b = ob.RealVectorBounds(2)
    minx, miny, maxx, maxy = cm.boundary.bounds
    b.setLow(0, minx)
    b.setLow(1, miny)
    b.setHigh(0, maxx)
    b.setHigh(1, maxy)
    space.setBounds(b)
    ss = og.SimpleSetup(space)
    si = ss.getSpaceInformation()

    class Motion(ob.MotionValidator):  # type: ignore[misc]
        def checkMotion(self, s1: Any, s2: Any) -> bool:
            return bool(cm.segment_ok((s1[0], s1[1]), (s2[0], s2[1])))

    mv = Motion(si)
    si.setMotionValidator(mv)
    ss.setStateValidityChecker(lambda s: cm.point_ok((s[0], s[1])))
    ss.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    kinds = {
        "RRTConnect+simplify": og.RRTConnect,
        "RRT*": og.RRTstar,
        "InformedRRT*": og.InformedRRTstar,
        "BIT*": og.BITstar,
    }

    def run(kind: str, o: XY, d: XY, budget: float) -> tuple[float, float, list[XY] | None, float]:
        start, goal = space.allocState(), space.allocState()
        start[0], start[1] = o
        goal[0], goal[1] = d
        ss.clear()
        ss.setStartAndGoalStates(start, goal)
        ss.setPlanner(kinds[kind](si))
        t0, c0 = time.perf_counter(), time.process_time()
        ss.solve(budget)
        if not ss.haveExactSolutionPath():
            return time.perf_counter() - t0, time.process_time() - c0, None, 0.0
        if kind.startswith("RRTConnect"):
            ss.simplifySolution()
        path = ss.getSolutionPath()
        dt, dc = time.perf_counter() - t0, time.process_time() - c0
        pts = [(float(s[0]), float(s[1])) for s in path.getStates()]
        return dt, dc, pts, float(path.length())

    run.keep = (ss, si, mv, space)  # type: ignore[attr-defined]
    return run


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m harpia.bench.paths")
    ap.add_argument("--fields", type=int, default=30, help="random fields of 20 squares")
    ap.add_argument("--no-ompl", action="store_true")
    ap.add_argument("--out", default=str(REPO / "docs" / "bench" / "paths.md"))
    args = ap.parse_args(argv)
    parse_check(ap, args, files=["--out"])  # before the minutes of benchmark
    t_all = time.perf_counter()
    cmd = ["python", "-m", "harpia.bench.paths", *(argv if argv is not None else sys.argv[1:])]
    lines = [
        header("Path planners: benchmark", cmd),
        "All planners ran in this one process, one after the other: compare the columns, not absolute "
        "times across runs. `CPU` is this process's CPU time, steadier than wall time when other work "
        "shares the machine; OMPL's budgets are wall-clock budgets.",
        "",
        "Quality figures of rrt, hga and pfp (the default, seeded): each uses the exact planner's "
        "(visibility graph's) corners, rrt to sample, hga for its initial population and mutations, all "
        "three to snap the final path onto, so their length / optimum reflects that help. The rows "
        "`unseeded` (random fields) run the same planners with `use_corners=False`: no corners, only "
        "shortcuts and the elastic band, as OMPL gets its simplifier.",
        "",
    ]

    # --- shipped maps -----------------------------------------------------------------------
    lines += ["## Shipped maps: every pair of bases and regions", ""]
    builds = []
    for name in ("farm", "campus", "campus_field"):
        fmap = resolve_map(name)
        t0 = time.perf_counter()
        cm = CollisionModel(fmap, 10.0)
        g = visgraph.graph_for(cm)
        t_graph = time.perf_counter() - t0
        t0 = time.perf_counter()
        from harpia.services.paths.pfp import field_for

        field_for(cm, 2.5, 0.05, 300)
        t_field = time.perf_counter() - t0
        builds.append(f"| {name} | {len(g.nodes)} | {g.n_edges} | {t_graph * 1e3:.1f} | {t_field * 1e3:.0f} |")
        tallies = {n: Tally() for n in OURS}
        for i, (a, b) in enumerate(itertools.combinations(fmap.names(), 2)):
            o, d = fmap.location(a), fmap.location(b)
            opt = visgraph.shortest_length(cm, o, d)
            run_ours(cm, o, d, opt, i, tallies)
        lines += [f"### {name} ({len(fmap.nfz)} zones, {len(fmap.names())} locations)", "", *HEADER]
        lines += [tallies[n].row(n) for n in OURS] + [""]
        print(f"[bench] {name} done", file=sys.stderr, flush=True)
    lines += [
        "Per-map precomputation (once per map and margin, cached in the process): visibility graph and "
        "the potential field's repulsive grid.",
        "",
        "| map | graph nodes | graph edges | graph build ms | PFP field build ms |",
        "|---|---|---|---|---|",
        *builds,
        "",
    ]

    # --- random fields ----------------------------------------------------------------------
    lines += [f"## Random fields: 20 overlapping squares, start and goal 1 km apart ({args.fields} fields)", ""]
    tallies = {n: Tally() for n in (*OURS, *(f"{u} unseeded" for u in UNSEEDED))}
    ompl_names = [f"{k} {b:g} s" for k in ("RRTConnect+simplify", "RRT*", "InformedRRT*", "BIT*") for b in OMPL_BUDGETS]
    ompl_t = {n: Tally() for n in ompl_names}
    prep: list[float] = []
    for seed in range(args.fields):
        fmap = square_field(seed)
        t0 = time.perf_counter()
        cm = collision_model(fmap, 10.0)
        visgraph.graph_for(cm)
        from harpia.services.paths.pfp import field_for

        field_for(cm, 2.5, 0.05, 300)
        prep.append(time.perf_counter() - t0)
        o, d = field_pair(cm, np.random.default_rng(seed))
        opt = visgraph.shortest_length(cm, o, d)
        run_ours(cm, o, d, opt, seed, tallies, unseeded=True)
        if not args.no_ompl:
            run = ompl_runner(cm)
            for kind in ("RRTConnect+simplify", "RRT*", "InformedRRT*", "BIT*"):
                for bud in OMPL_BUDGETS:
                    if kind.startswith("RRTConnect") and bud != OMPL_BUDGETS[0]:
                        # RRTConnect stops at its first solution: one run serves every budget.
                        continue
                    dt, dc, pts, length = run(kind, o, d, bud)
                    ompl_t[f"{kind} {bud:g} s"].add(dt, pts, length, opt, cm, dc)
        print(f"[bench] field {seed} done", file=sys.stderr, flush=True)
    lines += [*HEADER, *[tallies[n].row(n) for n in tallies]]
    if not args.no_ompl:
        lines += [ompl_t[n].row("OMPL " + n) for n in ompl_names if ompl_t[n].times]
    lines += [
        "",
        f"Per field, building the collision model, visibility graph and PFP grid took "
        f"{np.median(prep) * 1e3:.0f} ms (median); the times above are per query after that.",
        "",
    ]

    # --- the targets ------------------------------------------------------------------
    targets = {  # planner: (median ms, median ratio, max ratio)
        "visgraph": (20.0, 1.0, 1.0),
        "rrt": (50.0, 1.01, 1.05),
        "hga": (1000.0, 1.02, 1.10),
        "pfp": (100.0, 1.10, math.inf),
    }
    lines += [
        "Targets of issue 5 on these fields (time: median; met on CPU time / on wall time):",
        "",
        "| planner | target ms | CPU | wall | target median ratio | met | target max ratio | met | all valid |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, (t_ms, med_r, max_r) in targets.items():
        ta = tallies[name]
        r = np.asarray(ta.ratios) if ta.ratios else np.asarray([math.inf])
        yes = {True: "yes", False: "**no**"}
        lines.append(
            f"| {name} | {t_ms:g} | {yes[bool(np.median(ta.cpu) * 1e3 <= t_ms)]} "
            f"| {yes[bool(np.median(ta.times) * 1e3 <= t_ms)]} "
            f"| {med_r:g} | {yes[bool(np.median(r) <= med_r + 1e-12)]} | {max_r:g} | "
            f"{yes[bool(np.max(r) <= max_r + 1e-12)]} | {yes[ta.invalid == 0]} |"
        )
    lines += [""]

    # --- the original -----------------------------------------------------------------------
    # Wall time against wall time: the original's figures are wall-clock times from its logs.
    lines += [
        "## Against the original Harpia's planners",
        "",
        "The original's times (wall clock, per route) and its PFP's share of feasible routes "
        f"({ORIGINAL_PFP_FEASIBLE}) are quoted from its own logs, measured on another machine on its own "
        "maps, not in this run; ours are this run's median wall time on the random fields above. "
        "The ratio is therefore an order of magnitude, not a like-for-like measurement.",
        "",
        "| planner | original s per route (its logs) | ours | median wall ms | original / ours (wall) | valid |",
        "|---|---|---|---|---|---|",
    ]
    for name, (lo, hi) in ORIGINAL_S.items():
        for label in (name, f"{name} unseeded"):
            ta = tallies[label]
            med = float(np.median(ta.times))
            lines.append(
                f"| {name} | {lo:g}–{hi:g} | {label} | {med * 1e3:.1f} | {lo / med:,.0f}–{hi / med:,.0f} x "
                f"| {100.0 * ta.valid / max(len(ta.times), 1):.1f} % |"
            )
    lines += [""]

    # --- coverage and the table ---------------------------------------------------------------
    lines += [
        "## Coverage patterns and the distance table (shipped maps, default profile)",
        "",
        "| map | distance table (pairs) | build s | survey m (sum over regions) | spray m (sum) |",
        "|---|---|---|---|---|",
    ]
    from harpia.services.paths.table import distance_table

    for name in ("farm", "campus", "campus_field"):
        fmap = resolve_map(name)
        t0 = time.perf_counter()
        dists, costs = distance_table(fmap, DEFAULT_PROFILE)
        dt = time.perf_counter() - t0
        lines.append(
            f"| {name} | {len(dists)} | {dt:.2f} | {sum(c.survey_m for c in costs):,.0f} | "
            f"{sum(c.spray_m for c in costs):,.0f} |"
        )
    lines += ["", f"Total bench time: {time.perf_counter() - t_all:.0f} s."]
    atomic_write_text("--out", args.out, "\n".join(lines) + "\n")
    print(f"[bench] wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
