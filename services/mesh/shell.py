"""The common command line of every service process, and its main loop.

`python -m harpia.services.<name>.service --uav U --endpoint E --map M [--drone P] [--health H]
[--seed N]`: the launcher passes the same options to every service. A shell builds its core from
these options and hands it to `serve`, which opens the Zenoh session, runs the loop and closes.
Each shell module declares itself once as `SHELL = ShellDef(...)` and its `main` is
`serve(SHELL, argv)`.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NoReturn

from harpia.schemas.drone import DroneProfile, load_profile
from harpia.schemas.errors import HarpiaError
from harpia.schemas.geo import FarmMap, resolve_map
from harpia.services.mesh.argparsing import ArgParser
from harpia.services.mesh.runner import Service, StepFn
from harpia.services.mesh.zenoh_bus import DEFAULT_ENDPOINT, ZenohBus


def common_parser(prog: str) -> ArgParser:
    ap = ArgParser(prog=prog)
    ap.add_argument("--uav", default="uav1", help="drone id: the <uav> of harpia/<uav>/... keys")
    ap.add_argument("--endpoint", default=DEFAULT_ENDPOINT, help="the router's Zenoh endpoint")
    ap.add_argument("--map", default="farm", help="map file or shipped map name")
    ap.add_argument("--drone", default=None, help="drone profile (JSON or TOML); default: embedded")
    ap.add_argument("--health", type=float, default=1.0, help="battery health in (0, 1]")
    ap.add_argument("--seed", type=int, default=0, help="seed of every random choice")
    ap.add_argument("--max-seconds", type=float, default=float("inf"), help="stop after this wall time")
    ap.add_argument(
        "--no-recover",
        dest="recover",
        action="store_false",
        help="do not rebuild state from the recorder's history at start (crash recovery)",
    )
    ap.add_argument(
        "--zenoh-config", default="", help="a Zenoh JSON5 config file (secure profile: TLS, auth); replaces --endpoint"
    )
    return ap


def open_bus(args: argparse.Namespace) -> ZenohBus:
    """The service's session: the plain loopback client, or the one a config file describes."""
    if args.zenoh_config:
        import zenoh

        try:
            conf = zenoh.Config.from_file(args.zenoh_config)
        except (zenoh.ZError, OSError, ValueError) as e:
            raise HarpiaError(f"--zenoh-config {args.zenoh_config}: {e}") from None
        return ZenohBus(uav=args.uav, endpoint=args.endpoint, config=conf)
    return ZenohBus(uav=args.uav, endpoint=args.endpoint)


class ServiceContext:
    """What a shell's core factory gets: parsed options, map and profile, already validated."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.uav: str = args.uav
        self.fmap: FarmMap = resolve_map(args.map)
        self.profile: DroneProfile = load_profile(args.drone)
        if not 0.0 < args.health <= 1.0:
            raise HarpiaError(f"--health {args.health}: must be in (0, 1]")
        self.health: float = args.health
        self.seed: int = args.seed


BuildFn = Callable[[ServiceContext], tuple[StepFn[Any], Any]]


@dataclass(frozen=True)
class ShellDef:
    """A service's shell, declared once as its module's `SHELL`: the launcher starts the module,
    `serve` runs it, and `harpia replay --check` rebuilds its core from the same declaration
    (deploy/registry.py finds every one), so the inputs and options cannot drift apart."""

    name: str
    inputs: tuple[str, ...]
    build: BuildFn  # the core, built from the parsed options: (step, initial state)
    add_arguments: Callable[[ArgParser], None] | None = None  # options beyond common_parser's

    def parser(self, prog: str | None = None) -> ArgParser:
        ap = common_parser(prog or f"harpia-{self.name}")
        if self.add_arguments is not None:
            self.add_arguments(ap)
        return ap


def serve(
    shell: ShellDef,
    argv: Sequence[str] | None = None,
    idle: Callable[[Service[Any], ZenohBus], None] | None = None,
) -> int:
    name, inputs, build = shell.name, shell.inputs, shell.build
    args = shell.parser().parse_args(argv)
    try:
        ctx = ServiceContext(args)
        step, state = build(ctx)
        svc: Service[Any] = Service(name=name, inputs=list(inputs), step=step, state=state)
        with open_bus(args) as bus:

            def recover() -> Any:
                # After a crash the launcher restarts us: rebuild the core's state from the
                # recorder's history (a no-op at a normal start: no inputs recorded yet).
                from harpia.services.mesh.recovery import catch_up, fetch_history

                return catch_up(svc, bus, fetch_history(bus.session, ctx.uav)) if args.recover else None

            svc.run(
                bus,
                max_seconds=args.max_seconds,
                idle=(lambda: idle(svc, bus)) if idle else None,
                prepare=recover,
            )
    except HarpiaError as e:
        print(f"harpia-{name}: error: {e}", file=sys.stderr)
        return e.exit_code
    return 0


def exit_fast(code: int) -> NoReturn:
    """End a service process once its session is closed and its files are finished, without the
    interpreter's teardown: with unified-planning or pgmpy loaded that teardown alone takes 1–3 s,
    past the launcher's 2 s stop deadline (it then SIGKILLs the process)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
