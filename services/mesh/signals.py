"""SIGTERM/SIGINT as a stop request a loop polls or waits on.

Every long-running process of the mesh (services, the recorder, the router, `harpia sim`, the
benchmarks' helper processes) ends the same way: the launcher sends SIGTERM (Ctrl-C sends
SIGINT), the process leaves its loop and closes its session and files itself. A handler that
only records the request keeps that closing out of signal context.
"""

from __future__ import annotations

import contextlib
import signal
import time
from types import FrameType, TracebackType
from typing import Any

STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)


class StopOnSignal:
    """Installs handlers for SIGTERM and SIGINT that set a flag; `restore()` (or leaving the
    `with` block) puts the previous handlers back."""

    # How often `wait` looks at the flag: the stop request is seen within this.
    POLL_S = 0.05

    def __init__(self) -> None:
        # A plain attribute, not a threading.Event: the handler runs on the main thread between
        # two bytecodes, possibly inside Event.set()/wait() of the same event, and an Event's
        # lock is not reentrant (a second signal then deadlocked a service for good).
        self._set = False
        self._previous: dict[int, Any] = {}
        for sig in STOP_SIGNALS:
            # Outside the main thread (tests) signal.signal raises ValueError: no handler then;
            # the caller's own deadline or stop event ends its loop.
            with contextlib.suppress(ValueError):
                self._previous[sig] = signal.signal(sig, self._on)

    def _on(self, signum: int, frame: FrameType | None) -> None:
        self._set = True  # nothing that takes a lock: see __init__

    def is_set(self) -> bool:
        return self._set

    def wait(self, timeout: float | None = None) -> bool:
        """Block until a stop signal (or `timeout` seconds); whether one came."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while not self._set:
            left = self.POLL_S if deadline is None else min(self.POLL_S, deadline - time.monotonic())
            if left <= 0:
                break
            time.sleep(left)
        return self._set

    def restore(self) -> None:
        # Give the host its handlers back (pytest's SIGINT, an embedding launcher's SIGTERM).
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()

    def __enter__(self) -> StopOnSignal:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.restore()
