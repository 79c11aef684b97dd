"""Coverage goals across sorties: which goal a plan action works on, how far along its pattern
the drone has got, and what the next problem says of it.

Progress is metres of the goal's open pattern done (PlanningProblem.progress). A sortie that
ends as planned (a chunk of Plan.chunks) leaves it at the chunk's end; a coverage cut short (a
return on fault detection's word between two pieces of the route, a failed command) leaves it
where the last piece flown ended, so that the next plan resumes there instead of starting over.
"""

from __future__ import annotations

from harpia.schemas.goals import Goal, GoalAction
from harpia.schemas.planning import Chunk, PatternSpec, PlanAction, Progress
from harpia.schemas.sensors import pattern_spec
from harpia.services.mission.state import MissionState

CovKey = tuple[PatternSpec, str]  # (the pattern, the agent sprayed: "" for a survey)


def chunk_of(s: MissionState, name: str) -> Chunk | None:
    if s.plan is None:
        return None
    return next((c for c in s.plan.chunks if c.name == name), None)


def goal_for(s: MissionState, action: str, region: str, agent: str = "") -> Goal:
    """The mission's goal a task of the plan achieves (with its survey/spray parameters)."""
    kind: GoalAction = "take_image" if action == "take_image" else "pulverize"
    for g in s.goals:
        if g.action == kind and g.region == region and (kind == "take_image" or g.agent == agent):
            return g
    return Goal(action=kind, region=region, agent=agent if kind == "pulverize" else "")


def action_goal(s: MissionState, a: PlanAction) -> tuple[Goal, CovKey, Chunk | None]:
    """The goal of a take_image / pulverize_region action, its progress key, and its chunk."""
    agent = a.args[1] if a.name == "pulverize_region" else ""
    ch = chunk_of(s, a.args[0])
    region = ch.spec.region if ch is not None else a.args[0]
    g = goal_for(s, a.name, region, agent)
    spec = ch.spec if ch is not None else pattern_spec(g)
    return g, (spec, agent), ch


def is_last(s: MissionState, ch: Chunk) -> bool:
    """Whether no chunk of the plan continues this one's pattern."""
    assert s.plan is not None
    return not any(
        c.spec == ch.spec and c.agent == ch.agent and c.from_m >= ch.to_m - 1e-6 and c.name != ch.name
        for c in s.plan.chunks
    )


def begin(s: MissionState, key: CovKey, from_m: float) -> None:
    s.cov_key = key
    s.cov_from_m = from_m
    s.cov_approach_m = 0.0
    s.cov_pattern_m = 0.0


def interrupted(s: MissionState, flown_m: float) -> None:
    """The coverage running now stops after `flown_m` metres of its route: keep how far the
    pattern got (never less than before)."""
    if s.cov_key is None:
        return
    done = s.cov_from_m + max(0.0, flown_m - s.cov_approach_m)
    if s.cov_pattern_m > 0.0:
        done = min(done, s.cov_pattern_m)
    if done > s.progress.get(s.cov_key, 0.0):
        s.progress[s.cov_key] = done
    s.cov_key = None


def completed(s: MissionState, a: PlanAction) -> Goal | None:
    """A coverage action done: the goal when its pattern is finished, else None (more sorties)."""
    g, key, ch = action_goal(s, a)
    s.cov_key = None
    if ch is not None and not is_last(s, ch):
        s.progress[key] = ch.to_m
        return None
    s.progress.pop(key, None)
    return g


def problem_progress(s: MissionState) -> tuple[list[Progress], bool]:
    """The progress list of the next problem, and whether the drone is on a pattern (in the air
    at a chunk's entry or exit: the problem then starts from there, state.at "")."""
    ch = chunk_of(s, s.here) if s.here else None
    airborne = s.tel is not None and s.tel.mode != "landed"
    here_key = (ch.spec, ch.agent) if ch is not None and airborne else None
    if here_key is not None and ch is not None and here_key not in s.progress:
        s.progress[here_key] = ch.from_m
    out = [
        Progress(spec=k[0], agent=k[1], done_m=v, drone_here=k == here_key)
        for k, v in s.progress.items()
        if k == here_key
        or any(pattern_spec(g) == k[0] and (g.action == "take_image" or g.agent == k[1]) for g in s.goals)
    ]
    return out, here_key is not None
