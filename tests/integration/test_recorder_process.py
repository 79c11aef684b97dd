"""The recorder as a real process behind a real router: every message sent is in the MCAP, the
file decodes with the `mcap` reader, SIGTERM finishes it, and after kill -9 it stays readable."""

from __future__ import annotations

import contextlib
import json
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from harpia.replay import foxglove as fx
from harpia.replay.reader import Recording, read_recording
from harpia.replay.writer import MALFORMED_TOPIC
from harpia.schemas import topics as reg
from harpia.schemas.base import GeoPoint
from harpia.schemas.mission import LogMessage
from harpia.schemas.paths import RouteReply
from harpia.schemas.telemetry import Telemetry
from harpia.services.mesh.zenoh_bus import ZenohBus
from harpia.testing import WAIT_S, router, stop_process, wait_until
from mcap.reader import make_reader

pytestmark = pytest.mark.integration

N = 1500
TEL = reg.topic("vehicle/telemetry")


@contextlib.contextmanager
def recorder(ep: str, out: Path, log: Path, *extra: str) -> Iterator[subprocess.Popen[bytes]]:
    args = [
        sys.executable,
        "-m",
        "harpia.replay.recorder",
        "--uav",
        "uav1",
        "--endpoint",
        ep,
        "--out",
        str(out),
        "--map",
        "farm",
        "--seed",
        "11",
        "--meta",
        "run=integration",
        "--max-seconds",
        "60",
        *extra,
    ]
    with open(log, "ab") as err:
        p = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=err)
        try:
            yield p
        finally:
            stop_process(p)
            if p.stdout is not None:
                p.stdout.close()


def publish_mission_traffic(bus: ZenohBus) -> list[bytes]:
    """N telemetry messages, a log line, a route and a malformed payload; returns what was sent
    on the telemetry key, in order."""
    sent = []
    for i in range(N):
        m = Telemetry(lon=-50.35 + i * 1e-5, lat=-12.82, alt_m=30.0, battery_pct=100 - i * 0.01, t=i * 0.1, seq=i)
        payload = reg.encode(m)
        bus.publish_raw(TEL.key("uav1"), payload)
        sent.append(payload)
    bus.publish(reg.topic("log"), LogMessage(level="info", service="test", text="hello", t=1.0))
    wp = [GeoPoint(lon=-50.35, lat=-12.82), GeoPoint(lon=-50.34, lat=-12.81)]
    bus.publish(reg.topic("paths/reply"), RouteReply(req_id=1, ok=True, planner="visgraph", waypoints=wp, t=2.0))
    bus.publish_raw("harpia/uav1/log", b'{"type": "log", "level": "shouting"}')
    return sent


def wait_recorded(out: Path, n: int, timeout: float = WAIT_S) -> Recording | None:
    """Poll the file being written (periodic chunk flushes) until it holds n telemetry messages."""
    last: list[Recording] = []

    def enough() -> bool:
        try:
            rec = read_recording(out)
        except Exception:
            return False
        last[:] = [rec]
        return len(rec.on_key(TEL.key("uav1"))) >= n and len(rec.on_key(MALFORMED_TOPIC)) >= 1

    return last[0] if wait_until(enough, timeout, step=0.1) else None


@contextlib.contextmanager
def start_and_publish(ep: str, out: Path, log: Path) -> Iterator[tuple[subprocess.Popen[bytes], list[bytes]]]:
    with recorder(ep, out, log) as p, ZenohBus(endpoint=ep) as bus:
        assert not bus.wait_for({"uav1/recorder"}, timeout=WAIT_S), log.read_text()
        sent = publish_mission_traffic(bus)
        yield p, sent


def check_contents(rec: Recording, sent: list[bytes]) -> None:
    tel = rec.on_key(TEL.key("uav1"))
    assert [m.payload for m in tel] == sent  # every message, bytes as sent, in order
    assert len(rec.on_key(fx.LOCATION)) == N
    assert len(rec.on_key(fx.MAP)) == 1 and len(rec.on_key(fx.ROUTE)) == 1
    assert len(rec.on_key("harpia/uav1/log")) == 1 and len(rec.on_key(fx.LOG)) == 1
    (bad,) = rec.on_key(MALFORMED_TOPIC)
    assert bad.message["key"] == "harpia/uav1/log" and "shouting" in bad.message["payload"]
    assert rec.metadata["harpia"]["seed"] == "11" and rec.metadata["harpia"]["run"] == "integration"
    assert rec.metadata["map"]["name"] and json.loads(rec.metadata["drone"]["json"])["cruise_speed_mps"] == 3.5


def test_sigterm_finishes_a_file_holding_every_message(tmp_path: Path) -> None:
    out = tmp_path / "rec.mcap"
    with router(log=tmp_path / "router.log") as ep, start_and_publish(ep, out, tmp_path / "rec.log") as (p, sent):
        assert wait_recorded(out, N) is not None, (tmp_path / "rec.log").read_text()
        p.send_signal(signal.SIGTERM)
        stdout, _ = p.communicate(timeout=WAIT_S)
        assert p.returncode == 0, (tmp_path / "rec.log").read_text()
    summary = json.loads(stdout)
    assert summary["malformed"] == 1 and summary["received"] == N + 3
    assert "wrote" in (tmp_path / "rec.log").read_text()
    rec = read_recording(out)
    assert rec.complete
    check_contents(rec, sent)
    assert summary["written"] == len(rec.messages)
    # The official reader agrees, and the summary's statistics count every message.
    with open(out, "rb") as f:
        reader = make_reader(f)
        stats = reader.get_summary().statistics  # type: ignore[union-attr]
        assert stats is not None and stats.message_count == len(rec.messages)
        n_tel = sum(1 for _ in reader.iter_messages(topics=[TEL.key("uav1")]))
        assert n_tel == N
        decoded = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=[fx.LOCATION])]
        assert decoded[-1]["longitude"] == pytest.approx(-50.35 + (N - 1) * 1e-5)


def test_after_kill_9_the_file_is_readable_up_to_the_last_complete_chunk(tmp_path: Path) -> None:
    out = tmp_path / "rec.mcap"
    with router(log=tmp_path / "router.log") as ep, start_and_publish(ep, out, tmp_path / "rec.log") as (p, sent):
        # The recorder completes a chunk at least every 0.2 s: the file catches up on its own.
        assert wait_recorded(out, N) is not None, (tmp_path / "rec.log").read_text()
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=WAIT_S)  # the event: it died (how fast a SIGKILL lands is the kernel's)
    rec = read_recording(out)
    assert not rec.complete
    check_contents(rec, sent)
    assert len(rec.on_key(fx.TRACK)) >= 1  # republished every 30 s of sim time while running


def test_kill_9_in_the_middle_of_a_burst_leaves_a_clean_prefix(tmp_path: Path) -> None:
    out = tmp_path / "rec.mcap"
    burst = 20_000
    with (
        router(log=tmp_path / "router.log") as ep,
        recorder(ep, out, tmp_path / "rec.log") as p,
        ZenohBus(endpoint=ep) as bus,
    ):
        assert not bus.wait_for({"uav1/recorder"}, timeout=WAIT_S), (tmp_path / "rec.log").read_text()
        sent = []
        for i in range(burst):
            payload = reg.encode(Telemetry(lon=-50.35, lat=-12.82, alt_m=30.0, battery_pct=50.0, t=i * 0.01, seq=i))
            bus.publish_raw(TEL.key("uav1"), payload)
            sent.append(payload)

        def some() -> bool:
            try:
                return len(read_recording(out).on_key(TEL.key("uav1"))) > 0
            except Exception:
                return False

        assert wait_until(some, WAIT_S, step=0.05), "nothing of the burst reached the file"
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=WAIT_S)
    rec = read_recording(out)
    assert not rec.complete
    got = [m.payload for m in rec.on_key(TEL.key("uav1"))]
    # Whatever made it to disk is exactly the first k messages: no gap, no torn message.
    assert 0 < len(got) <= burst and got == sent[: len(got)]
