"""`python -m harpia.bench.selector_missions`: the mission-level effect of the KNN
selector (`auto`) against always using one path planner.

The same missions (the Table 3 campus and farm scenarios at health 1.0 and 0.5, 4 and 6 goals,
two seeds) are flown end to end with each `--path-planner`; per planner: missions completed,
distance flown, path planning's wall time over all routes, and both as ratios to visgraph (the
exact optimum). Writes docs/bench/selector_missions.md.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from typing import Any

from harpia.bench import table3
from harpia.bench.report import header
from harpia.bench.table3 import Scenario, feasible_regions, mission_for
from harpia.services.mesh.outpaths import atomic_write_text, parse_check

PLANNERS = ("visgraph", "auto", "rrt", "hga", "pfp")


def fly(sc: Scenario, seed: int, planner: str, out_dir: str) -> dict[str, Any]:
    mission = mission_for(sc, seed, feasible_regions(sc.map))
    return table3.fly(sc, seed, mission, out_dir, extra=["--path-planner", planner])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="selector_effect")
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--out", default="docs/bench/selector_missions.md")
    args = ap.parse_args(argv)
    parse_check(ap, args, files=["--out"])  # before the minutes of missions
    scenarios = [Scenario(h, m, g) for m in ("campus", "farm") for h in (100, 50) for g in (4, 6)]
    t0 = time.monotonic()
    rows: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as runs:
        for planner in PLANNERS:
            acc = {"missions": 0.0, "completed": 0.0, "distance_km": 0.0, "path_s": 0.0, "routes": 0.0}
            for sc in scenarios:
                for seed in range(args.seeds):
                    r = fly(sc, seed, planner, runs)
                    acc["missions"] += 1
                    acc["completed"] += r["status"] == "completed"
                    acc["distance_km"] += r["distance_m"] / 1000
                    acc["path_s"] += r["path_time_s"]
                    acc["routes"] += sum(r["path_planners"].values())
                    print(f"{planner:8} {sc.map} h{sc.health} g{sc.goals} s{seed}: {r['status']}", file=sys.stderr)
            rows[planner] = acc
    base = rows["visgraph"]
    lines = [
        header(
            "Path-planner selection at mission level",
            ["python", "-m", "harpia.bench.selector_missions", *(sys.argv[1:] if argv is None else argv)],
        ),
        f"The run took {time.monotonic() - t0:.0f} s wall. "
        f"The same {len(scenarios) * args.seeds} missions (campus and farm, "
        "health 1.0 and 0.5, 4 and 6 take_image goals) flown end to end with each planner "
        "for every route.",
        "",
        "| planner | missions | completed | routes | distance flown (km) | vs visgraph "
        "| path planning (s) | vs visgraph |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for p, a in rows.items():
        lines.append(
            f"| {p} | {a['missions']:.0f} | {a['completed']:.0f} | {a['routes']:.0f} | {a['distance_km']:.2f} | "
            f"{a['distance_km'] / base['distance_km']:.4f} | {a['path_s']:.2f} | "
            f"{a['path_s'] / max(base['path_s'], 1e-9):.1f}x |"
        )
    lines.append("")
    atomic_write_text("--out", args.out, "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
