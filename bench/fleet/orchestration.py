"""Orchestration of one fleet: the router, the observer, every drone's Launcher and services,
the missions flown over the mesh, and the stop of everything afterwards.

One router carries every drone. Each drone `uavK` gets its own Launcher with
`[mesh] router = false` (it joins that router), i.e. its own processes for DRONE_SERVICES plus a
recorder. Before stopping, CPU seconds and peak RSS of every process are read from /proc.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from harpia.bench.fleet.analysis import check_recording, latencies
from harpia.bench.fleet.missions import DroneMission
from harpia.bench.fleet.procstats import leftovers, mem_available_kb, proc_stat, status_kb
from harpia.bench.fleet.results import DroneResult, FleetResult
from harpia.deploy import registry
from harpia.schemas.base import EngineName
from harpia.schemas.errors import MeshError
from harpia.schemas.topics import GOALS_ACCEPTED, GOALS_REQUEST, MISSION_STATUS
from harpia.services.mesh.ports import free_port

if TYPE_CHECKING:
    from harpia.deploy.config import ServiceSpec

# The services every drone runs: the registry's standard mesh but its recorder, which is added
# beside them with the others' command lines.
DRONE_SERVICES = tuple(d.name for d in registry.services() if d.name != registry.RECORDER)
# Stop adding drones when less than this much memory would be left (the machine is shared).
MEM_RESERVE_KB = 3 * 1024 * 1024
STOP_TIMEOUT_S = 10.0  # per launcher: SIGTERM, then SIGKILL at this deadline
# The planning engines a MissionStart may ask for (its `engine` field).
Engine = EngineName


def drone_service_specs(d: DroneMission, zconf: Sequence[str]) -> list[ServiceSpec]:
    """One drone's service specs (without its recorder): the vehicle starts at the mission's
    start; every service gets the fleet's Zenoh config arguments, if any."""
    from harpia.deploy.config import ServiceSpec

    return [
        ServiceSpec(
            name=s,
            module=registry.get(s).module,
            restart=False,
            args=(["--start", d.mission["start"]] if s == "vehicle" else []) + list(zconf),
        )
        for s in DRONE_SERVICES
    ]


# ---- processes ---------------------------------------------------------------------------------
def _spawn(cmd: Sequence[str], log: str, stdout: int | None = None) -> subprocess.Popen[bytes]:
    with open(log, "ab") as f:
        return subprocess.Popen(
            list(cmd),
            stdin=subprocess.DEVNULL,
            stdout=stdout if stdout is not None else f,
            stderr=f,
            start_new_session=True,  # its own group: killpg reaches whatever it spawned
            env=dict(os.environ, PYTHONUNBUFFERED="1"),
        )


def _stop(p: subprocess.Popen[bytes], timeout: float = 5.0) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(p.pid, signal.SIGTERM)
    try:
        p.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=timeout)
    # A grandchild may outlive its leader: the group goes too.
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(p.pid, signal.SIGKILL)


def _wait_port(port: int, p: subprocess.Popen[bytes], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if p.poll() is not None:
            raise MeshError(f"router exited at start with status {p.returncode}")
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.05)
    raise MeshError(f"router not listening on port {port} after {timeout:g} s")


# ---- one fleet -----------------------------------------------------------------------------------
def zenoh_configs(endpoint: str, work: str, lease_ms: int) -> tuple[str, str]:
    """JSON5 files for the router and for every client with this lease (ms): the project's
    make_config settings otherwise. The lease is how long a peer may stay silent before its session
    (and with it its liveliness tokens) is dropped; 1 s by default (zenoh_bus.make_config)."""
    common = {
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": True}},
        "transport": {"link": {"tx": {"lease": lease_ms}}},
    }
    router = {
        **common,
        "mode": "router",
        "listen": {"endpoints": [endpoint]},
        "timestamping": {"enabled": {"router": True}},
    }
    client = {
        **common,
        "mode": "client",
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        "connect": {
            "endpoints": [endpoint],
            "timeout_ms": 60000,
            "exit_on_failure": True,
            "retry": {"period_init_ms": 50, "period_max_ms": 500, "period_increase_factor": 2},
        },
    }
    paths = os.path.join(work, "zenoh-router.json5"), os.path.join(work, "zenoh-client.json5")
    for path, doc in zip(paths, (router, client), strict=True):
        with open(path, "w") as f:
            json.dump(doc, f, indent=1)  # JSON is JSON5
    return paths


def _launcher_config(
    d: DroneMission, endpoint: str, work: str, engine_timeout: float, client_conf: str = ""
) -> tuple[Any, str]:
    from harpia.deploy.config import LauncherConfig, LauncherOptions, MeshConfig, MissionOptions, ServiceSpec
    from harpia.deploy.launcher import Launcher

    mission_path = os.path.join(work, f"{d.uav}.json")
    with open(mission_path, "w") as f:
        json.dump(d.mission, f)
    mcap = os.path.join(work, f"{d.uav}.mcap")
    zconf = ["--zenoh-config", client_conf] if client_conf else []
    services = drone_service_specs(d, zconf)
    cfg = LauncherConfig(
        mesh=MeshConfig(endpoint=endpoint, uav=d.uav, router=False),
        mission=MissionOptions(map=d.map, seed=d.seed, start=d.mission["start"]),
        launcher=LauncherOptions(start_timeout_s=engine_timeout),
        services=services,
    )
    # As `harpia run` does: the recorder keeps each service's command line for replay --check.
    argvs = {sv.name: Launcher(cfg).command(sv)[3:] for sv in services}
    rec = ServiceSpec(
        name=registry.RECORDER,
        module=registry.get(registry.RECORDER).module,
        restart=False,
        args=["--out", mcap, "--mission", mission_path, "--meta", "services=" + json.dumps(argvs), *zconf],
    )
    return LauncherConfig(mesh=cfg.mesh, mission=cfg.mission, launcher=cfg.launcher, services=[rec, *services]), mcap


def run_fleet(
    missions: Sequence[DroneMission],
    work: str,
    timeout_s: float = 300.0,
    start_timeout_s: float = 300.0,
    batch: int = 4,
    engine: Engine = "auto",
    say: Any = None,
    lease_ms: int = 0,
) -> FleetResult:
    """Fly every mission at once on one router; stop everything; the figures.

    Drones are started `batch` at a time (their launchers in parallel threads); before each batch
    the memory left is checked, and no more drones are added when less than MEM_RESERVE_KB would
    remain (estimated from the drones already up): `limit` then says so. `lease_ms` > 0 gives the
    router and every service process a Zenoh config with that lease (0: the project's default)."""
    from harpia.deploy.launcher import Launcher

    log = say or (lambda _m: None)
    os.makedirs(work, exist_ok=True)
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    res = FleetResult(asked=len(missions), mem_available_before_mb=mem_available_kb() / 1024, lease_ms=lease_ms)
    res.mem_available_min_mb = res.mem_available_before_mb
    res.results = [DroneResult(uav=d.uav, mission=d.mission["name"]) for d in missions]
    groups: list[int] = []
    launchers: list[tuple[int, Launcher, str]] = []
    holders: list[_Holder] = []
    router_conf, client_conf = zenoh_configs(endpoint, work, lease_ms) if lease_ms else ("", "")
    router_cmd = [sys.executable, "-m", "harpia.deploy.router", "--listen", endpoint]
    router = _spawn(router_cmd + (["--config", router_conf] if router_conf else []), os.path.join(work, "router.log"))
    groups.append(router.pid)
    observer: subprocess.Popen[bytes] | None = None
    obs_out = os.path.join(work, "observer.jsonl")
    try:
        _wait_port(port, router, 30.0)
        observer = _spawn(
            [
                sys.executable,
                "-m",
                "harpia.bench.fleet",
                "observe",
                "--endpoint",
                endpoint,
                "--out",
                obs_out,
                "--lease-ms",
                str(lease_ms),
            ],
            os.path.join(work, "observer.log"),
            stdout=subprocess.PIPE,
        )
        groups.append(observer.pid)
        assert observer.stdout is not None
        if observer.stdout.readline().strip() != b"ready":
            raise MeshError(f"observer did not start (see {work}/observer.log)")
        t0 = time.monotonic()
        per_drone_kb = 0.0
        for i in range(0, len(missions), batch):
            chunk = list(range(i, min(i + batch, len(missions))))
            avail = mem_available_kb()
            res.mem_available_min_mb = min(res.mem_available_min_mb, avail / 1024)
            if per_drone_kb and avail - per_drone_kb * len(chunk) < MEM_RESERVE_KB:
                res.limit = (
                    f"memory: {avail / 1024:.0f} MB available, ~{per_drone_kb / 1024:.0f} MB per drone, "
                    f"{MEM_RESERVE_KB // 1024} MB kept free"
                )
                log(f"fleet: not starting drones {i + 1}..{len(missions)}: {res.limit}")
                break
            before = avail
            started = _start_batch(
                missions, chunk, endpoint, work, start_timeout_s, launchers, groups, res, log, holders, client_conf
            )
            if not started:
                break
            used = before - mem_available_kb()
            per_drone_kb = max(per_drone_kb, used / len(chunk))
        res.start_wall_s = time.monotonic() - t0
        for idx, lch, _ in launchers:
            res.results[idx].cpu_start_s = _drone_stats(lch, res.results[idx], cpu_only=True)
        res.started = len(launchers)
        log(f"fleet: {res.started} drones live in {res.start_wall_s:.1f} s; missions start")
        if launchers:
            _fly(missions, launchers, endpoint, timeout_s, engine, res, log, lease_ms)
        res.mem_available_min_mb = min(res.mem_available_min_mb, mem_available_kb() / 1024)
        for idx, lch, _ in launchers:
            _drone_stats(lch, res.results[idx])
            res.results[idx].restarts = sum(lch.restarts().values())
        st = proc_stat(router.pid)
        if st:
            res.router_cpu_s, res.router_hwm_mb = st.cpu_s, st.hwm_kb / 1024
        ost = proc_stat(observer.pid)
        res.observer_hwm_mb = ost.hwm_kb / 1024 if ost else 0.0
        res.runner_hwm_mb = status_kb(os.getpid())[0] / 1024
    finally:
        _stop_all(holders, batch)
        if observer is not None:
            _stop(observer, 10.0)
            if observer.stdout is not None:
                observer.stdout.close()
        _stop(router)
        res.leftover = leftovers(groups)
    if os.path.exists(obs_out):
        with open(obs_out) as f:
            res.latency_s = latencies(json.loads(line) for line in f if line.strip())
    for idx, _, mcap in launchers:
        r = res.results[idx]
        r.mcap = mcap
        if os.path.exists(mcap):
            r.loss = check_recording(mcap)
    return res


def _start_batch(
    missions: Sequence[DroneMission],
    chunk: list[int],
    endpoint: str,
    work: str,
    timeout_s: float,
    launchers: list[tuple[int, Any, str]],
    groups: list[int],
    res: FleetResult,
    log: Any,
    holders: list[_Holder],
    client_conf: str,
) -> bool:
    from harpia.deploy.launcher import Launcher

    made = []
    for i in chunk:
        cfg, mcap = _launcher_config(missions[i], endpoint, work, timeout_s, client_conf)
        made.append((i, Launcher(cfg, log_dir=os.path.join(work, "logs", missions[i].uav)), mcap))
    errors: dict[int, str] = {}
    for _, lch, _ in made:
        # The thread that spawns a service must outlive it: the launcher sets PR_SET_PDEATHSIG,
        # which fires when the spawning *thread* exits. So each launcher lives in a thread of its
        # own that starts it, waits for the fleet's end and stops it.
        h = _Holder(lch, timeout_s)
        h.thread.start()
        holders.append(h)
    for (i, _, _), h in zip(made, holders[len(holders) - len(made) :], strict=True):
        h.started.wait()
        if h.error:
            errors[i] = h.error
    for i, lch, mcap in made:
        if i in errors:
            res.results[i].status = f"start failed: {errors[i]}"
            res.limit = res.limit or f"start: {errors[i]}"
            log(f"fleet: {missions[i].uav} did not start: {errors[i]}")
            continue
        launchers.append((i, lch, mcap))
        groups.extend(lch.pids().values())
    return not errors


def _drone_stats(lch: Any, r: DroneResult, cpu_only: bool = False) -> float:
    cpu, hwm = 0.0, 0.0
    for name, pid in lch.pids().items():
        st = proc_stat(pid)
        if st is None:
            continue
        cpu += st.cpu_s
        hwm += st.hwm_kb / 1024
        if not cpu_only:
            r.per_service_cpu_s[name] = round(st.cpu_s, 2)
            r.per_service_hwm_mb[name] = round(st.hwm_kb / 1024, 1)
    if not cpu_only:
        r.cpu_s, r.hwm_mb = cpu, hwm
    return cpu


def _fly(
    missions: Sequence[DroneMission],
    launchers: list[tuple[int, Any, str]],
    endpoint: str,
    timeout_s: float,
    engine: Engine,
    res: FleetResult,
    log: Any,
    lease_ms: int = 0,
) -> None:
    """Publish every MissionStart back to back, then collect the summaries (bounded). A drone
    that lost a service (its launcher does not restart it here) is given up at once."""
    from harpia.schemas.drone import load_profile
    from harpia.schemas.geo import resolve_map
    from harpia.schemas.goals import GoalAck, MissionStart
    from harpia.schemas.mission import MissionSummary
    from harpia.schemas.missionfile import parse_mission
    from harpia.schemas.topics import decode, split_key, topic
    from harpia.services.mesh.zenoh_bus import ZenohBus, make_config

    profile = load_profile(None)
    by_uav = {missions[i].uav: i for i, _, _ in launchers}
    starts = {}
    for uav, i in by_uav.items():
        d = missions[i]
        starts[uav] = MissionStart(
            mission=parse_mission(d.mission, resolve_map(d.map), profile, uav),
            engine=engine,
            uav=uav,
        )
    extra = {"transport/link/tx/lease": lease_ms} if lease_ms else None
    conf = make_config("client", [endpoint], extra=extra)
    lch_of = {missions[i].uav: lch for i, lch, _ in launchers}
    with ZenohBus(uav="fleet", endpoint=endpoint, config=conf) as bus:
        for uav in by_uav:
            bus.subscribe(topic(MISSION_STATUS), uav)
            bus.subscribe(topic(GOALS_ACCEPTED), uav)
        time.sleep(0.2)  # let the subscriptions reach the router before the starts
        t_start = {}
        for uav, msg in starts.items():
            t_start[uav] = time.monotonic()
            bus.publish(topic(GOALS_REQUEST), msg, uav)
        t0 = min(t_start.values())
        deadline = t0 + timeout_s
        waiting = set(by_uav)
        next_look = 0.0
        while waiting and time.monotonic() < deadline:
            if time.monotonic() >= next_look:
                next_look = time.monotonic() + 0.5
                for uav in list(waiting):
                    # restart = false: a service whose process is gone stays gone.
                    lost = {*DRONE_SERVICES, "recorder"} - set(lch_of[uav].pids())
                    if lost:
                        res.results[by_uav[uav]].status = "lost a service: " + ", ".join(sorted(lost))
                        waiting.discard(uav)
            env = bus.recv(0.2)
            if env is None:
                continue
            r = split_key(env.key)
            if r is None or r[0] not in waiting:
                continue
            try:
                m = decode(r[1], env.payload)
            except Exception:
                continue
            dr = res.results[by_uav[r[0]]]
            if isinstance(m, GoalAck) and not m.accepted:
                dr.status = f"refused: {m.reason}"
                waiting.discard(r[0])
            elif isinstance(m, MissionSummary):
                dr.status, dr.goals = m.status, f"{m.goals_achieved}/{m.goals_total}"
                dr.wall_s, dr.mission_time_s = time.monotonic() - t_start[r[0]], m.mission_time_s
                waiting.discard(r[0])
                log(f"fleet: {r[0]} {m.status} {dr.goals} in {dr.wall_s:.1f} s wall ({len(waiting)} flying)")
        for uav in waiting:
            res.results[by_uav[uav]].status = f"no summary within {timeout_s:g} s"
        res.missions_wall_s = time.monotonic() - t0


class _Holder:
    """A thread that starts one launcher, keeps it (and so its children) alive, and stops it."""

    def __init__(self, launcher: Any, timeout_s: float) -> None:
        self.launcher = launcher
        self.timeout_s = timeout_s
        self.error = ""
        self.started = threading.Event()
        self.release = threading.Event()
        self.thread = threading.Thread(target=self._run, name=f"fleet-{launcher.config.mesh.uav}", daemon=True)

    def _run(self) -> None:
        try:
            self.launcher.start(self.timeout_s)
        except Exception as e:
            self.error = f"{type(e).__name__}: {e}"
            self.started.set()
            return  # start() stopped what it had started
        self.started.set()
        self.release.wait()
        self.launcher.stop(STOP_TIMEOUT_S)


def _stop_all(holders: Sequence[_Holder], batch: int) -> None:
    # A batch at a time: 100+ Python processes exiting at once on 2 cores took more than the
    # launcher's SIGTERM grace (paths and planning were SIGKILLed at N=16 with all in parallel).
    for i in range(0, len(holders), batch):
        chunk = holders[i : i + batch]
        for h in chunk:
            h.release.set()
        for h in chunk:
            h.thread.join(timeout=STOP_TIMEOUT_S + 10.0)
