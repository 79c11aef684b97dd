"""The mission file (DESIGN.md §4), validated against a map and a drone profile."""

from __future__ import annotations

import os

import msgspec
from harpia.schemas.drone import DroneProfile
from harpia.schemas.errors import InputError
from harpia.schemas.geo import FarmMap, parse_json
from harpia.schemas.goals import Goal, MissionSpec

MAX_MISSION_BYTES = 2_000_000


def load_mission(path: str | os.PathLike[str], fmap: FarmMap, profile: DroneProfile) -> MissionSpec:
    p = os.fspath(path)
    if not os.path.exists(p):
        raise InputError(f"{p}: no such file")
    if not os.path.isfile(p):
        raise InputError(f"{p}: not a regular file")
    with open(p, "rb") as f:
        raw = f.read(MAX_MISSION_BYTES + 1)
    if len(raw) > MAX_MISSION_BYTES:
        raise InputError(f"{p}: file too large for a mission")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise InputError(f"{p}: not UTF-8 text (byte {e.start})") from None
    return parse_mission(parse_json(text, p), fmap, profile, p)


def parse_mission(
    doc: object, fmap: FarmMap, profile: DroneProfile, source: str = "<mission>"
) -> MissionSpec:
    try:
        spec = msgspec.convert(doc, MissionSpec)
    except msgspec.ValidationError as e:
        raise InputError(f"{source}: {e}") from None
    return check_mission(spec, fmap, profile, source)


def check_goal(g: Goal, fmap: FarmMap, profile: DroneProfile, where: str) -> Goal:
    if g.region not in fmap.regions:
        raise InputError(f"{where}: unknown region {g.region!r} (map {fmap.name!r})")
    if g.action == "pulverize":
        agent = g.agent or profile.tank.agents[0]
        if agent not in profile.tank.agents:
            raise InputError(
                f"{where}: unknown agent {agent!r} (drone carries {', '.join(profile.tank.agents)})"
            )
        return Goal(action=g.action, region=g.region, agent=agent)
    if g.agent:
        raise InputError(f"{where}: take_image takes no agent")
    return g


def check_mission(spec: MissionSpec, fmap: FarmMap, profile: DroneProfile, source: str) -> MissionSpec:
    for field, base in (("start", spec.start), ("end", spec.end)):
        if base not in fmap.bases:
            raise InputError(f"{source}: {field}: unknown base {base!r} (map {fmap.name!r})")
    goals: list[Goal] = []
    for i, g in enumerate(spec.goals):
        g2 = check_goal(g, fmap, profile, f"{source}: goals[{i}]")
        if g2 in goals:
            raise InputError(f"{source}: goals[{i}]: duplicate goal {g2.action} {g2.region}")
        goals.append(g2)
    events = [
        msgspec.structs.replace(e, goal=check_goal(e.goal, fmap, profile, f"{source}: events[{i}]"))
        for i, e in enumerate(spec.events)
    ]
    return msgspec.structs.replace(spec, goals=goals, events=sorted(events, key=lambda e: e.at_s))
