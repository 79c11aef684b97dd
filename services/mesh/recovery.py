"""Crash recovery by deterministic catch-up.

A service restarted by the launcher (after a crash or a `kill -9`) asks the recorder for the
history of the mesh, re-runs its pure core on its recorded inputs, in order, through the same
runner code, and so rebuilds exactly the state it had. What the core produces during catch-up
that the bus already carries (the service's own recorded outputs, counted per topic) is not
sent again; what it produces beyond that (answers to messages that arrived while it was down)
is published. Messages that reach the live loop and were already in the history are skipped.
At a normal start the history holds none of the service's inputs and nothing happens.
"""

from __future__ import annotations

import sys
from collections import Counter
from collections.abc import Callable
from typing import Any

import msgspec
from harpia.schemas.topics import BY_NAME
from harpia.services.mesh.bus import Envelope
from harpia.services.mesh.capture import CaptureBus

HISTORY_KEY = "harpia/{uav}/@recorder/history"
History = list[tuple[str, bytes]]


def encode_history(items: History) -> bytes:
    return msgspec.msgpack.encode(items)


def fetch_history(session: Any, uav: str, timeout: float = 3.0) -> History:
    """The recorder's history of this drone's keys ([] when no recorder answers)."""
    for reply in session.get(HISTORY_KEY.format(uav=uav), timeout=timeout):
        if reply.ok is not None:
            items = msgspec.msgpack.decode(reply.ok.payload.to_bytes(), type=list[tuple[str, bytes]])
            return items
    return []


def _src(payload: bytes) -> str:
    try:
        return str(msgspec.json.decode(payload, type=dict[str, Any]).get("src", ""))
    except (msgspec.DecodeError, msgspec.ValidationError):
        return ""


def catch_up(svc: Any, bus: Any, history: History) -> Callable[[Envelope], bool] | None:
    """Rebuild `svc`'s state from `history`; publish what the bus never saw. Returns the
    predicate of envelopes the live loop must skip (already processed), or None."""
    inputs = {BY_NAME[n].key(bus.uav) for n in svc.inputs}
    fed = [(k, p) for k, p in history if k in inputs]
    if not fed:
        return None
    already: Counter[str] = Counter()
    keys = {BY_NAME[n].key(bus.uav): n for n in BY_NAME}
    for k, p in history:
        if k in keys and _src(p) == svc.name:
            already[keys[k]] += 1
    cap = CaptureBus(uav=bus.uav)
    for k, p in fed:
        svc.receive(cap, Envelope(k, p))
    emitted: Counter[str] = Counter()
    sent = 0
    for name, payload in cap.published:
        emitted[name] += 1
        if emitted[name] > already[name]:
            bus.publish_raw(BY_NAME[name].key(bus.uav), payload)
            sent += 1
    print(
        f"[{svc.name}] recovered: {len(fed)} recorded inputs replayed, {sent} pending outputs published",
        file=sys.stderr,
        flush=True,
    )
    seen = {p for _, p in fed}
    return lambda env: env.payload in seen
