"""The fast engine: a search specialised to this domain, over goal order and base stops.

A node is the drone's state (location, landed, battery, tank agent and loads, camera, goals
left) after a *macro*: fly to a goal's region (directly, or through a base where it recharges,
refills and/or cleans the camera) and achieve the goal there; the last macro lands at
mission.end (through a recharge stop if need be). Every primitive step applies exactly the
conditions and effects of the PDDL model (model.py), so a plan found here is a plan of the
model; validate.py checks it with unified-planning's validator anyway.

Search: A* with an admissible bound (task times + the cheapest way into every region left +
the landing at the end + the recharge, refill and clean time the rest needs at least) and
Pareto pruning on (time, battery) per discrete state: exact within the macro space. Beyond a
node budget it returns the best plan of beam searches run first (anytime). Budgets count
nodes, not seconds, so that the same problem always gives the same plan (replay).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field
from typing import NamedTuple

from harpia.services.planning.problem import Instance, Task

EPS = 1e-7  # % of battery kept beyond each margin, so exact re-timing never fails a condition
TANK_EPS_L = 1e-7  # litres kept likewise: float sums of sprays stay within the model's exact ones


@dataclass(frozen=True)
class Step:
    name: str
    args: tuple[str, ...]
    duration_s: float
    battery_before: float
    battery_after: float


@dataclass(frozen=True)
class FastResult:
    steps: tuple[Step, ...]
    makespan_s: float
    optimal: bool  # True when A* finished within its budget: exact in the macro space
    expanded: int
    bound_s: float  # a lower bound on the makespan of any plan in the macro space


class SearchState(NamedTuple):
    """A search state (time is kept beside it, in the node)."""

    loc: str  # where the drone is: a base or a region
    landed: bool
    battery: float  # %
    agent: str  # the agent in the tank ("" = none)
    loads: float  # litres of that agent left in the tank
    clean: bool  # camera clean
    left: frozenset[int]  # indices into Instance.tasks of the goals not achieved yet


class GoalsLeftInfo(NamedTuple):
    """What the bound needs of a set of goals left, whatever the drone's state (built once per
    set, Domain._left_info caches it)."""

    work_s: float  # the goals' task time
    entry: tuple[tuple[str, float], ...]  # per region left: (region, its cheapest way in, s)
    n_sprays: float  # the litres the sprays need
    agents: frozenset[str]  # the agents the sprays need
    images: bool  # any take_image among them
    regions: frozenset[str]


# The tuples below are built or unpacked once per successor or more, so they stay plain tuples
# (named by these aliases): building a NamedTuple is a Python-level call and unpacking one takes
# the interpreter's slow path, together a few % of a search.

# One primitive step: ("go_to", region) ("go_to_base", base) ("task", str(task index))
# ("recharge",) ("refill", agent) ("clean",).
Op = tuple[str, ...]
# A primitive step applied: (the state after it, its duration s); None when not applicable.
Transition = tuple[SearchState, float]
# A macro from a state: (the state after it, its duration s, its ops).
Successor = tuple[SearchState, float, tuple[Op, ...]]
# A base stop before a goal: (its ops, the state after them, their duration s).
_BaseStop = tuple[tuple[Op, ...], SearchState, float]
# One way to be landed at a base: (the ops getting there, the state there, their duration s).
_Head = tuple[tuple[Op, ...], SearchState, float]
# The part of the bound that depends on neither battery nor tank (Domain._fly): (flight and work
# s the goals left need at least, landing at the end included; the battery % that costs; sprays;
# the agents they need; any take_image).
_FlyBound = tuple[float, float, float, frozenset[str], bool]
# Per task, what the fused go_to + task of Domain._tail reads: (region; battery % to leave it for
# its nearest base, None if none is reachable; duration s; take_image?; agent).
_TaskInfo = tuple[str, float | None, float, bool, str]


@dataclass(order=True)
class _Node:
    """A search node, in A* terms: g is the time (s) from the start to its state, f = g + Domain.h
    a lower bound on any plan through it; the heap orders nodes by (f, tie)."""

    f: float
    tie: float  # -g: on equal f, the deeper node first
    g: float = field(compare=False)
    state: SearchState = field(compare=False)
    parent: _Node | None = field(compare=False, default=None)
    ops: tuple[Op, ...] = field(compare=False, default=())  # the macro from the parent's state


class Domain:
    """Primitive steps of the model on SearchState: (new state, duration) or None when not applicable."""

    def __init__(self, inst: Instance) -> None:
        self.inst = inst
        self.speed_m_s = inst.speed
        self.discharge_pct_s = inst.discharge
        self.climb_s = inst.climb_s
        self.tank_capacity = inst.tank_capacity
        self.tasks = inst.tasks
        regions = sorted({t.region for t in inst.tasks})
        names = sorted({*inst.bases, *regions, inst.start})
        self.flight_s: dict[tuple[str, str], float] = {}  # (from, to) -> flight time at cruise, without climbs
        for a in names:
            for b in names:
                d = inst.d(a, b)
                if d is not None:
                    self.flight_s[a, b] = d / self.speed_m_s
        # Battery (%) a region costs to leave for its nearest base, landing included.
        self.home_pct: dict[str, float] = {}
        for r in names:
            bd = inst.base_distance(r)
            if bd is not None:
                self.home_pct[r] = self.discharge_pct_s * (bd / self.speed_m_s + self.climb_s)
        self.task_s = [inst.task_s(t) for t in inst.tasks]  # per task, its duration
        # Per task, the litres it sprays (0 for take_image), and the task it must follow: a
        # goal's sorties are flown in their order (any order covers the field; this one keeps
        # the search at the goals' size, and resumes where the last sortie stopped).
        self.litres = [inst.spray_l[t.region] if t.kind == "pulverize_region" else 0.0 for t in inst.tasks]
        pos = {(t.goal, t.seq): k for k, t in enumerate(inst.tasks)}
        self.after: list[int] = [pos.get((t.goal, t.seq - 1), -1) if t.seq > 1 else -1 for t in inst.tasks]
        ds = [self.flight_s[x, inst.end] for x in names if x != inst.end and (x, inst.end) in self.flight_s]
        # The cheapest way into mission.end from anywhere else, landing included.
        self.end_entry_s = (min(ds) if ds else math.inf) + self.climb_s
        # Both caches live as long as one search (one Domain), bounded by the states' values
        # (2^goals sets left; times locations x 2 for _fly_cache); they never change a value.
        self._left_cache: dict[frozenset[int], GoalsLeftInfo] = {}
        self._fly_cache: dict[tuple[frozenset[int], str, bool], _FlyBound] = {}
        # The thresholds of go_to and task, summed once (the same floats as summed in place).
        self._region_min = inst.region_margin + EPS
        self._reserve_min = inst.reserve + EPS
        self._task_info: list[_TaskInfo] = [
            (t.region, self.home_pct.get(t.region), self.task_s[k], t.kind == "take_image", t.agent)
            for k, t in enumerate(inst.tasks)
        ]
        # Per task, the macro's last ops: (go_to, task) and (task,).
        self._task_ops: list[tuple[tuple[Op, ...], tuple[Op, ...]]] = [
            ((("go_to", t.region), ("task", str(k))), (("task", str(k)),)) for k, t in enumerate(inst.tasks)
        ]

    def go_to(self, s: SearchState, r: str) -> Transition | None:
        flight = self.flight_s.get((s.loc, r))
        home = self.home_pct.get(r)
        if flight is None or home is None or s.loc == r:
            return None
        dur = flight + (self.climb_s if s.landed else 0.0)
        after = s.battery - self.discharge_pct_s * dur
        if after < self.inst.region_margin + EPS or after - home < self.inst.reserve + EPS:
            return None
        return SearchState(r, False, after, s.agent, s.loads, s.clean, s.left), dur

    def go_to_base(self, s: SearchState, b: str) -> Transition | None:
        flight = self.flight_s.get((s.loc, b))
        if flight is None:
            return None
        dur = flight + (self.climb_s if s.landed else 0.0) + self.climb_s
        after = s.battery - self.discharge_pct_s * dur
        if after < self.inst.base_margin + EPS:
            return None
        return SearchState(b, True, after, s.agent, s.loads, s.clean, s.left), dur

    def task(self, s: SearchState, k: int) -> Transition | None:
        t = self.tasks[k]
        if s.loc != t.region or s.landed:
            return None
        dur = self.task_s[k]
        after = s.battery - self.discharge_pct_s * dur
        if after < self.inst.region_margin + EPS or after - self.home_pct[t.region] < self.inst.reserve + EPS:
            return None
        if t.kind == "take_image":
            if not s.clean:
                return None
            return SearchState(s.loc, False, after, s.agent, s.loads, True, s.left - {k}), dur
        if s.loads < self.litres[k] + TANK_EPS_L or s.agent != t.agent:
            return None
        return SearchState(s.loc, False, after, s.agent, s.loads - self.litres[k], False, s.left - {k}), dur

    def recharge(self, s: SearchState) -> Transition | None:
        if not s.landed or s.loc not in self.inst.bases or s.battery >= 100.0:
            return None
        return SearchState(s.loc, True, 100.0, s.agent, s.loads, s.clean, s.left), (
            100.0 - s.battery
        ) / self.inst.recharge

    def refill(self, s: SearchState, agent: str) -> Transition | None:
        if not s.landed or s.loc not in self.inst.bases:
            return None
        return SearchState(s.loc, True, s.battery, agent, self.tank_capacity, s.clean, s.left), self.inst.refill_s

    def clean(self, s: SearchState) -> Transition | None:
        if s.clean or not s.landed or s.loc not in self.inst.bases:
            return None
        return SearchState(s.loc, True, s.battery, s.agent, s.loads, True, s.left), self.inst.clean_s

    def apply(self, s: SearchState, op: Op) -> Transition | None:
        name = op[0]
        if name == "go_to":
            return self.go_to(s, op[1])
        if name == "go_to_base":
            return self.go_to_base(s, op[1])
        if name == "task":
            return self.task(s, int(op[1]))
        if name == "recharge":
            return self.recharge(s)
        if name == "refill":
            return self.refill(s, op[1])
        return self.clean(s)

    # -- the bound ---------------------------------------------------------------------------

    def _left_info(self, left: frozenset[int]) -> GoalsLeftInfo:
        cached = self._left_cache.get(left)
        if cached is None:
            tasks = [self.tasks[k] for k in left]
            regions = frozenset(t.region for t in tasks)
            work = sum(self.task_s[k] for k in left)
            # A region left is entered from another region left, or from a base (taking off),
            # or from where the drone is now (added in h): the cheapest of those, per region.
            entry = []
            for r in sorted(regions):
                ds = [self.flight_s[x, r] for x in regions if x != r and (x, r) in self.flight_s]
                ds += [self.flight_s[b, r] + self.climb_s for b in self.inst.bases if (b, r) in self.flight_s]
                entry.append((r, min(ds) if ds else math.inf))
            sprays = [t.agent for t in tasks if t.kind == "pulverize_region"]
            litres = sum(self.litres[k] for k in sorted(left))
            images = any(t.kind == "take_image" for t in tasks)
            cached = self._left_cache[left] = GoalsLeftInfo(
                work, tuple(entry), litres, frozenset(sprays), images, regions
            )
        return cached

    def _fly(self, left: frozenset[int], loc: str, landed: bool) -> _FlyBound:
        """The part of h that depends on neither battery nor tank, once per (left, loc, landed):
        the flight and work time the goals left need at least from loc, its energy, and what
        _left_info says of their sprays and images."""
        key = (left, loc, landed)
        cached = self._fly_cache.get(key)
        if cached is None:
            work, entry, n_spray, need, images, _ = self._left_info(left)
            here = self.climb_s if landed else 0.0
            travel = 0.0
            for r, m in entry:
                if r == loc and not landed:
                    continue
                flight = self.flight_s.get((loc, r))
                travel += m if flight is None else min(m, flight + here)
            fly = work + travel + self.end_entry_s + (self.climb_s if landed else 0.0)
            cached = self._fly_cache[key] = (fly, self.discharge_pct_s * fly, n_spray, need, images)
        return cached

    def h(self, s: SearchState) -> float:
        """Admissible: no plan from s lands at the end sooner."""
        if not s.left:
            if s.loc == self.inst.end and s.landed:
                return 0.0
            flight = self.flight_s.get((s.loc, self.inst.end))
            return float(flight + self.climb_s * (2 if s.landed else 1)) if flight is not None else math.inf
        fly, energy, n_spray, need, images = self._fly(s.left, s.loc, s.landed)
        # Energy the rest needs beyond what the battery holds above the landing margin.
        extra = max(0.0, energy - (s.battery - self.inst.base_margin)) / self.inst.recharge
        if n_spray:
            usable = s.loads if s.agent in need else 0
            by_agents = len(need) - (1 if s.loads > 0 and s.agent in need else 0)
            by_loads = math.ceil(max(0.0, n_spray - usable) / self.tank_capacity - 1e-9)
            extra += max(by_agents, by_loads) * self.inst.refill_s
        if images and not s.clean:
            extra += self.inst.clean_s
        return float(fly + extra)

    # -- macros --------------------------------------------------------------------------------

    def _stops(self, s: SearchState, t: Task) -> list[tuple[Op, ...]]:
        """Option sets for a base stop before task t (recharge, refill agent, clean)."""
        refills: list[str | None] = [None]
        if t.kind == "pulverize_region":
            litres = self.litres[self.tasks.index(t)]
            if s.agent != t.agent or s.loads < litres + TANK_EPS_L:
                refills = [t.agent]
            elif s.loads < self.tank_capacity:
                refills = [None, t.agent]
        else:
            need = self._left_info(s.left).agents
            refills += [a for a in sorted(need) if not (a == s.agent and s.loads == self.tank_capacity)]
        # Cleaning before spraying is wasted: spraying dirties the camera again.
        clean = t.kind == "take_image" and not s.clean
        out: list[tuple[Op, ...]] = []
        for rc in (False, True) if s.battery < 100.0 else (False,):
            for rf in refills:
                opts: tuple[Op, ...] = (("recharge",),) if rc else ()
                opts += (("refill", rf),) if rf else ()
                opts += (("clean",),) if clean else ()
                if opts:
                    out.append(opts)
        return out

    def _run(self, s: SearchState, ops: tuple[Op, ...]) -> Transition | None:
        total = 0.0
        for op in ops:
            r = self.apply(s, op)
            if r is None:
                return None
            s, d = r
            total += d
        return s, total

    def successors(self, s: SearchState, nearest: int = 0) -> list[Successor]:
        """Every macro from s (nearest > 0: only towards the `nearest` closest goals)."""
        out: list[Successor] = []
        if not s.left:
            self._finish(s, out)
            return out
        ks = [k for k in sorted(s.left) if self.after[k] not in s.left]
        if 0 < nearest < len(ks):
            ks = sorted(ks, key=lambda k: (self.flight_s.get((s.loc, self.tasks[k].region), math.inf), k))[:nearest]
        heads = self._heads(s)
        stops: dict[tuple[int, str, str], list[_BaseStop]] = {}
        runs: list[dict[tuple[Op, ...], Transition | None]] = [{} for _ in heads]
        for k in ks:
            t = self.tasks[k]
            # Already there (else through a base if it must):
            self._tail(s, 0.0, (), k, not (s.loc == t.region and not s.landed), out)
            for i, (pre, s0, pre_s) in enumerate(heads):
                key = (i, t.kind, t.agent)
                pres = stops.get(key)
                if pres is None:
                    pres = stops[key] = self._prefixes(s0, t, runs[i])
                for opts, s1, opts_s in pres:
                    self._tail(s1, opts_s, opts, k, True, out, pre, pre_s)
        return out

    def _heads(self, s: SearchState) -> list[_Head]:
        """Per base, in order, the ways to be landed there: (ops, state, duration).

        They do not depend on the goal, so successors computes them once per state."""
        heads: list[_Head] = []
        for b in self.inst.bases:
            pres: list[tuple[Op, ...]] = [() if (s.loc == b and s.landed) else (("go_to_base", b),)]
            if s.landed and s.loc in self.inst.bases and s.loc != b and s.battery < 100.0:
                # Two base stops: charge here to reach a base nearer the goal (after a return
                # on a weak battery, the goal may be out of range from here even when full).
                pres.append((("recharge",), ("go_to_base", b)))
            for pre in pres:
                r0 = self._run(s, pre)
                if r0 is not None:
                    heads.append((pre, r0[0], r0[1]))
        return heads

    def _prefixes(self, s: SearchState, t: Task, runs: dict[tuple[Op, ...], Transition | None]) -> list[_BaseStop]:
        """The base stops before task t that apply at s, each with its state and duration.

        runs: the stops already run from s (for other goals), by ops, prefixes included: a
        stop extends its longest prefix by one step, the same additions as _run's, in order."""
        out: list[_BaseStop] = []
        for opts in self._stops(s, t):
            r = self._run_from(s, opts, runs)
            if r is not None:
                out.append((opts, r[0], r[1]))
        return out

    def _run_from(
        self, s: SearchState, ops: tuple[Op, ...], runs: dict[tuple[Op, ...], Transition | None]
    ) -> Transition | None:
        """_run(s, ops), through the memo `runs` of the ops already run from s."""
        if ops in runs:
            return runs[ops]
        r: Transition | None
        if len(ops) == 1:
            r = self.apply(s, ops[0])
            if r is not None:
                r = (r[0], 0.0 + r[1])  # _run's total starts at 0.0
        else:
            r0 = self._run_from(s, ops[:-1], runs)
            r1 = None if r0 is None else self.apply(r0[0], ops[-1])
            r = None if r0 is None or r1 is None else (r1[0], r0[1] + r1[1])
        runs[ops] = r
        return r

    def _tail(
        self,
        s: SearchState,
        total: float,
        ops: tuple[Op, ...],
        k: int,
        fly: bool,
        out: list[Successor],
        pre: tuple[Op, ...] = (),
        pre_s: float = 0.0,
    ) -> None:
        """Fly to task k's region (when fly) and do it, after `total` s of ops already run
        (the macro's ops are built only for the successors that apply: most do not).

        go_to then task, fused (the inner loop of the search: no state in between), with the
        same conditions and the same float operations in the same order as those two steps
        run by _run over the whole macro, so the same successors to the last bit."""
        r, home, dur, image, agent = self._task_info[k]
        loc, landed, battery = s.loc, s.landed, s.battery
        if fly:
            flight = self.flight_s.get((loc, r))
            if flight is None or home is None or loc == r:
                return
            d = flight + (self.climb_s if landed else 0.0)
            battery = battery - self.discharge_pct_s * d
            if battery < self._region_min or battery - home < self._reserve_min:
                return
            total += d
            loc, landed = r, False
        elif loc != r or landed:
            return
        else:
            home = self.home_pct[r]  # task() reads it so (here only after a go_to, which needs it)
        after = battery - self.discharge_pct_s * dur
        if after < self._region_min or after - home < self._reserve_min:
            return
        if image:
            if not s.clean:
                return
            # From this very object, as task() does: equal frozensets built along different
            # paths may iterate in different orders, and _left_info sums in that order.
            s2 = SearchState(loc, False, after, s.agent, s.loads, True, s.left - {k})
        elif s.loads < self.litres[k] + TANK_EPS_L or s.agent != agent:
            return
        else:
            s2 = SearchState(loc, False, after, s.agent, s.loads - self.litres[k], False, s.left - {k})
        out.append((s2, pre_s + (total + dur), pre + ops + self._task_ops[k][0 if fly else 1]))

    def _add(
        self, s: SearchState, ops: tuple[Op, ...], out: list[Successor], pre: tuple[Op, ...] = (), pre_s: float = 0.0
    ) -> None:
        r = self._run(s, ops)
        if r is not None:
            out.append((r[0], pre_s + r[1], pre + ops))

    def _finish(self, s: SearchState, out: list[Successor]) -> None:
        end = self.inst.end
        if s.loc == end and s.landed:
            return
        self._add(s, (("go_to_base", end),), out)
        for b in self.inst.bases:
            if b != end:
                pre: tuple[Op, ...] = () if (s.loc == b and s.landed) else (("go_to_base", b),)
                self._add(s, (*pre, ("recharge",), ("go_to_base", end)), out)


# A state without its battery: the states Pareto pruning compares on (time, battery).
_DiscreteKey = tuple[str, bool, str, float, bool, frozenset[int]]


def _discrete_key(s: SearchState) -> _DiscreteKey:
    return (s.loc, s.landed, s.agent, s.loads, s.clean, s.left)


def _is_final(dom: Domain, s: SearchState) -> bool:
    return not s.left and s.loc == dom.inst.end and s.landed


class _ParetoFronts:
    """Per discrete state, the Pareto front of (time, battery) reached so far."""

    def __init__(self) -> None:
        self.fronts: dict[_DiscreteKey, list[tuple[float, float]]] = {}  # -> [(time s, battery %)]

    def admit(self, s: SearchState, g: float) -> bool:
        front = self.fronts.setdefault(_discrete_key(s), [])
        b = s.battery
        for g0, b0 in front:
            if g0 <= g + 1e-9 and b0 >= b - 1e-9:
                return False
        front[:] = [(g0, b0) for g0, b0 in front if not (g <= g0 + 1e-9 and b >= b0 - 1e-9)]
        front.append((g, b))
        return True


def replay(dom: Domain, start: SearchState, ops: list[Op]) -> tuple[Step, ...]:
    """The model's actions (names, args, durations, battery) along a list of ops."""
    steps: list[Step] = []
    s = start
    for op in ops:
        r = dom.apply(s, op)
        assert r is not None, f"replay: {op} not applicable"
        s2, dur = r
        name, args = {
            "go_to": ("go_to", (s.loc, op[-1])),
            "go_to_base": ("go_to_base", (s.loc, op[-1])),
            "recharge": ("recharge_battery", (s.loc,)),
            "refill": ("recharge_input", (s.loc, op[-1])),
            "clean": ("clean_camera", (s.loc,)),
        }.get(op[0], ("", ()))
        if op[0] == "task":
            t = dom.tasks[int(op[1])]
            name, args = (t.kind, (t.region,) if t.kind == "take_image" else (t.region, t.agent))
        steps.append(Step(name, args, dur, s.battery, s2.battery))
        s = s2
    return tuple(steps)


def _plan_ops(n: _Node) -> list[Op]:
    parts: list[tuple[Op, ...]] = []
    cur: _Node | None = n
    while cur is not None:
        parts.append(cur.ops)
        cur = cur.parent
    return [op for p in reversed(parts) for op in p]


def initial_state(inst: Instance) -> SearchState:
    return SearchState(
        inst.start,
        inst.landed0,
        inst.battery0,
        inst.agent0,
        inst.tank0,
        inst.clean0,
        frozenset(range(len(inst.tasks))),
    )


def beam(dom: Domain, start: SearchState, width: int, nearest: int = 0) -> _Node | None:
    """Layer by layer (one goal per layer), keeping the `width` best by g + h."""
    layer = [_Node(dom.h(start), 0.0, 0.0, start)]
    for _ in range(len(start.left) + 1):
        nxt: list[_Node] = []
        fronts = _ParetoFronts()
        for n in layer:
            if _is_final(dom, n.state):
                nxt.append(n)
                continue
            for s2, dur, ops in dom.successors(n.state, nearest):
                g2 = n.g + dur
                if fronts.admit(s2, g2):
                    nxt.append(_Node(g2 + dom.h(s2), -g2, g2, s2, n, ops))
        if not nxt:
            return None
        nxt.sort()
        layer = nxt[:width]
    done = [n for n in layer if _is_final(dom, n.state)]
    return min(done, key=lambda n: n.g) if done else None


# (nearest, width) of the beams run before A* (nearest 0: towards every goal left).
SMALL_BEAMS = ((0, 6),)
CHUNKED_BUDGET = 8_000  # A*'s successors when some goal is split into sorties
# Sorties make the layers deep (one per chunk): a beam of 6 can starve in them (measured: a
# replan at health 0.7 on the farm with 17 tasks found nothing at width 6, 20,380 s at 24).
CHUNKED_BEAMS = ((0, 24), (0, 96))
# Beyond this many tasks (a large field sprayed in dozens of sorties) the width-96 beam costs
# seconds for a fraction of a percent (measured: 81 sorties, 1.8 s for 0.2 % of the makespan).
DEEP_TASKS = 30
LARGE_BEAMS = ((5, 24), (0, 24), (0, 96))


def solve(inst: Instance, max_successors: int | None = None, exact_up_to: int = 6) -> FastResult | None:
    """The best plan found, or None when the macro space holds none.

    Up to exact_up_to goals: a narrow beam for an incumbent, then A* to the proven optimum
    (budget 60k successors, ~5 us each). Beyond: wider beams (the anytime answer), then A*
    with 10k successors, which rarely improves them but bounds the gap (FastResult.bound_s)."""
    dom = Domain(inst)
    start = initial_state(inst)
    small = len({t.goal for t in inst.tasks}) <= exact_up_to  # a goal's sorties are in a fixed order
    # A goal split into sorties multiplies the states (a chunk per sortie) while the beams already
    # find what A* would (measured on 6-goal farm missions with 4-14 chunks: the same makespan or
    # within 0.4 %, in a quarter of the time): A* then only bounds the gap, on a smaller budget.
    chunked = len(inst.tasks) > len({t.goal for t in inst.tasks})
    default = CHUNKED_BUDGET if chunked else (60_000 if small else 10_000)
    budget = max_successors if max_successors is not None else default
    best = None
    beams: tuple[tuple[int, int], ...] = SMALL_BEAMS if small else LARGE_BEAMS
    if chunked and small:
        beams = CHUNKED_BEAMS if len(inst.tasks) <= DEEP_TASKS else CHUNKED_BEAMS[:1]
    for near, w in beams:
        cand = beam(dom, start, w, near)
        if cand is not None and (best is None or cand.g < best.g):
            best = cand
    incumbent_g = best.g if best is not None else math.inf
    open_nodes = [_Node(dom.h(start), 0.0, 0.0, start)]
    fronts = _ParetoFronts()
    expanded = generated = 0
    exhausted = True
    bound = open_nodes[0].f
    while open_nodes:
        n = heapq.heappop(open_nodes)
        bound = min(n.f, incumbent_g)
        if n.f >= incumbent_g - 1e-9:
            break  # nothing left can beat the incumbent: it is optimal
        if _is_final(dom, n.state):
            best, incumbent_g = n, n.g
            break
        if generated >= budget:
            exhausted = False
            break
        expanded += 1
        succ = dom.successors(n.state)
        generated += len(succ)
        for s2, dur, ops in succ:
            g2 = n.g + dur
            f2 = g2 + dom.h(s2)
            # Ties: deeper first (larger g), which reaches a goal state sooner.
            if f2 < incumbent_g - 1e-9 and fronts.admit(s2, g2):
                heapq.heappush(open_nodes, _Node(f2, -g2, g2, s2, n, ops))
    if best is None:
        return None
    steps = replay(dom, start, _plan_ops(best))
    optimal = exhausted
    return FastResult(steps, best.g, optimal, expanded, best.g if optimal else bound)
