"""`harpia sim`: the simulated drone alone, as a MAVLink 2 vehicle any ground station can fly.

harpia sim --map M [--uav U] [--health H] [--seed N] --mavlink URL [--speedup K] [--mavlink-key HEX]
           [--drone P] [--start BASE] [--faults F] [--wind-mean M --wind-dir D --wind-gust G]
           [--sysid S] [--stream-hz H] [--max-seconds S] [--link-timeout S]
e.g. `harpia sim --map farm --mavlink udpout:127.0.0.1:14550` (the port ground stations listen on).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from harpia.schemas.drone import load_profile
from harpia.schemas.errors import InputError
from harpia.schemas.geo import resolve_map
from harpia.services.mesh.argparsing import ArgParser, guarded
from harpia.services.mesh.signals import StopOnSignal
from harpia.services.vehicle.fault_file import load_scenario
from harpia.services.vehicle.faults import schedule
from harpia.services.vehicle.service import add_arguments as add_vehicle_arguments
from harpia.services.vehicle.service import wind_from_args


def _log(level: str, text: str) -> None:
    print(f"[harpia-sim] {level}: {text}", file=sys.stderr, flush=True)


def main(argv: Sequence[str] | None = None, prog: str = "harpia sim") -> int:
    ap = ArgParser(prog=prog, description="the simulated drone alone, as a MAVLink 2 vehicle")
    ap.add_argument("--map", default="farm", help="map file or shipped map name")
    ap.add_argument("--uav", default="uav1", help="drone id (for logs)")
    ap.add_argument("--drone", default=None, help="drone profile (JSON or TOML)")
    ap.add_argument("--health", type=float, default=1.0, help="battery health in (0, 1]")
    ap.add_argument("--seed", type=int, default=0, help="seed of wind and noise")
    ap.add_argument("--mavlink", required=True, help="e.g. udpout:127.0.0.1:14550 or udpin:0.0.0.0:14540")
    ap.add_argument("--speedup", type=float, default=1.0, help="simulated seconds per wall second")
    ap.add_argument("--mavlink-key", default=None, help="64 hex characters: sign, and accept only signed")
    ap.add_argument("--sysid", type=int, default=1, help="MAVLink system id of the vehicle")
    ap.add_argument("--stream-hz", type=float, default=10.0, help="telemetry stream rate (wall clock)")
    ap.add_argument("--max-seconds", type=float, default=float("inf"), help="stop after this wall time")
    add_vehicle_arguments(ap)  # the same vehicle options as the mesh's vehicle service
    args = ap.parse_args(list(argv) if argv is not None else None)

    def body() -> int:
        from harpia.services.vehicle.mavlink_common import open_link, parse_key
        from harpia.services.vehicle.mavlink_vehicle import MavVehicle
        from harpia.services.vehicle.simulator import TICKS_PER_S, make_sim

        fmap = resolve_map(args.map)
        profile = load_profile(args.drone)
        if not 0.0 < args.health <= 1.0:
            raise InputError(f"--health {args.health}: must be in (0, 1]")
        if not 0.0 < args.speedup <= 1000.0:
            raise InputError(f"--speedup {args.speedup}: must be in (0, 1000]")
        if not 1 <= args.sysid <= 255:
            raise InputError(f"--sysid {args.sysid}: must be in [1, 255]")
        if not 0.0 < args.stream_hz <= 100.0:
            raise InputError(f"--stream-hz {args.stream_hz}: must be in (0, 100]")
        start = args.start or next(iter(fmap.bases))
        if start not in fmap.bases:
            raise InputError(f"--start {start!r}: no such base in map {fmap.name!r}")
        if not 0.1 <= args.link_timeout <= 3600.0:
            raise InputError(f"--link-timeout {args.link_timeout}: must be in [0.1, 3600] s of simulated time")
        key = parse_key(args.mavlink_key)
        sim = make_sim(
            fmap, profile, args.health, args.seed, start, wind_from_args(args), schedule(load_scenario(args.faults))
        )
        sim.link_timeout_ticks = round(args.link_timeout * TICKS_PER_S)
        conn = open_link(args.mavlink, args.sysid, 1, key, _log)
        stop = StopOnSignal()
        _log(
            "info",
            f"vehicle {args.sysid} at {start} on {fmap.name!r}, MAVLink 2 on {args.mavlink}"
            f"{' (signed)' if key else ''}, speedup {args.speedup:g}",
        )
        try:
            MavVehicle(sim, conn, _log, sysid=args.sysid, speedup=args.speedup, stream_hz=args.stream_hz).run(
                args.max_seconds, stop
            )
        finally:
            conn.close()
        return 0

    rc: int = guarded(prog, body)
    return rc


if __name__ == "__main__":
    sys.exit(main())
