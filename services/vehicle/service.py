"""The vehicle service: the simulated drone on the mesh.

`python -m harpia.services.vehicle.service [common options] --start BASE [--faults F]
[--telemetry-hz H] [--wind-mean M --wind-dir D --wind-gust G] [--link-timeout S]`
Input: vehicle/command. Outputs: vehicle/reply (ack, done), vehicle/telemetry (telemetry,
geofence violations, events). The core (core.py) is pure; this shell only wires options to it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from harpia.schemas.errors import InputError
from harpia.services.mesh.argparsing import ArgParser
from harpia.services.mesh.runner import StepFn
from harpia.services.mesh.shell import ServiceContext, ShellDef, serve
from harpia.services.vehicle.core import COMMAND, make_core
from harpia.services.vehicle.failsafe import DEFAULT_LINK_TIMEOUT_S
from harpia.services.vehicle.fault_file import load_scenario
from harpia.services.vehicle.wind import WindConfig


def add_arguments(ap: ArgParser) -> None:
    ap.add_argument("--start", default=None, help="base the drone starts landed at (default: the map's first)")
    ap.add_argument("--faults", default=None, help="fault scenario file (TOML or JSON)")
    ap.add_argument("--telemetry-hz", type=float, default=1.0, help="telemetry rate in simulated time")
    ap.add_argument("--wind-mean", type=float, default=0.0, help="mean wind speed (m/s)")
    ap.add_argument("--wind-dir", type=float, default=0.0, help="direction the wind comes from (deg from north)")
    ap.add_argument("--wind-gust", type=float, default=0.0, help="gust standard deviation (m/s)")
    ap.add_argument(
        "--link-timeout",
        type=float,
        default=DEFAULT_LINK_TIMEOUT_S,
        help="simulated seconds without the mesh link before the vehicle returns to the nearest base",
    )


def wind_from_args(args: Any) -> WindConfig:
    if not 0.0 <= args.wind_mean <= 60.0:
        raise InputError(f"--wind-mean {args.wind_mean}: must be in [0, 60] m/s")
    if not 0.0 <= args.wind_gust <= 30.0:
        raise InputError(f"--wind-gust {args.wind_gust}: must be in [0, 30] m/s")
    return WindConfig(args.wind_mean, args.wind_dir, args.wind_gust)


def build(ctx: ServiceContext) -> tuple[StepFn[Any], Any]:
    a = ctx.args
    core: tuple[StepFn[Any], Any] = make_core(
        ctx.fmap,
        ctx.profile,
        ctx.health,
        ctx.seed,
        start_base=a.start,
        telemetry_hz=a.telemetry_hz,
        wind=wind_from_args(a),
        faults=load_scenario(a.faults),
        link_timeout_s=a.link_timeout,
    )
    return core


SHELL = ShellDef(name="vehicle", inputs=(COMMAND,), build=build, add_arguments=add_arguments)


def main(argv: Sequence[str] | None = None) -> int:
    return serve(SHELL, argv)


if __name__ == "__main__":
    from harpia.services.mesh.shell import exit_fast

    exit_fast(main())
