"""`harpia goals add|remove --region R --action A [--agent X]` against a running mesh.

Publishes the change to the goal manager and waits (bounded) for its answer: exit 0 accepted,
2 refused (the reason on stderr, one line), 4 no answer from the mesh.
"""

from __future__ import annotations

import argparse
import time

import msgspec
from harpia.schemas.errors import InputError, MeshError
from harpia.schemas.goals import Goal, GoalAck, GoalAdd, GoalRemove
from harpia.schemas.topics import GOALS_ACCEPTED, GOALS_REQUEST, topic
from harpia.services.mesh.argparsing import ArgParser, guarded, print_json
from harpia.services.mesh.bus import receive_until
from harpia.services.mesh.zenoh_bus import DEFAULT_ENDPOINT


def main(argv: list[str], prog: str) -> int:
    ap = ArgParser(prog=prog, description="add or remove a goal of the mission a running mesh flies")
    ap.add_argument("op", choices=["add", "remove"])
    ap.add_argument("--region", required=True)
    ap.add_argument("--action", required=True, choices=["take_image", "pulverize"])
    ap.add_argument("--agent", default="", help="spray agent (pulverize)")
    ap.add_argument("--gsd-cm", type=float, default=0.0, help="survey: ground sample distance (default: the drone's)")
    ap.add_argument("--front-overlap", type=float, default=-1.0, help="survey: front overlap %% (default: drone's)")
    ap.add_argument("--side-overlap", type=float, default=-1.0, help="survey: side overlap, %% (default: the drone's)")
    ap.add_argument("--rate-l-ha", type=float, default=0.0, help="spray: litres per hectare (default: the drone's)")
    ap.add_argument("--uav", default="uav1")
    ap.add_argument("--endpoint", default=DEFAULT_ENDPOINT, help="the mesh router's endpoint")
    ap.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for the goal manager")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    return guarded(prog, lambda: _run(args))


def _run(a: argparse.Namespace) -> int:
    from harpia.services.mesh.zenoh_bus import ZenohBus

    try:
        goal = msgspec.convert(
            {
                "action": a.action,
                "region": a.region,
                "agent": a.agent,
                "gsd_cm": a.gsd_cm,
                "overlap": {"front": a.front_overlap, "side": a.side_overlap},
                "rate_l_ha": a.rate_l_ha,
            },
            Goal,
        )
    except msgspec.ValidationError as e:
        raise InputError(f"goal: {e}") from None
    msg: msgspec.Struct = GoalAdd(goal=goal, uav=a.uav) if a.op == "add" else GoalRemove(goal=goal, uav=a.uav)
    with ZenohBus(uav=a.uav, endpoint=a.endpoint, connect_timeout_ms=2000) as bus:
        bus.subscribe(topic(GOALS_ACCEPTED))
        time.sleep(0.05)
        bus.publish(topic(GOALS_REQUEST), msg)
        for ack in receive_until(bus, a.timeout):
            if isinstance(ack, GoalAck):
                if a.json:
                    print_json(msgspec.to_builtins(ack))
                if not ack.accepted:
                    raise InputError(f"goal manager refused: {ack.reason}")
                if not a.json:
                    print(f"{ack.reason}; goals now: {', '.join(f'{g.action} {g.region}' for g in ack.goals)}")
                return 0
    raise MeshError(f"no answer from the goal manager on {a.endpoint} within {a.timeout} s")
