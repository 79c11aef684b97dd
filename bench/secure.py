"""What the secure profile costs: plain TCP vs mutual TLS vs mutual TLS + access control.

`python -m harpia.bench.secure [--rounds R] [--n N] [--opens K] [--out docs/bench/secure.md]`

Three routers run side by side on 127.0.0.1 (plain TCP; mTLS without rules; mTLS with the
profile's access control), each with a real echo service process standing in for the vehicle
(`harpia.testing.echo --name vehicle`, which answers vehicle/command on vehicle/reply).
Measured, the three profiles interleaved round by round so that load from other work on the
shared cores hits them alike (the ratios are the figures to read):
1. round trip: the mission identity publishes an Arm, waits for the CommandAck (decoded);
2. throughput: N commands back to back, time until the N-th ack is in;
3. session open: a client session opened and closed (TCP connect vs TLS handshake).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from importlib.metadata import version
from pathlib import Path

import zenoh
from harpia.bench.report import header
from harpia.deploy import secure as secure_profile
from harpia.deploy.secure.gen_configs import generate
from harpia.schemas import topics as reg
from harpia.schemas.errors import MeshError
from harpia.schemas.topics import VEHICLE_COMMAND, VEHICLE_REPLY
from harpia.schemas.vehicle import Arm, CommandAck
from harpia.services.mesh.bus import decode_envelope
from harpia.services.mesh.outpaths import atomic_write_text, parse_check
from harpia.services.mesh.zenoh_bus import ZenohBus
from harpia.testing import free_port, service_process, stop_process

# The certificate script ships with the secure profile (deploy/secure/), not with the benchmark.
MAKE_CERTS = Path(secure_profile.__file__).with_name("make-certs.sh")
PROFILES = ("tcp", "mtls", "mtls+acl")


@contextmanager
def _router(args: list[str], log: Path) -> Iterator[None]:
    with open(log, "wb") as out:
        p = subprocess.Popen(
            [sys.executable, "-m", "harpia.deploy.router", *args],
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=subprocess.STDOUT,
        )
        try:
            yield
        finally:
            stop_process(p)


class Side:
    """One profile: its endpoint and the config files its clients use (None: plain loopback)."""

    def __init__(self, name: str, endpoint: str, mission: Path | None, vehicle: Path | None) -> None:
        self.name, self.endpoint, self.mission, self.vehicle = name, endpoint, mission, vehicle

    def config(self) -> zenoh.Config | None:
        return zenoh.Config.from_file(str(self.mission)) if self.mission else None

    def bus(self) -> ZenohBus:
        return ZenohBus(endpoint=self.endpoint, config=self.config())


def _setup(stack: ExitStack, tmp: Path) -> list[Side]:
    certs, configs = tmp / "certs", tmp / "configs"
    subprocess.run(["bash", str(MAKE_CERTS), str(certs)], check=True, capture_output=True, timeout=60)
    tls_ep = f"tls/127.0.0.1:{free_port()}"
    generate(certs, configs, tls_ep, ["uav1"])
    # The same mTLS config with the rules switched off: what TLS alone costs.
    noacl = configs / "router-noacl.json5"
    text = (configs / "router.json5").read_text()
    noacl.write_text(
        text.replace(tls_ep, (tls2 := f"tls/127.0.0.1:{free_port()}")).replace('"enabled": true', '"enabled": false')
    )
    mission2 = configs / "mission-noacl.json5"
    mission2.write_text((configs / "mission.json5").read_text().replace(tls_ep, tls2))
    vehicle2 = configs / "vehicle-noacl.json5"
    vehicle2.write_text((configs / "vehicle.json5").read_text().replace(tls_ep, tls2))
    tcp_ep = f"tcp/127.0.0.1:{free_port()}"
    sides = [
        Side("tcp", tcp_ep, None, None),
        Side("mtls", tls2, mission2, vehicle2),
        Side("mtls+acl", tls_ep, configs / "mission.json5", configs / "vehicle.json5"),
    ]
    stack.enter_context(_router(["--listen", tcp_ep], tmp / "r-tcp.log"))
    stack.enter_context(_router(["--listen", tls2, "--config", str(noacl)], tmp / "r-mtls.log"))
    stack.enter_context(_router(["--listen", tls_ep, "--config", str(configs / "router.json5")], tmp / "r-acl.log"))
    for s in sides:
        args = ["-m", "harpia.testing.echo", "--name", "vehicle", "--endpoint", s.endpoint]
        args += ["--max-seconds", "600"] + (["--zenoh-config", str(s.vehicle)] if s.vehicle else [])
        stack.enter_context(service_process(args, tmp / f"echo-{s.name.replace('+', '-')}.log"))
    return sides


def _acks(bus: ZenohBus, want: int, timeout: float) -> int:
    got, deadline = 0, time.monotonic() + timeout
    while got < want and time.monotonic() < deadline:
        env = bus.recv(0.2)
        if env is not None and isinstance(decode_envelope(env)[1], CommandAck):
            got += 1
    return got


def measure(rounds: int, n: int, opens: int) -> dict[str, dict[str, float]]:
    lat: dict[str, list[float]] = {p: [] for p in PROFILES}
    thr: dict[str, list[float]] = {p: [] for p in PROFILES}
    opn: dict[str, list[float]] = {p: [] for p in PROFILES}
    with tempfile.TemporaryDirectory() as d, ExitStack() as stack:
        sides = _setup(stack, Path(d))
        buses = {s.name: stack.enter_context(s.bus()) for s in sides}
        for s in sides:
            buses[s.name].subscribe(reg.topic(VEHICLE_REPLY))
            if buses[s.name].wait_for({"uav1/vehicle"}, timeout=15.0):
                raise MeshError(f"{s.name}: the echo service did not come up")
        cmd = reg.topic(VEHICLE_COMMAND)
        for r in range(rounds):
            for s in sides:
                bus = buses[s.name]
                for i in range(n):
                    t0 = time.perf_counter()
                    bus.publish(cmd, Arm(cmd_id=r * n + i))
                    if _acks(bus, 1, 5.0) != 1:
                        raise MeshError(f"{s.name}: no ack within 5 s")
                    lat[s.name].append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                for i in range(n):
                    bus.publish(cmd, Arm(cmd_id=i))
                if _acks(bus, n, 30.0) != n:
                    raise MeshError(f"{s.name}: acks lost in the burst")
                thr[s.name].append(n / (time.perf_counter() - t0))
                for _ in range(opens):
                    t0 = time.perf_counter()
                    s.bus().close()
                    opn[s.name].append(time.perf_counter() - t0)
    out: dict[str, dict[str, float]] = {}
    for p in PROFILES:
        xs = sorted(lat[p])
        out[p] = {
            "rtt_median_us": statistics.median(xs) * 1e6,
            "rtt_p99_us": xs[min(len(xs) - 1, int(0.99 * len(xs)))] * 1e6,
            "msgs_per_s": statistics.median(thr[p]),
            "open_median_ms": statistics.median(opn[p]) * 1e3,
            "samples": float(len(xs)),
        }
    return out


def report(res: dict[str, dict[str, float]], argv: list[str]) -> str:
    base = res["tcp"]
    lines = [
        header(
            "Secure profile cost: plain TCP vs mutual TLS vs mutual TLS + access control",
            ["python", "-m", "harpia.bench.secure", *argv],
        ),
        f"{platform.python_implementation()}, eclipse-zenoh {version('eclipse-zenoh')}. "
        "Profiles were measured interleaved, so compare the ratios; absolute figures move with the load.",
        "Each profile: its own router process and a real echo service process (the vehicle identity) on",
        "127.0.0.1; the client is the mission identity. Profiles interleaved round by round.",
        "",
        "| profile | round trip median (µs) | p99 (µs) | burst (msg/s) | session open (ms) | RTT ratio vs tcp |",
        "|---|---|---|---|---|---|",
    ]
    for p in PROFILES:
        r = res[p]
        lines.append(
            f"| {p} | {r['rtt_median_us']:.0f} | {r['rtt_p99_us']:.0f} | {r['msgs_per_s']:.0f} | "
            f"{r['open_median_ms']:.1f} | {r['rtt_median_us'] / base['rtt_median_us']:.2f} |"
        )
    lines += [
        "",
        f"Samples per profile: {int(base['samples'])} round trips. Round trip = publish an Arm, the echo "
        "process decodes it, runs its core, publishes a CommandAck, the client decodes it.",
        "",
        "Raw figures (JSON):",
        "",
        "```json",
        json.dumps(res, indent=1),
        "```",
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="harpia-bench-secure")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--n", type=int, default=200, help="round trips and burst size per round and profile")
    ap.add_argument("--opens", type=int, default=5, help="session opens per round and profile")
    ap.add_argument("--out", default="docs/bench/secure.md")
    args = ap.parse_args(argv)
    parse_check(ap, args, files=["--out"])  # before the minutes of benchmark
    res = measure(args.rounds, args.n, args.opens)
    text = report(res, sys.argv[1:] if argv is None else argv)
    atomic_write_text("--out", args.out, text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
