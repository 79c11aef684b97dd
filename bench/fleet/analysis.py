"""Turning what a run recorded into figures: request -> answer latencies from the observer's
arrivals, loss checks on each drone's recording, and the summary of one fleet."""

from __future__ import annotations

import os
import statistics
from collections import Counter, defaultdict
from collections.abc import Iterable
from typing import Any

from harpia.bench.fleet.results import CONTROL, FleetResult, LossReport
from harpia.bench.stats import percentile
from harpia.schemas.topics import (
    FAULT_DECISION,
    FAULT_QUERY,
    PATHS_REPLY,
    PATHS_REQUEST,
    PLANNING_PLAN,
    PLANNING_PROBLEM,
    VEHICLE_COMMAND,
    VEHICLE_REPLY,
)


def latencies(lines: Iterable[dict[str, Any]]) -> dict[str, list[float]]:
    """Request -> answer wall times (s) per kind, from the observer's arrivals."""
    from harpia.schemas import topics as reg

    asked: dict[tuple[str, str, Any], float] = {}
    out: dict[str, list[float]] = defaultdict(list)
    for rec in sorted(lines, key=lambda r: float(r["t"])):
        r = reg.split_key(rec["key"])
        if r is None:
            continue
        try:
            msg = reg.decode(r[1], rec["p"].encode())
        except Exception:
            continue
        ident = _identity(r[1].name, msg)
        if ident is None:
            continue
        kind, key, is_answer = ident
        k = (r[0], kind, key)
        if not is_answer:
            asked.setdefault(k, float(rec["t"]))
        elif k in asked:
            out[kind].append(float(rec["t"]) - asked.pop(k))
    return dict(out)


def _identity(topic_name: str, msg: Any) -> tuple[str, Any, bool] | None:
    """(pairing kind, id, is the answer) of a control message; None if it pairs with nothing."""
    kind = type(msg).__name__
    if topic_name == FAULT_QUERY:
        return ("fault", msg.query_id, False)
    if topic_name == FAULT_DECISION:
        return ("fault", msg.query_id, True)
    if topic_name == PLANNING_PROBLEM:
        return ("plan", msg.problem_id, False)
    if topic_name == PLANNING_PLAN:
        return ("plan", msg.problem_id, True)
    if topic_name == PATHS_REQUEST:
        return (kind.removesuffix("Request").lower(), msg.req_id, False)
    if topic_name == PATHS_REPLY:
        return (kind.removesuffix("Reply").lower(), msg.req_id, True)
    if topic_name == VEHICLE_COMMAND:
        return ("ack", msg.cmd_id, False)
    if topic_name == VEHICLE_REPLY and kind == "CommandAck":
        return ("ack", msg.cmd_id, True)
    return None


# ---- loss checks on a recording ----------------------------------------------------------------
def check_recording(path: str) -> LossReport:
    """Seq gaps per (topic, publisher) and request/answer pairing in one drone's recording."""
    from harpia.replay.reader import read_recording

    rec = read_recording(path)
    rep = LossReport(complete=rec.complete)
    seqs: dict[str, list[int]] = defaultdict(list)
    asked: Counter[tuple[str, Any]] = Counter()
    answered: Counter[tuple[str, Any]] = Counter()
    cmds_accepted: set[int] = set()
    done: Counter[int] = Counter()
    for m in rec.messages:
        if not m.topic:
            continue
        msg = m.message
        rep.messages += 1
        rep.control_messages += m.topic in CONTROL
        if msg.src:  # the operator's MissionStart and the launcher's lines have no publisher seq
            seqs[f"{m.topic}@{msg.src}"].append(int(msg.seq))
        ident = _identity(m.topic, msg)
        if ident is not None:
            (answered if ident[2] else asked)[(ident[0], ident[1])] += 1
        if m.topic == VEHICLE_REPLY:
            if type(msg).__name__ == "CommandAck" and msg.accepted:
                cmds_accepted.add(int(msg.cmd_id))
            elif type(msg).__name__ == "CommandDone":
                done[int(msg.cmd_id)] += 1
    for k, s in seqs.items():
        distinct = set(s)
        missing = max(distinct) + 1 - len(distinct)
        if missing:
            rep.seq_gaps[k] = missing
        if len(s) != len(distinct):
            rep.seq_dups[k] = len(s) - len(distinct)
    for (kind, ident), n in asked.items():
        lack = n - answered.get((kind, ident), 0)
        if lack > 0:
            rep.unpaired[kind] = rep.unpaired.get(kind, 0) + lack
    no_done = sum(1 for c in cmds_accepted if done[c] == 0)
    if no_done:
        rep.unpaired["done"] = no_done
    return rep


# ---- the summary of one fleet ----------------------------------------------------------------------
def summarize(res: FleetResult) -> dict[str, Any]:
    rs = [r for r in res.results if r.loss is not None or r.status not in ("not started",)]
    up = [r for r in res.results if r.cpu_s > 0]
    gaps: dict[str, int] = defaultdict(int)
    unpaired: dict[str, int] = defaultdict(int)
    msgs = ctrl = 0
    complete = True
    for r in res.results:
        if r.loss is None:
            continue
        msgs += r.loss.messages
        ctrl += r.loss.control_messages
        complete = complete and r.loss.complete
        for k, v in r.loss.seq_gaps.items():
            gaps[k.partition("@")[0]] += v
        for k, v in r.loss.unpaired.items():
            unpaired[k] += v
    lat = {
        k: {
            "n": len(v),
            "p50_ms": round(percentile(v, 50) * 1e3, 2),
            "p99_ms": round(percentile(v, 99) * 1e3, 2),
            "max_ms": round(max(v) * 1e3, 2),
        }
        for k, v in sorted(res.latency_s.items())
        if v
    }
    svc_hwm: dict[str, list[float]] = defaultdict(list)
    for r in up:
        for name, mb in r.per_service_hwm_mb.items():
            svc_hwm[name].append(mb)
    return {
        "drones_asked": res.asked,
        "drones_started": res.started,
        "lease_ms": res.lease_ms,
        "limit": res.limit,
        "completed": sum(r.status == "completed" for r in res.results),
        "statuses": dict(Counter(r.status for r in rs)),
        "start_wall_s": round(res.start_wall_s, 1),
        "missions_wall_s": round(res.missions_wall_s, 1),
        "mission_wall_s": {
            "mean": round(statistics.mean([r.wall_s for r in up if r.wall_s] or [0.0]), 2),
            "max": round(max([r.wall_s for r in up] or [0.0]), 2),
        },
        "recorded_messages": msgs,
        "control_messages": ctrl,
        "control_lost": sum(v for k, v in gaps.items() if k in CONTROL) + sum(unpaired.values()),
        "seq_gaps": dict(gaps),
        "unpaired": dict(unpaired),
        "recordings_complete": complete,
        "latency": lat,
        "cpu_s_per_drone": round(statistics.mean([r.cpu_s for r in up] or [0.0]), 2),
        "cpu_start_s_per_drone": round(statistics.mean([r.cpu_start_s for r in up] or [0.0]), 2),
        "cpu_mission_s_per_drone": round(statistics.mean([r.cpu_s - r.cpu_start_s for r in up] or [0.0]), 2),
        # Share of the machine's cores the drones used while the missions flew: ~100 % = CPU-bound.
        "cpu_busy_pct": round(
            100 * sum(r.cpu_s - r.cpu_start_s for r in up) / max(1e-9, (os.cpu_count() or 1) * res.missions_wall_s)
        ),
        "hwm_mb_per_drone": round(statistics.mean([r.hwm_mb for r in up] or [0.0]), 0),
        "hwm_mb_per_service": {k: round(statistics.mean(v), 0) for k, v in sorted(svc_hwm.items())},
        # What the machine lost (MemAvailable), per drone: shared pages counted once, unlike VmHWM.
        "mem_used_mb_per_drone": round(
            (res.mem_available_before_mb - res.mem_available_min_mb) / max(1, res.started), 0
        ),
        "router_cpu_s": round(res.router_cpu_s, 2),
        "router_hwm_mb": round(res.router_hwm_mb, 0),
        "observer_hwm_mb": round(res.observer_hwm_mb, 0),
        "runner_hwm_mb": round(res.runner_hwm_mb, 0),
        "restarts": sum(r.restarts for r in res.results),
        "mem_available_mb": {"before": round(res.mem_available_before_mb), "min": round(res.mem_available_min_mb)},
        "leftover_processes": len(res.leftover),
    }
