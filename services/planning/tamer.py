"""The general temporal engines (TAMER, Kairos) in a killable subprocess with a hard time cap.

TAMER ignores timeouts, so it runs in a child process (`python -m harpia.services.planning.tamer
ENGINE TIMEOUT`, the PlanningProblem as JSON on stdin, the plan as JSON on stdout) that the
parent kills at the cap. Kairos runs the same way: anytime (improving until its timeout) by
default, or first plan only. The parent gets back the sequence of actions with the engine's
durations; portfolio.py re-times and validates it against the same model as every other plan.

This is the shell's world (a process, a wall-clock cap): the planning core never imports it,
it is handed `run` through runtime.py's Engines.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import msgspec
from harpia.schemas.planning import PlanningProblem
from harpia.services.planning.engines import External

ENGINES = ("tamer", "kairos", "kairos-first")
# Interpreter start + unified-planning import + grounding in the child (~1-2 s here), left
# out of the time a Kairos anytime run is given so that it returns before the hard cap.
STARTUP_S = 3.0


def run(problem: PlanningProblem, engine: str, time_cap_s: float) -> External:
    """Solve in a child process. TAMER is killed at time_cap_s (wall clock). Kairos keeps to
    its own timeout (time_cap_s less start-up) give or take its grounding and plan output,
    seen to overrun by ~5 s on this loaded machine: it is killed at 1.25 x cap + 5 s."""
    if engine not in ENGINES:
        raise ValueError(f"unknown engine {engine!r}")
    inner = max(0.5, time_cap_s - STARTUP_S)
    hard = time_cap_s if engine == "tamer" else 1.25 * time_cap_s + 5.0
    cmd = [sys.executable, "-m", "harpia.services.planning.tamer", engine, f"{inner:.3f}"]
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    try:
        cp = subprocess.run(
            cmd, input=msgspec.json.encode(problem), capture_output=True, timeout=hard, env=env, check=False
        )
    except subprocess.TimeoutExpired:
        return External("timeout", [], f"{engine} gave no plan within {hard:g} s")
    if cp.returncode != 0:
        last = (cp.stderr.decode(errors="replace").strip().splitlines() or ["?"])[-1]
        return External("error", [], f"{engine} exited with status {cp.returncode}: {last}")
    doc = json.loads(cp.stdout)
    acts = [(float(a[0]), str(a[1]), [str(x) for x in a[2]], float(a[3])) for a in doc["actions"]]
    return External(str(doc["status"]), acts, str(doc.get("detail", "")))


def _child(engine: str, timeout_s: float) -> int:
    import warnings

    warnings.simplefilter("ignore")
    from harpia.services.planning.model import build
    from harpia.services.planning.problem import instance
    from unified_planning.engines.results import PlanGenerationResultStatus as St
    from unified_planning.shortcuts import OneshotPlanner, get_environment

    get_environment().credits_stream = None
    problem = msgspec.json.decode(sys.stdin.buffer.read(), type=PlanningProblem)
    inst = instance(problem)
    if engine == "tamer":
        # TAMER is satisficing and rejects quality metrics: plan without one.
        model = build(inst, metric=False)
        with OneshotPlanner(name="tamer") as planner:
            res = planner.solve(model.problem)
    else:
        import up_kairos

        up_kairos.register()
        model = build(inst, metric=True)
        params = {"anytime": engine == "kairos"}
        with OneshotPlanner(name="kairos", params=params) as planner:
            res = planner.solve(model.problem, timeout=timeout_s)
    out: dict[str, object] = {"status": "no_plan", "actions": [], "detail": str(res.status.name)}
    if res.plan is not None and res.status in (St.SOLVED_SATISFICING, St.SOLVED_OPTIMALLY, St.TIMEOUT):
        acts = [
            [float(start), ai.action.name, [str(p) for p in ai.actual_parameters], float(dur or 0)]
            for start, ai, dur in res.plan.timed_actions
        ]
        out = {"status": "solved", "actions": sorted(acts, key=lambda a: a[0]), "detail": res.status.name}
    elif res.status == St.TIMEOUT:
        out["status"] = "timeout"
    sys.stdout.write(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(_child(sys.argv[1], float(sys.argv[2])))
