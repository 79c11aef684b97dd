"""The fleet report: the figures of every fleet size as markdown tables, and the statements the
rows support. Every number printed comes from a measured row (analysis.summarize); the
analysis of what limits N is hand-written, in docs/bench/fleet-analysis.md."""

from __future__ import annotations

import shlex
from collections.abc import Sequence
from typing import Any

from harpia.bench.report import header
from harpia.services.mesh.outpaths import atomic_write_text


def _label(r: dict[str, Any]) -> str:
    return f"{r['drones_asked']}" + (f" (lease {r['lease_ms'] / 1000:g} s)" if r.get("lease_ms") else "")


def _cells(r: dict[str, Any], cols: Sequence[tuple[str, Any]]) -> str:
    return "| " + " | ".join(str(f(r)) for _, f in cols) + " |"


def _lat(k: str, q: str = "p99_ms") -> Any:
    return lambda r: r["latency"][k][q] if k in r["latency"] else "-"


LOSS_COLS: tuple[tuple[str, Any], ...] = (
    ("drones", _label),
    ("started", lambda r: r["drones_started"]),
    ("completed", lambda r: r["completed"]),
    ("recorded msgs", lambda r: r["recorded_messages"]),
    ("control msgs", lambda r: r["control_messages"]),
    ("control lost", lambda r: r["control_lost"]),
    ("seq gaps, all topics", lambda r: sum(r["seq_gaps"].values())),
    ("restarts", lambda r: r["restarts"]),
    ("processes left", lambda r: r["leftover_processes"]),
)
LATENCY_COLS: tuple[tuple[str, Any], ...] = (
    ("drones", _label),
    ("fault n", _lat("fault", "n")),
    ("fault p50", _lat("fault", "p50_ms")),
    ("fault p99", _lat("fault")),
    ("fault max", _lat("fault", "max_ms")),
    ("cmd->ack p99", _lat("ack")),
    ("route p99", _lat("route")),
    ("problem->plan p50", _lat("plan", "p50_ms")),
    ("problem->plan p99", _lat("plan")),
)
RESOURCE_COLS: tuple[tuple[str, Any], ...] = (
    ("drones", _label),
    ("start wall s", lambda r: r["start_wall_s"]),
    ("mission wall mean / max s", lambda r: f"{r['mission_wall_s']['mean']} / {r['mission_wall_s']['max']}"),
    ("CPU s per drone (start + mission)", lambda r: f"{r['cpu_start_s_per_drone']} + {r['cpu_mission_s_per_drone']}"),
    ("CPU busy in missions", lambda r: f"{r['cpu_busy_pct']} %"),
    ("peak RSS per drone MB (sum VmHWM)", lambda r: r["hwm_mb_per_drone"]),
    ("RAM per drone MB (MemAvailable drop)", lambda r: r["mem_used_mb_per_drone"]),
    ("router CPU s / peak RSS MB", lambda r: f"{r['router_cpu_s']} / {r['router_hwm_mb']}"),
)


def _table(rows: list[dict[str, Any]], cols: Sequence[tuple[str, Any]]) -> list[str]:
    return ["| " + " | ".join(h for h, _ in cols) + " |", "|" + "---|" * len(cols), *(_cells(r, cols) for r in rows)]


def _ok(r: dict[str, Any]) -> bool:
    return bool(r["completed"] == r["drones_asked"] and r["control_lost"] == 0 and r["leftover_processes"] == 0)


def limits(rows: list[dict[str, Any]]) -> list[str]:
    """What the figures say about the limit, one bullet per fact."""
    out = []
    ok = [r for r in rows if _ok(r)]
    for lease in sorted({r["lease_ms"] for r in rows}):
        mine = [r for r in rows if r["lease_ms"] == lease]
        good = [r["drones_asked"] for r in mine if _ok(r)]
        bad = [r for r in mine if not _ok(r)]
        what = f"lease {lease / 1000:g} s" if lease else "default Zenoh lease (1 s)"
        parts = [f"every mission completed with 0 control messages lost up to N={max(good)}"] if good else []
        parts += [
            f"at N={r['drones_asked']}: {r['completed']} of {r['drones_asked']} completed ({r['statuses']}),"
            f" {r['control_lost']} control messages lost"
            for r in bad
        ]
        line = f"- {what}: " + "; ".join(parts)
        out.append(line + ".")
    if ok:
        big = max(ok, key=lambda r: r["drones_asked"])
        per = big["mem_used_mb_per_drone"]
        if per > 0:
            room = big["mem_available_mb"]["before"] / per
            out.append(
                f"- Memory: {per:.0f} MB per drone (MemAvailable drop at N={big['drones_asked']};"
                f" the sum of VmHWM, {big['hwm_mb_per_drone']:.0f} MB, counts shared pages per process), so the free"
                f" RAM would hold ~{room:.0f} drones."
            )
        one = min(ok, key=lambda r: r["drones_asked"])
        out.append(
            f"- CPU: the drones kept {big['cpu_busy_pct']} % of the cores busy at N={big['drones_asked']}; wall time"
            f" per mission {one['mission_wall_s']['mean']} s at N={one['drones_asked']} ->"
            f" {big['mission_wall_s']['mean']} s at N={big['drones_asked']}, fault decision p99"
            f" {_lat('fault')(one)} -> {_lat('fault')(big)} ms."
        )
        out.append(
            f"- Router: {big['router_cpu_s']} CPU s and {big['router_hwm_mb']:.0f} MB peak RSS"
            f" at N={big['drones_asked']}."
        )
    return out


def write_report(rows: list[dict[str, Any]], path: str, cmd: str, load: str) -> None:
    """The figures as markdown; the analysis of what limits N is hand-written, in fleet-analysis.md."""
    lines = [
        header("Several drones on one mesh: load test (issue 8 item 5)", shlex.split(cmd)),
        f"Load average at the start: {load}. "
        "Analysis (hand-written, not regenerated): [fleet-analysis.md](fleet-analysis.md).",
        "",
        "Each drone has its own 7 processes (vehicle simulator, paths, planning, fault, goals, mission,",
        "recorder), started by its own Launcher joining ONE router; the missions (2-4 take_image goals on",
        "campus/farm, drawn from the seed) all start at once and run in simulated time as fast as the CPU",
        "allows. *Control lost* = seq gaps per (topic, publisher) on control topics in the recordings plus",
        "requests without an answer (command -> ack and done, problem -> plan, fault query -> decision,",
        "paths request -> reply). Latencies (ms, wall): a passive observer process timestamps the arrival",
        "(time.monotonic) of the question and of its answer.",
        "",
        "## Delivery",
        "",
        *_table(rows, LOSS_COLS),
        "",
        "## Latency (ms)",
        "",
        *_table(rows, LATENCY_COLS),
        "",
        "## Resources",
        "",
        *_table(rows, RESOURCE_COLS),
        "",
        "Peak RSS per service process (MB, mean over drones):",
        "",
    ]
    for r in rows:
        per = ", ".join(f"{k} {v:.0f}" for k, v in r["hwm_mb_per_service"].items())
        lines.append(f"- N={_label(r)}: {per}")
    lines += ["", "Runs:", ""]
    for r in rows:
        mem = r["mem_available_mb"]
        lines.append(
            f"- N={_label(r)}: statuses {r['statuses']}; MemAvailable {mem['before']} MB before,"
            f" {mem['min']} MB at the lowest; recordings complete: {r['recordings_complete']}"
            + (f"; limit: {r['limit']}" if r["limit"] else "")
        )
    lines += ["", "## What limits N (computed from the rows above)", "", *limits(rows), ""]
    atomic_write_text("--report", path, "\n".join(lines))
