"""A tiny real service for tests and benchmarks of the mesh: it acknowledges every vehicle command.

`python -m harpia.testing.echo --name echo1 [common service options]` subscribes to
`harpia/<uav>/vehicle/command` and answers each command on `harpia/<uav>/vehicle/reply` with a
CommandAck carrying the same cmd_id and, in `reason`, its own name (so that a test can tell which
of several echoes answered). It declares the liveliness token `<uav>/<name>` like any service.
"""

from __future__ import annotations

import sys
from typing import Any

import msgspec
from harpia.schemas.topics import VEHICLE_COMMAND, VEHICLE_REPLY
from harpia.schemas.vehicle import CommandAck
from harpia.services.mesh.argparsing import ArgParser
from harpia.services.mesh.shell import ServiceContext, ShellDef, serve

IN_TOPIC = VEHICLE_COMMAND
OUT_TOPIC = VEHICLE_REPLY


class EchoState(msgspec.Struct, frozen=True):
    name: str
    echoed: int = 0


def step(state: EchoState, topic_name: str, msg: Any, now: float) -> tuple[EchoState, list[tuple[str, msgspec.Struct]]]:
    if topic_name != IN_TOPIC:
        return state, []
    ack = CommandAck(cmd_id=msg.cmd_id, accepted=True, reason=state.name)
    return msgspec.structs.replace(state, echoed=state.echoed + 1), [(OUT_TOPIC, ack)]


def main(argv: list[str] | None = None) -> int:
    # The name is needed before serve() parses the options: it names the liveliness token.
    pre = ArgParser(prog="harpia-echo", add_help=False)
    pre.add_argument("--name", default="echo")
    known, rest = pre.parse_known_args(argv)

    def build(ctx: ServiceContext) -> tuple[Any, EchoState]:
        return step, EchoState(name=known.name)

    return serve(ShellDef(name=known.name, inputs=(IN_TOPIC,), build=build), rest)


if __name__ == "__main__":
    sys.exit(main())
