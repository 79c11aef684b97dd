"""The start-up benchmark's measurement runs, and unified-planning loads without ConfigSpace.

Speed is not asserted here (a loaded 2-core machine would make that flaky): the benchmark
reports it (harpia bench startup). These tests show the measurement works and what it relies on.
"""

from __future__ import annotations

import subprocess
import sys

import pytest
from harpia.bench.startup import Figure, measure, report


def test_measure_one_run_of_each_command() -> None:
    # One fresh process per command; the planning-service figures need a router and Zenoh
    # (tests/integration covers the service), so they are left out here.
    figures = measure(1, service=False)
    assert [f.name for f in figures] == ["harpia --help", "harpia plan (6 goals, farm)", "harpia path (farm route)"]
    for f in figures:
        assert len(f.samples) == 1 and f.samples[0] > 0.0 and len(f.cpu) == 1
        assert f.verdict() in ("met", "MISSED")
    text = report(figures, 1, ["--runs", "1"])
    assert text.startswith("# Start-up benchmark\n")
    assert "`harpia plan --map farm --mission MISSION`" in text and "region_12" in text


def test_figure_without_target_has_no_verdict() -> None:
    f = Figure("spawn to ready", "cmd", (0.5, 0.2, 0.9), None)
    assert f.median == 0.5 and f.verdict() == "(no target)"
    assert Figure("x", "cmd", (0.2,), 0.1).verdict() == "MISSED"
    with pytest.raises(ValueError):
        measure(0)


def test_planner_loads_unified_planning_without_configspace() -> None:
    # A fresh interpreter: this test process may have imported scipy or ConfigSpace already.
    code = (
        "import sys\n"
        "import harpia.services.planning.portfolio\n"
        "from unified_planning.environment import get_environment\n"
        "from up_tamer.engine import EngineImpl\n"
        "engines = get_environment().factory.engines\n"
        "print('scipy.stats' in sys.modules, 'ConfigSpace' in sys.modules, 'tamer' in engines)\n"
        # The stand-in builds the real object when something does ask for a configuration space.
        "print(type(EngineImpl.get_configuration_space()).__module__.split('.')[0])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.split() == ["False", "False", "True", "ConfigSpace"]
