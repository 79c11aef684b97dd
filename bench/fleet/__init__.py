"""Several drones on one mesh, and the load benchmark.

`python -m harpia.bench.fleet [--sizes 1,4,16] [--seed S] [--report docs/bench/fleet.md]`
flies N simulated drones at once for each N and writes the report; `... fleet run --drones N`
flies one fleet and prints its figures as JSON; `... fleet observe` is the observer process
a fleet run starts.

One router (a process of this package) carries every drone. Each drone `uavK` gets its own
Launcher with `[mesh] router = false` (it joins that router), i.e. its own vehicle, paths,
planning, fault, goals, mission and recorder processes, and its own mission drawn reproducibly
from the seed (2-4 take_image goals a full battery can survey, on the campus or farm map). A
passive observer process timestamps (time.monotonic) every control message it sees, for the
request -> answer latencies; the recordings give the loss checks: per publisher and topic, `seq`
must run 0..max without gaps, and every command must have its ack (and its done when accepted),
every planning problem its plan, every fault query its decision, every paths request its reply.
Before stopping, CPU seconds and peak RSS (VmHWM) of every process are read from /proc.

Modules: missions (what each drone flies), orchestration (router, drones, missions, stop),
procstats (CPU and RSS from /proc), observer (the passive timestamping process), results (what
a run records), analysis (latencies, loss checks, the summary), report (the markdown). This
module holds the command line; __main__ runs it.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from collections.abc import Sequence
from typing import Any

from harpia.bench.fleet.analysis import check_recording, latencies, summarize
from harpia.bench.fleet.missions import MAPS, DroneMission, fleet_missions
from harpia.bench.fleet.observer import OBSERVED, observe
from harpia.bench.fleet.orchestration import DRONE_SERVICES, MEM_RESERVE_KB, STOP_TIMEOUT_S, run_fleet, zenoh_configs
from harpia.bench.fleet.procstats import ProcStat, leftovers, mem_available_kb, proc_stat
from harpia.bench.fleet.report import limits, write_report
from harpia.bench.fleet.results import CONTROL, DroneResult, FleetResult, LossReport
from harpia.schemas.errors import InputError
from harpia.services.mesh.argparsing import ArgParser, guarded, print_json
from harpia.services.mesh.outpaths import parse_check

__all__ = [
    "CONTROL",
    "DRONE_SERVICES",
    "MAPS",
    "MEM_RESERVE_KB",
    "OBSERVED",
    "STOP_TIMEOUT_S",
    "DroneMission",
    "DroneResult",
    "FleetResult",
    "LossReport",
    "ProcStat",
    "check_recording",
    "fleet_missions",
    "latencies",
    "leftovers",
    "limits",
    "main",
    "mem_available_kb",
    "observe",
    "proc_stat",
    "run_fleet",
    "summarize",
    "write_report",
    "zenoh_configs",
]


# ---- command line ------------------------------------------------------------------------------------
def _sizes(text: str) -> list[tuple[int, int]]:
    """ "1,4,16,32@5000" -> [(1, 0), (4, 0), (16, 0), (32, 5000)]: fleet size, Zenoh lease (ms)."""
    out = []
    for item in (x.strip() for x in text.split(",")):
        if not item:
            continue
        n, _, lease = item.partition("@")
        try:
            pair = int(n), int(lease or 0)
        except ValueError:
            raise InputError(f"--sizes {text!r}: {item!r} is not N or N@LEASE_MS") from None
        if not 1 <= pair[0] <= 64 or not (pair[1] == 0 or 100 <= pair[1] <= 600_000):
            raise InputError(f"--sizes {text!r}: {item!r}: N in 1..64, lease 0 or 100..600000 ms")
        out.append(pair)
    if not out:
        raise InputError(f"--sizes {text!r}: no fleet size")
    return out


def main(argv: Sequence[str] | None = None, prog: str = "python -m harpia.bench.fleet") -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["observe"]:
        ap = ArgParser(prog=f"{prog} observe")
        ap.add_argument("--endpoint", required=True)
        ap.add_argument("--out", required=True)
        ap.add_argument("--lease-ms", type=int, default=0)
        a = ap.parse_args(argv[1:])
        parse_check(ap, a, files=["--out"])
        orc: int = guarded(f"{prog} observe", lambda: observe(a.endpoint, a.out, a.lease_ms))
        return orc
    single = argv[:1] == ["run"]
    ap = ArgParser(prog=prog, description=__doc__.splitlines()[0])
    if single:
        ap.add_argument("--drones", type=int, default=2)
        ap.add_argument("--lease-ms", type=int, default=0, help="Zenoh lease of every session (0: default 1 s)")
    else:
        ap.add_argument("--sizes", default="1,4,16", help="fleet sizes, e.g. 1,4,16,32@5000 (@: Zenoh lease ms)")
        ap.add_argument("--report", default="docs/bench/fleet.md")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--maps", default="campus,farm", help="maps the drones fly, in turn")
    ap.add_argument("--engine", choices=["fast", "tamer", "kairos", "auto"], default="auto")
    ap.add_argument("--timeout", type=float, default=600.0, help="wall limit for all missions (s)")
    ap.add_argument("--batch", type=int, default=4, help="drones started at once")
    ap.add_argument("--work", default=os.path.join(tempfile.gettempdir(), "harpia-fleet"))
    a = ap.parse_args(argv[1:] if single else argv)
    # Before the fleets fly: the report file and the work folder (recordings, logs).
    parse_check(ap, a, files=[] if single else ["--report"], dirs=["--work"])
    maps = [m for m in a.maps.split(",") if m]

    def say(m: str) -> None:
        print(m, file=sys.stderr, flush=True)

    def one(n: int, lease_ms: int) -> dict[str, Any]:
        work = os.path.join(a.work, f"n{n}" + (f"-lease{lease_ms}" if lease_ms else ""))
        missions = fleet_missions(n, a.seed, maps)
        res = run_fleet(missions, work, a.timeout, batch=a.batch, engine=a.engine, say=say, lease_ms=lease_ms)
        return summarize(res)

    def body() -> int:
        if a.batch < 1:
            raise InputError(f"--batch {a.batch}: must be at least 1")
        if single:
            if a.lease_ms and not 100 <= a.lease_ms <= 600_000:
                raise InputError(f"--lease-ms {a.lease_ms}: 0 or 100..600000")
            out = one(a.drones, a.lease_ms)
            print_json(out)
            return 0 if out["completed"] == a.drones and out["control_lost"] == 0 else 1
        load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
        rows = []
        for n, lease in _sizes(a.sizes):
            rows.append(one(n, lease))
            print(json.dumps(rows[-1]), flush=True)
        write_report(rows, a.report, f"{prog} " + " ".join(argv), load)
        say(f"wrote {a.report}")
        return 0

    rc: int = guarded(prog, body)
    return rc
