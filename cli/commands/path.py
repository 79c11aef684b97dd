"""`harpia path`: one route between two locations, or one region's coverage pattern.

    harpia path --map M --from A --to B [--planner visgraph|rrt|hga|pfp|auto] [--seed N] [--json]
    harpia path --map M --coverage REGION [--task survey|spray] [--json]

A and B are base/region names or `lon,lat` (write `--from=-47.9,-22.0`: a leading minus looks
like an option). `--json` prints {"planner", "waypoints": [[lon, lat], ...], "length_m",
"time_s"}, where time_s is the flight time at the profile's cruise speed (and wall_time_s the
planner's CPU time). Exit 2 on bad input, 3 when there is no route (with the reason).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from typing import Any, get_args

from harpia.schemas.drone import load_profile
from harpia.schemas.errors import InputError, NoSolution
from harpia.schemas.geo import FarmMap, resolve_map
from harpia.schemas.paths import PlannerName
from harpia.schemas.routing.collision import collision_model
from harpia.schemas.routing.route import XY, NoRoute
from harpia.services.mesh.argparsing import ArgParser, guarded, parse_lonlat, print_json
from harpia.services.paths.core import plan_route
from harpia.services.paths.coverage import coverage
from harpia.services.paths.selector_file import load_selector


def parser(prog: str) -> ArgParser:
    ap = ArgParser(prog=prog, description="Plan one route, or one region's coverage pattern.")
    ap.add_argument("--map", required=True, help="map file or shipped map name (farm, campus, campus_field)")
    ap.add_argument("--from", dest="origin", help="origin: a base or region name, or lon,lat")
    ap.add_argument("--to", dest="dest", help="destination: a base or region name, or lon,lat")
    ap.add_argument("--planner", default="auto", choices=get_args(PlannerName))
    ap.add_argument("--seed", type=int, default=0, help="seed of the planner's random choices")
    ap.add_argument("--battery", type=float, default=100.0, help="battery %% (a feature of the auto selector)")
    ap.add_argument("--margin", type=float, default=10.0, help="safety margin around no-fly zones (m)")
    ap.add_argument("--coverage", metavar="REGION", help="plan the coverage pattern of this region instead")
    ap.add_argument("--task", default="survey", choices=["survey", "spray"], help="coverage task")
    ap.add_argument("--drone", default=None, help="drone profile (JSON or TOML); default: embedded")
    ap.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    return ap


def locate(fmap: FarmMap, text: str, what: str) -> XY:
    ll = parse_lonlat(text, what)
    if ll is not None:
        return fmap.to_local(*ll)
    try:
        return fmap.location(text)
    except InputError as e:
        raise InputError(f"{what}: {e}") from None


def _run(args: Any) -> int:
    fmap = resolve_map(args.map)
    profile = load_profile(args.drone)
    if args.seed < 0:
        raise InputError(f"--seed {args.seed}: must be >= 0")
    if not 0.0 <= args.battery <= 100.0:
        raise InputError(f"--battery {args.battery}: must be in [0, 100]")
    cm = collision_model(fmap, args.margin)
    t0 = time.perf_counter()
    if args.coverage is not None:
        if args.origin or args.dest:
            raise InputError("--coverage: takes no --from/--to (the pattern starts and ends at the region)")
        r = coverage(fmap, args.coverage, args.task, profile, cm)
        label = f"coverage ({args.task}) of {args.coverage}"
    else:
        if not args.origin or not args.dest:
            raise InputError("--from and --to are both required (or --coverage REGION)")
        o = locate(fmap, args.origin, "--from")
        d = locate(fmap, args.dest, "--to")
        r = plan_route(cm, o, d, args.planner, args.battery, args.seed, load_selector())
        label = f"{args.origin} -> {args.dest}"
    wall = time.perf_counter() - t0
    if isinstance(r, NoRoute):
        raise NoSolution(f"no route for {label}: {r.reason}")
    lonlat = [list(fmap.to_wgs84(x, y)) for x, y in r.points]
    flight_s = r.length_m / profile.cruise_speed_mps
    if args.json:
        print_json(
            {
                "planner": r.planner,
                "waypoints": lonlat,
                "length_m": round(r.length_m, 3),
                "time_s": round(flight_s, 3),
                "wall_time_s": round(wall, 6),
            }
        )
    else:
        print(f"{label}: {r.planner}, {len(r.points)} waypoints, {r.length_m:.1f} m, {flight_s:.0f} s of flight")
        for lon, lat in lonlat:
            print(f"  {lon:.7f},{lat:.7f}")
    return 0


def main(argv: Sequence[str] | None = None, prog: str = "harpia path") -> int:
    args = parser(prog).parse_args(list(argv) if argv is not None else sys.argv[1:])
    return int(guarded(prog, lambda: _run(args)))


if __name__ == "__main__":
    sys.exit(main())
