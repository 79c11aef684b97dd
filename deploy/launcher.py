"""The launcher: the router, then every service as its own process; liveliness watch; restarts.

`Launcher(config).start()` spawns `python -m harpia.deploy.router` (unless `[mesh] router = false`),
then `python -m MODULE --uav U --endpoint E --map M [--drone P] --health H --seed N ARGS` for every
service, each in its own process group, and returns once every service's liveliness token
`<uav>/<name>` is on the mesh. A watchdog thread restarts a service whose process exits or whose
token goes away (a frozen process: its lease expires), with bounded exponential backoff and a cap
on restarts, saying so on stderr and as a LogMessage on harpia/<uav>/log. `stop()` sends SIGTERM,
then SIGKILL at the deadline, to every group: no process is left behind.

`harpia up [--config C]` runs a mesh until Ctrl-C/SIGTERM (`main`).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Literal

from harpia.deploy.config import LauncherConfig, ServiceSpec, load_config
from harpia.schemas.errors import InputError, MeshError
from harpia.schemas.mission import LogMessage
from harpia.schemas.topics import LOG, topic
from harpia.services.mesh.argparsing import ArgParser, guarded
from harpia.services.mesh.outpaths import check_outputs, make_out_dir, writing_below
from harpia.services.mesh.zenoh_bus import ZenohBus

# The values of LogMessage.level (schemas/mission.py).
LogLevel = Literal["debug", "info", "warning", "error"]

ROUTER = "router"
# A token gone while its process still runs: wait this long for it to come back before killing.
LOST_GRACE_S = 0.5
POLL_S = 0.05

try:  # children get SIGTERM if the launcher itself dies (even by SIGKILL): nothing is orphaned
    _libc: Any = ctypes.CDLL(None, use_errno=True) if sys.platform == "linux" else None
except OSError:  # pragma: no cover - no libc to load
    _libc = None


def _die_with_parent() -> None:
    if _libc is not None:
        _libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


@dataclass
class _Child:
    spec: ServiceSpec
    cmd: tuple[str, ...] = ()
    popen: subprocess.Popen[bytes] | None = None
    log: IO[bytes] | None = None
    started_at: float = 0.0
    live: bool = False  # its token has been seen since this process started
    live_after_s: float = 0.0  # from spawn to token, for the last start
    lost_at: float | None = None  # its token went away while the process ran
    restarts: int = 0
    failures: int = 0  # consecutive short-lived runs: the backoff exponent
    next_start: float | None = None
    given_up: bool = False


class Launcher:
    def __init__(
        self,
        config: LauncherConfig,
        log_dir: str | None = None,
        overrides: Mapping[str, Any] | None = None,
        cwd: str | None = None,
    ) -> None:
        self.config = config.with_overrides(overrides) if overrides else config
        self.log_dir = Path(log_dir) if log_dir is not None else None
        self.cwd = cwd  # working directory of the services (where relative outputs land)
        self._children = {s.name: _Child(s) for s in self.config.services}
        self._router: _Child | None = None
        self._bus: ZenohBus | None = None
        self._lock = threading.Condition()
        self._stopping = threading.Event()
        self._watchdog: threading.Thread | None = None
        self._log_seq = 0

    # ---- processes -------------------------------------------------------------------------
    def command(self, spec: ServiceSpec) -> list[str]:
        """The command line of one service."""
        m, mission = self.config.mesh, self.config.mission
        cmd = [sys.executable, "-m", spec.module, "--uav", m.uav, "--endpoint", m.endpoint, "--map", mission.map]
        if mission.drone:
            cmd += ["--drone", mission.drone]
        cmd += ["--health", repr(mission.health), "--seed", str(mission.seed), *spec.args]
        if m.zenoh_config_dir:
            cmd += ["--zenoh-config", self._secure_file(spec.name)]
        return cmd

    def _spawn(self, child: _Child, cmd: Sequence[str]) -> None:
        out: IO[bytes] | int = 2  # no log dir: the launcher's stderr (stdout stays for its own lines)
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            child.log = open(self.log_dir / f"{child.spec.name}.log", "ab")  # noqa: SIM115 - closed at death
            out = child.log
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        try:
            child.popen = subprocess.Popen(
                list(cmd),
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,  # own group: Ctrl-C reaches the launcher only; killpg reaches all
                env=env,
                cwd=self.cwd,
                preexec_fn=_die_with_parent,  # one libc call after fork: no Python state touched
            )
        except OSError as e:
            raise MeshError(f"{child.spec.name}: cannot start {cmd[0]}: {e.strerror}") from None
        child.cmd = tuple(cmd)
        child.started_at = time.monotonic()
        child.live = False
        child.lost_at = None
        child.next_start = None

    def _spawn_router(self) -> None:
        spec = ServiceSpec(name=ROUTER, module="harpia.deploy.router", restart=True)
        self._router = _Child(spec)
        cmd = [sys.executable, "-m", spec.module, "--listen", self.config.mesh.endpoint]
        if self.config.mesh.zenoh_config_dir:
            cmd += ["--config", self._secure_file("router")]
        self._spawn(self._router, cmd)

    def _secure_file(self, identity: str) -> str:
        """The secure profile's Zenoh config of one identity; a missing file is bad input."""
        path = os.path.join(self.config.mesh.zenoh_config_dir, f"{identity}.json5")
        if not os.path.isfile(path):
            raise InputError(f"mesh.zenoh_config_dir: no {identity}.json5 in {self.config.mesh.zenoh_config_dir}")
        return path

    # ---- start / stop ----------------------------------------------------------------------
    def start(self, timeout_s: float = 10.0) -> None:
        """Start the mesh; returns when every service is live, raises MeshError naming the missing."""
        if self._watchdog is not None:
            raise MeshError("launcher: already started")
        deadline = time.monotonic() + timeout_s
        try:
            if self.config.mesh.router:
                _check_free(self.config.mesh.endpoint)
                self._spawn_router()
            with self._lock:
                for child in self._children.values():
                    self._spawn(child, self.command(child.spec))
            self._watchdog = threading.Thread(target=self._watch, name="harpia-watchdog", daemon=True)
            self._watchdog.start()
            # The services connect while the launcher does: their client sessions retry too.
            budget_ms = max(1, int((deadline - time.monotonic()) * 1000))
            mesh = self.config.mesh
            if mesh.zenoh_config_dir:
                import zenoh

                conf = zenoh.Config.from_file(self._secure_file("launcher"))
                self._bus = ZenohBus(uav=mesh.uav, endpoint=mesh.endpoint, config=conf)
            else:
                self._bus = ZenohBus(uav=mesh.uav, endpoint=mesh.endpoint, connect_timeout_ms=budget_ms)
            if self._router is not None and self._router.popen is not None and self._router.popen.poll() is not None:
                raise MeshError(f"router on {self.config.mesh.endpoint} exited at start (port in use?)")
            self._bus.watch_liveliness(self._on_token, f"{self.config.mesh.uav}/*")
            missing = self.wait_live(max(0.0, deadline - time.monotonic()))
            if missing:
                where = f" (logs in {self.log_dir})" if self.log_dir else ""
                raise MeshError(f"services not live after {timeout_s:g} s: {', '.join(sorted(missing))}{where}")
        except BaseException:
            self.stop()
            raise

    def wait_live(self, timeout_s: float) -> set[str]:
        """Wait until every service not given up is live; returns the names still missing."""
        deadline = time.monotonic() + timeout_s
        with self._lock:
            while True:
                missing = {n for n, c in self._children.items() if not c.live}
                if not missing or all(self._children[n].given_up for n in missing):
                    return missing
                left = deadline - time.monotonic()
                if left <= 0:
                    return missing
                self._lock.wait(min(left, 0.1))

    def stop(self, timeout_s: float = 2.0) -> None:
        """SIGTERM every process group (services first, then the router), SIGKILL at the deadline."""
        t0 = time.monotonic()
        self._stopping.set()
        if self._watchdog is not None and self._watchdog is not threading.current_thread():
            self._watchdog.join(timeout=max(0.1, timeout_s / 4))
        services = [c for c in self._children.values() if c.popen is not None]
        _signal_all(services, signal.SIGTERM)
        _wait_all(services, t0 + timeout_s * 0.6)
        if self._bus is not None:
            self._bus.close()
            self._bus = None
        everyone = services + ([self._router] if self._router is not None and self._router.popen is not None else [])
        if self._router is not None:
            _signal_all([self._router], signal.SIGTERM)
        _wait_all(everyone, t0 + timeout_s * 0.85)
        stubborn = [c.spec.name for c in everyone if c.popen is not None and c.popen.poll() is None]
        # The leaders are gone or about to be; a group may still hold a grandchild: kill it too.
        _signal_all(everyone, signal.SIGKILL)
        if stubborn:
            print(f"harpia-launcher: warning: killed (no exit on SIGTERM): {', '.join(stubborn)}", file=sys.stderr)
        for c in everyone:
            assert c.popen is not None
            with contextlib.suppress(subprocess.TimeoutExpired):
                c.popen.wait(timeout=max(0.05, t0 + timeout_s - time.monotonic()))
            _close_log(c)
            c.popen = None

    def __enter__(self) -> Launcher:
        self.start(self.config.launcher.start_timeout_s)
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ---- what the mesh looks like now ------------------------------------------------------
    def pids(self) -> dict[str, int]:
        """The running processes by service name (the router as "router")."""
        with self._lock:
            out = {n: c.popen.pid for n, c in self._children.items() if c.popen is not None}
            if self._router is not None and self._router.popen is not None:
                out[ROUTER] = self._router.popen.pid
            return out

    def restarts(self) -> dict[str, int]:
        with self._lock:
            return {n: c.restarts for n, c in self._children.items()}

    def live_after(self) -> dict[str, float]:
        """Seconds from spawn to liveliness token, per live service (its latest start)."""
        with self._lock:
            return {n: c.live_after_s for n, c in self._children.items() if c.live}

    def live(self) -> set[str]:
        with self._lock:
            return {n for n, c in self._children.items() if c.live}

    # ---- the watchdog ----------------------------------------------------------------------
    def _on_token(self, name: str, alive: bool) -> None:
        # Zenoh thread. Tokens are "<uav>/<service>".
        with self._lock:
            child = self._children.get(name.rpartition("/")[2])
            if child is None or self._stopping.is_set():
                return
            if alive:
                if not child.live:
                    child.live_after_s = time.monotonic() - child.started_at
                child.live, child.lost_at = True, None
            elif child.live:
                # Only a token seen for *this* process counts; a late DELETE of the previous one doesn't.
                child.live = False
                child.lost_at = time.monotonic()
            self._lock.notify_all()

    def _watch(self) -> None:
        while not self._stopping.wait(POLL_S):
            messages: list[tuple[LogLevel, str]] = []
            with self._lock:
                if self._stopping.is_set():
                    return
                now = time.monotonic()
                for child in [*self._children.values(), *([self._router] if self._router else [])]:
                    messages += self._check(child, now)
            for level, text in messages:
                self.say(level, text)

    def _check(self, child: _Child, now: float) -> list[tuple[LogLevel, str]]:
        name = child.spec.name
        if child.popen is None:
            if child.next_start is not None and now >= child.next_start:
                try:
                    self._spawn(child, child.cmd)
                except MeshError as e:
                    child.given_up = True
                    child.next_start = None
                    return [("error", f"{e}; not restarted")]
                return [("info", f"service {name} restarted (pid {child.popen.pid if child.popen else 0})")]
            return []
        rc = child.popen.poll()
        frozen = (
            rc is None
            and child.lost_at is not None
            and now - child.lost_at > LOST_GRACE_S
            and self._router_settled(now)
        )
        if rc is None and not frozen:
            return []
        if frozen:
            _signal_all([child], signal.SIGKILL)
            child.popen.wait()
            why = "lost its liveliness token (unresponsive); killed"
        else:
            why = f"exited with status {rc}" if rc is not None and rc >= 0 else f"killed by signal {-(rc or 0)}"
        child.popen = None
        child.live = False
        child.lost_at = None
        _close_log(child)
        opts = self.config.launcher
        if not child.spec.restart or child.restarts >= opts.max_restarts:
            child.given_up = True
            self._lock.notify_all()
            cause = "restart = false" if not child.spec.restart else f"gave up after {child.restarts} restarts"
            return [("error", f"service {name} {why}; not restarted ({cause})")]
        if now - child.started_at >= opts.stable_after_s:
            child.failures = 0
        delay = min(opts.backoff_initial_s * 2**child.failures, opts.backoff_max_s)
        child.failures += 1
        child.restarts += 1
        child.next_start = now + delay
        return [
            (
                "warning",
                f"service {name} {why}; restarting in {delay:.2f} s (restart {child.restarts} of {opts.max_restarts})",
            )
        ]

    def _router_settled(self, now: float) -> bool:
        # A router down or just restarted takes every token with it: that says nothing about a
        # service, so a lost token only counts once the router has been up for a while.
        r = self._router
        if r is None:
            return True
        if r.popen is None or now - r.started_at < 4 * LOST_GRACE_S:
            for c in self._children.values():
                c.lost_at = None if c.lost_at is None else max(c.lost_at, now)
            return False
        return True

    def say(self, level: LogLevel, text: str) -> None:
        """A launcher line: on stderr and, when the mesh is reachable, as a LogMessage."""
        print(f"harpia-launcher: {level}: {text}", file=sys.stderr, flush=True)
        bus = self._bus
        if bus is None:
            return
        self._log_seq += 1
        msg = LogMessage(level=level, service="launcher", text=text, uav=bus.uav, seq=self._log_seq)
        with contextlib.suppress(Exception):  # the mesh may be going down; stderr has the line
            bus.publish(topic(LOG), msg)


def _check_free(ep: str) -> None:
    """A router cannot listen where another one does; say so before anything is spawned."""
    proto, _, addr = ep.partition("/")
    host, _, port = addr.rpartition(":")
    if proto != "tcp":
        return
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # TIME_WAIT leftovers are no conflict
        try:
            s.bind((host.strip("[]"), int(port)))
        except OSError as e:
            raise MeshError(
                f"mesh.endpoint {ep}: cannot listen there ({e.strerror}); another mesh up? "
                "choose another endpoint, or set [mesh] router = false to join it"
            ) from None


def _signal_all(children: Sequence[_Child], sig: signal.Signals) -> None:
    for c in children:
        if c.popen is not None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(c.popen.pid, sig)


def _wait_all(children: Sequence[_Child], deadline: float) -> None:
    for c in children:
        if c.popen is None:
            continue
        left = deadline - time.monotonic()
        if left <= 0:
            return
        with contextlib.suppress(subprocess.TimeoutExpired):
            c.popen.wait(timeout=left)


def _close_log(c: _Child) -> None:
    if c.log is not None:
        c.log.close()
        c.log = None


# ---- harpia up ---------------------------------------------------------------------------------
def main(argv: list[str] | None = None, prog: str = "harpia up") -> int:
    ap = ArgParser(prog=prog, description="Start the Harpia mesh and keep it up until Ctrl-C/SIGTERM.")
    ap.add_argument("--config", default=None, help="launcher config (TOML); default: the shipped harpia.toml")
    ap.add_argument("--log-dir", default=None, help="write each service's output to DIR/<name>.log")
    for opt, kind in (("map", str), ("drone", str), ("health", float), ("seed", int), ("uav", str), ("endpoint", str)):
        ap.add_argument(f"--{opt}", type=kind, default=None, help=f"override the config's {opt}")
    args = ap.parse_args(argv)

    def body() -> int:
        check_outputs(args, dirs=["--log-dir"])
        cfg = load_config(args.config)
        overrides: dict[str, Any] = {}
        for key in ("map", "drone", "health", "seed"):
            if getattr(args, key) is not None:
                overrides[key] = getattr(args, key)
        for key in ("uav", "endpoint"):
            if getattr(args, key) is not None:
                overrides[f"mesh.{key}"] = getattr(args, key)
        if args.log_dir is None:
            return up(Launcher(cfg, None, overrides), cfg.launcher.start_timeout_s)
        make_out_dir("--log-dir", args.log_dir)
        with writing_below("--log-dir", args.log_dir):  # e.g. DIR/<name>.log is a folder
            return up(Launcher(cfg, args.log_dir, overrides), cfg.launcher.start_timeout_s)

    rc: int = guarded(prog, body)
    return rc


def up(launcher: Launcher, timeout_s: float) -> int:
    # A plain flag, not a threading.Event: the handler may run inside Event.wait() on this same
    # thread, and an Event's lock is not reentrant (see services/mesh/signals.py).
    done = False
    starting = True

    def on_signal(signum: int, frame: object) -> None:
        nonlocal starting, done
        done = True
        if starting:  # interrupt start() once; it stops what it started (a second signal waits)
            starting = False
            raise KeyboardInterrupt

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        t0 = time.monotonic()
        launcher.start(timeout_s)
        starting = False
        n = len(launcher.config.services)
        print(f"mesh up: {n} services live in {time.monotonic() - t0:.2f} s", flush=True)
        while not done:
            time.sleep(0.2)
    finally:
        starting = False
        launcher.stop(2.0)
        for s, h in previous.items():
            signal.signal(s, h)
    print("mesh down", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:], "harpia up"))
