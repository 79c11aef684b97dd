"""The Bus hot path: decode_envelope's per-key cache and ZenohBus delivery over real Zenoh.

decode_envelope caches (topic, decoder) per key; these tests pin that the cache changes nothing
a caller can see (same messages, same failures) and stays bounded. ZenohBus runs two peer
sessions on 127.0.0.1: one wildcard subscriber per drone, delivered on Zenoh's receive thread,
must keep a publisher's order across keys, filter the keys not asked for, and deliver the bus's
own publications.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import msgspec
import pytest
from harpia.schemas import topics as reg
from harpia.schemas.mission import LogMessage
from harpia.schemas.vehicle import Arm, CommandAck
from harpia.services.mesh import bus as busmod
from harpia.services.mesh.bus import DecodeFailure, Envelope, decode_envelope
from harpia.services.mesh.zenoh_bus import ZenohBus, make_config
from harpia.testing import WAIT_S, endpoint, free_port, wait_routed

CMD = reg.topic("vehicle/command")
REPLY = reg.topic("vehicle/reply")
LOG = reg.topic("log")


def test_decode_envelope_matches_the_registry_decoder_on_every_call() -> None:
    payload = reg.encode(Arm(cmd_id=7))
    for _ in range(3):  # first call fills the cache, the others read it
        t, msg = decode_envelope(Envelope(CMD.key("uav3"), payload))
        assert t is CMD
        assert msg == reg.decode(CMD, payload)


def test_decode_envelope_failures_name_the_key() -> None:
    with pytest.raises(DecodeFailure, match="key outside the topic registry"):
        decode_envelope(Envelope("harpia/uav1/no/such/topic", b"{}"))
    with pytest.raises(DecodeFailure, match=r"harpia/uav1/vehicle/command: .*"):
        decode_envelope(Envelope(CMD.key("uav1"), b'{"type": "arm", "cmd_id": "x"}'))
    with pytest.raises(DecodeFailure, match="harpia/uav1/vehicle/command"):
        decode_envelope(Envelope(CMD.key("uav1"), b"\xff\xfe"))


def test_decode_envelope_survives_a_deeply_nested_payload() -> None:
    deep = b'{"type": "arm", "cmd_id": 1, "x": ' + b"[" * 100_000 + b"]" * 100_000 + b"}"
    try:
        decode_envelope(Envelope(CMD.key("uav1"), deep))
    except DecodeFailure as e:  # msgspec may also reject it itself: either way, no crash
        assert "harpia/uav1/vehicle/command" in str(e)


def test_the_route_cache_is_bounded(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(busmod, "_ROUTES", {})
    monkeypatch.setattr(busmod, "_ROUTES_MAX", 5)
    payload = reg.encode(Arm(cmd_id=1))
    for i in range(20):
        assert decode_envelope(Envelope(CMD.key(f"made-up-{i}"), payload))[1].cmd_id == 1
    assert len(busmod._ROUTES) == 5


# Tests on `pair` open real Zenoh sessions: integration tests (the decode tests above are unit ones).
@pytest.fixture
def pair() -> Iterator[tuple[ZenohBus, ZenohBus]]:
    ep = endpoint(free_port())
    with (
        ZenohBus(uav="uav1", config=make_config("peer", listen=[ep])) as a,
        ZenohBus(uav="uav1", config=make_config("peer", connect=[ep])) as b,
    ):
        yield a, b


def _drain(bus: ZenohBus, n: int, timeout: float = WAIT_S) -> list[msgspec.Struct]:
    out: list[msgspec.Struct] = []
    deadline = time.monotonic() + timeout
    while len(out) < n and time.monotonic() < deadline:
        env = bus.recv(0.2)
        if env is not None:
            out.append(decode_envelope(env)[1])
    return out


@pytest.mark.integration
def test_order_across_keys_is_kept_and_other_keys_are_filtered(pair: tuple[ZenohBus, ZenohBus]) -> None:
    a, b = pair
    b.subscribe(CMD)
    b.subscribe(REPLY)
    wait_routed(a, CMD.key("uav1"), "b's subscription reaching a")
    n = 2000
    for i in range(n):
        a.publish(CMD, Arm(cmd_id=i))
        a.publish(LOG, LogMessage(level="info", service="s", text=str(i)))  # not subscribed: filtered
        a.publish(REPLY, CommandAck(cmd_id=i, accepted=True))
    got = _drain(b, 2 * n)
    assert [(type(m).__name__, getattr(m, "cmd_id", None)) for m in got] == [
        (kind, i) for i in range(n) for kind in ("Arm", "CommandAck")
    ]
    assert b.recv(0.1) is None  # the log lines never came through


@pytest.mark.integration
def test_own_publications_are_delivered_once_and_timeouts_hold(pair: tuple[ZenohBus, ZenohBus]) -> None:
    a, _ = pair
    a.subscribe(REPLY)
    a.publish(REPLY, CommandAck(cmd_id=3, accepted=True))
    a.publish(LOG, LogMessage(level="info", service="s", text="not asked for"))
    env = a.recv(1.0)
    assert env is not None and env.key == REPLY.key("uav1")
    assert decode_envelope(env)[1] == CommandAck(cmd_id=3, accepted=True)
    t0 = time.monotonic()
    assert a.recv(0.2) is None  # no loop-back copy from Zenoh
    # recv waited out its timeout (a load can only lengthen that), and came back (bounded
    # generously: how soon is the mesh benchmark's business).
    assert 0.15 < time.monotonic() - t0 < WAIT_S
