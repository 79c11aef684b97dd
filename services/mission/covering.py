"""Proof of coverage, live: the mission manager's own meter of what the photos and the sprayed
swath really cover (schemas/routing/covered.py, the same meter `harpia replay --coverage` uses).

A coverage goal counts as achieved only when its pattern is flown to the end and the meter says
at least ACHIEVED_FRACTION of the region (minus no-fly zones) is covered: the plan's word that
the route was flown is not proof. A spray counts between two telemetry samples that both say
the sprayer was on (the vehicle sends one at each switch).
"""

from __future__ import annotations

from harpia.schemas.goals import Goal
from harpia.schemas.mission import GoalReport
from harpia.schemas.routing.covered import CoverageMeter
from harpia.schemas.telemetry import Photo, Telemetry
from harpia.services.mission.state import MissionState

ACHIEVED_FRACTION = 0.99


def meter(s: MissionState) -> CoverageMeter:
    if s.meter is None:
        s.meter = CoverageMeter(s.fmap, s.profile.camera, s.profile.tank.swath_m)
    return s.meter


def on_telemetry(s: MissionState, prev: Telemetry | None, t: Telemetry) -> None:
    if prev is None or not prev.sprayer_on:
        return
    m = meter(s)
    agent = prev.tank_agent or t.tank_agent
    if t.sprayer_on:
        p = s.fmap.to_local(prev.lon, prev.lat)
        q = s.fmap.to_local(t.lon, t.lat)
        m.spray(agent, p, q, litres=max(0.0, prev.tank_l - t.tank_l))
    else:
        m.spray_off(agent)


def on_photo(s: MissionState, p: Photo) -> None:
    x, y = s.fmap.to_local(p.lon, p.lat)
    meter(s).photo(x, y, p.alt_m, p.heading_deg)


def fraction(s: MissionState, g: Goal) -> float:
    return meter(s).fraction(g.region, g.action, g.agent)


def report(s: MissionState, g: Goal) -> GoalReport:
    m = meter(s)
    spray = g.action == "pulverize"
    return GoalReport(
        goal=g,
        achieved=g in s.achieved,
        covered_pct=round(100.0 * m.fraction(g.region, g.action, g.agent), 3),
        photos=0 if spray else m.photos_in(g.region),
        litres=round(m.litres_in(g.region, g.agent), 3) if spray else 0.0,
        sorties=s.sorties.get(goal_key(g), 0),
    )


def goal_key(g: Goal) -> str:
    return f"{g.action} {g.region} {g.agent}"
