"""`harpia bench table3`: the paper's 21 scenarios flown end to end over the mesh.

Health 100/70/50/30 % x farm ("Map 1") / campus ("Map 2") x 2/4/6 goals (30 % only on the
campus), each with several seeds. Goals are take_image goals (as in the paper), drawn with the
seed from the regions a full battery can survey with the planning margins (so that every mission
is feasible at full health; at lower health the system must find out in flight). Every mission
runs the real services as processes. Writes docs/table3.md, docs/table3.csv and a PNG plot.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import shlex
import statistics
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from harpia.bench.report import header
from harpia.schemas.drone import DEFAULT_PROFILE
from harpia.schemas.geo import resolve_map
from harpia.services.mesh.argparsing import ArgParser
from harpia.services.mesh.outpaths import atomic_path, atomic_write_text, make_out_dir, parse_check

# The paper's Table 3: (health %, map, goals) -> (replans, AG/HGA, RRT, PFP, mean POPF time s).
PAPER: dict[tuple[int, str, int], tuple[int, int, int, int, float]] = {
    (100, "farm", 2): (1, 1, 2, 1, 0.02),
    (100, "farm", 4): (0, 1, 4, 2, 0.12),
    (100, "farm", 6): (0, 4, 3, 3, 0.76),
    (100, "campus", 2): (0, 1, 1, 1, 0.01),
    (100, "campus", 4): (0, 2, 1, 2, 0.06),
    (100, "campus", 6): (0, 5, 1, 1, 0.2),
    (70, "farm", 2): (2, 1, 0, 2, 0.01),
    (70, "farm", 4): (0, 0, 6, 1, 0.12),
    (70, "farm", 6): (0, 3, 5, 3, 0.84),
    (70, "campus", 2): (0, 0, 2, 1, 0.02),
    (70, "campus", 4): (0, 2, 1, 2, 0.06),
    (70, "campus", 6): (0, 4, 2, 2, 0.2),
    (50, "farm", 2): (3, 0, 2, 2, 0.2),
    (50, "farm", 4): (3, 0, 6, 2, 0.08),
    (50, "farm", 6): (2, 4, 5, 2, 0.23),
    (50, "campus", 2): (0, 0, 2, 1, 0.01),
    (50, "campus", 4): (2, 1, 1, 3, 0.03),
    (50, "campus", 6): (2, 6, 1, 1, 0.24),
    (30, "campus", 2): (1, 0, 2, 1, 0.01),
    (30, "campus", 4): (2, 1, 3, 2, 0.1),
    (30, "campus", 6): (8, 6, 0, 3, 0.13),
}


@dataclass(frozen=True)
class Scenario:
    health: int
    map: str
    goals: int


def scenarios() -> list[Scenario]:
    return [Scenario(h, m, g) for (h, m, g) in PAPER]


def feasible_regions(map_name: str) -> list[str]:
    """Regions a full battery can survey from the nearest base and come back, with the margins."""
    from harpia.services.paths.table import distance_table

    fmap = resolve_map(map_name)
    p = DEFAULT_PROFILE
    dists, cover = distance_table(fmap, p)
    d = {(x.a, x.b): x.m for x in dists}
    budget = 100.0 - p.region_margin_pct - p.base_margin_pct
    out = []
    for c in cover:
        near = min(d[(b, c.region)] for b in fmap.bases)
        secs = (2 * near + c.survey_m) / p.cruise_speed_mps + 2 * p.transit_alt_m / p.climb_speed_mps
        if secs * p.battery.discharge_pct_s <= budget:
            out.append(c.region)
    return sorted(out)


def mission_for(sc: Scenario, seed: int, regions: list[str]) -> dict[str, Any]:
    fmap = resolve_map(sc.map)
    rng = np.random.default_rng([seed, sc.health, sc.goals, len(sc.map)])
    k = min(sc.goals, len(regions))
    picked = sorted(rng.choice(regions, size=k, replace=False).tolist())
    bases = sorted(fmap.bases)
    start = bases[int(rng.integers(len(bases)))]
    return {
        "name": f"t3-{sc.map}-h{sc.health}-g{sc.goals}-s{seed}",
        "start": start,
        "end": start,
        "goals": [{"action": "take_image", "region": r} for r in picked],
    }


def fly(
    sc: Scenario,
    seed: int,
    mission: dict[str, Any],
    out_dir: str,
    timeout: float | None = None,
    extra: Sequence[str] = (),
) -> dict[str, Any]:
    """One scenario's mission flown by `harpia run`'s own code (the whole mesh); its summary.
    `extra`: more `harpia run` options (the selector benchmark's --path-planner)."""
    from harpia.commands.run import add_run_args, execute

    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump(mission, f)
        path = f.name
    try:
        ap = ArgParser(prog="table3")
        add_run_args(ap, demo=False)
        argv = ["--map", sc.map, "--mission", path, "--health", str(sc.health / 100), "--seed", str(seed)]
        if timeout is not None:
            argv += ["--timeout", str(timeout)]
        args = ap.parse_args([*argv, *extra, "--out", out_dir, "--quiet"])
        summary: dict[str, Any] = execute(args, demo=False)
        return summary
    finally:
        os.unlink(path)


def _row(sc: Scenario, runs: list[dict[str, Any]]) -> dict[str, Any]:
    pp: dict[str, int] = {}
    for r in runs:
        for k, v in r["path_planners"].items():
            pp[k] = pp.get(k, 0) + v
    landed = [r["battery_final_pct"] for r in runs if r["landed_at"]]
    paper = PAPER[(sc.health, sc.map, sc.goals)]
    n = len(runs)
    return {
        "health_pct": sc.health,
        "map": sc.map,
        "goals": sc.goals,
        "runs": n,
        "completed": sum(r["status"] == "completed" for r in runs),
        "infeasible": sum(r["status"] == "infeasible" for r in runs),
        "goals_achieved": f"{sum(r['goals_achieved'] for r in runs)}/{sum(r['goals_total'] for r in runs)}",
        "replans_mean": round(statistics.mean(r["replans"] for r in runs), 2),
        "hga": round(pp.get("hga", 0) / n, 1),
        "rrt": round(pp.get("rrt", 0) / n, 1),
        "pfp": round(pp.get("pfp", 0) / n, 1),
        "visgraph": round(pp.get("visgraph", 0) / n, 1),
        "plan_time_mean_s": round(statistics.mean(r["plan_time_s"]["mean"] for r in runs), 3),
        "landing_battery_min_pct": round(min(landed), 1) if landed else None,
        "landed_ge_5pct": sum(b >= 5.0 for b in landed),
        "nfz_violations": sum(r["nfz_violations"] for r in runs),
        "distance_km": round(statistics.mean(r["distance_m"] for r in runs) / 1000, 2),
        "mission_time_min": round(statistics.mean(r["mission_time_s"] for r in runs) / 60, 1),
        "wall_time_s": round(statistics.mean(r["wall_time_s"] for r in runs), 1),
        "paper_replans": paper[0],
        "paper_hga_rrt_pfp": f"{paper[1]}/{paper[2]}/{paper[3]}",
        "paper_plan_time_s": paper[4],
    }


def write_reports(rows: list[dict[str, Any]], out_dir: str, cmd: str, seeds: int, wall: float) -> None:
    make_out_dir("--out", out_dir)
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
    atomic_write_text("--out", os.path.join(out_dir, "table3.csv"), buf.getvalue())
    cols = list(rows[0])
    total = sum(r["runs"] for r in rows)
    landed_ok = sum(r["landed_ge_5pct"] for r in rows)
    completed = sum(r["completed"] for r in rows)
    viol = sum(r["nfz_violations"] for r in rows)
    lines = [
        header("Table 3 of the paper, reproduced end to end", shlex.split(cmd)),
        f"{seeds} seeds per scenario, {total} missions, {wall / 60:.1f} min wall.",
        "Every mission runs the whole mesh as processes (vehicle simulator, paths, planning, fault, goals, mission,",
        "recorder) in simulated time. Path-planner columns are routes per mission; `paper_*` columns are quoted from",
        "the paper's Table 3 (its runs, not measured here).",
        "",
        f"- missions completed: {completed}/{total}; no-fly-zone violations: {viol};"
        f" landed with >= 5 % battery: {landed_ok}/{total} (the paper reports 97.5 %: quoted, not measured here)",
        "",
        "| " + " | ".join(cols) + " |",
        "|" + "---|" * len(cols),
    ]
    lines += ["| " + " | ".join("" if r[c] is None else str(r[c]) for c in cols) + " |" for r in rows]
    lines += ["", "![replans and landing battery per health](table3.png)", ""]
    atomic_write_text("--out", os.path.join(out_dir, "table3.md"), "\n".join(lines))
    _plot(rows, os.path.join(out_dir, "table3.png"))


def _plot(rows: list[dict[str, Any]], path: str) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("table3: matplotlib not installed (pip install '.[bench]'): no plot", file=sys.stderr)
        return
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    for m, mark in (("farm", "o"), ("campus", "s")):
        for g in (2, 4, 6):
            rs = [r for r in rows if r["map"] == m and r["goals"] == g]
            hs = [r["health_pct"] for r in rs]
            a1.plot(hs, [r["replans_mean"] for r in rs], marker=mark, label=f"{m} {g} goals")
            a1.plot(hs, [r["paper_replans"] for r in rs], marker=mark, linestyle=":", color="grey")
            a2.plot(hs, [r["landing_battery_min_pct"] or 0 for r in rs], marker=mark, label=f"{m} {g} goals")
    a1.set(xlabel="battery health (%)", ylabel="replans per mission", title="Replans (dotted: paper)")
    a2.axhline(5.0, color="red", linestyle="--", linewidth=1)
    a2.set(xlabel="battery health (%)", ylabel="lowest landing battery (%)", title="Battery at landing")
    a1.legend(fontsize=7)
    fig.tight_layout()
    with atomic_path("--out", path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="harpia bench table3")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--out", default="docs")
    ap.add_argument("--runs-dir", default=os.path.join(tempfile.gettempdir(), "harpia-table3"))
    ap.add_argument("--only", default="", help="e.g. campus:50 to run one map/health")
    ap.add_argument("--timeout", type=float, default=300.0)
    args = ap.parse_args(argv)
    # Before the hour of missions: the reports' folder and the recordings' folder.
    parse_check(ap, args, dirs=["--out", "--runs-dir"])
    t0 = time.monotonic()
    regions = {m: feasible_regions(m) for m in ("farm", "campus")}
    rows = []
    for sc in scenarios():
        if args.only and args.only != f"{sc.map}:{sc.health}":
            continue
        runs = []
        for seed in range(args.seeds):
            mission = mission_for(sc, seed, regions[sc.map])
            r = fly(sc, seed, mission, args.runs_dir, args.timeout)
            print(
                f"{sc.map:6} h{sc.health:3} g{sc.goals} s{seed}: {r['status']:9} "
                f"{r['goals_achieved']}/{r['goals_total']} "
                f"replans {r['replans']} battery {r['battery_final_pct']:5.1f} % wall {r['wall_time_s']:5.1f} s",
                file=sys.stderr,
                flush=True,
            )
            runs.append(r)
        rows.append(_row(sc, runs))
    cmd = "harpia bench table3 " + " ".join(argv if argv is not None else sys.argv[1:])
    write_reports(rows, args.out, cmd.strip(), args.seeds, time.monotonic() - t0)
    print(f"wrote {args.out}/table3.md, table3.csv, table3.png", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
