"""The Bus protocol every service shell stands on, and the envelope it delivers.

Three implementations: Zenoh (production, integration tests), in-memory (unit tests of cores)
and replay (feeds a recording). Messages reach a service through one FIFO inbox, read by one
loop: processing is single-threaded and in arrival order, which keeps cores deterministic.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, Protocol

import msgspec
from harpia.schemas import topics as reg
from harpia.schemas.errors import InputError
from harpia.schemas.topics import Topic


@dataclass(frozen=True)
class Envelope:
    key: str
    payload: bytes

    def route(self) -> tuple[str, Topic] | None:
        return reg.split_key(self.key)


class Bus(Protocol):
    uav: str

    def publish(self, topic: Topic, msg: msgspec.Struct, uav: str | None = None) -> None: ...

    def publish_raw(self, key: str, payload: bytes) -> None: ...

    def subscribe(self, topic: Topic, uav: str | None = None) -> None: ...

    def subscribe_raw(self, key_expr: str) -> None: ...

    def recv(self, timeout: float) -> Envelope | None: ...

    def declare_token(self, name: str) -> None: ...

    def close(self) -> None: ...


class DecodeFailure(InputError):
    """A payload that does not decode to its topic's type; the message names key and path.

    Bad input like any other (exit 2 where it reaches a command), from a peer or a recording
    rather than the user; a service's loop catches it first, counts the message and drops it."""


# key -> (topic, its decoder). Every received message is decoded here: splitting its key and
# looking up the decoder once per key instead of once per message is ~0.6 µs of the ~2 µs this
# function costs for a command (profiled on the mesh benchmark's echo). Keys carry the drone id,
# so the cache is bounded: a stream of made-up ids cannot grow it without limit (past the bound,
# keys are still decoded, only not cached).
_ROUTES: dict[str, tuple[Topic, msgspec.json.Decoder[Any]]] = {}
_ROUTES_MAX = 4096


def _route(key: str) -> tuple[Topic, msgspec.json.Decoder[Any]] | None:
    r = _ROUTES.get(key)
    if r is None:
        split = reg.split_key(key)
        if split is None:
            return None
        r = (split[1], reg.decoder(split[1]))
        if len(_ROUTES) < _ROUTES_MAX:
            _ROUTES[key] = r
    return r


def decode_envelope(env: Envelope) -> tuple[Topic, Any]:
    """The envelope's topic and its decoded, validated message; DecodeFailure for a key outside
    the registry or a payload that does not decode (the same checks as `reg.decode`)."""
    r = _route(env.key)
    if r is None:
        raise DecodeFailure(f"{env.key}: key outside the topic registry")
    t, dec = r
    try:
        return t, dec.decode(env.payload)
    except (msgspec.ValidationError, msgspec.DecodeError) as e:
        raise DecodeFailure(f"{env.key}: {e}") from None
    except RecursionError:
        # As reg.decode: msgspec recurses into unknown nested fields; a hostile payload must
        # not stop a service.
        raise DecodeFailure(f"{env.key}: {t.name}: JSON nested too deeply") from None


def receive_until(bus: Bus, timeout: float, poll: float = 0.1) -> Iterator[Any]:
    """Decoded registry messages from the bus until `timeout` seconds pass (for command-line
    clients waiting for an answer); keys outside the registry and malformed payloads are skipped."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        env = bus.recv(poll)
        if env is None:
            continue
        try:
            yield decode_envelope(env)[1]
        except DecodeFailure:
            continue
