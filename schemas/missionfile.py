"""The mission file (DESIGN.md §4), validated against a map and a drone profile."""

from __future__ import annotations

import os
from typing import Any

import msgspec
from harpia.schemas.drone import DroneProfile
from harpia.schemas.errors import InputError
from harpia.schemas.geo import FarmMap, parse_json, read_text_file
from harpia.schemas.goals import Goal, GoalEvent, MissionSpec, Overlap
from harpia.schemas.sensors import survey_geometry

MAX_MISSION_BYTES = 2_000_000
# Keys a mission file may carry beside the fields of MissionSpec (editors add `$schema`).
_EXTRA_KEYS = frozenset({"$schema", "description"})


def load_mission(path: str | os.PathLike[str], fmap: FarmMap, profile: DroneProfile) -> MissionSpec:
    p = os.fspath(path)
    return parse_mission(parse_json(read_text_file(p, MAX_MISSION_BYTES, "mission file"), p), fmap, profile, p)


def parse_mission(doc: object, fmap: FarmMap, profile: DroneProfile, source: str = "<mission>") -> MissionSpec:
    _check_keys(doc, source)
    try:
        spec = msgspec.convert(doc, MissionSpec)
    except msgspec.ValidationError as e:
        raise InputError(f"{source}: {e}") from None
    return check_mission(spec, fmap, profile, source)


def _fields(t: type[msgspec.Struct]) -> frozenset[str]:
    return frozenset(f.encode_name for f in msgspec.structs.fields(t))


def _unknown(obj: object, allowed: frozenset[str], source: str, path: str) -> None:
    if isinstance(obj, dict):
        extra = sorted(str(k) for k in obj if k not in allowed)
        if extra:
            # msgspec ignores unknown fields of these types; in a file they are typos (`agnet`)
            # that would silently change the mission, so refuse them by name.
            raise InputError(f"{source}: unknown key {extra[0][:60]!r} at `{path}`")


def _check_keys(doc: object, source: str) -> None:
    _unknown(doc, _fields(MissionSpec) | _EXTRA_KEYS, source, "$")
    if not isinstance(doc, dict):
        return
    goal_keys = _fields(Goal)
    goals: Any = doc.get("goals")
    if isinstance(goals, list):
        for i, g in enumerate(goals):
            _unknown(g, goal_keys, source, f"$.goals[{i}]")
    events: Any = doc.get("events")
    if isinstance(events, list):
        for i, e in enumerate(events):
            _unknown(e, _fields(GoalEvent), source, f"$.events[{i}]")
            if isinstance(e, dict):
                _unknown(e.get("goal"), goal_keys, source, f"$.events[{i}].goal")


def check_goal(g: Goal, fmap: FarmMap, profile: DroneProfile, where: str) -> Goal:
    if g.region not in fmap.regions:
        raise InputError(f"{where}: unknown region {g.region!r} (map {fmap.name!r})")
    if g.action == "pulverize":
        agent = g.agent or profile.tank.agents[0]
        if agent not in profile.tank.agents:
            raise InputError(f"{where}: unknown agent {agent!r} (drone carries {', '.join(profile.tank.agents)})")
        if g.gsd_cm > 0.0 or g.overlap != Overlap():
            raise InputError(f"{where}: gsd_cm and overlap apply to take_image goals only")
        return msgspec.structs.replace(g, agent=agent)
    if g.agent:
        raise InputError(f"{where}: take_image takes no agent")
    if g.rate_l_ha > 0.0:
        raise InputError(f"{where}: rate_l_ha applies to pulverize goals only")
    survey_geometry(profile, g, where)  # a resolution the camera cannot give is refused here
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
