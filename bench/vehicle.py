"""Vehicle benchmarks: simulated seconds per wall second alone and through the mesh, MAVLink
mission upload of 100 items, telemetry rates sustained. Writes docs/bench/vehicle.md.

`python -m harpia.bench.vehicle [--out docs/bench/vehicle.md] [--repeat N]`
"""

from __future__ import annotations

import os

from harpia.schemas.topics import VEHICLE_COMMAND, VEHICLE_TELEMETRY

os.environ["MAVLINK20"] = "1"

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from harpia.bench.report import header
from harpia.deploy import registry
from harpia.schemas import topics as reg
from harpia.schemas.base import GeoPoint
from harpia.schemas.drone import DEFAULT_PROFILE
from harpia.schemas.geo import FarmMap, resolve_map
from harpia.schemas.telemetry import Telemetry
from harpia.schemas.vehicle import Arm, CommandDone, FlyRoute, Takeoff
from harpia.services.mesh.bus import decode_envelope
from harpia.services.mesh.outpaths import atomic_write_text, parse_check
from harpia.services.mesh.zenoh_bus import ZenohBus
from harpia.services.vehicle.core import make_core
from harpia.services.vehicle.wind import WindConfig
from harpia.testing import free_udp_port, router, service_process, wait_until
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

KEY = bytes(range(32))


def long_flight(fmap: FarmMap, legs: int) -> list[Any]:
    """Arm, take off, fly north-south legs of 2 km from base_1 at cruise speed (legs x ~9.5 min)."""
    x, y = fmap.bases["base_1"]

    def g(dx: float, dy: float) -> GeoPoint:
        lon, lat = fmap.to_wgs84(x + dx, y + dy)
        return GeoPoint(lon=lon, lat=lat)

    wps = [g(0, 2000) if i % 2 == 0 else g(0, 0) for i in range(legs)]
    return [
        Arm(cmd_id=1),
        Takeoff(cmd_id=2, alt_m=30.0),
        FlyRoute(cmd_id=3, waypoints=wps, speed_mps=DEFAULT_PROFILE.cruise_speed_mps),
    ]


def bench_alone(fmap: FarmMap, wind: WindConfig, repeat: int) -> dict[str, float]:
    walls, sim_s, msgs = [], 0.0, 0
    for _ in range(repeat):
        step, st = make_core(fmap, DEFAULT_PROFILE, 1.0, 0, wind=wind)
        t0 = time.perf_counter()
        n = 0
        for c in long_flight(fmap, 5):
            st, out = step(st, VEHICLE_COMMAND, c, 0.0)
            n += len(out)
        walls.append(time.perf_counter() - t0)
        sim_s, msgs = st.sim.t, n
    w = statistics.median(walls)
    return {"sim_s": sim_s, "wall_s": w, "ratio": sim_s / w, "msgs": msgs}


def bench_mesh(fmap: FarmMap, tmp: Path) -> dict[str, float]:
    with router(log=tmp / "router.log") as ep:
        args = ["-m", registry.get("vehicle").module, "--endpoint", ep, "--map", "farm", "--max-seconds", "120"]
        with service_process(args, tmp / "vehicle.log"), ZenohBus(endpoint=ep) as bus:
            bus.subscribe_raw(f"harpia/{bus.uav}/vehicle/*")
            if bus.wait_for({"uav1/vehicle"}, timeout=15.0):
                raise RuntimeError("vehicle service did not come up")
            t0 = time.perf_counter()
            tel = 0
            last_t = 0.0
            for c in long_flight(fmap, 5):
                bus.publish(reg.topic(VEHICLE_COMMAND), c)
                deadline = time.monotonic() + 60
                while time.monotonic() < deadline:
                    env = bus.recv(0.5)
                    if env is None or env.key.endswith("/command"):
                        continue
                    m = decode_envelope(env)[1]
                    if isinstance(m, Telemetry):
                        tel += 1
                        last_t = m.t
                    if isinstance(m, CommandDone) and m.cmd_id == c.cmd_id:
                        break
            wall = time.perf_counter() - t0
    return {"sim_s": last_t, "wall_s": wall, "ratio": last_t / wall, "telemetry": tel, "tel_rate": tel / wall}


def upload(c: Any, items: list[tuple[float, float]]) -> float:
    t0 = time.perf_counter()
    c.mav.mission_count_send(1, 1, len(items))
    while True:
        m = c.recv_match(type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], blocking=True, timeout=5)
        if m is None:
            raise RuntimeError("upload timed out")
        if m.get_type() == "MISSION_ACK":
            if m.type != mav.MAV_MISSION_ACCEPTED:
                raise RuntimeError(f"upload refused: {m.type}")
            return time.perf_counter() - t0
        lon, lat = items[m.seq]
        c.mav.mission_item_int_send(
            1,
            1,
            m.seq,
            mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            mav.MAV_CMD_NAV_WAYPOINT,
            0,
            1,
            0,
            0,
            0,
            0,
            int(lat * 1e7),
            int(lon * 1e7),
            30,
        )


def _sim_argv(port: int, speedup: int, key: bytes | None) -> list[str]:
    """`harpia sim` on the farm map sending to 127.0.0.1:port, 60 s at most, streams at 50 Hz."""
    args = ["-m", "harpia.commands.sim", "--map", "farm", "--mavlink", f"udpout:127.0.0.1:{port}"]
    args += ["--max-seconds", "60", "--stream-hz", "50", "--speedup", str(speedup)]
    return [*args, "--mavlink-key", key.hex()] if key else args


def bench_mavlink(fmap: FarmMap, tmp: Path, key: bytes | None, repeat: int) -> dict[str, float]:
    port = free_udp_port()
    args = _sim_argv(port, speedup=10, key=key)
    x, y = fmap.bases["base_1"]
    items = [fmap.to_wgs84(x + 10.0 * (i % 10), y + 10.0 * (i // 10)) for i in range(100)]
    with service_process(args, tmp / "sim.log"):
        c = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
        try:
            if key:
                c.setup_signing(key, sign_outgoing=True)
            if c.wait_heartbeat(timeout=10) is None:
                raise RuntimeError("no heartbeat from harpia sim")
            times = [upload(c, items) for _ in range(repeat)]
            n, t0 = 0, time.perf_counter()
            while time.perf_counter() - t0 < 3.0:
                if c.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=0.5) is not None:
                    n += 1
            rate = n / (time.perf_counter() - t0)
        finally:
            c.close()
    return {"upload_ms": 1000 * statistics.median(times), "upload_max_ms": 1000 * max(times), "pos_hz": rate}


def bench_bridge(tmp: Path) -> dict[str, float]:
    """Harpia Telemetry published by the bridge per wall second, vehicle at speedup 50."""
    port = free_udp_port()
    sim = _sim_argv(port, speedup=50, key=KEY)
    with router(log=tmp / "router2.log") as ep:
        br = [
            "-m",
            registry.alternative("vehicle").module,
            "--endpoint",
            ep,
            "--map",
            "farm",
            "--max-seconds",
            "60",
            "--mavlink",
            f"udpin:127.0.0.1:{port}",
            "--mavlink-key",
            KEY.hex(),
            "--telemetry-hz",
            "10",
        ]
        with (
            service_process(sim, tmp / "sim2.log"),
            service_process(br, tmp / "bridge.log"),
            ZenohBus(endpoint=ep) as bus,
        ):
            bus.subscribe(reg.topic(VEHICLE_TELEMETRY))
            got: list[float] = []

            def first() -> bool:
                env = bus.recv(0.05)
                return env is not None

            wait_until(first, 15.0)
            t0 = time.perf_counter()
            while time.perf_counter() - t0 < 3.0:
                env = bus.recv(0.1)
                if env is not None:
                    m = decode_envelope(env)[1]
                    if isinstance(m, Telemetry):
                        got.append(m.t)
            wall = time.perf_counter() - t0
    span = (got[-1] - got[0]) if len(got) > 1 else 0.0
    return {"tel_hz_wall": len(got) / wall, "vehicle_s_per_wall_s": span / wall}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m harpia.bench.vehicle")
    ap.add_argument("--out", default="docs/bench/vehicle.md")
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args(argv)
    parse_check(ap, a, files=["--out"])  # before the minutes of benchmark
    fmap = resolve_map("farm")
    tmp = Path(os.environ.get("TMPDIR", "/tmp")) / f"harpia-vehicle-bench-{os.getpid()}"
    tmp.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    still = bench_alone(fmap, WindConfig(), a.repeat)
    gusty = bench_alone(fmap, WindConfig(3.0, 45.0, 1.5), a.repeat)
    mesh = bench_mesh(fmap, tmp)
    plain = bench_mavlink(fmap, tmp, None, a.repeat)
    signed = bench_mavlink(fmap, tmp, KEY, a.repeat)
    bridge = bench_bridge(tmp)
    took = time.perf_counter() - t_start
    cmd = ["python", "-m", "harpia.bench.vehicle", *(sys.argv[1:] if argv is None else argv)]
    lines = [
        header("Vehicle benchmark", cmd),
        f"The run took {took:.0f} s, all sections side by side. "
        "Analysis (hand-written, not regenerated): [vehicle-analysis.md](vehicle-analysis.md).",
        "",
        "## Simulated seconds per wall second",
        "",
        f"A {still['sim_s'] / 60:.0f}-minute flight (arm, take-off to 30 m, 5 legs of 2 km at 3.5 m/s from base_1 "
        "on the farm map, until the battery failsafe at 3 %): 10 ticks per simulated second, telemetry at 1 Hz.",
        "",
        "| run | simulated s | wall s | sim s / wall s | messages |",
        "|---|---:|---:|---:|---:|",
        f"| core alone, still air (median of {a.repeat}) | {still['sim_s']:.0f} | {still['wall_s']:.3f} | "
        f"{still['ratio']:.0f} | {still['msgs']:.0f} |",
        f"| core alone, wind 3 m/s + gusts 1.5 m/s | {gusty['sim_s']:.0f} | {gusty['wall_s']:.3f} | "
        f"{gusty['ratio']:.0f} | {gusty['msgs']:.0f} |",
        f"| through the mesh (service process, router, client) | {mesh['sim_s']:.0f} | {mesh['wall_s']:.3f} | "
        f"{mesh['ratio']:.0f} | {mesh['telemetry']:.0f} telemetry |",
        "",
        f"Mesh / alone (still air): {mesh['wall_s'] / still['wall_s']:.2f}x the wall time; "
        f"telemetry received through the mesh at {mesh['tel_rate']:.0f} messages per wall second "
        "(JSON over Zenoh, BLOCK congestion control). Target (issue 3): a 40-minute flight in < 2 s wall.",
        "",
        "## MAVLink 2 (`harpia sim`, UDP on 127.0.0.1)",
        "",
        "| measure | unsigned | signed |",
        "|---|---:|---:|",
        f"| mission upload, 100 MISSION_ITEM_INT, median of {a.repeat} (ms) | {plain['upload_ms']:.1f} | "
        f"{signed['upload_ms']:.1f} |",
        f"| mission upload, worst (ms) | {plain['upload_max_ms']:.1f} | {signed['upload_max_ms']:.1f} |",
        f"| GLOBAL_POSITION_INT sustained at --stream-hz 50 (Hz, wall) | {plain['pos_hz']:.1f} | "
        f"{signed['pos_hz']:.1f} |",
        "",
        f"Signed / unsigned upload time: {signed['upload_ms'] / plain['upload_ms']:.2f}x. An upload is 100 "
        "request/item round trips through the simulator's loop, which waits on the socket (select) between ticks.",
        "",
        "## Bridge (`harpia sim` --speedup 50, signed, -> bridge -> mesh)",
        "",
        f"Harpia Telemetry out of the bridge: {bridge['tel_hz_wall']:.0f} messages per wall second while the "
        f"vehicle's clock advanced {bridge['vehicle_s_per_wall_s']:.1f} s per wall second (bridge "
        "`--telemetry-hz 10`, simulator `--stream-hz 50 --speedup 50`).",
        "",
    ]
    atomic_write_text("--out", a.out, "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
