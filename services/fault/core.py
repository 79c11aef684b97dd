"""Fault detection's pure core: telemetry feeds the rate estimate, each query gets a decision.

`make_core(params) -> (step, state)`; `step(state, topic_name, msg, now) -> (state, out)`.

Inputs: "vehicle/telemetry" (only Telemetry is used; every message on the topic advances the seq
seen) and "fault/query". A query names the last telemetry seq the mission saw: until the core
has seen that seq the query waits, and the decision then uses the estimate as it stood at that
seq (a short history is kept), so the answer does not depend on how the two topics interleave.

Decision, in order:
 1. airborne and battery <= abort_pct                               -> return (continue when the
    next action is the plan's own go_to_base and can land with the reserve)
 2. next action safe (it can still end at a base with the reserve: P >= safe_p, and Table 2 says
    >= 0.5 for a flying action) and (the plan lands with the reserve, P >= replan_p, or the
    estimate agrees with the plan, so a replan would give the same plan)   -> continue
 3. a base is reachable from here and this is not the first query of a plan we just asked for
    while nothing got worse                                          -> replan, with the estimate
 4. otherwise                                                        -> return
Step 3's guard and "agrees with the plan" are what keep a replan from following a replan: the
new plan is made with the estimated rate, so its expectations match what is observed.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Literal

from harpia.schemas.fault import FaultDecision, FaultQuery
from harpia.schemas.mission import LogMessage
from harpia.schemas.telemetry import Telemetry
from harpia.schemas.topics import FAULT_DECISION, FAULT_QUERY, LOG, VEHICLE_TELEMETRY
from harpia.services.fault import estimator as est_mod
from harpia.services.fault.estimator import (
    ActionEstimate,
    ActionParams,
    EstimatorParams,
    RateEstimate,
    effective_rate,
    observe_action,
)
from harpia.services.fault.network import FLYING, Answer, NetParams, PlanNetwork, consumption, ratio_prior
from harpia.services.fault.table2 import table2
from harpia.services.mesh.runner import Out, StepFn

Kind = Literal["continue", "replan", "return"]


@dataclass(frozen=True)
class FaultParams:
    estimator: EstimatorParams = field(default_factory=EstimatorParams)
    actions: ActionParams = field(default_factory=ActionParams)
    noise_rel: float = 0.08  # sd of an action's consumption / its mean, in the network
    safe_p: float = 0.5  # P(next action ends at a base with the reserve) needed to start it
    replan_p: float = 0.5  # P(whole plan lands with the reserve) below which the plan is at risk
    rate_tol: float = 0.10  # estimated/planned rate above 1 + this (and 1 sd): the plan is wrong
    battery_tol_pct: float = 3.0  # observed battery below the plan's expectation by more: wrong too
    min_airborne_s: float = 30.0  # less airborne time than this: the estimate is only the prior
    conservative_sd: float = 1.0  # the rate sent with a replan: mean + this many sd
    history: int = 512  # telemetry estimates kept for late queries
    max_pending: int = 64  # queries waiting for telemetry


@dataclass(frozen=True)
class Started:
    """The action the last `continue` let start: the next query of the plan tells what it cost."""

    plan_id: str
    index: int
    battery_pct: float
    planned_pct: float  # its planned cost (0: not a draining action)
    planned_rate: float


@dataclass(frozen=True)
class FaultState:
    params: FaultParams
    est: RateEstimate
    history: tuple[tuple[int, RateEstimate], ...] = ()
    last_seq: int = -1
    pending: tuple[FaultQuery, ...] = ()
    net: PlanNetwork | None = None
    last_kind: str = ""  # the last decision and the plan it was for
    last_plan_id: str = ""
    replan_rate: float = 0.0  # the rate sent with the last replan
    actions: ActionEstimate = field(default_factory=ActionEstimate)  # effective rate from completed actions
    started: Started | None = None


def make_core(params: FaultParams | None = None) -> tuple[StepFn[FaultState], FaultState]:
    p = params or FaultParams()
    p.estimator.validate()
    return step, FaultState(params=p, est=est_mod.initial(p.estimator))


def step(state: FaultState, topic_name: str, msg: Any, now: float) -> tuple[FaultState, Out]:
    if topic_name == VEHICLE_TELEMETRY:
        state = _on_telemetry(state, msg)
        return _release(state, now)
    if topic_name == FAULT_QUERY and isinstance(msg, FaultQuery):
        out: Out = []
        pending = (*state.pending, msg)
        if len(pending) > state.params.max_pending:
            dropped, pending = pending[0], pending[1:]
            out.append(
                (
                    LOG,
                    LogMessage(
                        level="warning",
                        service="fault",
                        text=(f"query {dropped.query_id} dropped: telemetry seq {dropped.telemetry_seq} never arrived"),
                    ),
                )
            )
        state, more = _release(replace(state, pending=pending), now)
        return state, out + more
    return state, []


def _on_telemetry(state: FaultState, msg: Any) -> FaultState:
    seq = int(getattr(msg, "seq", 0))
    last_seq = max(state.last_seq, seq)
    if not isinstance(msg, Telemetry):
        return replace(state, last_seq=last_seq)
    est = est_mod.update(state.est, msg.t, msg.battery_pct, msg.mode != "landed", state.params.estimator)
    hist = (*state.history, (seq, est))[-state.params.history :]
    return replace(state, est=est, history=hist, last_seq=last_seq)


def _release(state: FaultState, now: float) -> tuple[FaultState, Out]:
    """Answer, in arrival order, every waiting query whose telemetry has been seen."""
    out: Out = []
    while state.pending and state.pending[0].telemetry_seq <= state.last_seq:
        q, rest = state.pending[0], state.pending[1:]
        state, d = decide(replace(state, pending=rest), q, now)
        out.append((FAULT_DECISION, d))
    return state, out


def _estimate_at(state: FaultState, seq: int) -> RateEstimate:
    """The estimate as it stood after telemetry `seq` (the latest one at or before it)."""
    for s, e in reversed(state.history):
        if s <= seq:
            return e
    return state.history[0][1] if state.history else state.est


def _network(state: FaultState, q: FaultQuery) -> tuple[PlanNetwork, int]:
    net = state.net
    if (
        net is not None
        and net.plan_id == q.plan_id
        and net.planned_rate == q.planned_discharge_pct_s
        and net.params.reserve_pct == q.reserve_pct
        and net.params.abort_pct == q.abort_pct
    ):
        off = net.suffix(q.next_index, q.remaining)
        if off >= 0:
            return net, off
    params = NetParams(noise_rel=state.params.noise_rel, reserve_pct=q.reserve_pct, abort_pct=q.abort_pct)
    return PlanNetwork(q.plan_id, q.next_index, q.remaining, q.planned_discharge_pct_s, params), 0


def decide(state: FaultState, q: FaultQuery, now: float) -> tuple[FaultState, FaultDecision]:
    p = state.params
    state = _observe_started(state, q)
    est = _estimate_at(state, q.telemetry_seq)
    planned = q.planned_discharge_pct_s
    flown = est.airborne_s >= p.min_airborne_s
    rate = est.rate if flown else planned
    rate_sd = est.rate_sd if flown else 0.05 * planned  # nothing flown yet: trust the plan's rate
    if state.actions.n > 0:  # what completed actions really cost beats the rate per second
        rate, rate_sd = effective_rate(rate, rate_sd, state.actions, p.actions)
    informed = flown or state.actions.n > 0
    sent = rate + p.conservative_sd * rate_sd if informed else planned
    mu_r, sd_r = rate / planned, rate_sd / planned
    net, off = _network(state, q)
    state = replace(state, net=net)
    nxt = q.remaining[0].name if q.remaining else ""
    airborne = est.airborne if est.battery_pct >= 0.0 else False
    t2_applies = nxt in FLYING  # Table 2 is about flying the action; on the ground nothing drains
    ans = net.query(off, q.battery_pct, ratio_prior(mu_r, sd_r), q.nearest_base_battery_pct, t2_applies)

    def out(kind: Kind, reason: str) -> tuple[FaultState, FaultDecision]:
        d = FaultDecision(
            query_id=q.query_id,
            plan_id=q.plan_id,
            next_index=q.next_index,
            decision=kind,
            reason=reason,
            p_next=_prob(ans.p_next),
            p_plan=_prob(ans.p_plan),
            battery_pct=q.battery_pct,
            health_est=min(max(planned / sent, 0.0), 1.5),
            discharge_pct_s_est=sent,
            t=now,
        )
        started = None
        if kind == "continue" and q.remaining:
            what, v = consumption(q.remaining[0], planned)
            started = Started(q.plan_id, q.next_index, q.battery_pct, v if what == "drain" else 0.0, planned)
        st = replace(
            state,
            last_kind=kind,
            last_plan_id=q.plan_id,
            started=started,
            replan_rate=sent if kind == "replan" else state.replan_rate,
        )
        return st, d

    if airborne and q.battery_pct <= q.abort_pct:
        # The abort rule sends the drone to a base; when the plan's next leg already does that and
        # can land with the reserve, flying it is the return (the planner's 15 % region margin
        # lets plans reach this band on their way home).
        if nxt == "go_to_base" and ans.p_reach >= p.safe_p:
            return out(
                "continue", f"battery {q.battery_pct:.1f}% <= abort {q.abort_pct:.0f}%: the next leg returns to base"
            )
        return out("return", f"battery {q.battery_pct:.1f}% <= abort {q.abort_pct:.0f}% while airborne")
    if not q.remaining:
        return out("continue", "no action left")
    expected = q.remaining[0].battery_before_pct
    behind = expected > 0.0 and q.battery_pct < expected - p.battery_tol_pct
    faster = mu_r > 1.0 + max(p.rate_tol, sd_r)
    diverged = faster or behind
    t2_ok = not t2_applies or table2(q.battery_pct) >= 0.5
    safe_next = ans.p_reach >= p.safe_p and t2_ok
    why = _why(ans, mu_r, q, expected, faster, behind)
    if safe_next and (ans.p_plan >= p.replan_p or not diverged):
        return out("continue", "plan holds" if ans.p_plan >= p.replan_p else f"{why}; a replan would not change it")
    if not safe_next:
        why = (
            f"next action cannot end at a base with {q.reserve_pct:.0f}% (P={ans.p_reach:.2f})"
            if t2_ok
            else f"Table 2: battery {q.battery_pct:.1f}% gives P={table2(q.battery_pct):.2f} < 0.5"
        ) + f"; {why}"
    just_replanned = state.last_kind == "replan" and state.last_plan_id != q.plan_id
    # A replan asked with this very estimate that still gives an unsafe plan will not improve.
    repeat = just_replanned and not (rate > state.replan_rate * (1.0 + p.rate_tol) or behind)
    if repeat and safe_next:  # no replan storm: keep the new plan while its next action is safe
        return out("continue", f"{why}; the plan was just made with this estimate")
    if (ans.p_home >= 0.5 or not airborne) and not repeat:
        return out("replan", why)
    return out("return", why + ("; the new plan is no safer" if repeat else "; no base reachable with the reserve"))


def _observe_started(state: FaultState, q: FaultQuery) -> FaultState:
    """The query after a `continue` of the same plan closes the action it let start."""
    s = state.started
    if s is None or s.plan_id != q.plan_id or q.next_index != s.index + 1:
        return state
    a = state.params.actions
    used = s.battery_pct - q.battery_pct
    if s.planned_pct < a.min_planned_pct or used < 0.0:  # not a draining action, or a recharge
        return replace(state, started=None)
    est = _estimate_at(state, q.telemetry_seq)
    ref = est.rate if est.airborne_s >= state.params.min_airborne_s else s.planned_rate
    acts = observe_action(state.actions, used, s.planned_pct / s.planned_rate, a, ref)
    return replace(state, actions=acts, started=None)


def _why(ans: Answer, mu_r: float, q: FaultQuery, expected: float, faster: bool, behind: bool) -> str:
    parts = [f"P(plan lands with {q.reserve_pct:.0f}%)={ans.p_plan:.2f}"]
    if faster:
        parts.append(f"discharge {mu_r:.2f}x planned")
    if behind:
        parts.append(f"battery {q.battery_pct:.1f}% vs {expected:.1f}% planned")
    return ", ".join(parts)


def _prob(x: float) -> float:
    return min(max(x, 0.0), 1.0)
