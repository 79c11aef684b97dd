"""The generic service runner: a pure core plus a thin shell around a Bus.

A core is `step(state, topic_name, message, now) -> (state, [(topic_name, message), ...])`.
The runner decodes each envelope (a malformed message is logged, counted and dropped: the
service goes on), advances the simulated clock from the message's `t`, calls the core and
publishes what it returns. SIGTERM/SIGINT end the loop and close the session.

A core returns a new state and leaves the one it was given as it was, so when a step raises the
runner keeps the previous state whole: it logs the exception with the message that caused it and
serves the next one. In strict mode (the replay check, tests) the exception propagates instead.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, Generic, Literal, TypeVar

import msgspec
from harpia.schemas.mission import LogMessage
from harpia.schemas.topics import BY_NAME, LOG, topic
from harpia.services.mesh.bus import Bus, DecodeFailure, Envelope, decode_envelope
from harpia.services.mesh.clock import SimClock
from harpia.services.mesh.signals import StopOnSignal

S = TypeVar("S")
Out = list[tuple[str, msgspec.Struct]]
StepFn = Callable[[S, str, Any, float], tuple[S, Out]]
# The values of LogMessage.level (schemas/mission.py).
LogLevel = Literal["debug", "info", "warning", "error"]


@dataclass
class Stats:
    received: int = 0
    published: int = 0
    malformed: int = 0
    errors: int = 0


@dataclass
class Service(Generic[S]):
    name: str
    inputs: Sequence[str]
    step: StepFn[S]
    state: S
    stats: Stats = field(default_factory=Stats)
    clock: SimClock = field(default_factory=SimClock)
    seq: dict[str, int] = field(default_factory=dict)
    # A core's exception propagates instead of being logged: the replay check must not report a
    # replay as identical when a core failed on the way, and a test wants the traceback.
    strict: bool = False

    def stamp(self, topic_name: str, msg: msgspec.Struct, uav: str) -> msgspec.Struct:
        """Fill seq (per topic) and, when left at 0, t (the clock) and uav."""
        n = self.seq.get(topic_name, 0)
        self.seq[topic_name] = n + 1
        # Keywords spelled out rather than a dict of changes unpacked: once per published message.
        if getattr(msg, "t", 0.0) == 0.0:
            return msgspec.structs.replace(msg, seq=n, uav=uav, src=self.name, t=self.clock.now())
        return msgspec.structs.replace(msg, seq=n, uav=uav, src=self.name)

    def log(self, bus: Bus, level: LogLevel, text: str) -> None:
        msg = self.stamp(LOG, LogMessage(level=level, service=self.name, text=text), bus.uav)
        bus.publish(topic(LOG), msg)
        print(f"[{self.name}] {level}: {text}", file=sys.stderr, flush=True)

    def handle(self, bus: Bus, topic_name: str, msg: Any) -> None:
        self.clock.advance_to(float(getattr(msg, "t", 0.0)))
        try:
            state, out = self.step(self.state, topic_name, msg, self.clock.now())
        except Exception as e:
            if self.strict:
                raise
            # A core bug must not take the mesh down. A core leaves the state it is given as it
            # was (the contract above), so keeping that state drops this one message, nothing else.
            self.stats.errors += 1
            what = f"{topic_name} seq {getattr(msg, 'seq', -1)} ({type(msg).__name__})"
            self.log(bus, "error", f"{what}: {type(e).__name__}: {e}; message dropped, state kept")
            return
        self.state = state
        self.emit(bus, out)

    def emit(self, bus: Bus, out: Iterable[tuple[str, msgspec.Struct]]) -> None:
        for name, m in out:
            bus.publish(BY_NAME[name], self.stamp(name, m, bus.uav))
            self.stats.published += 1

    def run(
        self,
        bus: Bus,
        max_seconds: float = float("inf"),
        idle: Callable[[], None] | None = None,
        stop: threading.Event | None = None,
        prepare: Callable[[], Callable[[Envelope], bool] | None] | None = None,
    ) -> Stats:
        """Serve until SIGTERM/SIGINT (main thread only), `stop` is set, or `max_seconds` pass.
        `prepare` runs once subscribed and before the service shows as live (crash recovery's
        catch-up); it may return a predicate of envelopes to skip as already processed."""
        for name in self.inputs:
            bus.subscribe(BY_NAME[name])
        flag = StopOnSignal()
        skip = prepare() if prepare is not None else None
        try:
            bus.declare_token(f"{bus.uav}/{self.name}")
            deadline = time.monotonic() + max_seconds
            forever = max_seconds == float("inf")  # services: no deadline, no clock read per message
            while not flag.is_set() and not (stop is not None and stop.is_set()):
                if forever:
                    wait = 0.1
                else:
                    left = deadline - time.monotonic()
                    if left <= 0:
                        break
                    wait = min(0.1, left)
                env = bus.recv(wait)
                if env is None:
                    if idle is not None:
                        idle()
                    continue
                if skip is not None and skip(env):
                    continue
                self.receive(bus, env)
        finally:
            flag.restore()
        return self.stats

    def receive(self, bus: Bus, env: Envelope) -> None:
        """One envelope: decode (malformed: log, count, drop), then the core."""
        self.stats.received += 1
        try:
            t, msg = decode_envelope(env)
        except DecodeFailure as e:
            self.stats.malformed += 1
            self.log(bus, "warning", f"malformed message dropped ({self.stats.malformed} so far): {e}")
            return
        self.handle(bus, t.name, msg)
