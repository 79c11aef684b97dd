"""`harpia bench NAME [options]`: the benchmarks, each writing its report under docs/.

Each benchmark is a module runnable on its own (`python -m MODULE`); this command runs it as
`__main__` with the remaining options, so both ways give the same report.
"""

from __future__ import annotations

import runpy
import sys

BENCHES: dict[str, tuple[str, str]] = {
    "table3": ("harpia.bench.table3", "the paper's Table 3 scenarios, end to end over the mesh"),
    "paths": ("harpia.bench.paths", "path planners vs the visibility-graph optimum and OMPL"),
    "planning": ("harpia.bench.planning", "task planning engines: plan time and makespan"),
    "fault": ("harpia.bench.fault", "fault detection: decision time and decision quality"),
    "vehicle": ("harpia.bench.vehicle", "simulator speed, MAVLink upload, telemetry rate"),
    "mesh": ("harpia.bench.mesh", "bus round trip vs raw Zenoh, start-up time"),
    "recorder": ("harpia.bench.recorder", "MCAP recorder throughput"),
    "fleet": ("harpia.bench.fleet", "several drones on one mesh: the load test"),
    "selector": ("harpia.bench.selector_missions", "path-planner selector at mission level"),
    "startup": ("harpia.bench.startup", "fresh-process start-up: --help, plan, path, planning service"),
    "coverage": ("harpia.bench.coverage", "coverage patterns: length vs the swath bound, direction, coverage"),
    "sorties": ("harpia.bench.sorties", "fields beyond one battery: sorties, coverage, missions by health"),
}


def main(argv: list[str], prog: str) -> int:
    if not argv or argv[0] in ("-h", "--help"):
        print(f"usage: {prog} NAME [options]\n\nbenchmarks:")
        for name, (_, text) in BENCHES.items():
            print(f"  {name:<9} {text}")
        return 0 if argv else 2
    entry = BENCHES.get(argv[0])
    if entry is None:
        print(f"{prog}: error: unknown benchmark {argv[0]!r} (one of {', '.join(BENCHES)})", file=sys.stderr)
        return 2
    sys.argv = [f"{prog} {argv[0]}", *argv[1:]]
    from harpia.schemas.errors import HarpiaError

    try:
        runpy.run_module(entry[0], run_name="__main__", alter_sys=True)
    except SystemExit as e:
        return int(e.code or 0) if not isinstance(e.code, str) else 1
    except HarpiaError as e:
        # A benchmark module runs without `guarded`: e.g. its report cannot be written (full
        # disk) after the run. One line and the error's exit status, not a traceback.
        print(f"{prog} {argv[0]}: error: {e}", file=sys.stderr)
        return int(e.exit_code)
    return 0
