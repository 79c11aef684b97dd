"""The injected clocks: simulated time moves only forward and only when told; wall time is monotonic."""

from __future__ import annotations

import time

from harpia.services.mesh.clock import SimClock, WallClock


def test_sim_clock_starts_where_told_and_moves_only_when_told() -> None:
    c = SimClock(5.0)
    assert c.now() == 5.0
    time.sleep(0.01)
    assert c.now() == 5.0
    c.advance_to(7.5)
    assert c.now() == 7.5


def test_sim_clock_never_runs_backwards() -> None:
    c = SimClock()
    c.advance_to(10.0)
    c.advance_to(3.0)  # a late message
    assert c.now() == 10.0


def test_wall_clock_is_monotonic_from_zero() -> None:
    c = WallClock()
    a = c.now()
    time.sleep(0.02)
    b = c.now()
    assert 0.0 <= a < b
    assert b >= 0.015
