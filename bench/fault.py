"""Fault detection benchmark: decision time vs plan length, and decision quality over a sweep.

`python -m harpia.bench.fault [--plans N] [--out docs/bench/fault.md]`

Decision time: the core's whole step for a query (estimate lookup, network from the per-plan
cache, inference, decision), median and p99 over the plan's queries; beside it the first query of
a plan (which builds the network) and the same query answered by pgmpy's VariableElimination.
Quality: fault_sim.py's missions (health x wind x plans, seeded), flown with this core, the original's
Table 2 rule and a fixed threshold rule; a replan is "unnecessary" when the plan it replaced
would have landed with the reserve at every base (flown again on the same wind, no decisions).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Sequence
from importlib.metadata import version
from typing import Literal

import numpy as np
from harpia.bench import fault_loop as vehicle_loop
from harpia.bench import fault_sim as sim
from harpia.bench.report import header
from harpia.schemas.fault import FaultQuery
from harpia.schemas.planning import PlanAction
from harpia.schemas.telemetry import Telemetry
from harpia.schemas.topics import FAULT_QUERY, VEHICLE_TELEMETRY
from harpia.services.fault.core import make_core
from harpia.services.fault.network import load_pgmpy, ratio_prior
from harpia.services.mesh.outpaths import atomic_write_text, parse_check
from harpia.services.vehicle.wind import WindConfig

RATE = 0.042


def bench_plan(n: int) -> list[PlanAction]:
    """n actions: legs of 6 % with a go_to_base + recharge every 8 actions, to the end base."""
    acts, b = [], 100.0
    name: Literal["go_to_base", "go_to", "take_image"]
    for i in range(n):
        if i == n - 1 or i % 8 == 6:
            name = "go_to_base"
        elif i % 8 == 7:
            acts.append(
                PlanAction(
                    name="recharge_battery",
                    args=["b"],
                    start_s=0,
                    duration_s=40,
                    battery_before_pct=b,
                    battery_after_pct=100.0,
                )
            )
            b = 100.0
            continue
        else:
            name = "go_to" if i % 2 == 0 else "take_image"
        acts.append(
            PlanAction(
                name=name,
                args=[f"r{i}"],
                start_s=0,
                duration_s=6.0 / RATE,
                battery_before_pct=b,
                battery_after_pct=b - 6.0,
            )
        )
        b -= 6.0
    return acts


def time_decisions(n: int, reps: int) -> dict[str, float]:
    plan = bench_plan(n)
    step, st = make_core()
    for i in range(100):  # an estimate with airborne data behind it
        m = Telemetry(lon=0, lat=0, alt_m=30, battery_pct=100 - 0.05 * 2 * i, t=2.0 * i, seq=i, mode="mission")
        st, _ = step(st, VEHICLE_TELEMETRY, m, m.t)
    times: list[float] = []
    first: list[float] = []
    qid = 0
    for r in range(reps):
        for i in range(n):
            q = FaultQuery(
                query_id=qid,
                plan_id=f"p{r}",
                next_index=i,
                remaining=plan[i:],
                battery_pct=90.0,
                telemetry_seq=99,
                t=200.0,
            )
            qid += 1
            t0 = time.perf_counter()
            st, _ = step(st, FAULT_QUERY, q, 200.0)
            dt = time.perf_counter() - t0
            (first if i == 0 else times).append(dt)
    # The same network and evidence in pgmpy (the reference engine).
    net = st.net
    assert net is not None
    t0 = time.perf_counter()
    model = net.to_pgmpy(0)
    build_pg = time.perf_counter() - t0
    prior = ratio_prior(1.2, 0.05)
    pg = []
    for _ in range(5):
        t0 = time.perf_counter()
        net.query_pgmpy(model, 90.0, prior)
        pg.append((time.perf_counter() - t0) / 3)  # three queries (plan, reach, next) per call
    ours = []
    for _ in range(50):
        t0 = time.perf_counter()
        net.query(0, 90.0, prior, 5.0, True)
        ours.append(time.perf_counter() - t0)
    times.sort()
    return {
        "median_ms": 1e3 * statistics.median(times),
        "p99_ms": 1e3 * times[int(0.99 * (len(times) - 1))],
        "first_ms": 1e3 * statistics.median(first),
        "query_full_ms": 1e3 * statistics.median(ours),
        "pgmpy_query_ms": 1e3 * statistics.median(pg),
        "pgmpy_build_ms": 1e3 * build_pg,
    }


RULES = ("bayes", "table2", "threshold")


def sweep(n_plans: int, goals: int) -> dict[str, dict[str, float]]:
    res: dict[str, dict[str, float]] = {}
    rows: dict[str, list[sim.Outcome]] = {r: [] for r in RULES}
    per_health: dict[tuple[str, float], list[sim.Outcome]] = {}
    for health in (1.0, 0.7, 0.5, 0.3):
        for wind in (0.0, 0.1, 0.2):
            for k in range(n_plans):
                seed = 1000 * k + int(100 * health) + int(1000 * wind) * 7
                rng = np.random.default_rng(seed)
                world = sim.make_world(rng, goals, 800.0)
                truth = sim.make_truth(rng, health, wind)
                for name in RULES:
                    rule = {"bayes": sim.bn_rule, "table2": sim.table2_rule, "threshold": sim.threshold_rule}[name]()
                    o = sim.fly_mission(world, truth, rule, seed=seed)
                    rows[name].append(o)
                    per_health.setdefault((name, health), []).append(o)
    for name, outs in rows.items():
        res[name] = _summary(outs)
        for h in (1.0, 0.7, 0.5, 0.3):
            res[f"{name}@{h}"] = _summary(per_health[(name, h)])
    return res


def _summary(outs: list[sim.Outcome]) -> dict[str, float]:
    n = len(outs)
    safe = sum(1 for o in outs if o.final_pct >= 5.0 and o.min_pct > 0.0)
    return {
        "n": n,
        "safe_pct": 100.0 * safe / n,
        "completed_pct": 100.0 * sum(o.status == "completed" for o in outs) / n,
        "returned_pct": 100.0 * sum(o.status == "returned" for o in outs) / n,
        "depleted_pct": 100.0 * sum(o.min_pct <= 0.0 for o in outs) / n,
        "replans": sum(o.replans for o in outs) / n,
        "unnecessary": sum(o.unnecessary_replans for o in outs),
        "replans_total": sum(o.replans for o in outs),
        "min_final": min(o.final_pct for o in outs),
    }


WINDS = {
    "calm": WindConfig(),
    "3 m/s, gusts 1": WindConfig(mean_mps=3.0, dir_deg=45.0, gust_mps=1.0),
    "6 m/s, gusts 2": WindConfig(mean_mps=6.0, dir_deg=200.0, gust_mps=2.0),
}
MAPS = (("campus", 6), ("farm", 4), ("campus_field", 6))


def vehicle_sweep(seeds: int) -> dict[str, dict[str, float]]:
    """The same rules against the vehicle simulator; unnecessary = replans in missions that the
    same vehicle (same seed) flies safely with no fault detection at all."""
    out: dict[str, dict[str, float]] = {}
    acc: dict[str, dict[str, float]] = {
        r: {"n": 0, "safe": 0, "completed": 0, "returned": 0, "failsafe": 0, "replans": 0, "unnecessary": 0}
        for r in (*RULES, "none")
    }
    for map_name, goals in MAPS:
        for health in (1.0, 0.7, 0.5, 0.3):
            for wind in WINDS.values():
                for seed in range(1, seeds + 1):
                    base = vehicle_loop.fly(map_name, health, seed, wind, goals, decide=vehicle_loop.blind)
                    deciders = {"bayes": None, "table2": sim.table2_rule()[0], "threshold": sim.threshold_rule()[0]}
                    runs = {
                        name: vehicle_loop.fly(map_name, health, seed, wind, goals, decide=d)
                        for name, d in deciders.items()
                    }
                    runs["none"] = base
                    for name, r in runs.items():
                        a = acc[name]
                        a["n"] += 1
                        a["safe"] += r.safe
                        a["completed"] += r.status == "completed"
                        a["returned"] += r.status == "returned"
                        a["failsafe"] += r.status == "failsafe"
                        a["replans"] += r.replans
                        a["unnecessary"] += r.replans if base.safe and not base.abort_hit else 0
    for name, a in acc.items():
        n = a["n"]
        out[name] = {
            "n": n,
            "safe_pct": 100 * a["safe"] / n,
            "completed_pct": 100 * a["completed"] / n,
            "returned_pct": 100 * a["returned"] / n,
            "failsafe_pct": 100 * a["failsafe"] / n,
            "replans": a["replans"] / n,
            "unnecessary": a["unnecessary"],
            "replans_total": a["replans"],
        }
    return out


def report(
    timing: dict[int, dict[str, float]],
    quality: dict[str, dict[str, float]],
    vehicle: dict[str, dict[str, float]],
    argv: Sequence[str],
    n_plans: int,
    goals: int,
    seeds: int,
    wall_s: float,
    import_s: float,
) -> str:
    lines = [
        header("Fault detection benchmark", ["python", "-m", "harpia.bench.fault", *argv]),
        f"The run took {wall_s:.0f} s. "
        "Analysis (hand-written, not regenerated): [fault-analysis.md](fault-analysis.md).",
        "",
        "## What is measured",
        "",
        "`services/fault/`: `estimator.py` (a 2-state Kalman filter on airborne SoC readings: the rate in",
        "%/s, plus the *effective* rate from what each completed action really cost against its plan),",
        "`network.py` (the Bayesian network over the remaining plan: rate ratio R, battery before/after",
        "each action, recharges resetting it, checks `>= reserve` at each base arrival and `> abort` between",
        "airborne actions, Table 2 as the CPD of the next action's completion; exact chain inference in",
        "numpy, the same model in pgmpy for reference), `core.py` (decision: return at <= abort airborne;",
        "continue while the next action can end at a base with the reserve, P >= 0.5, and the plan completes,",
        "P >= 0.5, or the estimate agrees with the plan; else replan with the effective rate + 1 sd, or",
        "return when no base is reachable or a fresh replan did not help).",
        "",
        "## Decision time vs plan length",
        "",
        "Whole core step for a query (estimate at the query's telemetry seq, network from the per-plan",
        "cache, exact chain inference, decision). `first` = first query of a plan (builds the network).",
        "`full query` = inference over the whole plan; `pgmpy` = the same network and evidence answered",
        f"by pgmpy {version('pgmpy')} VariableElimination (one query variable), and its model build. "
        "Same run, side by side.",
        f"(pgmpy's import, once per process and only for the pgmpy engine: {import_s:.1f} s, not counted.)",
        "",
        "| actions | median ms | p99 ms | first (build) ms | full query ms | pgmpy query ms | pgmpy build ms "
        "| pgmpy / ours |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for n, t in timing.items():
        ratio = t["pgmpy_query_ms"] / t["query_full_ms"]
        lines.append(
            f"| {n} | {t['median_ms']:.2f} | {t['p99_ms']:.2f} | {t['first_ms']:.1f} "
            f"| {t['query_full_ms']:.2f} | {t['pgmpy_query_ms']:.1f} | {t['pgmpy_build_ms']:.0f} "
            f"| {ratio:.0f}x |"
        )
    lines += [
        "",
        "## Decision quality",
        "",
        f"Simulated missions (`bench/fault_sim.py`): {goals} imaging goals on a 1.6 km square around one base,",
        "a greedy planner with the original's margins (25 % after a region so the 20 % abort rule is",
        "not hit by design, 5 % at a base), truth = planned drain / health x (1 + wind + gusts changing",
        "every 10 s, sd 0.1 + wind), telemetry every 2 s with 0.1 % reading noise.",
        f"Sweep: health 1.0/0.7/0.5/0.3 x wind 0/0.1/0.2 x {n_plans} seeded plans = {12 * n_plans} missions per rule.",
        "Rules: **bayes** = this service (estimator + network, replans carry the estimated rate);",
        "**table2** = the original (continue while Table 2 >= 0.5, return at <= 20 %, never replans);",
        "**threshold** = replan when the battery is 5 % below the plan's expectation (no rate estimate:",
        "the planner keeps the nominal rate). Landing safely = final battery >= 5 % and never depleted.",
        "A replan is unnecessary when the plan it replaced, flown on (same wind), would have finished:",
        "every base reached with >= 5 % and never airborne at <= 20 % before an action (the abort rule).",
        "",
        "| rule | health | missions | landed >= 5 % | completed | returned | depleted | replans / mission "
        "| unnecessary replans | min final % |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name in RULES:
        for key, h in ((name, "all"), *((f"{name}@{x}", str(x)) for x in (1.0, 0.7, 0.5, 0.3))):
            q = quality[key]
            lines.append(
                f"| {name} | {h} | {q['n']:.0f} | {q['safe_pct']:.1f} % | {q['completed_pct']:.1f} % "
                f"| {q['returned_pct']:.1f} % "
                f"| {q['depleted_pct']:.1f} % | {q['replans']:.2f} | {q['unnecessary']:.0f} / {q['replans_total']:.0f} "
                f"| {q['min_final']:.1f} |"
            )
    lines += [
        "",
        "## Against the vehicle simulator",
        "",
        "`bench/fault_loop.py`: the vehicle core (services/vehicle: effort-dependent drain,",
        "climbs, Ornstein-Uhlenbeck gusts, health) flies each action as the mission manager commands it",
        "(arm, take off, fly the visibility-graph route, the paths service's survey pattern, return to",
        "base and land, recharge), and its 1 Hz telemetry feeds the fault core. Plans: the greedy planner",
        "above on the real route and survey lengths. Maps: campus (6 goals), farm (4 goals near the base",
        "that suits them), campus_field (6 goals); health 1.0/0.7/0.5/0.3; winds: "
        + ", ".join(WINDS)
        + f"; {seeds} seeds: {len(MAPS) * 4 * len(WINDS) * seeds} missions per rule.",
        "Safe = every landing at the base with >= 5 % and no failsafe landing in the field. `none` flies",
        "every action regardless; a replan is counted unnecessary when `none` was safe on that mission",
        "and never airborne at <= 20 % when asked (so the original plan would have finished).",
        "",
        "| rule | missions | safe | completed | returned | failsafe | replans / mission | unnecessary replans |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, q in vehicle.items():
        lines.append(
            f"| {name} | {q['n']:.0f} | {q['safe_pct']:.1f} % | {q['completed_pct']:.1f} % "
            f"| {q['returned_pct']:.1f} % | {q['failsafe_pct']:.1f} % | {q['replans']:.2f} "
            f"| {q['unnecessary']:.0f} / {q['replans_total']:.0f} |"
        )
    lines += [""]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="harpia-fault-bench")
    ap.add_argument("--plans", type=int, default=10, help="seeded plans per health x wind cell")
    ap.add_argument("--goals", type=int, default=6)
    ap.add_argument("--reps", type=int, default=20, help="plans timed per length")
    ap.add_argument("--seeds", type=int, default=2, help="vehicle seeds per map x health x wind")
    ap.add_argument("--out", default="docs/bench/fault.md")
    args = ap.parse_args(argv)
    parse_check(ap, args, files=["--out"])  # before the minutes of benchmark
    if min(args.plans, args.goals, args.reps, args.seeds) < 1:
        print("harpia-fault-bench: error: --plans, --goals, --reps and --seeds must be >= 1", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    load_pgmpy()
    import_s = time.perf_counter() - t0
    timing = {n: time_decisions(n, args.reps) for n in (5, 10, 20, 40)}
    for n, t in timing.items():
        print(
            f"{n} actions: median {t['median_ms']:.2f} ms p99 {t['p99_ms']:.2f} ms pgmpy {t['pgmpy_query_ms']:.1f} ms",
            file=sys.stderr,
        )
    quality = sweep(args.plans, args.goals)
    for name in RULES:
        print(f"{name}: {quality[name]}", file=sys.stderr)
    vehicle = vehicle_sweep(args.seeds)
    for name, v in vehicle.items():
        print(f"vehicle {name}: {v}", file=sys.stderr)
    text = report(
        timing,
        quality,
        vehicle,
        list(argv if argv is not None else sys.argv[1:]),
        args.plans,
        args.goals,
        args.seeds,
        time.perf_counter() - t0,
        import_s,
    )
    atomic_write_text("--out", args.out, text)
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
