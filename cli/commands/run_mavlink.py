"""`harpia run --vehicle mavlink`: the same mission flown through the MAVLink 2 bridge.

In place of the simulated vehicle service, the mesh gets the bridge
(`harpia.services.vehicle.bridge`, under the same service name and liveliness token, so nothing
else changes), and the bridge flies either `harpia sim` started here as a MAVLink vehicle on a
free loopback UDP port, paced at `--speedup` simulated seconds per wall second, or the autopilot
at `--mavlink URL` (PX4 / ArduPilot SITL or a real one; then nothing is simulated here).

A bridged recording is not replayable for the vehicle (its inputs are an autopilot's), so the
recorder lists the bridge under `bridge`, not `vehicle`: `harpia replay --check` re-runs the
other services' cores and skips it.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import subprocess
import sys
from collections.abc import Iterator

from harpia.schemas.errors import InputError
from harpia.services.mesh.ports import free_udp_port

STOP_GRACE_S = 3.0


def add_args(ap: argparse.ArgumentParser) -> None:
    ap.add_argument(
        "--vehicle",
        choices=["sim", "mavlink"],
        default="sim",
        help="sim: the simulator as a mesh service; mavlink: through the MAVLink 2 bridge",
    )
    ap.add_argument("--mavlink", default="", help="the autopilot's link for the bridge (implies --vehicle mavlink)")
    ap.add_argument(
        "--speedup", type=float, default=50.0, help="--vehicle mavlink: simulated s per wall s of `harpia sim`"
    )


def wanted(args: argparse.Namespace) -> bool:
    return bool(args.vehicle == "mavlink" or args.mavlink)


def validate(args: argparse.Namespace) -> None:
    if not wanted(args):
        return
    if not 1.0 <= args.speedup <= 500.0:
        raise InputError(f"--speedup {args.speedup}: must be in [1, 500]")
    if args.secure:
        raise InputError("--vehicle mavlink: not with --secure (the bridge's link is MAVLink, not the mesh)")


def bridge_args(link: str, start: str) -> list[str]:
    return ["--mavlink", link, "--start", start]


def sim_command(args: argparse.Namespace, map_arg: str, start: str, port: int) -> list[str]:
    """`harpia sim` as the MAVLink vehicle of this mission: same map, drone, health, seed, faults."""
    cmd = [sys.executable, "-m", "harpia.commands.sim", "--map", map_arg, "--mavlink"]
    cmd += [f"udpout:127.0.0.1:{port}", "--speedup", str(args.speedup), "--start", start]
    cmd += ["--health", str(args.health), "--seed", str(args.seed), "--uav", args.uav]
    cmd += ["--link-timeout", str(args.link_timeout), "--max-seconds", str(args.timeout + 60.0)]
    if args.drone:
        cmd += ["--drone", args.drone]
    if args.faults:
        cmd += ["--faults", args.faults]
    if args.wind_mean or args.wind_gust:
        cmd += ["--wind-mean", str(args.wind_mean), "--wind-dir", str(args.wind_dir)]
        cmd += ["--wind-gust", str(args.wind_gust)]
    return cmd


@contextlib.contextmanager
def vehicle_link(args: argparse.Namespace, map_arg: str, start: str, log_dir: str) -> Iterator[str]:
    """The bridge's MAVLink URL; with no --mavlink, `harpia sim` runs for the block and is
    stopped after it (SIGTERM, then SIGKILL after STOP_GRACE_S)."""
    if args.mavlink:
        yield str(args.mavlink)
        return
    port = free_udp_port()
    os.makedirs(log_dir, exist_ok=True)
    with open(os.path.join(log_dir, "mavlink-sim.log"), "wb") as log:
        proc = subprocess.Popen(sim_command(args, map_arg, start, port), stdout=log, stderr=subprocess.STDOUT)
        try:
            yield f"udpin:127.0.0.1:{port}"
        finally:
            proc.terminate()
            try:
                proc.wait(STOP_GRACE_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
