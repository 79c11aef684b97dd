"""Recorder benchmark: messages per second written to MCAP with zstd, and nothing dropped.

`python -m harpia.bench.recorder [--n N] [--repeat R] [--out docs/bench/recorder.md]`
(also `harpia bench recorder`). Side by side in one run, so that a machine shared with other work
gives comparable ratios:

1. the writer alone (pre-encoded 200 B payloads), zstd vs uncompressed chunks;
2. the recorder's loop state fed envelopes in-process (decode, derive Foxglove, write);
3. the whole recorder process behind a real router, fed over Zenoh by a publisher process:
   published vs written counts (nothing may be dropped), and the rate the recorder sustained
   (messages over the wall time from its first to its last received message).

Target: >= 50,000 msg/s of 200 B messages, never a dropped message.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from harpia.bench.report import header
from harpia.deploy import registry
from harpia.replay.reader import read_recording
from harpia.replay.recorder import Recorder
from harpia.replay.writer import RecordingWriter
from harpia.schemas import topics as reg
from harpia.schemas.mission import ActionFeedback
from harpia.schemas.telemetry import Telemetry
from harpia.schemas.topics import MISSION_DISPATCH, VEHICLE_TELEMETRY
from harpia.services.mesh.bus import Envelope
from harpia.services.mesh.outpaths import atomic_write_text, parse_check

TARGET = 50_000
SIZE = 200
KEY = reg.topic(MISSION_DISPATCH).key("uav1")
TEL_KEY = reg.topic(VEHICLE_TELEMETRY).key("uav1")


def feedback_payload(i: int, size: int = SIZE) -> bytes:
    """An ActionFeedback of exactly `size` bytes (the reason padded), seq and t increasing."""
    base = reg.encode(ActionFeedback(plan_id="p1", index=i % 50, status="succeeded", reason="", t=i * 0.01, seq=i))
    pad = size - len(base)
    if pad < 0:
        raise ValueError(f"message of {len(base)} B is already over {size} B")
    payload: bytes = reg.encode(
        ActionFeedback(plan_id="p1", index=i % 50, status="succeeded", reason="r" * pad, t=i * 0.01, seq=i)
    )
    return payload


def telemetry_payload(i: int) -> bytes:
    payload: bytes = reg.encode(
        Telemetry(lon=-50.35 + i * 1e-7, lat=-12.82, alt_m=30.0, battery_pct=90.0, t=i * 0.01, seq=i)
    )
    return payload


def _median_rate(fn: Callable[[], float], n: int, repeat: int) -> float:
    return statistics.median(n / fn() for _ in range(repeat))


def bench_writers(payloads: list[bytes], repeat: int) -> tuple[float, float, float]:
    """msg/s of RecordingWriter (zstd, 64 KiB chunks) with mcap's own chunk builder and with the
    packed one, run alternately (fair on a shared machine); and the file's size / payload bytes."""
    from harpia.replay import writer as writer_module

    size = 0

    def run(fast: bool) -> float:
        nonlocal size
        saved = writer_module.FAST_CHUNKS
        writer_module.FAST_CHUNKS = fast
        try:
            with tempfile.TemporaryDirectory() as d:
                path = os.path.join(d, "w.mcap")
                t0 = time.perf_counter()
                with RecordingWriter(path) as w:
                    for i, p in enumerate(payloads):
                        w.write_key(KEY, i * 10_000_000, p)
                dt = time.perf_counter() - t0
                size = os.path.getsize(path)
        finally:
            writer_module.FAST_CHUNKS = saved
        return dt

    stock, fast = [], []
    for _ in range(repeat):
        stock.append(len(payloads) / run(False))
        fast.append(len(payloads) / run(True))
    return statistics.median(stock), statistics.median(fast), size / sum(len(p) for p in payloads)


def bench_core(key: str, payloads: list[bytes], repeat: int) -> tuple[float, int]:
    written = 0

    def run() -> float:
        nonlocal written
        envs = [Envelope(key, p) for p in payloads]
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            with RecordingWriter(os.path.join(d, "c.mcap")) as w:
                rec = Recorder(w, None)
                for e in envs:
                    rec.on_envelope(e)
                written = rec.finish()
            return time.perf_counter() - t0

    return _median_rate(run, len(payloads), repeat), written


PUBLISHER = """
import sys, time, json
from harpia.services.mesh.zenoh_bus import ZenohBus
from harpia.bench.recorder import feedback_payload, telemetry_payload
ep, kind, n, rate = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
make = feedback_payload if kind == "feedback" else telemetry_payload
payloads = [make(i) for i in range(n)]
key = {"feedback": "harpia/uav1/mission/dispatch", "telemetry": "harpia/uav1/vehicle/telemetry"}[kind]
with ZenohBus(endpoint=ep) as bus:
    assert not bus.wait_for({"uav1/recorder"}, timeout=15.0), "recorder not live"
    t0 = time.perf_counter()
    if rate <= 0:  # a burst: as fast as the publisher can
        for p in payloads:
            bus.publish_raw(key, p)
    else:  # paced: batches of 1 ms worth of messages, on schedule
        step = max(1, int(rate / 1000))
        for i in range(0, n, step):
            ahead = t0 + i / rate - time.perf_counter()
            if ahead > 0:
                time.sleep(ahead)
            for p in payloads[i : i + step]:
                bus.publish_raw(key, p)
    dt = time.perf_counter() - t0
    time.sleep(0.5)  # let the last samples leave before the session closes
print(json.dumps({"published": n, "publish_s": dt}))
"""


def bench_process(kind: str, n: int, tmp: Path, rate: float = 0.0) -> dict[str, Any]:
    from harpia.testing import router, stop_process, wait_until

    out = tmp / f"proc-{kind}.mcap"
    with router(log=tmp / "router.log") as ep:
        rec = subprocess.Popen(
            [
                sys.executable,
                "-m",
                registry.get(registry.RECORDER).module,
                "--endpoint",
                ep,
                "--out",
                str(out),
                "--max-seconds",
                "300",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
        )
        try:
            pub = subprocess.run(
                [sys.executable, "-c", PUBLISHER, ep, kind, str(n), str(rate)],
                capture_output=True,
                timeout=300,
                check=True,
            )
            published = json.loads(pub.stdout)
            key = KEY if kind == "feedback" else TEL_KEY
            # Wait for the file to stop growing (the recorder completes a chunk every 0.2 s when
            # idle) rather than reading it while it grows: that would steal a core from the recorder.
            sizes = [-1]

            def settled() -> bool:
                size = out.stat().st_size if out.exists() else 0
                same = size == sizes[-1]
                sizes.append(size)
                return same

            wait_until(settled, 120.0, step=1.0)
            rec.send_signal(signal.SIGTERM)
            stdout, _ = rec.communicate(timeout=60)
        finally:
            stop_process(rec)
    summary = json.loads(stdout)
    on_key = read_recording(out).counts().get(key, 0)
    return {
        "kind": kind if rate <= 0 else f"{kind}, paced at {rate:,.0f}/s",
        "published": published["published"],
        "publish_rate": published["published"] / published["publish_s"],
        "received": summary["received"],
        "recorded_on_key": on_key,
        "written_total": summary["written"],
        "dropped": published["published"] - on_key,
        "recorder_rate": summary["received"] / max(summary["wall_receive_span_s"], 1e-9),
        "peak_backlog": summary["peak_backlog"],
    }


def report(res: dict[str, Any], args: argparse.Namespace) -> str:
    w, ws, ratio = res["writer_fast"], res["writer_stock"], res["zstd_ratio"]
    opts = {"--n": args.n, "--repeat": args.repeat, "--process-repeat": args.process_repeat}
    lines = [
        header("Recorder benchmark", ["python", "-m", "harpia.bench.recorder", *(f"{k}={v}" for k, v in opts.items())]),
        f"Load average {res['load'][0]:.1f} at the start, {res['load'][1]:.1f} at the end ({os.cpu_count()} cores: "
        "above that, other work was competing for the CPU). "
        "Analysis (hand-written, not regenerated): [recorder-analysis.md](recorder-analysis.md).",
        f"Messages: {SIZE} B JSON (ActionFeedback on `mission/dispatch`, no Foxglove channel derived) and "
        f"Telemetry (~{len(telemetry_payload(1))} B, one `/foxglove/location` derived per message). "
        "Chunks: zstd, 64 KiB, each flushed to the OS when complete.",
        "",
        f"Target: >= {TARGET:,} msg/s of {SIZE} B, no message dropped.",
        "",
        "## In-process (median of repeats)",
        "",
        "| what | msg/s | vs target |",
        "|---|---:|---:|",
        f"| RecordingWriter with mcap's own chunk builder, {SIZE} B | {ws:,.0f} | {ws / TARGET:.1f}x |",
        f"| RecordingWriter (packed message records), {SIZE} B | {w:,.0f} | {w / TARGET:.1f}x |",
        f"| Recorder loop (decode + write), {SIZE} B | {res['core_fb']:,.0f} | {res['core_fb'] / TARGET:.1f}x |",
        f"| Recorder loop (decode + LocationFix + write), telemetry | {res['core_tel']:,.0f} "
        f"| {res['core_tel'] / TARGET:.1f}x |",
        "",
        f"Packed records vs mcap's builder: {w / ws:.2f}x (same bytes: a unit test compares the files). "
        f"zstd file size / payload bytes: {ratio:.2f}.",
        "",
        "## Whole recorder process behind a router, fed over Zenoh by another process",
        "",
        "`recorder rate` = messages received / wall time from the recorder's first to its last received "
        "message; `dropped` = published - recorded on the key. The first row offers the target load "
        "exactly (paced publisher); the others are bursts as fast as one publisher process can go.",
        "",
        "| messages | published | publish msg/s | recorded | dropped | recorder msg/s | vs target | "
        "records written | peak inbox backlog |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for p in res["process"]:
        lines.append(
            f"| {p['kind']} | {p['published']:,} | {p['publish_rate']:,.0f} | {p['recorded_on_key']:,} | "
            f"{p['dropped']} | {p['recorder_rate']:,.0f} | {p['recorder_rate'] / TARGET:.1f}x | "
            f"{p['written_total']:,} | {p['peak_backlog']:,} |"
        )
    lines += [""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="harpia bench recorder")
    ap.add_argument("--n", type=int, default=200_000, help="messages per measurement")
    ap.add_argument("--repeat", type=int, default=5, help="repeats of the in-process measurements")
    ap.add_argument("--process-repeat", type=int, default=2, help="repeats of each burst over the mesh")
    ap.add_argument("--out", default="docs/bench/recorder.md")
    args = ap.parse_args(argv)
    parse_check(ap, args, files=["--out"])  # before the minutes of benchmark
    fb = [feedback_payload(i) for i in range(args.n)]
    tel = [telemetry_payload(i) for i in range(args.n)]
    res: dict[str, Any] = {"load": [os.getloadavg()[0], 0.0]}
    res["writer_stock"], res["writer_fast"], res["zstd_ratio"] = bench_writers(fb, args.repeat)
    res["core_fb"], _ = bench_core(KEY, fb, args.repeat)
    res["core_tel"], _ = bench_core(TEL_KEY, tel, args.repeat)
    print(json.dumps({k: v for k, v in res.items()}), file=sys.stderr)
    with tempfile.TemporaryDirectory() as d:
        res["process"] = [
            bench_process("feedback", args.n, Path(d), rate=TARGET),
            *(
                bench_process(kind, args.n, Path(d))
                for kind in ("feedback", "telemetry")
                for _ in range(args.process_repeat)
            ),
        ]
    print(json.dumps(res["process"]), file=sys.stderr)
    res["load"][1] = os.getloadavg()[0]
    text = report(res, args)
    atomic_write_text("--out", args.out, text)
    print(text)
    dropped = sum(p["dropped"] for p in res["process"])
    return 0 if dropped == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
