"""Mesh benchmarks: round trip through our Bus vs raw Zenoh, and launcher start-up.

`python -m harpia.bench.mesh [--rounds R] [--n N] [--out docs/bench/mesh.md]`

1. Round trip between two processes through the router. *Ours*: a client ZenohBus publishes a
   VehicleCommand (msgspec JSON), the echo service (runner.Service in its own process) decodes it,
   runs its core, stamps and publishes a CommandAck; the client decodes the ack. *Raw*: the same
   payload bytes through plain Zenoh sessions, the echo answering from its subscriber callback.
   Both run in the same invocation, interleaved round by round, so that load from other work on
   the machine hits both alike; the ratio is the figure to read.
2. Throughput: N commands published back to back, time until the N-th answer is in.
3. Start-up: Launcher.start() until every service's liveliness token is seen, for meshes of echo
   services and, when its modules are importable, the shipped config.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import platform
import queue
import statistics
import sys
import time
from collections.abc import Callable
from importlib.metadata import version
from pathlib import Path
from typing import Any

import zenoh
from harpia.bench.report import header
from harpia.bench.stats import percentile
from harpia.deploy.config import LauncherConfig, load_config, parse_config
from harpia.deploy.launcher import Launcher
from harpia.schemas import topics as reg
from harpia.schemas.errors import HarpiaError
from harpia.schemas.topics import VEHICLE_COMMAND, VEHICLE_REPLY
from harpia.schemas.vehicle import Arm
from harpia.services.mesh.bus import decode_envelope
from harpia.services.mesh.outpaths import atomic_write_text, parse_check
from harpia.services.mesh.signals import StopOnSignal
from harpia.services.mesh.zenoh_bus import ZenohBus, close_session, make_config, open_session, undeclare
from harpia.testing import endpoint, free_port, router, service_process

# ---- the raw side ---------------------------------------------------------------------------
# The QoS our Bus gives control topics (reliable, block); zenoh-python's defaults are best effort
# and drop, which would compare different guarantees.
RAW_QOS: dict[str, Any] = {
    "congestion_control": zenoh.CongestionControl.BLOCK,
    "reliability": zenoh.Reliability.RELIABLE,
}


def raw_echo(ep: str, seconds: float, loop: bool) -> int:
    """The raw echo process: bytes untouched, answered from the subscriber callback (the fastest
    raw echo), or (`loop`) handed to one loop thread first, the threading model of our runner."""
    name = "rawloop" if loop else "raw"
    done = StopOnSignal()
    with open_session(make_config("client", [ep]), ep) as session:
        pub = session.declare_publisher(f"bench/{name}/pong", **RAW_QOS)
        inbox: queue.SimpleQueue[zenoh.Sample] = queue.SimpleQueue()
        # Both echoes use zenoh-python's default callback, as our Bus does (see zenoh_bus.py on
        # why not a direct one): the loop echo is fed exactly as our service loop is.
        sub = session.declare_subscriber(f"bench/{name}/ping", inbox.put if loop else (lambda s: pub.put(s.payload)))
        token = session.liveliness().declare_token(f"harpia/@live/bench/{name}")  # dropped = undeclared
        deadline = time.monotonic() + seconds
        while not done.is_set() and time.monotonic() < deadline:
            if not loop:
                done.wait(0.2)
                continue
            with contextlib.suppress(queue.Empty):
                pub.put(inbox.get(timeout=0.1).payload.to_bytes())
        undeclare(token)
        undeclare(sub)
        undeclare(pub)
    return 0


class RawClient:
    def __init__(self, ep: str, name: str) -> None:
        self.session = open_session(make_config("client", [ep]), ep)
        self.pub = self.session.declare_publisher(f"bench/{name}/ping", **RAW_QOS)
        self.inbox: queue.SimpleQueue[zenoh.Sample] = queue.SimpleQueue()
        # A callback into a queue, read by this thread: what our Bus does too, so that the client
        # sides hop alike and the difference is in our code.
        self.sub = self.session.declare_subscriber(f"bench/{name}/pong", self.inbox.put)

    def ping(self, payload: bytes) -> None:
        self.pub.put(payload)

    def pong(self, timeout: float) -> bytes | None:
        try:
            return self.inbox.get(timeout=timeout).payload.to_bytes()
        except queue.Empty:
            return None

    def close(self) -> None:
        undeclare(self.sub)
        undeclare(self.pub)
        close_session(self.session)


# ---- measurements ------------------------------------------------------------------------------
def round_trips_ours(bus: ZenohBus, n: int, start_id: int) -> list[float]:
    out = []
    cmd = reg.topic(VEHICLE_COMMAND)
    for i in range(start_id, start_id + n):
        t0 = time.perf_counter()
        bus.publish(cmd, Arm(cmd_id=i))
        while True:
            env = bus.recv(2.0)
            if env is None:
                raise HarpiaError(f"echo did not answer command {i}")
            if decode_envelope(env)[1].cmd_id == i:
                break
        out.append(time.perf_counter() - t0)
    return out


def round_trips_raw(client: RawClient, payload: bytes, n: int) -> list[float]:
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        client.ping(payload)
        if client.pong(2.0) is None:
            raise HarpiaError("raw echo did not answer")
        out.append(time.perf_counter() - t0)
    return out


def throughput(send: Callable[[int], None], recv_one: Callable[[], bool], n: int) -> float:
    t0 = time.perf_counter()
    for i in range(n):
        send(i)
    got = 0
    while got < n and recv_one():
        got += 1
    dt = time.perf_counter() - t0
    if got < n:
        raise HarpiaError(f"throughput: {got} of {n} answers arrived")
    return n / dt


def raw_throughput(c: RawClient, payload: bytes, n: int) -> float:
    return throughput(lambda i: c.ping(payload), lambda: c.pong(5.0) is not None, n)


def stats(xs: list[float]) -> dict[str, float]:
    return {"p50": percentile(xs, 50), "p99": percentile(xs, 99), "mean": statistics.fmean(xs)}


def bench_round_trip(rounds: int, per_round: int, n_tput: int, tmp: Path) -> dict[str, Any]:
    with router(log=tmp / "router.log") as ep:
        echo_cmd = ["-m", "harpia.testing.echo", "--name", "bench", "--endpoint", ep]
        raw_cmd = ["-m", "harpia.bench.mesh", "--raw-echo", "--endpoint", ep]
        with (
            service_process(echo_cmd, tmp / "echo.log"),
            service_process(raw_cmd, tmp / "raw.log"),
            service_process([*raw_cmd, "--loop"], tmp / "rawloop.log"),
            ZenohBus(endpoint=ep) as bus,
        ):
            bus.subscribe(reg.topic(VEHICLE_REPLY))
            if bus.wait_for({"uav1/bench", "bench/raw", "bench/rawloop"}, 15.0):
                raise HarpiaError("echo processes did not come up")
            raws = {"raw": RawClient(ep, "raw"), "rawloop": RawClient(ep, "rawloop")}
            try:
                payload = reg.encode(Arm(cmd_id=123456))
                lat: dict[str, list[float]] = {"ours": [], "raw": [], "rawloop": []}
                round_trips_ours(bus, 200, 0)  # warm-up: publishers declared, caches hot
                for c in raws.values():
                    round_trips_raw(c, payload, 200)
                next_id = 1000
                ratios = []  # per round: all sides saw the same load
                for _ in range(rounds):
                    a = round_trips_ours(bus, per_round, next_id)
                    next_id += per_round
                    b = round_trips_raw(raws["raw"], payload, per_round)
                    lat["ours"] += a
                    lat["raw"] += b
                    lat["rawloop"] += round_trips_raw(raws["rawloop"], payload, per_round)
                    ratios.append(percentile(a, 50) / percentile(b, 50))
                cmd = reg.topic(VEHICLE_COMMAND)
                tput: dict[str, list[float]] = {k: [] for k in lat}
                for _ in range(3):
                    tput["ours"].append(
                        throughput(
                            lambda i: bus.publish(cmd, Arm(cmd_id=i)),
                            lambda: (e := bus.recv(5.0)) is not None and decode_envelope(e) is not None,
                            n_tput,
                        )
                    )
                    for k, c in raws.items():
                        tput[k].append(raw_throughput(c, payload, n_tput))
            finally:
                for c in raws.values():
                    c.close()
    out: dict[str, Any] = {k: stats(v) for k, v in lat.items()}
    out |= {f"tput_{k}": statistics.median(v) for k, v in tput.items()}
    out |= {"payload_bytes": len(payload), "n": len(lat["ours"]), "n_tput": n_tput}
    out |= {"round_ratio": statistics.median(ratios), "rounds": rounds}
    return out


def echo_mesh(n: int) -> LauncherConfig:
    text = f'[mesh]\nendpoint = "{endpoint(free_port())}"\n'
    for i in range(n):
        text += f'[[services]]\nname = "e{i}"\nmodule = "harpia.testing.echo"\nargs = ["--name", "e{i}"]\n'
    return parse_config(text, "bench mesh")


SLOWEST: dict[str, dict[str, float]] = {}


def time_start(cfg: LauncherConfig, tmp: Path, label: str, timeout: float = 20.0) -> float | str:
    # cwd = the scratch directory: whatever a service writes (the recorder's MCAP) lands there.
    launcher = Launcher(cfg, log_dir=str(tmp / "logs"), cwd=str(tmp))
    t0 = time.perf_counter()
    try:
        launcher.start(timeout)
    except HarpiaError as e:
        return f"failed: {e}"
    dt = time.perf_counter() - t0
    for name, t in launcher.live_after().items():
        SLOWEST.setdefault(label, {})[name] = max(t, SLOWEST.get(label, {}).get(name, 0.0))
    launcher.stop()
    return dt


def bench_startup(sizes: list[int], repeats: int, tmp: Path) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for n in sizes:
        label = f"{n} echo services"
        out[label] = [time_start(echo_mesh(n), tmp, label) for _ in range(repeats)]
    real = load_config()
    missing = [s.module for s in real.services if importlib.util.find_spec(s.module) is None]
    if missing:
        out["shipped config"] = f"not run: modules missing: {', '.join(missing)}"
    else:
        real = real.with_overrides({"mesh.endpoint": endpoint(free_port())})
        out["shipped config"] = [time_start(real, tmp, "shipped config") for _ in range(repeats)]
    return out


# ---- report -------------------------------------------------------------------------------------
def us(x: float) -> str:
    return f"{x * 1e6:.0f} µs"


def fmt_runs(runs: Any) -> str:
    if isinstance(runs, str):
        return runs
    ok = [r for r in runs if isinstance(r, float)]
    bad = [r for r in runs if isinstance(r, str)]
    text = ", ".join(f"{r:.2f}" for r in ok) + " s" if ok else ""
    if ok:
        text = f"median **{statistics.median(ok):.2f} s**, max {max(ok):.2f} s ({text})"
    return text + ("; " + "; ".join(bad) if bad else "")


def report(rt: dict[str, Any], st: dict[str, Any], argv: list[str]) -> str:
    o, r, rl = rt["ours"], rt["raw"], rt["rawloop"]
    ratio50, ratio99 = o["p50"] / r["p50"], o["p99"] / r["p99"]
    lines = [
        header("Mesh benchmark", ["python", "-m", "harpia.bench.mesh", *argv]),
        f"{platform.python_implementation()}, eclipse-zenoh {version('eclipse-zenoh')}, msgspec {version('msgspec')}; "
        "read the ratios, the absolute figures move with the load. "
        "Analysis (hand-written, not regenerated): [mesh-analysis.md](mesh-analysis.md).",
        "",
        "## Round trip between two processes through the router (loopback)",
        "",
        f"{rt['n']} round trips each, interleaved in rounds; payload {rt['payload_bytes']} B "
        "(an `Arm` command as msgspec JSON; our echo answers with a `CommandAck`, the raw echo "
        "with the same bytes). *Ours*: ZenohBus publish -> echo service (runner.Service: decode, core, "
        "stamp, encode, publish) -> ZenohBus recv + decode. *Raw*: the same bytes through plain Zenoh "
        "sessions with our QoS (reliable, block) and client config, received as our Bus receives (the "
        "default callback into a queue read by the client), echoed from the subscriber "
        "callback (the fastest raw echo), and echoed from one loop thread fed by the callback (the "
        "runner's threading model, without our code). What raw does not do and our Bus must, by "
        "contract: encode and decode/validate msgspec messages on both ends, the service core and its "
        "stamp (seq, uav, src, t), the per-drone key filter, and (vs the in-callback echo) the hand-off "
        "to one ordered service loop.",
        "",
        "| path | p50 | p99 | mean | msg/s (round trips, pipelined) |",
        "|---|---|---|---|---|",
        f"| ours (msgspec + Bus + runner) | {us(o['p50'])} | {us(o['p99'])} | {us(o['mean'])} "
        f"| {rt['tput_ours']:,.0f} |",
        f"| raw Zenoh bytes, echo in the callback | {us(r['p50'])} | {us(r['p99'])} | {us(r['mean'])} "
        f"| {rt['tput_raw']:,.0f} |",
        f"| raw Zenoh bytes, echo from one loop thread | {us(rl['p50'])} | {us(rl['p99'])} | {us(rl['mean'])} "
        f"| {rt['tput_rawloop']:,.0f} |",
        f"| **ratio ours / raw (callback)** | {ratio50:.2f}x | {ratio99:.2f}x | {o['mean'] / r['mean']:.2f}x | "
        f"{rt['tput_raw'] / rt['tput_ours']:.2f}x slower |",
        f"| ratio ours / raw (loop thread) | {o['p50'] / rl['p50']:.2f}x | {o['p99'] / rl['p99']:.2f}x "
        f"| {o['mean'] / rl['mean']:.2f}x | {rt['tput_rawloop'] / rt['tput_ours']:.2f}x slower |",
        "",
        f"Median over the {rt['rounds']} rounds of (ours p50 / raw p50 in that round): **{rt['round_ratio']:.2f}x**.",
        "",
        f"Targets: ours <= 1.3x raw (p50 {'met' if ratio50 <= 1.3 else 'NOT met'}: {ratio50:.2f}x); "
        f"p50 round trip < 0.5 ms ({'met' if o['p50'] < 5e-4 else 'NOT met'}: {us(o['p50'])}). "
        f"Throughput: {rt['n_tput']} commands published back to back, time to the last answer (median of 3).",
        "",
        "## Start-up: `Launcher.start()` to every service live (liveliness tokens seen)",
        "",
        "Includes spawning the router and every service process (Python start-up, imports, Zenoh session, "
        "token). Target < 3 s.",
        "",
        "| mesh | start-up |",
        "|---|---|",
    ]
    lines += [f"| {k} | {fmt_runs(v)} |" for k, v in st.items()]
    if "shipped config" in SLOWEST:
        per = sorted(SLOWEST["shipped config"].items(), key=lambda kv: -kv[1])
        lines += [
            "",
            "Shipped config, spawn to token per service (worst of the runs): "
            + ", ".join(f"{n} {t:.2f} s" for n, t in per)
            + ".",
        ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    args_in = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(prog="python -m harpia.bench.mesh")
    ap.add_argument("--raw-echo", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--loop", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--endpoint", default="", help=argparse.SUPPRESS)
    ap.add_argument("--rounds", type=int, default=40)
    ap.add_argument("--per-round", type=int, default=150)
    ap.add_argument("--throughput-n", type=int, default=5000)
    ap.add_argument("--sizes", default="3,7,12", help="echo mesh sizes for the start-up figure")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default="docs/bench/mesh.md")
    args = ap.parse_args(args_in)
    if args.raw_echo:
        return raw_echo(args.endpoint, 600.0, args.loop)
    parse_check(ap, args, files=["--out"])  # before the minutes of benchmark
    import tempfile

    with tempfile.TemporaryDirectory(prefix="harpia-bench-") as d:
        tmp = Path(d)
        print("round trips ...", file=sys.stderr, flush=True)
        rt = bench_round_trip(args.rounds, args.per_round, args.throughput_n, tmp)
        print("start-up ...", file=sys.stderr, flush=True)
        st = bench_startup([int(x) for x in args.sizes.split(",")], args.repeats, tmp)
    text = report(rt, st, args_in)
    atomic_write_text("--out", args.out, text)
    print(text)
    print(f"written to {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
