"""The recorder service: every recorded registry topic of one drone, written to one MCAP file.

`python -m harpia.replay.recorder --uav U --endpoint E --out FILE.mcap [--map M] [--mission F]
[--drone P] [--seed N] [--meta KEY=VALUE ...] [--meta-record NAME=FILE.json ...]`

Payloads are written as received (bytes, never re-encoded); each is also decoded once, to read
its sim time `t` (the log time) and to derive Foxglove's channels. A payload that does not decode
goes to `/harpia/malformed` with its key and the reason, and is counted. One FIFO loop does all
of it, so the file holds messages in arrival order. Completed chunks reach the OS at once and a
chunk in progress is completed every FLUSH_PERIOD_S of wall time, so that after `kill -9` the file
is readable up to its last complete chunk; SIGTERM/SIGINT finish the file and print the counts.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import msgspec
from harpia.replay import foxglove as fx
from harpia.replay.writer import RecordingWriter, recording_metadata, time_ns
from harpia.schemas import topics as reg
from harpia.schemas.drone import load_profile
from harpia.schemas.errors import InputError
from harpia.schemas.geo import resolve_map
from harpia.services.mesh.argparsing import ArgParser, guarded, print_json
from harpia.services.mesh.bus import Bus, Envelope
from harpia.services.mesh.shell import common_parser, open_bus
from harpia.services.mesh.signals import StopOnSignal

FLUSH_PERIOD_S = 0.2  # wall clock: bounds what a kill -9 can lose, not part of any payload
SERVICE = "recorder"
BATCH = 2000  # envelopes handled between two looks at the clock


@dataclass
class RecorderStats:
    received: int = 0
    malformed: int = 0
    derived: int = 0
    # Wall clock, for the benchmark only (never in a recorded payload).
    wall_first: float = 0.0
    wall_last: float = 0.0
    peak_backlog: int = 0  # the most envelopes seen waiting in the inbox at once

    def summary(self, w: RecordingWriter, out: str) -> dict[str, Any]:
        return {
            "out": out,
            "written": w.written,
            "received": self.received,
            "malformed": self.malformed,
            "derived": self.derived,
            "wall_receive_span_s": round(self.wall_last - self.wall_first, 6),
            "peak_backlog": self.peak_backlog,
            "channels": dict(sorted(w.counts.items())),
        }


class Recorder:
    """The loop's state: the writer, the Foxglove deriver and the counts. No Zenoh in here, so
    that the bench and tests can feed it envelopes directly."""

    def __init__(self, writer: RecordingWriter, map_geojson: Any | None = None) -> None:
        self.w = writer
        self.fox = fx.FoxgloveDeriver()
        self.stats = RecorderStats()
        self.last_ns = 0
        # Every registry message in arrival order (also those of an earlier part of this
        # recording): a restarted service rebuilds its state from it (services/mesh/recovery.py).
        self.history: list[tuple[str, bytes]] = []
        self.seen: dict[str, int] = {}
        for name, sname in fx.SCHEMA_OF.items():
            writer.add_channel(name, sname, fx.schema(sname))
        self._derived(self.fox.start(map_geojson, 0))

    def _derived(self, out: fx.Out) -> None:
        for topic, t_ns, payload in out:
            self.w.write(topic, t_ns, payload)
        self.stats.derived += len(out)

    def on_envelope(self, env: Envelope) -> None:
        self.stats.received += 1
        r = reg.split_key(env.key)
        if r is None:  # not subscribed to such keys; kept anyway rather than lost
            self._malformed(env, "key outside the topic registry")
            return
        try:
            msg = reg.decode(r[1], env.payload)
        except (msgspec.ValidationError, msgspec.DecodeError) as e:
            self._malformed(env, str(e))
            return
        t_ns = time_ns(float(msg.t))
        self.last_ns = max(self.last_ns, t_ns)
        self.w.write_key(env.key, t_ns, env.payload)
        self.remember(env.key, env.payload)
        self._derived(self.fox.on_message(msg, t_ns))

    def remember(self, key: str, payload: bytes) -> None:
        self.history.append((key, payload))
        self.seen[key] = self.seen.get(key, 0) + 1

    def _malformed(self, env: Envelope, reason: str) -> None:
        self.stats.malformed += 1
        # No trustworthy `t` in a bad payload: stamp it with the latest sim time seen.
        self.w.write_malformed(env.key, self.last_ns, env.payload, reason)

    def finish(self) -> int:
        self._derived(self.fox.finish())
        return int(self.w.close())


def _parse_meta(items: Sequence[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for it in items:
        k, sep, v = it.partition("=")
        if not sep or not k.strip():
            raise InputError(f"--meta {it!r}: expected KEY=VALUE")
        out[k.strip()] = v
    return out


def _parse_records(items: Sequence[str]) -> dict[str, dict[str, str]]:
    """`NAME=FILE.json` or `NAME={...}`: a whole metadata record from a JSON object of strings
    (e.g. `harpia.services`: the command line of every service process, for the replay check)."""
    import json

    out: dict[str, dict[str, str]] = {}
    for it in items:
        name, sep, value = it.partition("=")
        if not sep or not name.strip():
            raise InputError(f"--meta-record {it!r}: expected NAME=FILE.json or NAME={{JSON object}}")
        where = f"--meta-record {name.strip()}"
        try:
            if value.lstrip().startswith("{"):
                doc = json.loads(value)
            else:
                where = f"--meta-record {value}"
                with open(value, encoding="utf-8") as f:
                    doc = json.load(f)
        except (OSError, ValueError) as e:
            raise InputError(f"{where}: {e}") from None
        if not isinstance(doc, dict) or not all(isinstance(v, str) for v in doc.values()):
            raise InputError(f"{where}: expected a JSON object of strings")
        out[name.strip()] = {str(k): v for k, v in doc.items()}
    return out


def build_metadata(args: argparse.Namespace) -> tuple[dict[str, dict[str, str]], Any]:
    """Validate the map, drone and mission options; return the metadata records and the map."""
    from harpia.schemas.missionfile import load_mission

    fmap = resolve_map(args.map)
    profile = load_profile(args.drone)
    mission_json = ""
    if args.mission:
        load_mission(args.mission, fmap, profile)  # validates; the file's text is what we keep
        with open(args.mission, encoding="utf-8") as f:
            mission_json = f.read()
    meta = recording_metadata(
        uav=args.uav,
        seed=args.seed,
        map_name=fmap.name,
        map_geojson=fmap.geojson,
        mission_json=mission_json,
        mission_source=args.mission or "",
        drone_json=msgspec.json.encode(profile).decode(),
        health=args.health,
        extra=_parse_meta(args.meta),
    )
    for name, rec in _parse_records(args.meta_record).items():
        if name in meta:
            raise InputError(f"--meta-record {name}: reserved metadata record")
        meta[name] = rec
    return meta, fmap.geojson


COUNTS_KEY = "harpia/{uav}/@recorder/counts"


def _declare_counts(bus: Bus, rec: Recorder, uav: str) -> Any:
    """Queryables answering how many messages were recorded per key (so that `harpia run` can
    wait until the mission's summary is in the file before it stops the recorder) and the whole
    history (crash recovery of the other services)."""
    session = getattr(bus, "session", None)
    if session is None:
        return None
    from harpia.services.mesh.recovery import HISTORY_KEY, encode_history

    key, hkey = COUNTS_KEY.format(uav=uav), HISTORY_KEY.format(uav=uav)

    def counts(query: Any) -> None:
        query.reply(key, msgspec.json.encode(dict(rec.seen)))

    def history(query: Any) -> None:
        query.reply(hkey, encode_history(list(rec.history)))

    return [session.declare_queryable(key, counts), session.declare_queryable(hkey, history)]


def record(bus: Bus, rec: Recorder, uav: str, max_seconds: float = float("inf")) -> None:
    """Subscribe, declare liveliness, and run the FIFO loop until a signal or the deadline."""
    for t in reg.TOPICS:
        if t.recorded:
            bus.subscribe(t, uav)  # one ordered wildcard subscriber, filtered by key
    # Not restored after the loop: a second signal while the file is being finished must not
    # cut it short.
    stop = StopOnSignal()
    counts_q = _declare_counts(bus, rec, uav)
    bus.declare_token(f"{uav}/{SERVICE}")
    inbox = getattr(bus, "inbox", None)  # ZenohBus's queue: its depth shows how far behind we run
    st = rec.stats
    deadline = time.monotonic() + max_seconds
    next_flush = time.monotonic() + FLUSH_PERIOD_S
    while not stop.is_set():
        now = time.monotonic()
        if now >= deadline:
            break
        if now >= next_flush:
            rec.w.flush()
            next_flush = now + FLUSH_PERIOD_S
        env = bus.recv(min(0.05, FLUSH_PERIOD_S))
        if env is None:
            continue
        if st.received == 0:
            st.wall_first = time.monotonic()
        if inbox is not None:
            st.peak_backlog = max(st.peak_backlog, inbox.qsize())
        # A bounded batch without waiting, then back to the clock checks above.
        for _ in range(BATCH):
            rec.on_envelope(env)
            env = bus.recv(0)
            if env is None:
                break
        else:
            if env is not None:
                rec.on_envelope(env)
        st.wall_last = time.monotonic()
    for q in counts_q or []:
        q.undeclare()
    # Keep what already arrived: drain the inbox before finishing the file.
    env = bus.recv(0)
    while env is not None:
        rec.on_envelope(env)
        env = bus.recv(0)


def continue_after_restart(out: str) -> tuple[list[tuple[str, bytes]], str]:
    """An existing --out means this recorder was restarted (`harpia run` removes a stale file
    before it starts the mesh): keep what the earlier parts hold as history and write the next
    part, `<name>.1.mcap`, `<name>.2.mcap`, ... so that no part is overwritten."""
    from harpia.replay.reader import read_recording

    if not os.path.exists(out):
        return [], out
    stem = out[: -len(".mcap")] if out.endswith(".mcap") else out
    parts = [out]
    n = 1
    while os.path.exists(f"{stem}.{n}.mcap"):
        parts.append(f"{stem}.{n}.mcap")
        n += 1
    history: list[tuple[str, bytes]] = []
    for part in parts:
        try:
            rec = read_recording(part)
        except InputError:
            continue  # an empty or unreadable part holds nothing to keep
        history.extend((m.key, bytes(m.payload)) for m in sorted(rec.messages, key=lambda m: m.index) if m.topic)
    return history, f"{stem}.{n}.mcap"


def default_out(uav: str) -> str:
    # Wall-clock date in a file name only: nothing recorded depends on it.
    return os.path.join("recordings", f"{uav}-{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())}.mcap")


def parser(prog: str = "harpia-recorder") -> ArgParser:
    ap = common_parser(prog)
    ap.add_argument(
        "--out", default="", help="the MCAP file to write (default: recordings/<uav>-<UTC date and time>.mcap)"
    )
    ap.add_argument("--mission", default="", help="mission file, recorded as metadata")
    ap.add_argument("--meta", action="append", default=[], metavar="KEY=VALUE", help="extra metadata")
    ap.add_argument(
        "--meta-record", action="append", default=[], metavar="NAME=FILE.json", help="a whole metadata record"
    )
    return ap


def main(argv: Sequence[str] | None = None, prog: str = "harpia-recorder") -> int:
    args = parser(prog).parse_args(argv)

    def body() -> int:

        if not 0.0 < args.health <= 1.0:
            raise InputError(f"--health {args.health}: must be in (0, 1]")
        meta, geojson = build_metadata(args)
        out = args.out or default_out(args.uav)
        parent = os.path.dirname(out)
        if parent:
            try:
                os.makedirs(parent, exist_ok=True)
            except OSError as e:
                raise InputError(f"--out {out}: cannot create {parent}: {e.strerror}") from None
        earlier, out = continue_after_restart(out)
        print(f"{prog}: recording harpia/{args.uav}/** to {out}", file=sys.stderr, flush=True)
        with RecordingWriter(out) as w:
            for name, data in meta.items():
                w.metadata(name, data)
            rec = Recorder(w, geojson)
            for key, payload in earlier:
                rec.remember(key, payload)
            try:
                with open_bus(args) as bus:  # plain loopback client, or --zenoh-config (secure)
                    record(bus, rec, args.uav, args.max_seconds)
            finally:
                rec.finish()
        print_json(rec.stats.summary(w, out))
        print(f"{prog}: wrote {w.written} messages to {out} ({rec.stats.malformed} malformed)", file=sys.stderr)
        return 0

    return int(guarded(prog, body))


if __name__ == "__main__":
    from harpia.services.mesh.shell import exit_fast

    exit_fast(main())
