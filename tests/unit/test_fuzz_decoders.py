"""Fuzzing every bus decoder (issue 8 item 3): random bytes, random JSON values and mutated valid
messages never raise anything but msgspec's ValidationError/DecodeError, and a service fed
garbage counts it, logs it and goes on with the next valid message."""

from __future__ import annotations

import random
import sys
import threading
from pathlib import Path
from typing import Any

import msgspec
import pytest
from harpia.schemas import topics as reg
from harpia.schemas.mission import LogMessage
from harpia.schemas.telemetry import Telemetry
from harpia.services.mesh.memory import MemoryBus, MemoryHub
from harpia.services.mesh.runner import Service
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fixtures"))
from msgstrategies import minimal, strategy, struct_types

ALLOWED = (msgspec.ValidationError, msgspec.DecodeError)
TOPIC_NAMES = [t.name for t in reg.TOPICS]
FUZZ = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])

json_scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=False, allow_infinity=False),
    st.text(max_size=20),
)
json_values = st.recursive(
    json_scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=4)),
    max_leaves=20,
)


def _decode(name: str, payload: bytes) -> None:
    """Decode; the only acceptable failures are msgspec's. A success must be of the topic's type."""
    t = reg.topic(name)
    try:
        msg = reg.decode(t, payload)
    except ALLOWED:
        return
    assert isinstance(msg, tuple(s.cls for s in struct_types(t.type)))


@pytest.mark.parametrize("name", TOPIC_NAMES)
def test_random_bytes(name: str) -> None:
    @FUZZ
    @given(payload=st.binary(max_size=200))
    def check(payload: bytes) -> None:
        _decode(name, payload)

    check()


@pytest.mark.parametrize("name", TOPIC_NAMES)
def test_random_json_values(name: str) -> None:
    @FUZZ
    @given(value=json_values)
    def check(value: Any) -> None:
        _decode(name, msgspec.json.encode(value))

    check()


def _mutations(d: dict[str, Any], tags: list[str]) -> st.SearchStrategy[dict[str, Any]]:
    """A valid message's dict with one field replaced, removed or added, or its tag changed."""
    keys = sorted(d)

    def replace(k: str, v: Any) -> dict[str, Any]:
        return {**d, k: v}

    def remove(k: str) -> dict[str, Any]:
        return {x: y for x, y in d.items() if x != k}

    return st.one_of(
        st.builds(replace, st.sampled_from(keys), json_values),
        st.builds(remove, st.sampled_from(keys)),
        st.builds(lambda k, v: {**d, k: v}, st.text(max_size=8), json_values),
        st.builds(lambda tag: {**d, "type": tag}, st.sampled_from([*tags, "", "x"])),
    )


@pytest.mark.parametrize("name", TOPIC_NAMES)
def test_mutated_valid_messages(name: str) -> None:
    t = reg.topic(name)
    tags = [str(s.tag) for s in struct_types(t.type) if s.tag is not None]

    @FUZZ
    @given(data=st.data())
    def check(data: st.DataObject) -> None:
        msg = data.draw(strategy(t.type))
        d = msgspec.json.decode(reg.encode(msg))
        _decode(name, msgspec.json.encode(data.draw(_mutations(d, tags))))

    check()


@pytest.mark.parametrize("name", TOPIC_NAMES)
def test_damaged_bytes_of_valid_messages(name: str) -> None:
    t = reg.topic(name)

    @FUZZ
    @given(data=st.data())
    def check(data: st.DataObject) -> None:
        raw = bytearray(reg.encode(data.draw(strategy(t.type))))
        op = data.draw(st.sampled_from(["truncate", "flip", "insert"]))
        i = data.draw(st.integers(0, len(raw) - 1))
        if op == "truncate":
            del raw[i:]
        elif op == "flip":
            raw[i] ^= data.draw(st.integers(1, 255))
        else:
            raw[i:i] = data.draw(st.binary(min_size=1, max_size=8))
        _decode(name, bytes(raw))

    check()


@pytest.mark.parametrize(
    "payload",
    [
        b"",
        b"null",
        b"NaN",
        b'{"type": "telemetry", "lon": NaN}',
        b'{"type": "telemetry", "lon": 0, "lat": 0, "alt_m": 1e999, "battery_pct": 50}',
        b'{"type": "telemetry", "lon": 0, "lat": 0, "alt_m": 1, "battery_pct": ' + b"9" * 5000 + b"}",
        b'{"type": "telemetry", "lon": "\\ud800", "lat": 0}',
        b"\xff\xfe" + "{}".encode("utf-16-le"),
        b'{"type": "telemetry", "type": "vehicle_event"}',
        b"[" * 500 + b"]" * 500,
    ],
)
def test_hostile_payloads(payload: bytes) -> None:
    for name in TOPIC_NAMES:
        _decode(name, payload)


# Found by this file: msgspec raises RecursionError (not DecodeError) on deep nesting, which once
# stopped a service; schemas/topics.py decode() now turns it into msgspec.DecodeError.
DEEP = [
    b"[" * 100_000,
    b'{"type": "telemetry", "x": ' + b"[" * 5000 + b"]" * 5000 + b"}",
    b'{"type": "fly_route", "cmd_id": 1, "speed_mps": 1, "waypoints": [{"lon": 0, "lat": 0, "x": '
    + b"[" * 5000
    + b"]" * 5000
    + b"}]}",
]


@pytest.mark.parametrize("payload", DEEP[1:], ids=["unknown_field", "nested_unknown_field"])
def test_deeply_nested_payloads(payload: bytes) -> None:
    for name in TOPIC_NAMES:
        _decode(name, payload)


def test_deeply_nested_top_level_is_refused() -> None:
    for name in TOPIC_NAMES:
        _decode(name, DEEP[0])


# --- through a service ---


def _telemetry(i: int) -> Telemetry:
    return Telemetry(lon=-50.0, lat=-12.0, alt_m=30.0, battery_pct=float(100 - i), seq=i)


def _step(state: list[int], topic_name: str, msg: Any, now: float) -> tuple[list[int], list[Any]]:
    if msg.battery_pct == 13.0:
        raise RuntimeError("core bug on purpose")
    return [*state, msg.seq], []


def _service(hub: MemoryHub) -> tuple[Service[list[int]], MemoryBus, MemoryBus]:
    bus = MemoryBus(hub)
    logs = MemoryBus(hub)
    logs.subscribe(reg.topic("log"))
    svc: Service[list[int]] = Service(name="fuzzed", inputs=["vehicle/telemetry"], step=_step, state=[])
    bus.subscribe(reg.topic("vehicle/telemetry"))  # before anything is delivered to the inbox
    return svc, bus, logs


def _serve(svc: Service[list[int]], bus: MemoryBus) -> None:
    """Run the real loop until the inbox is empty (idle stops it), bounded by 10 s."""
    stop = threading.Event()
    svc.run(bus, max_seconds=10.0, idle=stop.set, stop=stop)


def _garbage(rng: random.Random, valid: bytes) -> bytes:
    """A malformed payload: truncated, a field of the wrong type or range, random bytes, wrong tag."""
    d = msgspec.json.decode(valid)
    kind = rng.randrange(5)
    if kind == 0:
        return valid[: rng.randrange(1, len(valid) - 1)]
    if kind == 1:
        d[rng.choice(["lon", "lat", "battery_pct", "alt_m"])] = rng.choice(["x", None, [], 1e6, -1e6, True])
    elif kind == 2:
        return rng.randbytes(rng.randrange(1, 64))
    elif kind == 3:
        d["type"] = rng.choice(["fly_route", "", "telemetry2", 7])
    else:
        del d[rng.choice(["lon", "lat", "battery_pct", "alt_m"])]
    return msgspec.json.encode(d)


def test_service_counts_logs_and_survives_malformed_messages(capsys: pytest.CaptureFixture[str]) -> None:
    hub = MemoryHub()
    svc, bus, logs = _service(hub)
    key = reg.topic("vehicle/telemetry").key("uav1")
    rng = random.Random(8)
    sent_valid: list[int] = []
    bad = 0
    for i in range(300):
        valid = reg.encode(_telemetry(i % 80))
        if rng.random() < 0.5:
            payload = _garbage(rng, valid)
            try:  # the oracle: what the registry decoder says of it
                reg.decode(reg.topic("vehicle/telemetry"), payload)
                sent_valid.append(i % 80)
            except ALLOWED:
                bad += 1
        else:
            payload = valid
            sent_valid.append(i % 80)
        hub.deliver(key, payload)
    _serve(svc, bus)
    assert bad > 100
    assert svc.stats.received == 300
    assert svc.stats.malformed == bad
    assert svc.state == sent_valid  # every valid message reached the core, in order
    warnings = [reg.decode(reg.topic("log"), e.payload) for e in logs.drain()]
    dropped = [w for w in warnings if isinstance(w, LogMessage) and "malformed message dropped" in w.text]
    assert len(dropped) == bad and all(w.level == "warning" and w.service == "fuzzed" for w in dropped)
    assert f"({bad} so far)" in dropped[-1].text
    assert "malformed message dropped" in capsys.readouterr().err


def test_service_survives_a_core_error_and_goes_on() -> None:
    hub = MemoryHub()
    svc, bus, logs = _service(hub)
    key = reg.topic("vehicle/telemetry").key("uav1")
    for i in [85, 87, 88]:  # battery 15, 13 (the core raises), 12
        hub.deliver(key, reg.encode(_telemetry(i)))
    _serve(svc, bus)
    assert svc.state == [85, 88]
    assert svc.stats.errors == 1 and svc.stats.malformed == 0
    texts = [reg.decode(reg.topic("log"), e.payload).text for e in logs.drain()]
    assert any("RuntimeError: core bug on purpose" in t for t in texts)


def test_service_survives_a_deeply_nested_message() -> None:
    hub = MemoryHub()
    svc, bus, _ = _service(hub)
    key = reg.topic("vehicle/telemetry").key("uav1")
    hub.deliver(key, DEEP[1])
    hub.deliver(key, reg.encode(_telemetry(1)))
    _serve(svc, bus)
    assert svc.stats.malformed == 1 and svc.state == [1]


def test_minimal_messages_of_every_arm_decode() -> None:
    # The oracle the fuzzers lean on: valid messages do decode (so "refused" means something).
    for t in reg.TOPICS:
        for arm in struct_types(t.type):
            assert reg.decode(t, reg.encode(minimal(arm))) == minimal(arm)
