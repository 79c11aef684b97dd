"""In-memory bus for unit tests of service cores: same semantics as the Zenoh one, no network."""

from __future__ import annotations

import fnmatch
import queue
from collections.abc import Iterable

import msgspec
from harpia.schemas import topics as reg
from harpia.services.mesh.bus import Envelope


def _matches(expr: str, key: str) -> bool:
    # Zenoh-style: `*` one chunk, `**` any number of chunks.
    if expr.endswith("/**"):
        return key == expr[:-3] or key.startswith(expr[:-2])
    return fnmatch.fnmatchcase(key, expr) and key.count("/") == expr.count("/")


class MemoryHub:
    """Connects MemoryBus instances in one process."""

    def __init__(self) -> None:
        self.buses: list[MemoryBus] = []
        self.tokens: set[str] = set()

    def deliver(self, key: str, payload: bytes) -> None:
        for b in self.buses:
            if any(_matches(e, key) for e in b.exprs):
                b.inbox.put(Envelope(key, payload))


class MemoryBus:
    def __init__(self, hub: MemoryHub, uav: str = "uav1") -> None:
        self.hub = hub
        self.uav = uav
        self.exprs: list[str] = []
        self.inbox: queue.Queue[Envelope] = queue.Queue()
        hub.buses.append(self)

    def publish(self, topic: reg.Topic, msg: msgspec.Struct, uav: str | None = None) -> None:
        self.hub.deliver(topic.key(uav or self.uav), reg.encode(msg))

    def publish_raw(self, key: str, payload: bytes) -> None:
        self.hub.deliver(key, payload)

    def subscribe(self, topic: reg.Topic, uav: str | None = None) -> None:
        self.exprs.append(topic.key(uav or self.uav))

    def subscribe_raw(self, key_expr: str) -> None:
        self.exprs.append(key_expr)

    def recv(self, timeout: float) -> Envelope | None:
        try:
            return self.inbox.get(timeout=timeout) if timeout > 0 else self.inbox.get_nowait()
        except queue.Empty:
            return None

    def drain(self) -> Iterable[Envelope]:
        while (e := self.recv(0)) is not None:
            yield e

    def declare_token(self, name: str) -> None:
        self.hub.tokens.add(name)

    def close(self) -> None:
        if self in self.hub.buses:
            self.hub.buses.remove(self)
