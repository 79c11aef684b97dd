"""The temporal model of pddl/harpia_domain.pddl, built through the unified-planning API.

Same names, same conditions and effects as the shipped PDDL file (tests/unit/test_planning_model.py
writes this model back to PDDL and compares). Numbers enter as exact Fractions of the floats of
the Instance, so that validation (validate.py) can re-time a plan with exact durations.

Battery and tank are consumed at the start of an action and the drone does one thing at a time
(`idle`), so every plan is a sequence; a missing route is a distance of UNREACHABLE_M, which no
battery condition accepts.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import harpia.services.planning.uplib  # noqa: F401  (first: UP without ConfigSpace, see uplib)
import unified_planning.model as upm
from harpia.services.planning.problem import Instance, Task
from unified_planning.shortcuts import (
    GE,
    LT,
    BoolType,
    Div,
    DurativeAction,
    EndTiming,
    Equals,
    Fluent,
    Minus,
    Not,
    Plus,
    Problem,
    RealType,
    StartTiming,
    Times,
    UserType,
)

UNREACHABLE_M = Fraction(10**9)


def q(x: float) -> Fraction:
    """The exact rational of a float: the same value everywhere (model and re-timing)."""
    return Fraction(repr(float(x)))


@dataclass
class Model:
    """A UP problem plus the handles the converters need."""

    problem: Problem
    actions: dict[str, DurativeAction]
    objects: dict[str, upm.Object]
    agent_ids: dict[str, int]


_Domain = tuple[dict[str, Any], dict[str, DurativeAction], UserType, UserType]


@functools.cache
def _shared_domain() -> _Domain:
    """The fluents, actions and types: the same for every problem, so built once per process.

    UP problems only read them (Problem.add_action/add_fluent keep references), and sharing
    them keeps the validator's grounding cache (validate.py) hitting across problems."""
    return _domain()


def _domain() -> _Domain:
    loc = UserType("location")
    agent = UserType("agent")
    f: dict[str, Any] = {}

    def fl(name: str, typ: Any, **params: Any) -> Any:
        f[name] = Fluent(name, typ, **params)
        return f[name]

    at = fl("drone_at", BoolType(), l=loc)
    is_base = fl("is_base", BoolType(), l=loc)
    is_region = fl("is_region", BoolType(), l=loc)
    landed = fl("landed", BoolType())
    idle = fl("idle", BoolType())
    camera_clean = fl("camera_clean", BoolType())
    imaged = fl("imaged", BoolType(), r=loc)
    pulverized = fl("pulverized", BoolType(), r=loc, a=agent)
    battery = fl("battery", RealType())
    capacity = fl("battery_capacity", RealType())
    discharge = fl("discharge_rate", RealType())
    recharge = fl("recharge_rate", RealType())
    velocity = fl("velocity", RealType())
    takeoff = fl("takeoff_time", RealType())  # climb time when landed, 0 in the air
    climb = fl("climb_time", RealType())  # the landing at a base (same as the take-off)
    distance = fl("distance", RealType(), a=loc, b=loc)
    base_distance = fl("base_distance", RealType(), l=loc)
    survey = fl("survey_length", RealType(), r=loc)
    spray = fl("spray_length", RealType(), r=loc)
    spray_litres = fl("spray_litres", RealType(), r=loc)
    tank_level = fl("tank_level", RealType())  # litres
    tank_capacity = fl("tank_capacity", RealType())
    tank_agent = fl("tank_agent", RealType())  # agent_id of the loaded agent, 0 = none
    agent_id = fl("agent_id", RealType(), a=agent)
    refill_time = fl("refill_time", RealType())
    clean_time = fl("clean_time", RealType())
    region_margin = fl("region_margin", RealType())
    base_margin = fl("base_margin", RealType())
    reserve = fl("reserve", RealType())

    acts: dict[str, DurativeAction] = {}

    def begin(a: DurativeAction) -> None:
        a.add_condition(StartTiming(), idle())
        a.add_effect(StartTiming(), idle(), False)
        a.add_effect(EndTiming(), idle(), True)
        acts[a.name] = a

    def to_base_after(loc_p: Any, used_s: Any) -> Any:
        # Battery left at the nearest base after `used_s` more seconds of flight at loc_p.
        return Minus(battery(), Times(discharge(), Plus(used_s, Div(base_distance(loc_p), velocity()), climb())))

    go = DurativeAction("go_to", frm=loc, to=loc)
    s = Plus(Div(distance(go.frm, go.to), velocity()), takeoff())
    go.set_fixed_duration(s)
    begin(go)
    go.add_condition(StartTiming(), at(go.frm))
    go.add_condition(StartTiming(), is_region(go.to))
    go.add_condition(StartTiming(), GE(Minus(battery(), Times(discharge(), s)), region_margin()))
    go.add_condition(StartTiming(), GE(to_base_after(go.to, s), reserve()))
    go.add_effect(StartTiming(), at(go.frm), False)
    go.add_effect(StartTiming(), landed(), False)
    go.add_decrease_effect(StartTiming(), battery(), Times(discharge(), s))
    go.add_effect(EndTiming(), at(go.to), True)
    go.add_effect(EndTiming(), takeoff(), 0)

    gb = DurativeAction("go_to_base", frm=loc, to=loc)
    s = Plus(Div(distance(gb.frm, gb.to), velocity()), takeoff(), climb())
    gb.set_fixed_duration(s)
    begin(gb)
    gb.add_condition(StartTiming(), at(gb.frm))
    gb.add_condition(StartTiming(), is_base(gb.to))
    gb.add_condition(StartTiming(), GE(Minus(battery(), Times(discharge(), s)), base_margin()))
    gb.add_effect(StartTiming(), at(gb.frm), False)
    gb.add_effect(StartTiming(), landed(), False)
    gb.add_decrease_effect(StartTiming(), battery(), Times(discharge(), s))
    gb.add_effect(EndTiming(), at(gb.to), True)
    gb.add_effect(EndTiming(), landed(), True)
    gb.add_effect(EndTiming(), takeoff(), climb())

    ti = DurativeAction("take_image", r=loc)
    s = Div(survey(ti.r), velocity())
    ti.set_fixed_duration(s)
    begin(ti)
    ti.add_condition(StartTiming(), at(ti.r))
    ti.add_condition(StartTiming(), is_region(ti.r))
    ti.add_condition(StartTiming(), camera_clean())
    ti.add_condition(StartTiming(), GE(to_base_after(ti.r, s), reserve()))
    ti.add_condition(StartTiming(), GE(Minus(battery(), Times(discharge(), s)), region_margin()))
    ti.add_decrease_effect(StartTiming(), battery(), Times(discharge(), s))
    ti.add_effect(EndTiming(), imaged(ti.r), True)

    pu = DurativeAction("pulverize_region", r=loc, a=agent)
    s = Div(spray(pu.r), velocity())
    pu.set_fixed_duration(s)
    begin(pu)
    pu.add_condition(StartTiming(), at(pu.r))
    pu.add_condition(StartTiming(), is_region(pu.r))
    pu.add_condition(StartTiming(), GE(tank_level(), spray_litres(pu.r)))
    pu.add_condition(StartTiming(), Equals(tank_agent(), agent_id(pu.a)))
    pu.add_condition(StartTiming(), GE(to_base_after(pu.r, s), reserve()))
    pu.add_condition(StartTiming(), GE(Minus(battery(), Times(discharge(), s)), region_margin()))
    pu.add_decrease_effect(StartTiming(), battery(), Times(discharge(), s))
    pu.add_decrease_effect(StartTiming(), tank_level(), spray_litres(pu.r))
    pu.add_effect(EndTiming(), pulverized(pu.r, pu.a), True)
    pu.add_effect(EndTiming(), camera_clean(), False)

    rb = DurativeAction("recharge_battery", b=loc)
    rb.set_fixed_duration(Div(Minus(capacity(), battery()), recharge()))
    begin(rb)
    rb.add_condition(StartTiming(), at(rb.b))
    rb.add_condition(StartTiming(), is_base(rb.b))
    rb.add_condition(StartTiming(), landed())
    rb.add_condition(StartTiming(), LT(battery(), capacity()))
    rb.add_effect(EndTiming(), battery(), capacity())

    ri = DurativeAction("recharge_input", b=loc, a=agent)
    ri.set_fixed_duration(refill_time())
    begin(ri)
    ri.add_condition(StartTiming(), at(ri.b))
    ri.add_condition(StartTiming(), is_base(ri.b))
    ri.add_condition(StartTiming(), landed())
    # Refilling with another agent replaces the tank's content.
    ri.add_effect(EndTiming(), tank_agent(), agent_id(ri.a))
    ri.add_effect(EndTiming(), tank_level(), tank_capacity())

    cc = DurativeAction("clean_camera", b=loc)
    cc.set_fixed_duration(clean_time())
    begin(cc)
    cc.add_condition(StartTiming(), at(cc.b))
    cc.add_condition(StartTiming(), is_base(cc.b))
    cc.add_condition(StartTiming(), landed())
    cc.add_condition(StartTiming(), Not(camera_clean()))
    cc.add_effect(EndTiming(), camera_clean(), True)
    return f, acts, loc, agent


def locations(inst: Instance) -> list[str]:
    """The objects of type location: bases, the goals' regions, and the start."""
    regs = sorted({t.region for t in inst.tasks} | ({inst.start} if inst.start in inst.regions else set()))
    return [*inst.bases, *regs, *([inst.start] if inst.start not in inst.bases and inst.start not in regs else [])]


def build(inst: Instance, name: str = "harpia", metric: bool = True) -> Model:
    """The UP problem of an Instance (goals = its tasks, landed at inst.end)."""
    f, acts, loc_t, agent_t = _shared_domain()
    acts = dict(acts)  # Model.actions is handed out: a copy, so the shared dict stays as built
    prob = Problem(name)
    for fl in f.values():
        default: Any = False if fl.type.is_bool_type() else 0
        if fl.name == "distance":
            default = UNREACHABLE_M
        prob.add_fluent(fl, default_initial_value=default)
    for a in acts.values():
        prob.add_action(a)
    objs = {n: upm.Object(n, loc_t) for n in locations(inst)}
    agents = {a: upm.Object(a, agent_t) for a in inst.agents}
    prob.add_objects([*objs.values(), *agents.values()])
    ids = {a: i + 1 for i, a in enumerate(inst.agents)}
    init = prob.set_initial_value
    for n, o in objs.items():
        if n in inst.bases:
            init(f["is_base"](o), True)
        elif n in inst.regions:
            init(f["is_region"](o), True)
            init(f["survey_length"](o), q(inst.survey_m[n]))
            init(f["spray_length"](o), q(inst.spray_m[n]))
            init(f["spray_litres"](o), q(inst.spray_l[n]))
        bd = inst.base_distance(n)
        init(f["base_distance"](o), q(bd) if bd is not None else UNREACHABLE_M)
        for m, o2 in objs.items():
            d = inst.d(n, m)
            if d is not None:
                init(f["distance"](o, o2), q(d))
    for a, o in agents.items():
        init(f["agent_id"](o), ids[a])
    init(f["drone_at"](objs[inst.start]), True)
    init(f["landed"](), inst.landed0)
    init(f["idle"](), True)
    init(f["camera_clean"](), inst.clean0)
    init(f["battery"](), q(inst.battery0))
    init(f["battery_capacity"](), 100)
    init(f["discharge_rate"](), q(inst.discharge))
    init(f["recharge_rate"](), q(inst.recharge))
    init(f["velocity"](), q(inst.speed))
    init(f["climb_time"](), q(inst.climb_s))
    init(f["takeoff_time"](), q(inst.climb_s) if inst.landed0 else 0)
    init(f["tank_level"](), q(inst.tank0))
    init(f["tank_capacity"](), q(inst.tank_capacity))
    init(f["tank_agent"](), ids[inst.agent0] if inst.agent0 else 0)
    init(f["refill_time"](), q(inst.refill_s))
    init(f["clean_time"](), q(inst.clean_s))
    init(f["region_margin"](), q(inst.region_margin))
    init(f["base_margin"](), q(inst.base_margin))
    init(f["reserve"](), q(inst.reserve))
    for t in inst.tasks:
        prob.add_goal(goal_fluent(f, objs, agents, t))
    prob.add_goal(f["drone_at"](objs[inst.end]))
    prob.add_goal(f["landed"]())
    if metric:
        prob.add_quality_metric(upm.metrics.MinimizeMakespan())
    return Model(prob, acts, {**objs, **agents}, ids)


def goal_fluent(f: dict[str, Any], objs: dict[str, upm.Object], agents: dict[str, upm.Object], t: Task) -> Any:
    if t.kind == "take_image":
        return f["imaged"](objs[t.region])
    return f["pulverized"](objs[t.region], agents[t.agent])
