"""Coverage goals longer than a battery (or a tank) allows, split into sorties.

A goal with its own pattern (PlanningProblem.patterns) is planned as one task at the region's
point when one sortie does it (the closed tour from that point, as always). Otherwise its open
pattern, from where it was left (PlanningProblem.progress) to its end, is cut greedily into
chunks: each starts at the previous one's end, is entered from the base nearest to that point
on a full battery and a full tank, and ends where the model's own conditions say stop (the
region margin, the reserve at the nearest base after it, the tank). Every chunk is a location
of its own (entry on arrival, exit after the work: route lengths are directed) and a task of
its own; the plan names them and carries their definitions (Plan.chunks).

Route lengths to and from a point of the pattern come from its stations (every vertex, with
its route length to each base and to the region's point): between two stations the pattern is
straight, so the length from a point is at most a station's plus the way along the segment.
Other locations reach a chunk through the region's point (an upper bound: the mission flies
the real, shorter route).
"""

from __future__ import annotations

import bisect
import dataclasses
import math

from harpia.schemas import motion
from harpia.schemas.drone import DroneProfile
from harpia.schemas.goals import Goal
from harpia.schemas.planning import Chunk, PatternCost, Progress
from harpia.schemas.sensors import pattern_spec, spray_geometry
from harpia.services.planning.problem import HERE, Instance, Task, goal_task, leg_m

MAX_CHUNKS = 500  # per goal: beyond this the goal is refused (a few hundred sorties is a season)
SLACK_PCT = 0.01  # battery kept beyond each of the model's margins when cutting
TANK_SLACK_L = 1e-6  # litres a cut leaves in the tank: the fast engine's float sums stay inside the model's
HERE_TO_PATTERN_M = 0.1  # "here" is the resume point itself: a go_to of (almost) nothing
_BISECT_STEPS = 40


@dataclasses.dataclass(frozen=True)
class _Line:
    """A pattern's stations as arrays, with the lengths from any point along it."""

    pc: PatternCost
    at: list[float]
    work: list[float]
    turn: list[float]
    to_m: list[dict[str, float]]  # per station: route length to each base and the region's point

    @classmethod
    def of(cls, pc: PatternCost) -> _Line:
        st = pc.stations
        return cls(
            pc,
            [s.at_m for s in st],
            [s.working_m for s in st],
            [s.turn_s for s in st],
            [{r.to: r.m for r in s.routes} for s in st],
        )

    def _seg(self, m: float) -> int:
        i = bisect.bisect_right(self.at, m) - 1
        return max(0, min(i, len(self.at) - 2))

    def to(self, m: float, key: str) -> float | None:
        """Route length from the pattern's point at m to `key` (a base or the region's point)."""
        if len(self.at) == 1:
            return self.to_m[0].get(key)
        i = self._seg(m)
        a, b = self.to_m[i], self.to_m[i + 1]
        out = [x for x in (_plus(a.get(key), m - self.at[i]), _plus(b.get(key), self.at[i + 1] - m)) if x is not None]
        return min(out) if out else None

    def _interp(self, m: float, ys: list[float]) -> float:
        if len(self.at) == 1:
            return ys[0]
        i = self._seg(m)
        span = self.at[i + 1] - self.at[i]
        f = 0.0 if span <= 0.0 else (m - self.at[i]) / span
        return ys[i] + f * (ys[i + 1] - ys[i])

    def working(self, m: float) -> float:
        return self._interp(m, self.work)

    def turn_s(self, m: float) -> float:
        return self._interp(m, self.turn)

    def point(self, m: float) -> tuple[float, float]:
        st = self.pc.stations
        return (
            self._interp(m, [s.lon for s in st]),
            self._interp(m, [s.lat for s in st]),
        )


def piece_stops_s(length_m: float, speed: float, prof: DroneProfile) -> float:
    """The mission flies a route in pieces, each ending at rest: the seconds those stops cost."""
    accel = prof.max_accel_mps2 * motion.REFERENCE_ACCEL_FRACTION
    return (motion.pieces(length_m) - 1) * motion.stop_s(speed, accel)


def _plus(x: float | None, y: float) -> float | None:
    return None if x is None else x + max(0.0, y)


def _goal_of(inst: Instance, t: Task) -> Goal | None:
    prof = inst.problem.profile
    return next((g for g in inst.problem.mission.goals if goal_task(g, prof) == t), None)


@dataclasses.dataclass
class _Build:
    """The Instance's tables, copied and extended chunk by chunk."""

    inst: Instance
    dist: dict[tuple[str, str], float]
    survey_m: dict[str, float]
    spray_m: dict[str, float]
    spray_l: dict[str, float]
    tasks: list[Task] = dataclasses.field(default_factory=list)
    chunks: list[Chunk] = dataclasses.field(default_factory=list)
    unsplittable: list[tuple[Task, str]] = dataclasses.field(default_factory=list)
    # Per split goal: (its region, first chunk, entry route to the region's point, last chunk, exit's)
    ends: list[tuple[str, str, float, str, float]] = dataclasses.field(default_factory=list)
    start: str = ""

    def seconds(self, metres: float) -> float:
        return metres / self.inst.speed


class _Cutter:
    """Where the model's conditions let a sortie starting at a pattern point end."""

    def __init__(self, b: _Build, line: _Line, per_m: float, eq: float, alt_m: float) -> None:
        self.b, self.line, self.per_m, self.eq, self.alt_m = b, line, per_m, eq, alt_m
        inst = b.inst
        self.rate, self.v, self.climb = inst.discharge, inst.speed, inst.climb_s

    def home(self, m: float) -> float | None:
        """The model's distance (leg_m) from the pattern point at m to its nearest base."""
        ds = [x for base in self.b.inst.bases if (x := self.line.to(m, base)) is not None]
        return leg_m(min(ds), self.b.inst.problem.profile) if ds else None

    def task_m(self, a: float, e: float) -> float:
        """The chunk's work as metres at cruise speed (the model's survey/spray length): the
        pattern at its own speed, its turns, the stops between the pieces the mission flies it in,
        the climb to its altitude and back."""
        prof = self.b.inst.problem.profile
        turns = self.line.turn_s(e) - self.line.turn_s(a) + piece_stops_s(e - a, self.line.pc.speed_mps, prof)
        return (e - a) * self.eq + turns * prof.cruise_speed_mps + self.alt_m

    def litres(self, a: float, e: float) -> float:
        return (self.line.working(e) - self.line.working(a)) * self.per_m

    def fits(self, a: float, e: float) -> bool:
        inst = self.b.inst
        entry = self.home(a)
        home = self.home(e)
        if entry is None or home is None or self.litres(a, e) > inst.tank_capacity - TANK_SLACK_L:
            return False
        arrive = 100.0 - self.rate * (self.climb + entry / self.v)
        back = self.rate * (home / self.v + self.climb)
        after = arrive - self.rate * self.task_m(a, e) / self.v
        return (
            arrive >= inst.region_margin + SLACK_PCT
            and after >= inst.region_margin + SLACK_PCT
            and after - back >= max(inst.reserve, inst.base_margin) + SLACK_PCT
        )

    def need_pct(self, a: float) -> float:
        """Battery % a sortie from the nearest base to the pattern point at a and back needs."""
        inst = self.b.inst
        d = self.home(a)
        if d is None:
            return math.inf
        there = self.rate * (self.climb + d / self.v)
        back = self.rate * (d / self.v + self.climb)
        return (
            there
            + self.rate * self.alt_m / self.v
            + max(inst.region_margin, back + max(inst.reserve, inst.base_margin))
        )

    def end(self, a: float) -> float | None:
        """The furthest point a sortie entering at a can cover to; None when not even 1 m."""
        length = self.line.pc.length_m
        if not self.fits(a, min(a + 1.0, length)):
            return None
        lo, hi = a, math.inf
        for at in self.line.at:
            if at <= a + 1e-9:
                continue
            if not self.fits(a, at):
                hi = at
                break
            lo = at
        if hi == math.inf:
            return length
        lo = max(lo, min(a + 1.0, length))
        for _ in range(_BISECT_STEPS):
            mid = (lo + hi) / 2.0
            if self.fits(a, mid):
                lo = mid
            else:
                hi = mid
        return lo


def _one_sortie(inst: Instance, region: str, metres: float, litres: float) -> bool:
    """The model's conditions for the closed tour from the best base, full battery and tank."""
    if litres > inst.tank_capacity - TANK_SLACK_L:
        return False
    home = inst.base_distance(region)
    if home is None:
        return False
    rate, v = inst.discharge, inst.speed
    back = rate * (home / v + inst.climb_s)
    for b in inst.bases:
        d = inst.d(b, region)
        if d is None:
            continue
        arrive = 100.0 - rate * (inst.climb_s + d / v)
        after = arrive - rate * metres / v
        if (
            arrive >= inst.region_margin
            and after >= inst.region_margin
            and after - back >= max(inst.reserve, inst.base_margin)
        ):
            return True
    return False


def _chunk_name(t: Task, k: int) -> str:
    what = "survey" if t.kind == "take_image" else f"spray-{t.agent}"
    return f"{t.region}-{what}-{k}"


def _split(b: _Build, t: Task, g: Goal, pc: PatternCost, pr: Progress | None) -> None:
    inst = b.inst
    prof = inst.problem.profile
    spray = t.kind == "pulverize_region"
    per_m = spray_geometry(prof, g).litres_per_m if spray else 0.0
    eq = prof.cruise_speed_mps / pc.speed_mps
    alt = 2.0 * abs(pc.alt_m - prof.transit_alt_m) / prof.climb_speed_mps * prof.cruise_speed_mps
    done = min(pr.done_m, pc.length_m) if pr is not None else 0.0
    here = pr is not None and pr.drone_here
    table = b.spray_m if spray else b.survey_m
    if done <= 0.0 and not here:
        turns = pc.turn_s + piece_stops_s(pc.tour_m, pc.speed_mps, prof)
        metres = (pc.tour_m * eq) + turns * prof.cruise_speed_mps + alt
        litres = pc.working_m * per_m
        if _one_sortie(inst, t.region, metres, litres):
            table[t.region] = metres
            b.spray_l[t.region] = litres
            b.tasks.append(t)
            return
    line = _Line.of(pc)
    cut = _Cutter(b, line, per_m, eq, alt)
    cuts: list[tuple[float, float]] = []
    a = done
    while pc.length_m - a > 1e-6:
        e = cut.end(a)
        if e is None:
            what = "take_image" if t.kind == "take_image" else f"pulverize_region ({t.agent})"
            need = cut.need_pct(a)
            b.unsplittable.append(
                (t, f"{t.region}: {what}: even a sortie to its pattern's point at {a:.0f} m needs {need:.1f} % battery")
            )
            return
        if len(cuts) >= MAX_CHUNKS:
            b.unsplittable.append((t, f"{t.region}: needs more than {MAX_CHUNKS} sorties"))
            return
        cuts.append((a, e))
        a = e
    if not cuts:
        return  # the pattern is done: nothing left of this goal but to mark it
    names: list[str] = []
    for k, (a, e) in enumerate(cuts, start=1):
        name = _chunk_name(t, k)
        if name in inst.regions or name in inst.bases:
            b.unsplittable.append((t, f"{t.region}: sortie name {name!r} is taken by a map location"))
            return
        names.append(name)
        table[name] = cut.task_m(a, e)
        (b.survey_m if spray else b.spray_m)[name] = table[name]
        b.spray_l[name] = cut.litres(a, e)
        for base in inst.bases:
            if (x := line.to(a, base)) is not None:
                b.dist[base, name] = leg_m(x, prof)
            if (y := line.to(e, base)) is not None:
                b.dist[name, base] = leg_m(y, prof)
        (elon, elat), (xlon, xlat) = line.point(a), line.point(e)
        b.chunks.append(
            Chunk(
                name=name,
                spec=pc.spec,
                agent=t.agent,
                from_m=a,
                to_m=e,
                litres=b.spray_l[name],
                entry_lon=elon,
                entry_lat=elat,
                exit_lon=xlon,
                exit_lat=xlat,
            )
        )
        b.tasks.append(Task(t.kind, name, t.agent, t.region, k))
    first_in = line.to(cuts[0][0], t.region)
    last_out = line.to(cuts[-1][1], t.region)
    b.ends.append((t.region, names[0], first_in if first_in is not None else math.inf, names[-1], last_out or 0.0))
    if here:
        b.dist[HERE, names[0]] = HERE_TO_PATTERN_M
        _here_rows(b, line, done, t.region)


def _here_rows(b: _Build, line: _Line, done: float, region: str) -> None:
    """The drone is in the air on this pattern at `done`: the plan starts from "here"."""
    b.start = HERE
    for base in b.inst.bases:
        if (x := line.to(done, base)) is not None:
            b.dist[HERE, base] = leg_m(x, b.inst.problem.profile)
    if (x := line.to(done, region)) is not None:
        b.ends.append((region, HERE, x, HERE, math.inf))


def _link_ends(b: _Build) -> None:
    """Routes between split goals' first/last chunks and every other non-base location, through
    the regions' points."""
    inst = b.inst
    others = sorted({t.region for t in b.tasks if not t.goal_region} | {inst.start} - set(inst.bases))
    for region, first, into, last, out in b.ends:
        for x in others:
            if x == region:  # the region's own point (another goal done there)
                if first != HERE and math.isfinite(into):
                    b.dist[x, first] = into
                if last != HERE:
                    b.dist[last, x] = out
                continue
            if (d := inst.d(x, region)) is not None and math.isfinite(into) and first != HERE:
                b.dist[x, first] = d + into
            if (d := inst.d(region, x)) is not None and math.isfinite(out) and last != HERE:
                b.dist[last, x] = out + d
            if first == HERE and (d := inst.d(region, x)) is not None:
                b.dist[HERE, x] = into + d
        for region2, first2, into2, _, _ in b.ends:
            if region2 == region or first2 == HERE or last == HERE:
                continue
            d = inst.d(region, region2)
            if d is not None and math.isfinite(into2):
                b.dist[last, first2] = out + d + into2


def expand(inst: Instance) -> Instance:
    """The Instance with every goal that has a pattern planned as one sortie or several."""
    p = inst.problem
    if not p.patterns:
        return inst
    pats = {pc.spec: pc for pc in p.patterns}
    prog = {(pr.spec, pr.agent): pr for pr in p.progress}
    b = _Build(inst, dict(inst.dist), dict(inst.survey_m), dict(inst.spray_m), dict(inst.spray_l), start=inst.start)
    for t in inst.tasks:
        g = _goal_of(inst, t)
        pc = pats.get(pattern_spec(g)) if g is not None else None
        if g is None or pc is None:
            b.tasks.append(t)
            continue
        _split(b, t, g, pc, prog.get((pc.spec, t.agent)))
    for pr in p.progress:
        # On a pattern whose goal is gone (removed in flight): start from there all the same.
        if pr.drone_here and b.start != HERE and (pc := pats.get(pr.spec)) is not None:
            _here_rows(b, _Line.of(pc), min(pr.done_m, pc.length_m), pr.spec.region)
    _link_ends(b)
    regions = tuple(sorted({*inst.regions, *(c.name for c in b.chunks)}))
    return dataclasses.replace(
        inst,
        start=b.start,
        landed0=inst.landed0 and b.start == inst.start,
        regions=regions,
        tasks=tuple(b.tasks),
        dist=b.dist,
        survey_m=b.survey_m,
        spray_m=b.spray_m,
        spray_l=b.spray_l,
        chunks=tuple(b.chunks),
        unsplittable=tuple(b.unsplittable),
    )
