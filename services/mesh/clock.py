"""Injected clocks. Cores never read time themselves: the shell hands them `now`."""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    def now(self) -> float: ...


class SimClock:
    """Simulated mission time: it only moves when told (by the vehicle's messages)."""

    def __init__(self, start: float = 0.0) -> None:
        self._t = start

    def now(self) -> float:
        return self._t

    def advance_to(self, t: float) -> None:
        # Time never runs backwards: a late message keeps the clock where it is.
        if t > self._t:
            self._t = t


class WallClock:
    """Monotonic wall time since construction, for timeouts and wall-clock measurements."""

    def __init__(self) -> None:
        self._t0 = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self._t0
