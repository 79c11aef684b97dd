"""The Zenoh implementation of the Bus: client sessions to a router on explicit endpoints.

Multicast scouting is off, endpoints are explicit, connecting retries until a deadline, and the
session is always closed (a session left open with callback subscribers hangs the process at exit).
"""

from __future__ import annotations

import json
import queue
import time
from collections.abc import Callable
from typing import Any

import msgspec
import zenoh
from harpia.schemas import topics as reg
from harpia.schemas.errors import MeshError
from harpia.services.mesh.bus import Envelope

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
LIVELINESS_PREFIX = "harpia/@live"


def make_config(
    mode: str = "client",
    connect: list[str] | None = None,
    listen: list[str] | None = None,
    connect_timeout_ms: int = 5000,
    extra: dict[str, Any] | None = None,
) -> zenoh.Config:
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false" if mode == "client" else "true")
    if connect is not None:
        conf.insert_json5("connect/endpoints", json.dumps(connect))
        # Retry until the router answers or the deadline passes (default 0 fails at once).
        conf.insert_json5("connect/timeout_ms", json.dumps(connect_timeout_ms))
        conf.insert_json5("connect/exit_on_failure", "true")
        conf.insert_json5("connect/retry", '{"period_init_ms": 50, "period_max_ms": 500, "period_increase_factor": 2}')
    if listen is not None:
        conf.insert_json5("listen/endpoints", json.dumps(listen))
    # A frozen process shows as gone after 1 s instead of the default 10 s lease.
    conf.insert_json5("transport/link/tx/lease", "1000")
    for k, v in (extra or {}).items():
        conf.insert_json5(k, json.dumps(v))
    return conf


def open_session(conf: zenoh.Config, what: str) -> zenoh.Session:
    try:
        return zenoh.open(conf)
    except zenoh.ZError as e:
        raise MeshError(f"{what}: cannot open Zenoh session: {e}") from None


# zenoh's stubs declare undeclare() and Session.close() without annotations, so mypy --strict
# rejects every call; these typed wrappers keep the one ignore each in a single place.
def undeclare(entity: zenoh.Publisher | zenoh.Subscriber[Any] | zenoh.LivelinessToken) -> None:
    entity.undeclare()  # type: ignore[no-untyped-call]


def close_session(session: zenoh.Session) -> None:
    session.close()  # type: ignore[no-untyped-call]


class ZenohBus:
    def __init__(
        self,
        uav: str = "uav1",
        endpoint: str = DEFAULT_ENDPOINT,
        connect_timeout_ms: int = 5000,
        config: zenoh.Config | None = None,
    ) -> None:
        self.uav = uav
        self.endpoint = endpoint
        conf = config or make_config("client", [endpoint], connect_timeout_ms=connect_timeout_ms)
        self.session = open_session(conf, endpoint)
        # SimpleQueue (C): put() wakes the reader without a Python-level mutex hand-off, which
        # measurably shortens the callback-thread -> service-loop hop.
        self.inbox: queue.SimpleQueue[Envelope | zenoh.Sample] = queue.SimpleQueue()
        self._pubs: dict[str, zenoh.Publisher] = {}
        # topic name -> (key, publisher) on this bus's own drone: publish() is on every service's
        # hot path, and this spares it the key's f-string and a second lookup per message.
        self._own: dict[str, tuple[str, zenoh.Publisher]] = {}
        self._subs: list[zenoh.Subscriber[Any]] = []
        self._keys: set[str] = set()  # registry keys wanted, filtered from one subscriber per uav
        self._wild: set[str] = set()
        self._tokens: list[zenoh.LivelinessToken] = []
        self._closed = False

    def _on_sample(self, sample: zenoh.Sample) -> None:
        self.inbox.put(Envelope(str(sample.key_expr), sample.payload.to_bytes()))

    def _publisher(self, key: str, t: reg.Topic | None) -> zenoh.Publisher:
        p = self._pubs.get(key)
        if p is None:
            cc = zenoh.CongestionControl.BLOCK if t is None or t.congestion == "block" else zenoh.CongestionControl.DROP
            rel = zenoh.Reliability.RELIABLE if t is None or t.reliable else zenoh.Reliability.BEST_EFFORT
            p = self._pubs[key] = self.session.declare_publisher(key, congestion_control=cc, reliability=rel)
        return p

    def publish(self, topic: reg.Topic, msg: msgspec.Struct, uav: str | None = None) -> None:
        if not uav or uav == self.uav:  # as `uav or self.uav`: None and "" mean this bus's drone
            own = self._own.get(topic.name)
            if own is None:
                key = topic.key(self.uav)
                own = self._own[topic.name] = (key, self._publisher(key, topic))
            key, pub = own
        else:
            key = topic.key(uav)
            pub = self._publisher(key, topic)
        payload = reg.encode(msg)
        pub.put(payload)
        if key in self._keys:  # _deliver_own, inlined: this runs for every message published
            self.inbox.put(Envelope(key, payload))

    def publish_raw(self, key: str, payload: bytes) -> None:
        r = reg.split_key(key)
        self._publisher(key, r[1] if r else None).put(payload)
        self._deliver_own(key, payload)

    def _deliver_own(self, key: str, payload: bytes) -> None:
        # A bus reads its own publications on the keys it subscribed, as the MemoryBus does.
        if key in self._keys:
            self.inbox.put(Envelope(key, payload))

    def subscribe(self, topic: reg.Topic, uav: str | None = None) -> None:
        """Receive a registry topic. All topics of one drone come through ONE wildcard subscriber
        filtered by key: Zenoh keeps a publisher's order within a subscription, but callbacks of
        separate subscriptions run on separate threads and interleave (measured: 76 inversions in
        20,000 messages over two keys, 0 with one wildcard). The mission depends on seeing a
        command's last telemetry before its CommandDone."""
        u = uav or self.uav
        self._keys.add(topic.key(u))
        if u not in self._wild:
            self._wild.add(u)
            # Remote samples only: this bus's own publications are put into the inbox by publish()
            # itself; letting Zenoh loop them back costs a Zenoh-thread callback per message that
            # fights the service loop for the GIL (measured: 2-4x lower echo throughput). The
            # callback is the queue's own C `put` (no Python frame, the shortest GIL hold); recv()
            # filters by key on the loop thread.
            # zenoh-python's default (indirect) callback runs on a Python thread fed by Zenoh's
            # receive thread: one thread hand-off more than calling it directly (measured: ~5 us
            # of a ~135 us round trip). Kept on purpose: called directly, Zenoh's receive thread
            # would wait for the GIL (up to a 5 ms switch interval) whenever the service is busy
            # in Python, which stalls that session's network I/O, keep-alives included, in
            # exactly the CPU-starved cases (planning, a 16-drone fleet) where leases expire.
            remote = zenoh.Locality.REMOTE
            sub = self.session.declare_subscriber(f"harpia/{u}/**", self.inbox.put, allowed_origin=remote)
            self._subs.append(sub)

    def subscribe_raw(self, key_expr: str) -> None:
        self._subs.append(self.session.declare_subscriber(key_expr, self._on_sample))

    def recv(self, timeout: float) -> Envelope | None:
        deadline = time.monotonic() + timeout
        left = timeout
        while True:
            try:
                item = self.inbox.get(timeout=left) if left > 0 else self.inbox.get_nowait()
            except queue.Empty:
                return None
            if isinstance(item, Envelope):  # own publications, subscribe_raw: already envelopes
                return item
            key = str(item.key_expr)  # a Sample from a drone's wildcard: only the keys asked for
            if key in self._keys:
                return Envelope(key, item.payload.to_bytes())
            # Another topic of the drone, not asked for: wait on for the rest of the timeout (the
            # clock is read again on this path only, not for every message delivered).
            left = deadline - time.monotonic()

    def declare_token(self, name: str) -> None:
        self._tokens.append(self.session.liveliness().declare_token(f"{LIVELINESS_PREFIX}/{name}"))

    def live_services(self, timeout: float = 1.0) -> set[str]:
        """Names with a liveliness token on the mesh now."""
        out: set[str] = set()
        replies = self.session.liveliness().get(f"{LIVELINESS_PREFIX}/**", timeout=timeout)
        for r in replies:
            if r.ok is not None:
                out.add(str(r.ok.key_expr).removeprefix(LIVELINESS_PREFIX + "/"))
        return out

    def watch_liveliness(
        self, on_change: Callable[[str, bool], None], pattern: str = "**", history: bool = True
    ) -> None:
        """Call `on_change(name, alive)` for every token under `pattern` that appears (True) or
        goes (False); with `history`, the tokens already live are reported at once. The callback
        runs on a Zenoh thread; the subscriber is undeclared at close."""

        def cb(sample: zenoh.Sample) -> None:
            name = str(sample.key_expr).removeprefix(LIVELINESS_PREFIX + "/")
            on_change(name, sample.kind == zenoh.SampleKind.PUT)

        self._subs.append(
            self.session.liveliness().declare_subscriber(f"{LIVELINESS_PREFIX}/{pattern}", cb, history=history)
        )

    def wait_for(self, names: set[str], timeout: float) -> set[str]:
        """Wait until every name is live; returns those still missing at the deadline."""
        deadline = time.monotonic() + timeout
        missing = set(names)
        while missing and time.monotonic() < deadline:
            missing = names - self.live_services(timeout=0.5)
            if missing:
                time.sleep(0.02)
        return missing

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for tok in self._tokens:
            undeclare(tok)
        for s in self._subs:
            undeclare(s)
        for p in self._pubs.values():
            undeclare(p)
        close_session(self.session)

    def __enter__(self) -> ZenohBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
