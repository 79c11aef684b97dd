"""Several drones on one mesh, and the load benchmark (issue 8 item 5).

`python -m harpia.bench.fleet [--sizes 1,4,16] [--seed S] [--out docs/bench/fleet.md]`
flies N simulated drones at once for each N and writes the report; `... fleet run --drones N`
flies one fleet and prints its figures as JSON.

One router (a process of this module) carries every drone. Each drone `uavK` gets its own
Launcher with `[mesh] router = false` (it joins that router), i.e. its own vehicle, paths,
planning, fault, goals, mission and recorder processes, and its own mission drawn reproducibly
from the seed (2-4 take_image goals a full battery can survey, on the campus or farm map). A
passive observer process timestamps (time.monotonic) every control message it sees, for the
request -> answer latencies; the recordings give the loss checks: per publisher and topic, `seq`
must run 0..max without gaps, and every command must have its ack (and its done when accepted),
every planning problem its plan, every fault query its decision, every paths request its reply.
Before stopping, CPU seconds and peak RSS (VmHWM) of every process are read from /proc.
"""

from __future__ import annotations

import contextlib
import json
import os
import shlex
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter, defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from harpia.bench.report import header
from harpia.schemas.errors import InputError, MeshError
from harpia.services.mesh.argparsing import ArgParser, guarded, print_json
from harpia.services.mesh.outpaths import atomic_write_text, parse_check

SERVICES = ("vehicle", "paths", "planning", "fault", "goals", "mission")
MAPS = ("campus", "farm")
# Control topics: everything the mission's correctness depends on (telemetry and log are checked
# for gaps too but reported apart: telemetry is a stream, log lines are not control).
CONTROL = (
    "vehicle/command",
    "vehicle/reply",
    "goals/request",
    "goals/accepted",
    "planning/problem",
    "planning/plan",
    "fault/query",
    "fault/decision",
    "paths/request",
    "paths/reply",
    "mission/dispatch",
    "mission/status",
)
OBSERVED = ("fault/*", "planning/*", "paths/*", "vehicle/command", "vehicle/reply")
_TICK = os.sysconf("SC_CLK_TCK")
_PAGE_KB = os.sysconf("SC_PAGE_SIZE") // 1024
# Stop adding drones when less than this much memory would be left (the machine is shared).
MEM_RESERVE_KB = 3 * 1024 * 1024
STOP_TIMEOUT_S = 10.0  # per launcher: SIGTERM, then SIGKILL at this deadline


# ---- missions ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class DroneMission:
    uav: str
    map: str
    mission: dict[str, Any]  # the mission file's JSON document
    seed: int


def fleet_missions(
    n: int, seed: int, maps: Sequence[str] = MAPS, goals: tuple[int, int] = (2, 4)
) -> list[DroneMission]:
    """N missions, one per drone uav1..uavN, reproducible from `seed`: maps in turn, 2-4
    take_image goals drawn from the regions a full battery can survey (table3.feasible_regions)."""
    from harpia.bench.table3 import feasible_regions
    from harpia.schemas.geo import resolve_map

    if n < 1:
        raise InputError(f"--drones {n}: must be at least 1")
    if not maps:
        raise InputError("--maps: no map given")
    regions = {m: feasible_regions(m) for m in dict.fromkeys(maps)}
    out = []
    for i in range(n):
        m = maps[i % len(maps)]
        if len(regions[m]) < goals[0]:
            raise InputError(f"map {m}: only {len(regions[m])} regions a full battery can survey")
        rng = np.random.default_rng([seed, i])
        k = min(int(rng.integers(goals[0], goals[1] + 1)), len(regions[m]))
        picked = sorted(rng.choice(regions[m], size=k, replace=False).tolist())
        bases = sorted(resolve_map(m).bases)
        start = bases[int(rng.integers(len(bases)))]
        uav = f"uav{i + 1}"
        doc = {
            "name": f"fleet-{uav}-{m}-g{k}-s{seed}",
            "start": start,
            "end": start,
            "goals": [{"action": "take_image", "region": r} for r in picked],
        }
        out.append(DroneMission(uav=uav, map=m, mission=doc, seed=seed + i))
    return out


# ---- processes ---------------------------------------------------------------------------------
def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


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


@dataclass
class ProcStat:
    cpu_s: float  # user + system, with reaped children (a planner subprocess)
    hwm_kb: int  # peak resident set (VmHWM)
    rss_kb: int


def proc_stat(pid: int) -> ProcStat | None:
    """CPU seconds and peak RSS of a process and the live members of its process group."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rpartition(")")[2].split()
    except OSError:
        return None
    # After ")": state is fields[0]; utime, stime, cutime, cstime are stat fields 14-17.
    cpu = sum(int(x) for x in fields[11:15]) / _TICK
    hwm, rss = _status_kb(pid)
    for other in _group_members(pid):
        try:
            with open(f"/proc/{other}/stat") as f:
                of = f.read().rpartition(")")[2].split()
        except OSError:
            continue
        cpu += sum(int(x) for x in of[11:15]) / _TICK
        h, r = _status_kb(other)
        hwm, rss = hwm + h, rss + r
    return ProcStat(cpu, hwm, rss)


def _status_kb(pid: int) -> tuple[int, int]:
    hwm = rss = 0
    with contextlib.suppress(OSError), open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                hwm = int(line.split()[1])
            elif line.startswith("VmRSS:"):
                rss = int(line.split()[1])
    return hwm, rss


def _group_members(pgid: int) -> list[int]:
    """Processes of group `pgid` other than its leader."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit() or int(d) == pgid:
            continue
        try:
            with open(f"/proc/{d}/stat") as f:
                fields = f.read().rpartition(")")[2].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            out.append(int(d))
    return out


def leftovers(groups: Iterable[int]) -> list[int]:
    """Live (non-zombie) processes still in any of these process groups."""
    gs = set(groups)
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as f:
                fields = f.read().rpartition(")")[2].split()
        except OSError:
            continue
        if int(fields[2]) in gs and fields[0] != "Z":
            out.append(int(d))
    return out


def mem_available_kb() -> int:
    with open("/proc/meminfo") as f:
        for line in f:
            if line.startswith("MemAvailable:"):
                return int(line.split()[1])
    return 0


# ---- the observer: a passive process timestamping arrivals -------------------------------------
def observe(endpoint: str, out: str, lease_ms: int = 0) -> int:
    """Subscribe to every drone's control keys, keep (monotonic time, key, payload) per sample,
    write them as JSON lines at SIGTERM. The callback only appends: the time is taken on Zenoh's
    thread as the sample arrives, not when some loop gets to it."""
    import zenoh
    from harpia.services.mesh.zenoh_bus import (
        LIVELINESS_PREFIX,
        close_session,
        make_config,
        open_session,
        undeclare,
    )

    got: list[tuple[float, str, bytes]] = []
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())

    def cb(s: zenoh.Sample) -> None:
        got.append((time.monotonic(), str(s.key_expr), s.payload.to_bytes()))

    extra = {"transport/link/tx/lease": lease_ms} if lease_ms else None
    session = open_session(make_config("client", [endpoint], extra=extra), endpoint)
    try:
        subs = [session.declare_subscriber(f"harpia/*/{k}", cb) for k in OBSERVED]
        token = session.liveliness().declare_token(f"{LIVELINESS_PREFIX}/fleet-observer/observer")
        print("ready", flush=True)
        stop.wait()
        undeclare(token)
        for s in subs:
            undeclare(s)
    finally:
        close_session(session)
    text = "".join(
        json.dumps({"t": t, "key": key, "p": p.decode("utf-8", "replace")}) + "\n" for t, key, p in list(got)
    )
    atomic_write_text("--out", out, text)
    return 0


def latencies(lines: Iterable[dict[str, Any]]) -> dict[str, list[float]]:
    """Request -> answer wall times (s) per kind, from the observer's arrivals."""
    from harpia.schemas import topics as reg

    asked: dict[tuple[str, str, Any], float] = {}
    out: dict[str, list[float]] = defaultdict(list)
    for rec in sorted(lines, key=lambda r: float(r["t"])):
        r = reg.split_key(rec["key"])
        if r is None:
            continue
        try:
            msg = reg.decode(r[1], rec["p"].encode())
        except Exception:
            continue
        ident = _identity(r[1].name, msg)
        if ident is None:
            continue
        kind, key, is_answer = ident
        k = (r[0], kind, key)
        if not is_answer:
            asked.setdefault(k, float(rec["t"]))
        elif k in asked:
            out[kind].append(float(rec["t"]) - asked.pop(k))
    return dict(out)


def _identity(topic_name: str, msg: Any) -> tuple[str, Any, bool] | None:
    """(pairing kind, id, is the answer) of a control message; None if it pairs with nothing."""
    kind = type(msg).__name__
    if topic_name == "fault/query":
        return ("fault", msg.query_id, False)
    if topic_name == "fault/decision":
        return ("fault", msg.query_id, True)
    if topic_name == "planning/problem":
        return ("plan", msg.problem_id, False)
    if topic_name == "planning/plan":
        return ("plan", msg.problem_id, True)
    if topic_name == "paths/request":
        return (kind.removesuffix("Request").lower(), msg.req_id, False)
    if topic_name == "paths/reply":
        return (kind.removesuffix("Reply").lower(), msg.req_id, True)
    if topic_name == "vehicle/command":
        return ("ack", msg.cmd_id, False)
    if topic_name == "vehicle/reply" and kind == "CommandAck":
        return ("ack", msg.cmd_id, True)
    return None


# ---- loss checks on a recording ----------------------------------------------------------------
@dataclass
class LossReport:
    messages: int = 0
    control_messages: int = 0
    seq_gaps: dict[str, int] = field(default_factory=dict)  # "topic@src" -> missing seq numbers
    seq_dups: dict[str, int] = field(default_factory=dict)
    unpaired: dict[str, int] = field(default_factory=dict)  # "kind" -> requests with no answer
    complete: bool = True

    @property
    def control_lost(self) -> int:
        gaps = sum(v for k, v in self.seq_gaps.items() if k.partition("@")[0] in CONTROL)
        return gaps + sum(self.unpaired.values())


def check_recording(path: str) -> LossReport:
    """Seq gaps per (topic, publisher) and request/answer pairing in one drone's recording."""
    from harpia.replay.reader import read_recording

    rec = read_recording(path)
    rep = LossReport(complete=rec.complete)
    seqs: dict[str, list[int]] = defaultdict(list)
    asked: Counter[tuple[str, Any]] = Counter()
    answered: Counter[tuple[str, Any]] = Counter()
    cmds_accepted: set[int] = set()
    done: Counter[int] = Counter()
    for m in rec.messages:
        if not m.topic:
            continue
        msg = m.message
        rep.messages += 1
        rep.control_messages += m.topic in CONTROL
        if msg.src:  # the operator's MissionStart and the launcher's lines have no publisher seq
            seqs[f"{m.topic}@{msg.src}"].append(int(msg.seq))
        ident = _identity(m.topic, msg)
        if ident is not None:
            (answered if ident[2] else asked)[(ident[0], ident[1])] += 1
        if m.topic == "vehicle/reply":
            if type(msg).__name__ == "CommandAck" and msg.accepted:
                cmds_accepted.add(int(msg.cmd_id))
            elif type(msg).__name__ == "CommandDone":
                done[int(msg.cmd_id)] += 1
    for k, s in seqs.items():
        distinct = set(s)
        missing = max(distinct) + 1 - len(distinct)
        if missing:
            rep.seq_gaps[k] = missing
        if len(s) != len(distinct):
            rep.seq_dups[k] = len(s) - len(distinct)
    for (kind, ident), n in asked.items():
        lack = n - answered.get((kind, ident), 0)
        if lack > 0:
            rep.unpaired[kind] = rep.unpaired.get(kind, 0) + lack
    no_done = sum(1 for c in cmds_accepted if done[c] == 0)
    if no_done:
        rep.unpaired["done"] = no_done
    return rep


# ---- one fleet -----------------------------------------------------------------------------------
@dataclass
class DroneResult:
    uav: str
    mission: str
    status: str = "not started"
    goals: str = ""
    wall_s: float = 0.0  # MissionStart published -> MissionSummary received
    mission_time_s: float = 0.0
    cpu_start_s: float = 0.0  # every process of the drone, from spawn to all services live
    cpu_s: float = 0.0  # ... to the end of the mission
    hwm_mb: float = 0.0  # sum of the processes' peak RSS
    per_service_hwm_mb: dict[str, float] = field(default_factory=dict)
    per_service_cpu_s: dict[str, float] = field(default_factory=dict)
    restarts: int = 0
    loss: LossReport | None = None
    mcap: str = ""


@dataclass
class FleetResult:
    asked: int
    started: int = 0
    results: list[DroneResult] = field(default_factory=list)
    start_wall_s: float = 0.0  # spawning all drones' processes until all are live
    missions_wall_s: float = 0.0  # first MissionStart to last summary (or the deadline)
    latency_s: dict[str, list[float]] = field(default_factory=dict)
    router_cpu_s: float = 0.0
    router_hwm_mb: float = 0.0
    observer_hwm_mb: float = 0.0
    runner_hwm_mb: float = 0.0
    leftover: list[int] = field(default_factory=list)
    limit: str = ""  # why fewer drones than asked were started
    lease_ms: int = 0
    mem_available_before_mb: float = 0.0
    mem_available_min_mb: float = 0.0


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
    services = [
        ServiceSpec(
            name=s,
            module=f"harpia.services.{s}.service",
            restart=False,
            args=(["--start", d.mission["start"]] if s == "vehicle" else []) + zconf,
        )
        for s in SERVICES
    ]
    cfg = LauncherConfig(
        mesh=MeshConfig(endpoint=endpoint, uav=d.uav, router=False),
        mission=MissionOptions(map=d.map, seed=d.seed, start=d.mission["start"]),
        launcher=LauncherOptions(start_timeout_s=engine_timeout),
        services=services,
    )
    # As `harpia run` does: the recorder keeps each service's command line for replay --check.
    argvs = {sv.name: Launcher(cfg).command(sv)[3:] for sv in services}
    rec = ServiceSpec(
        name="recorder",
        module="harpia.replay.recorder",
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
    engine: str = "auto",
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
        res.runner_hwm_mb = _status_kb(os.getpid())[0] / 1024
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
    engine: str,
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
            bus.subscribe(topic("mission/status"), uav)
            bus.subscribe(topic("goals/accepted"), uav)
        time.sleep(0.2)  # let the subscriptions reach the router before the starts
        t_start = {}
        for uav, msg in starts.items():
            t_start[uav] = time.monotonic()
            bus.publish(topic("goals/request"), msg, uav)
        t0 = min(t_start.values())
        deadline = t0 + timeout_s
        waiting = set(by_uav)
        next_look = 0.0
        while waiting and time.monotonic() < deadline:
            if time.monotonic() >= next_look:
                next_look = time.monotonic() + 0.5
                for uav in list(waiting):
                    # restart = false: a service whose process is gone stays gone.
                    lost = {*SERVICES, "recorder"} - set(lch_of[uav].pids())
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


# ---- figures ---------------------------------------------------------------------------------------
def pct(xs: Sequence[float], q: float) -> float:
    if not xs:
        return 0.0
    return float(np.percentile(np.asarray(xs), q))


def summarize(res: FleetResult) -> dict[str, Any]:
    rs = [r for r in res.results if r.loss is not None or r.status not in ("not started",)]
    up = [r for r in res.results if r.cpu_s > 0]
    gaps: dict[str, int] = defaultdict(int)
    unpaired: dict[str, int] = defaultdict(int)
    msgs = ctrl = 0
    complete = True
    for r in res.results:
        if r.loss is None:
            continue
        msgs += r.loss.messages
        ctrl += r.loss.control_messages
        complete = complete and r.loss.complete
        for k, v in r.loss.seq_gaps.items():
            gaps[k.partition("@")[0]] += v
        for k, v in r.loss.unpaired.items():
            unpaired[k] += v
    lat = {
        k: {
            "n": len(v),
            "p50_ms": round(pct(v, 50) * 1e3, 2),
            "p99_ms": round(pct(v, 99) * 1e3, 2),
            "max_ms": round(max(v) * 1e3, 2),
        }
        for k, v in sorted(res.latency_s.items())
        if v
    }
    svc_hwm: dict[str, list[float]] = defaultdict(list)
    for r in up:
        for name, mb in r.per_service_hwm_mb.items():
            svc_hwm[name].append(mb)
    return {
        "drones_asked": res.asked,
        "drones_started": res.started,
        "lease_ms": res.lease_ms,
        "limit": res.limit,
        "completed": sum(r.status == "completed" for r in res.results),
        "statuses": dict(Counter(r.status for r in rs)),
        "start_wall_s": round(res.start_wall_s, 1),
        "missions_wall_s": round(res.missions_wall_s, 1),
        "mission_wall_s": {
            "mean": round(statistics.mean([r.wall_s for r in up if r.wall_s] or [0.0]), 2),
            "max": round(max([r.wall_s for r in up] or [0.0]), 2),
        },
        "recorded_messages": msgs,
        "control_messages": ctrl,
        "control_lost": sum(v for k, v in gaps.items() if k in CONTROL) + sum(unpaired.values()),
        "seq_gaps": dict(gaps),
        "unpaired": dict(unpaired),
        "recordings_complete": complete,
        "latency": lat,
        "cpu_s_per_drone": round(statistics.mean([r.cpu_s for r in up] or [0.0]), 2),
        "cpu_start_s_per_drone": round(statistics.mean([r.cpu_start_s for r in up] or [0.0]), 2),
        "cpu_mission_s_per_drone": round(statistics.mean([r.cpu_s - r.cpu_start_s for r in up] or [0.0]), 2),
        # Share of the machine's cores the drones used while the missions flew: ~100 % = CPU-bound.
        "cpu_busy_pct": round(
            100 * sum(r.cpu_s - r.cpu_start_s for r in up) / max(1e-9, (os.cpu_count() or 1) * res.missions_wall_s)
        ),
        "hwm_mb_per_drone": round(statistics.mean([r.hwm_mb for r in up] or [0.0]), 0),
        "hwm_mb_per_service": {k: round(statistics.mean(v), 0) for k, v in sorted(svc_hwm.items())},
        # What the machine lost (MemAvailable), per drone: shared pages counted once, unlike VmHWM.
        "mem_used_mb_per_drone": round(
            (res.mem_available_before_mb - res.mem_available_min_mb) / max(1, res.started), 0
        ),
        "router_cpu_s": round(res.router_cpu_s, 2),
        "router_hwm_mb": round(res.router_hwm_mb, 0),
        "observer_hwm_mb": round(res.observer_hwm_mb, 0),
        "runner_hwm_mb": round(res.runner_hwm_mb, 0),
        "restarts": sum(r.restarts for r in res.results),
        "mem_available_mb": {"before": round(res.mem_available_before_mb), "min": round(res.mem_available_min_mb)},
        "leftover_processes": len(res.leftover),
    }


def _label(r: dict[str, Any]) -> str:
    return f"{r['drones_asked']}" + (f" (lease {r['lease_ms'] / 1000:g} s)" if r.get("lease_ms") else "")


def _cells(r: dict[str, Any], cols: Sequence[tuple[str, Any]]) -> str:
    return "| " + " | ".join(str(f(r)) for _, f in cols) + " |"


def _lat(k: str, q: str = "p99_ms") -> Any:
    return lambda r: r["latency"][k][q] if k in r["latency"] else "-"


LOSS_COLS: tuple[tuple[str, Any], ...] = (
    ("drones", _label),
    ("started", lambda r: r["drones_started"]),
    ("completed", lambda r: r["completed"]),
    ("recorded msgs", lambda r: r["recorded_messages"]),
    ("control msgs", lambda r: r["control_messages"]),
    ("control lost", lambda r: r["control_lost"]),
    ("seq gaps, all topics", lambda r: sum(r["seq_gaps"].values())),
    ("restarts", lambda r: r["restarts"]),
    ("processes left", lambda r: r["leftover_processes"]),
)
LATENCY_COLS: tuple[tuple[str, Any], ...] = (
    ("drones", _label),
    ("fault n", _lat("fault", "n")),
    ("fault p50", _lat("fault", "p50_ms")),
    ("fault p99", _lat("fault")),
    ("fault max", _lat("fault", "max_ms")),
    ("cmd->ack p99", _lat("ack")),
    ("route p99", _lat("route")),
    ("problem->plan p50", _lat("plan", "p50_ms")),
    ("problem->plan p99", _lat("plan")),
)
RESOURCE_COLS: tuple[tuple[str, Any], ...] = (
    ("drones", _label),
    ("start wall s", lambda r: r["start_wall_s"]),
    ("mission wall mean / max s", lambda r: f"{r['mission_wall_s']['mean']} / {r['mission_wall_s']['max']}"),
    ("CPU s per drone (start + mission)", lambda r: f"{r['cpu_start_s_per_drone']} + {r['cpu_mission_s_per_drone']}"),
    ("CPU busy in missions", lambda r: f"{r['cpu_busy_pct']} %"),
    ("peak RSS per drone MB (sum VmHWM)", lambda r: r["hwm_mb_per_drone"]),
    ("RAM per drone MB (MemAvailable drop)", lambda r: r["mem_used_mb_per_drone"]),
    ("router CPU s / peak RSS MB", lambda r: f"{r['router_cpu_s']} / {r['router_hwm_mb']}"),
)


def _table(rows: list[dict[str, Any]], cols: Sequence[tuple[str, Any]]) -> list[str]:
    return ["| " + " | ".join(h for h, _ in cols) + " |", "|" + "---|" * len(cols), *(_cells(r, cols) for r in rows)]


def _ok(r: dict[str, Any]) -> bool:
    return bool(r["completed"] == r["drones_asked"] and r["control_lost"] == 0 and r["leftover_processes"] == 0)


def limits(rows: list[dict[str, Any]]) -> list[str]:
    """What the figures say about the limit, one bullet per fact."""
    out = []
    ok = [r for r in rows if _ok(r)]
    for lease in sorted({r["lease_ms"] for r in rows}):
        mine = [r for r in rows if r["lease_ms"] == lease]
        good = [r["drones_asked"] for r in mine if _ok(r)]
        bad = [r for r in mine if not _ok(r)]
        what = f"lease {lease / 1000:g} s" if lease else "default Zenoh lease (1 s)"
        parts = [f"every mission completed with 0 control messages lost up to N={max(good)}"] if good else []
        parts += [
            f"at N={r['drones_asked']}: {r['completed']} of {r['drones_asked']} completed ({r['statuses']}),"
            f" {r['control_lost']} control messages lost"
            for r in bad
        ]
        line = f"- {what}: " + "; ".join(parts)
        out.append(line + ".")
    if ok:
        big = max(ok, key=lambda r: r["drones_asked"])
        per = big["mem_used_mb_per_drone"]
        if per > 0:
            room = big["mem_available_mb"]["before"] / per
            out.append(
                f"- Memory: {per:.0f} MB per drone (MemAvailable drop at N={big['drones_asked']};"
                f" the sum of VmHWM, {big['hwm_mb_per_drone']:.0f} MB, counts shared pages per process), so the free"
                f" RAM would hold ~{room:.0f} drones."
            )
        one = min(ok, key=lambda r: r["drones_asked"])
        out.append(
            f"- CPU: the drones kept {big['cpu_busy_pct']} % of the cores busy at N={big['drones_asked']}; wall time"
            f" per mission {one['mission_wall_s']['mean']} s at N={one['drones_asked']} ->"
            f" {big['mission_wall_s']['mean']} s at N={big['drones_asked']}, fault decision p99"
            f" {_lat('fault')(one)} -> {_lat('fault')(big)} ms."
        )
        out.append(
            f"- Router: {big['router_cpu_s']} CPU s and {big['router_hwm_mb']:.0f} MB peak RSS"
            f" at N={big['drones_asked']}."
        )
    return out


def write_report(rows: list[dict[str, Any]], path: str, cmd: str, load: str) -> None:
    """The figures as markdown; the analysis of what limits N is hand-written, in fleet-analysis.md."""
    lines = [
        header("Several drones on one mesh: load test (issue 8 item 5)", shlex.split(cmd)),
        f"Load average at the start: {load}. "
        "Analysis (hand-written, not regenerated): [fleet-analysis.md](fleet-analysis.md).",
        "",
        "Each drone has its own 7 processes (vehicle simulator, paths, planning, fault, goals, mission,",
        "recorder), started by its own Launcher joining ONE router; the missions (2-4 take_image goals on",
        "campus/farm, drawn from the seed) all start at once and run in simulated time as fast as the CPU",
        "allows. *Control lost* = seq gaps per (topic, publisher) on control topics in the recordings plus",
        "requests without an answer (command -> ack and done, problem -> plan, fault query -> decision,",
        "paths request -> reply). Latencies (ms, wall): a passive observer process timestamps the arrival",
        "(time.monotonic) of the question and of its answer.",
        "",
        "## Delivery",
        "",
        *_table(rows, LOSS_COLS),
        "",
        "## Latency (ms)",
        "",
        *_table(rows, LATENCY_COLS),
        "",
        "## Resources",
        "",
        *_table(rows, RESOURCE_COLS),
        "",
        "Peak RSS per service process (MB, mean over drones):",
        "",
    ]
    for r in rows:
        per = ", ".join(f"{k} {v:.0f}" for k, v in r["hwm_mb_per_service"].items())
        lines.append(f"- N={_label(r)}: {per}")
    lines += ["", "Runs:", ""]
    for r in rows:
        mem = r["mem_available_mb"]
        lines.append(
            f"- N={_label(r)}: statuses {r['statuses']}; MemAvailable {mem['before']} MB before,"
            f" {mem['min']} MB at the lowest; recordings complete: {r['recordings_complete']}"
            + (f"; limit: {r['limit']}" if r["limit"] else "")
        )
    lines += ["", "## What limits N (computed from the rows above)", "", *limits(rows), ""]
    atomic_write_text("--report", path, "\n".join(lines))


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


if __name__ == "__main__":
    sys.exit(main())
