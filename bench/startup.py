"""`harpia bench startup`: a user's first contact, timed in fresh processes.

Each figure is N fresh processes (default 5), runs of the commands interleaved so that a load
change on the shared machine hits them alike; median, min and max of wall time:

- `harpia --help`                                                  target <= 0.3 s
- `harpia plan --map farm --mission <MISSION, 6 goals>`            target <= 1.0 s
- `harpia path --map farm --from base_1 --to region_6`             target <= 1.0 s
- a fresh planning service behind a router: spawn to ready (its liveliness token seen; the
  imports and the warm-up happen before it, so this is reported with no target), then from
  ready to the plan of the same 6-goal farm problem received               target <= 0.1 s

The wall time of a command includes the interpreter's start and exit, as a user sees it.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shlex
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import msgspec
from harpia.bench.report import header
from harpia.deploy import registry
from harpia.schemas.planning import PlanningProblem
from harpia.schemas.topics import PLANNING_PLAN, PLANNING_PROBLEM
from harpia.services.mesh.outpaths import atomic_write_text, parse_check

# The 6-goal farm mission of the plan and service figures: surveys and sprays spread over the
# farm, so that the plan needs recharges and refills (21 actions), not a lucky easy case.
MISSION: dict[str, object] = {
    "name": "farm: six goals",
    "start": "base_1",
    "end": "base_2",
    "goals": [
        {"action": "take_image", "region": "region_7"},
        {"action": "take_image", "region": "region_6"},
        {"action": "take_image", "region": "region_9"},
        {"action": "pulverize", "region": "region_10", "agent": "A"},
        {"action": "pulverize", "region": "region_11", "agent": "B"},
        {"action": "take_image", "region": "region_12"},
    ],
}
ROUTE = ("base_1", "region_6")

TARGET_HELP_S = 0.3
TARGET_CLI_S = 1.0
TARGET_FIRST_PLAN_S = 0.1
# Bound of one process or one wait; a hang fails the benchmark instead of stalling it.
TIMEOUT_S = 120.0


@dataclass(frozen=True)
class Figure:
    name: str
    command: str
    samples: tuple[float, ...]
    target_s: float | None  # None: reported, no target
    # CPU seconds (user + system) of each process: less sensitive than wall time to other
    # work on a shared machine; empty where the figure is not one whole process.
    cpu: tuple[float, ...] = ()

    @property
    def median(self) -> float:
        return statistics.median(self.samples)

    def verdict(self) -> str:
        if self.target_s is None:
            return "(no target)"
        return "met" if self.median <= self.target_s else "MISSED"


def harpia_command() -> list[str]:
    """The `harpia` console script next to this interpreter (what a user runs), else -m harpia."""
    script = Path(sys.executable).with_name("harpia")
    return [str(script)] if script.exists() else [sys.executable, "-m", "harpia"]


def _cpu_of_children() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _wall(cmd: Sequence[str], env: Mapping[str, str] | None) -> tuple[float, float]:
    """(wall, CPU) seconds of one run of `cmd`; the children are run one at a time, so the
    change in RUSAGE_CHILDREN is this one's."""
    c0 = _cpu_of_children()
    t0 = time.perf_counter()
    cp = subprocess.run(list(cmd), capture_output=True, timeout=TIMEOUT_S, env=env, check=False)
    wall = time.perf_counter() - t0
    cpu = _cpu_of_children() - c0
    if cp.returncode != 0:
        err = cp.stderr.decode(errors="replace").strip().splitlines()
        raise RuntimeError(f"{shlex.join(cmd)}: exit {cp.returncode}: {err[-1] if err else ''}")
    return wall, cpu


def _problem(mission_path: Path) -> PlanningProblem:
    """The PlanningProblem `harpia plan` builds for the mission (obstacle-aware route lengths)."""
    from harpia.commands.plan import build_problem

    ns = argparse.Namespace(map="farm", mission=str(mission_path), uav="uav1", health=1.0, drone=None, time_cap=30.0)
    return build_problem(ns)


def _service_runs(
    problem: PlanningProblem, runs: int, env: Mapping[str, str] | None
) -> tuple[list[float], list[float], list[float]]:
    """(spawn to ready, ready to plan received, the service's own plan time) per fresh process."""
    from harpia.schemas.planning import Plan
    from harpia.schemas.topics import decode, topic
    from harpia.services.mesh.zenoh_bus import ZenohBus
    from harpia.testing import router, stop_process

    ready_s: list[float] = []
    first_s: list[float] = []
    solve_s: list[float] = []
    live = threading.Event()
    seen_at = [0.0]

    def on_token(name: str, alive: bool) -> None:
        # On a Zenoh thread: the instant the token arrives is the instant the service is ready.
        if name == "uav1/planning" and alive:
            seen_at[0] = time.perf_counter()
            live.set()

    with router() as ep, ZenohBus(endpoint=ep) as bus:
        bus.subscribe(topic(PLANNING_PLAN))
        bus.watch_liveliness(on_token, "uav1/*")
        cmd = [sys.executable, "-m", registry.get("planning").module, "--endpoint", ep, "--max-seconds", "300"]
        for i in range(runs):
            live.clear()
            t0 = time.perf_counter()
            p = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, env=env)
            try:
                if not live.wait(TIMEOUT_S):
                    raise RuntimeError("planning service did not come up")
                t_ready = seen_at[0]
                pid = f"startup-bench-{i}"
                bus.publish(topic(PLANNING_PROBLEM), msgspec.structs.replace(problem, problem_id=pid))
                plan = None
                deadline = time.monotonic() + TIMEOUT_S
                while plan is None and time.monotonic() < deadline:
                    got = bus.recv(0.05)
                    if got is None:
                        continue
                    msg = decode(topic(PLANNING_PLAN), got.payload)
                    if getattr(msg, "problem_id", "") == pid:
                        plan = msg
                t_plan = time.perf_counter()
            finally:
                stop_process(p)
            if not isinstance(plan, Plan) or not plan.validated:
                raise RuntimeError(f"planning service: no validated plan ({plan!r:.200})")
            ready_s.append(t_ready - t0)
            first_s.append(t_plan - t_ready)
            solve_s.append(plan.wall_plan_time_s)
    return ready_s, first_s, solve_s


def measure(
    runs: int = 5, work: Path | None = None, env: Mapping[str, str] | None = None, service: bool = True
) -> list[Figure]:
    """Every figure over `runs` fresh processes; `env`: the children's environment (default:
    this one's), `work`: where the mission file goes (default: a temporary folder)."""
    if runs < 1:
        raise ValueError("runs must be >= 1")
    with tempfile.TemporaryDirectory(prefix="harpia-startup-") as d:
        folder = work or Path(d)
        mission = folder / "farm_6goals.json"
        mission.write_text(json.dumps(MISSION, indent=1))
        h = harpia_command()
        route = ["--from", ROUTE[0], "--to", ROUTE[1]]
        cmds = {
            "harpia --help": ([*h, "--help"], TARGET_HELP_S),
            "harpia plan (6 goals, farm)": ([*h, "plan", "--map", "farm", "--mission", str(mission)], TARGET_CLI_S),
            "harpia path (farm route)": ([*h, "path", "--map", "farm", *route], TARGET_CLI_S),
        }
        samples: dict[str, list[float]] = {k: [] for k in cmds}
        cpus: dict[str, list[float]] = {k: [] for k in cmds}
        for _ in range(runs):
            for k, (cmd, _t) in cmds.items():
                wall, cpu = _wall(cmd, env)
                samples[k].append(wall)
                cpus[k].append(cpu)

        def shown(cmd: list[str]) -> str:
            return shlex.join(["harpia", *cmd[len(h) :]]).replace(str(mission), "MISSION")

        out = [Figure(k, shown(c), tuple(samples[k]), t, tuple(cpus[k])) for k, (c, t) in cmds.items()]
        if service:
            ready, first, solve = _service_runs(_problem(mission), runs, env)
            svc = f"python -m {registry.get('planning').module} --endpoint E"
            out += [
                Figure("planning service: spawn to ready", svc, tuple(ready), None),
                Figure("planning service: first plan after ready (6 goals)", svc, tuple(first), TARGET_FIRST_PLAN_S),
                Figure("  of which the service's plan time", "Plan.wall_plan_time_s", tuple(solve), None),
            ]
    return out


def report(figures: Sequence[Figure], runs: int, argv: Sequence[str]) -> str:
    lines = [
        header("Start-up benchmark", ["harpia", "bench", "startup", *argv]),
        f"{runs} fresh process(es) per figure, runs interleaved; seconds. The verdict compares the median "
        "wall time with the target; CPU is the process's user + system time. MISSION is the 6-goal farm "
        "mission below; ready = the service's liveliness token seen by another session.",
        "",
        "| figure | command | median | min | max | CPU median | target | |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for f in figures:
        target = f"<= {f.target_s:g}" if f.target_s is not None else ""
        cpu = f"{statistics.median(f.cpu):.3f}" if f.cpu else ""
        lines.append(
            f"| {f.name} | `{f.command}` | {f.median:.3f} | {min(f.samples):.3f} | {max(f.samples):.3f} "
            f"| {cpu} | {target} | {f.verdict()} |"
        )
    lines += ["", f"MISSION: `{json.dumps(MISSION)}`", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args_in = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(prog="harpia bench startup", description=__doc__.split("\n")[0] if __doc__ else "")
    ap.add_argument("--runs", type=int, default=5, help="fresh processes per figure (default 5)")
    ap.add_argument("--no-service", action="store_true", help="skip the planning-service figures")
    ap.add_argument("--out", default="docs/bench/startup.md", help="the report (Markdown)")
    args = ap.parse_args(args_in)
    if args.runs < 1:
        ap.error("--runs must be >= 1")
    parse_check(ap, args, files=["--out"])
    figures = measure(args.runs, env=dict(os.environ), service=not args.no_service)
    text = report(figures, args.runs, args_in)
    atomic_write_text("--out", args.out, text)
    print(text)
    print(f"written to {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
