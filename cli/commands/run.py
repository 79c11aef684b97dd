"""`harpia run` and `harpia demo`: start the whole mesh, fly one mission in simulated time, stop.

Everything is validated before anything starts (bad input: exit 2, one line). The mesh runs as
real processes through the launcher, on a free loopback port; this command is a client of it:
it submits the mission to the goal manager, prints progress on stderr, waits for the mission
manager's summary, stops every process (the recorder finishes its MCAP file) and prints the
summary (`--json`: one JSON object, DESIGN.md §4). Exit status: EXIT_STATUS below.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys
import time
from collections.abc import Callable
from importlib import resources
from typing import Any, get_args

import msgspec
from harpia.commands import run_mavlink as mavlink_run
from harpia.deploy import registry
from harpia.schemas.base import EngineName
from harpia.schemas.drone import load_profile
from harpia.schemas.errors import InputError, MeshError
from harpia.schemas.geo import resolve_map
from harpia.schemas.goals import GoalAck, MissionSpec, MissionStart
from harpia.schemas.mission import MissionStatus, MissionSummary
from harpia.schemas.missionfile import load_mission, parse_mission
from harpia.schemas.paths import PlannerName
from harpia.schemas.topics import GOALS_ACCEPTED, GOALS_REQUEST, MISSION_STATUS, topic
from harpia.services.mesh.argparsing import ArgParser, guarded, print_json
from harpia.services.mesh.bus import receive_until
from harpia.services.mesh.outpaths import check_outputs, make_out_dir, os_error, writing_below
from harpia.services.mesh.ports import free_port

DEMO_MISSION = "demo_mission.json"
# The mission summary's status -> the exit status (anything else: 1).
EXIT_BY_STATUS = {"completed": 0, "partial": 5, "aborted": 1, "infeasible": 3}
EXIT_STATUS = (
    "exit status: 0 the mission completed; 5 partial: it landed safely at its end base without some "
    "goals (dropped_goals says which and why); 1 it aborted; 2 bad input (one line naming the fault); "
    "3 infeasible (no plan achieves the goals); 4 the mesh did not answer (no summary within --timeout)"
)
# The service the MAVLink bridge stands in for (the registry's alternative to it).
VEHICLE = "vehicle"


def add_run_args(ap: argparse.ArgumentParser, demo: bool) -> None:
    if not demo:
        ap.add_argument("--map", required=True, help="map file or shipped map name")
        ap.add_argument("--mission", required=True, help="mission file (JSON)")
    ap.add_argument("--uav", default="uav1")
    ap.add_argument("--drone", default=None, help="drone profile (JSON/TOML); default embedded")
    ap.add_argument("--health", type=float, default=1.0 if not demo else 0.7, help="real battery health in (0, 1]")
    ap.add_argument("--assumed-health", type=float, default=1.0, help="health planning assumes at take-off")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--engine", choices=get_args(EngineName), default="auto")
    ap.add_argument("--faults", default=None, help="fault scenario for the simulator (TOML/JSON)")
    ap.add_argument("--wind-mean", type=float, default=0.0, help="mean wind speed (m/s)")
    ap.add_argument("--wind-dir", type=float, default=0.0, help="wind direction (deg, from north)")
    ap.add_argument("--wind-gust", type=float, default=0.0, help="gust strength (m/s)")
    ap.add_argument(
        "--path-planner",
        choices=get_args(PlannerName),
        default="auto",
        help="planner for every route (auto: the KNN selector)",
    )
    ap.add_argument("--link-timeout", type=float, default=10.0, help="vehicle's link-loss failsafe delay (sim s)")
    ap.add_argument(
        "--secure",
        default="",
        metavar="DIR",
        help="secure profile: the Zenoh configs of deploy/secure/gen_configs (needs --endpoint)",
    )
    ap.add_argument("--endpoint", default="", help="the router's endpoint (default: a free loopback TCP port)")
    mavlink_run.add_args(ap)
    ap.add_argument("--out", default="runs", help="directory of the MCAP recording")
    ap.add_argument("--timeout", type=float, default=300.0, help="wall-clock limit of the mission (s)")
    ap.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    ap.add_argument("--quiet", action="store_true", help="no progress on stderr")


def main(argv: list[str], prog: str) -> int:
    cmd = argv[0] if argv else "run"
    demo = cmd == "demo"
    ap = ArgParser(prog=f"{prog} {cmd}", description=__doc__.splitlines()[0], epilog=EXIT_STATUS)
    add_run_args(ap, demo)
    args = ap.parse_args(argv[1:])

    def body() -> int:
        check_outputs(args, dirs=["--out"])  # before the mesh starts, not after the flight
        return run(args, demo)

    return guarded(f"{prog} {cmd}", body)


def _validate(args: argparse.Namespace, demo: bool) -> tuple[Any, Any, MissionSpec, str, str]:
    for name in ("health", "assumed_health"):
        v = getattr(args, name)
        if not 0.0 < v <= 1.0:
            raise InputError(f"--{name.replace('_', '-')} {v}: must be in (0, 1]")
    if args.timeout <= 0:
        raise InputError(f"--timeout {args.timeout}: must be positive")
    profile = load_profile(args.drone)
    if demo:
        map_arg = "farm"
        fmap = resolve_map(map_arg)
        text = resources.files("harpia.maps").joinpath(DEMO_MISSION).read_text()
        spec = parse_mission(json.loads(text), fmap, profile, DEMO_MISSION)
        mission_path = str(resources.files("harpia.maps").joinpath(DEMO_MISSION))
    else:
        map_arg = args.map
        fmap = resolve_map(map_arg)
        spec = load_mission(args.mission, fmap, profile)
        mission_path = args.mission
    if args.faults is not None and not os.path.isfile(args.faults):
        raise InputError(f"{args.faults}: no such fault scenario file")
    mavlink_run.validate(args)
    return fmap, profile, spec, map_arg, mission_path


def _services(args: argparse.Namespace, spec: MissionSpec, link: str = "") -> list[Any]:
    """The mission's services (the recorder comes after: it records their command lines); with
    a MAVLink `link`, the bridge in the vehicle's place."""
    from harpia.deploy.config import ServiceSpec

    vehicle_args = ["--start", spec.start, "--link-timeout", str(args.link_timeout)]
    if args.faults:
        vehicle_args += ["--faults", args.faults]
    if args.wind_mean or args.wind_gust:
        vehicle_args += [
            "--wind-mean",
            str(args.wind_mean),
            "--wind-dir",
            str(args.wind_dir),
            "--wind-gust",
            str(args.wind_gust),
        ]
    own_args = {"vehicle": vehicle_args, "mission": ["--path-planner", args.path_planner]}
    out: list[ServiceSpec] = []
    for d in registry.services():
        if d.name == registry.RECORDER:
            continue
        if link and d.name == VEHICLE:
            bridge = registry.alternative(VEHICLE)
            out.append(ServiceSpec(name=d.name, module=bridge.module, args=mavlink_run.bridge_args(link, spec.start)))
        else:
            out.append(ServiceSpec(name=d.name, module=d.module, args=own_args.get(d.name, [])))
    return out


def execute(args: argparse.Namespace, demo: bool, on_started: Callable[[Any], None] | None = None) -> dict[str, Any]:
    """Fly one mission over a fresh mesh; the summary (DESIGN.md §4 fields)."""
    _, _, spec, map_arg, mission_path = _validate(args, demo)
    make_out_dir("--out", args.out)
    mcap = os.path.abspath(os.path.join(args.out, f"{spec.name}-h{args.health:g}-s{args.seed}.mcap"))
    # A new run replaces an old recording of the same name (the recorder treats an existing
    # file as its own earlier part, after a restart).
    for stale in [p for p in [mcap, *glob.glob(mcap[: -len(".mcap")] + ".*.mcap")] if os.path.lexists(p)]:
        try:
            os.unlink(stale)
        except OSError as e:
            raise os_error("--out", args.out, e) from None
    if args.secure and not args.endpoint:
        raise InputError("--secure: give the --endpoint the configs were generated for (tls/HOST:PORT)")
    endpoint = args.endpoint or f"tcp/127.0.0.1:{free_port()}"
    log_dir = os.path.join(args.out, "logs", spec.name)
    with writing_below("--out", args.out):  # the services' logs go below --out too
        if not mavlink_run.wanted(args):
            return _fly(args, spec, map_arg, mission_path, mcap, endpoint, log_dir, "", on_started)
        with mavlink_run.vehicle_link(args, map_arg, spec.start, log_dir) as link:
            return _fly(args, spec, map_arg, mission_path, mcap, endpoint, log_dir, link, on_started)


def _fly(
    args: argparse.Namespace,
    spec: MissionSpec,
    map_arg: str,
    mission_path: str,
    mcap: str,
    endpoint: str,
    log_dir: str,
    link: str,
    on_started: Callable[[Any], None] | None,
) -> dict[str, Any]:
    from harpia.deploy.config import LauncherConfig, MeshConfig, MissionOptions, ServiceSpec
    from harpia.deploy.launcher import Launcher

    cfg = LauncherConfig(
        mesh=MeshConfig(endpoint=endpoint, uav=args.uav, zenoh_config_dir=args.secure),
        mission=MissionOptions(
            map=map_arg, drone=args.drone or "", health=args.health, seed=args.seed, start=spec.start
        ),
        services=_services(args, spec, link),
    )
    # The recorder keeps every service's command line, so that `harpia replay --check` can
    # rebuild each core exactly as it ran.
    # (A bridge is listed as `bridge`: its inputs are an autopilot's, not replayable.)
    bridge = registry.alternative(VEHICLE).name
    argvs = {(bridge if link and sv.name == VEHICLE else sv.name): Launcher(cfg).command(sv)[3:] for sv in cfg.services}
    rec_args = ["--out", mcap, "--mission", mission_path, "--meta", "services=" + json.dumps(argvs)]
    cfg = msgspec.structs.replace(
        cfg,
        services=[
            ServiceSpec(name=registry.RECORDER, module=registry.get(registry.RECORDER).module, args=rec_args),
            *cfg.services,
        ],
    )
    say: Callable[[str], None] = (lambda _m: None) if args.quiet else (lambda m: print(m, file=sys.stderr, flush=True))
    t0 = time.monotonic()
    summary: MissionSummary | None = None
    # Starting all services takes ~3 s here; under load (benchmarks, CI) allow more.
    cfg = msgspec.structs.replace(cfg, launcher=msgspec.structs.replace(cfg.launcher, start_timeout_s=60.0))
    memory: dict[str, float] = {}
    restarts: dict[str, int] = {}
    with Launcher(cfg, log_dir=log_dir) as launcher:
        say(f"mesh up ({len(cfg.services)} services) in {time.monotonic() - t0:.1f} s; mission {spec.name!r}")
        with _operator_bus(args, endpoint) as bus:
            for name in (MISSION_STATUS, GOALS_ACCEPTED):
                bus.subscribe(topic(name))
            time.sleep(0.05)  # let the subscriptions reach the router before the start
            bus.publish(
                topic(GOALS_REQUEST),
                MissionStart(mission=spec, assumed_health=args.assumed_health, engine=args.engine, uav=args.uav),
            )
            if on_started is not None:
                on_started(launcher)  # tests: e.g. kill a service while the mission flies
            summary = _wait(bus, args.timeout, say)
            if summary is not None:
                _wait_recorded(bus, args.uav, MISSION_STATUS, summary.seq + 1, 10.0)
        memory = peak_rss_mb(launcher.pids())
        restarts = {k: v for k, v in launcher.restarts().items() if v}
    wall = time.monotonic() - t0
    if summary is None:
        raise MeshError(f"no mission summary within {args.timeout:.0f} s (recording: {mcap})")
    out = summary_json(summary, wall, mcap)
    out["memory_peak_mb"] = memory
    out["memory_peak_total_mb"] = round(sum(memory.values()), 1)
    out["restarts"] = restarts
    return out


def run(args: argparse.Namespace, demo: bool) -> int:
    out = execute(args, demo)
    if args.json:
        print_json(out)
    else:
        _print_summary(out)
    return EXIT_BY_STATUS.get(str(out["status"]), 1)


def _operator_bus(args: argparse.Namespace, endpoint: str) -> Any:
    """This command's own session: the operator's identity in the secure profile."""
    from harpia.services.mesh.zenoh_bus import ZenohBus

    if args.secure:
        import zenoh

        conf = zenoh.Config.from_file(os.path.join(args.secure, "operator.json5"))
        return ZenohBus(uav=args.uav, endpoint=endpoint, config=conf)
    return ZenohBus(uav=args.uav, endpoint=endpoint)


def _wait(bus: Any, timeout: float, say: Any) -> MissionSummary | None:
    last = ""
    for msg in receive_until(bus, timeout, poll=0.2):
        if isinstance(msg, MissionSummary):
            return msg
        if isinstance(msg, GoalAck) and not msg.accepted:
            raise InputError(f"mission refused: {msg.reason}")
        if isinstance(msg, MissionStatus):
            line = f"[t={msg.t:7.0f} s] {msg.state:<10} {msg.action} battery {msg.battery_pct:5.1f} % {msg.text}"
            if line != last:
                say(line.rstrip())
                last = line
    return None


def peak_rss_mb(pids: dict[str, int]) -> dict[str, float]:
    """Peak resident memory (VmHWM) of each mesh process, in MB, read from /proc."""
    out: dict[str, float] = {}
    for name, pid in sorted(pids.items()):
        try:
            with open(f"/proc/{pid}/status") as f:
                for line in f:
                    if line.startswith("VmHWM:"):
                        out[name] = round(int(line.split()[1]) / 1024, 1)
        except OSError:
            continue
    return out


def _wait_recorded(bus: Any, uav: str, name: str, count: int, timeout: float) -> None:
    """Wait (bounded) until the recorder has written `count` messages of a topic, so that
    stopping the mesh does not cut the summary out of the recording."""
    from harpia.replay.recorder import COUNTS_KEY

    key, want = COUNTS_KEY.format(uav=uav), topic(name).key(uav)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for reply in bus.session.get(key, timeout=1.0):
            if reply.ok is not None and msgspec.json.decode(reply.ok.payload.to_bytes()).get(want, 0) >= count:
                return
        time.sleep(0.02)
    print(f"harpia run: warning: the recorder did not confirm {name} within {timeout:g} s", file=sys.stderr)


def summary_json(s: MissionSummary, wall: float, mcap: str) -> dict[str, Any]:
    return {
        "status": s.status,
        "reason": s.reason,
        "goals_total": s.goals_total,
        "goals_achieved": s.goals_achieved,
        "replans": s.replans,
        "plan_time_s": {"mean": round(s.wall_plan_time_mean_s, 4), "max": round(s.wall_plan_time_max_s, 4)},
        "path_planners": {p.planner: p.count for p in s.path_planners},
        "path_time_s": round(s.wall_path_time_s, 4),
        "battery_min_pct": round(s.battery_min_pct, 2),
        "battery_final_pct": round(s.battery_final_pct, 2),
        "landed_at": s.landed_at or None,
        "nfz_violations": s.nfz_violations,
        "distance_m": round(s.distance_m, 1),
        "mission_time_s": round(s.mission_time_s, 1),
        "wall_time_s": round(wall, 2),
        "mcap": mcap,
        "dropped_goals": [msgspec.to_builtins(d) for d in s.dropped_goals],
        "goals": [msgspec.to_builtins(g) for g in s.goals],
    }


def _print_summary(o: dict[str, Any]) -> None:
    print(f"mission {o['status']}" + (f": {o['reason']}" if o["reason"] else ""))
    print(f"  goals       {o['goals_achieved']}/{o['goals_total']}, replans {o['replans']}")
    print(f"  battery     min {o['battery_min_pct']} %, final {o['battery_final_pct']} %, landed at {o['landed_at']}")
    print(f"  flight      {o['distance_m']} m in {o['mission_time_s']} s simulated ({o['wall_time_s']} s wall)")
    print(
        f"  planning    mean {o['plan_time_s']['mean']} s, max {o['plan_time_s']['max']} s; routes {o['path_planners']}"
    )
    print(f"  no-fly-zone violations {o['nfz_violations']}")
    for g in o.get("goals", []):
        goal = g["goal"]
        what = f"{goal['action']} {goal['region']}" + (f" ({goal['agent']})" if goal.get("agent") else "")
        done = "achieved" if g["achieved"] else "NOT achieved"
        print(
            f"  goal        {what}: {done}, covered {g['covered_pct']:.1f} %, "
            f"{g['photos']} photos, {g['litres']:.1f} l, {g['sorties']} sorties"
        )
    for d in o.get("dropped_goals", []):
        goal = d["goal"]
        print(f"  dropped     {goal['action']} {goal['region']}: {d['reason']}")
    if o.get("memory_peak_mb"):
        print(f"  memory      {o['memory_peak_total_mb']} MB peak RSS over {len(o['memory_peak_mb'])} processes")
    print(f"  recording   {o['mcap']}")
