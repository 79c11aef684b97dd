"""The MCAP writer of Harpia recordings: zstd chunks, small and flushed, explicit sim-time stamps.

One channel per Zenoh key, JSON payloads written as received, each channel with the Foxglove-ready
JSON Schema of its registry type. Chunks are kept small and every completed chunk reaches the OS at
once, so that a file cut by `kill -9` is readable up to its last complete chunk (`flush()` also
completes a chunk on demand: the recorder calls it on a wall-clock period). Timestamps are always
given by the caller (the message's simulated `t`), never taken from the wall clock.
"""

from __future__ import annotations

import json
import os
import struct
from collections.abc import Mapping
from importlib.metadata import PackageNotFoundError, version
from typing import IO, Any

from harpia.replay.environment import RECORD as ENV_RECORD
from harpia.replay.environment import environment
from harpia.schemas import topics as reg
from harpia.schemas.errors import InputError
from harpia.schemas.jsonschema import foxglove_schema
from mcap._chunk_builder import ChunkBuilder
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import Message, MessageIndex
from mcap.writer import CompressionType, Writer

PROFILE = ""  # no ROS profile: plain JSON channels
DEFAULT_CHUNK_BYTES = 64 * 1024
# Per-message record overhead inside a chunk (opcode, length, channel, sequence, two times) plus
# its message-index entry: used to estimate a chunk's size without asking the writer.
_RECORD_OVERHEAD = 1 + 8 + 2 + 4 + 8 + 8 + 16
MALFORMED_TOPIC = "/harpia/malformed"
MALFORMED_SCHEMA: dict[str, Any] = {
    "title": "harpia.Malformed",
    "type": "object",
    "properties": {
        "key": {"type": "string"},
        "reason": {"type": "string"},
        "payload": {"type": "string", "description": "the bytes received, as UTF-8 with replacement"},
        "size": {"type": "integer"},
    },
}


FAST_CHUNKS = True  # tests turn it off to compare with mcap's own chunk builder, byte for byte
_MESSAGE = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log time, publish time
_OP_MESSAGE = int(Opcode.MESSAGE)
_OP_MESSAGE_INDEX = int(Opcode.MESSAGE_INDEX)


class _FastMessageIndex(MessageIndex):
    """A chunk's message index packed in two struct calls instead of two per entry."""

    def write(self, stream: RecordBuilder) -> None:
        n = len(self.records)
        stream.write(struct.pack("<BQHI", _OP_MESSAGE_INDEX, 2 + 4 + 16 * n, self.channel_id, 16 * n))
        stream.write(struct.pack(f"<{2 * n}Q", *(v for pair in self.records for v in pair)))


class _FastChunkBuilder(ChunkBuilder):
    """mcap's chunk builder with the message record packed in one struct call. The stock one
    writes it field by field: the largest single cost per message in the recorder's profile
    (~40 %). The bytes are the same (a unit test compares whole files)."""

    def add_message(self, message: Message) -> None:
        t = message.log_time
        if self.num_messages == 0 or t < self.message_start_time:
            self.message_start_time = t
        if t > self.message_end_time:
            self.message_end_time = t
        index = self.message_indices.get(message.channel_id)
        if index is None:
            index = self.message_indices[message.channel_id] = _FastMessageIndex(message.channel_id, [])
        index.records.append((t, self.record_writer.count))
        self.num_messages += 1
        data = message.data
        self.record_writer.write(
            _MESSAGE.pack(_OP_MESSAGE, 22 + len(data), message.channel_id, message.sequence, t, message.publish_time)
        )
        self.record_writer.write(data)


def software_version() -> str:
    try:
        return version("harpia")
    except PackageNotFoundError:  # running from a tree that was never installed
        return "unknown"


def time_ns(t_s: float) -> int:
    """Simulated seconds -> MCAP nanoseconds (MCAP times are unsigned)."""
    return max(0, round(t_s * 1e9))


def registry_schema(t: reg.Topic) -> dict[str, Any]:
    out: dict[str, Any] = foxglove_schema(t.type, f"harpia.{t.name.replace('/', '.')}")
    return out


class RecordingWriter:
    """Writes one recording; use as a context manager or call `close()` (which finishes the file)."""

    def __init__(
        self,
        out: str | os.PathLike[str] | IO[bytes],
        chunk_bytes: int = DEFAULT_CHUNK_BYTES,
        library: str = "",
    ) -> None:
        if isinstance(out, str | os.PathLike):
            path = os.fspath(out)
            try:
                self._stream: IO[bytes] = open(path, "wb")  # noqa: SIM115 (closed in close())
            except OSError as e:
                raise InputError(f"{path}: cannot write the recording: {e.strerror}") from None
            self._owns = True
        else:
            self._stream = out
            self._owns = False
        self.chunk_bytes = chunk_bytes
        # The writer's own size trigger is disabled: this class decides where chunks end, so that
        # every chunk it completes is flushed to the OS at once.
        self._mcap = Writer(self._stream, chunk_size=1 << 40, compression=CompressionType.ZSTD)
        if FAST_CHUNKS and isinstance(getattr(self._mcap, "_Writer__chunk_builder", None), ChunkBuilder):
            # A private slot of mcap's Writer; if a future mcap renames it, the stock builder stays.
            self._mcap._Writer__chunk_builder = _FastChunkBuilder()  # type: ignore[attr-defined]
        self._mcap.start(PROFILE, library or f"harpia {software_version()}")
        self._stream.flush()
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._pending = 0
        self.counts: dict[str, int] = {}
        self.written = 0
        self._closed = False

    # channels ---------------------------------------------------------------------------------
    def add_channel(
        self, topic: str, schema_name: str, schema: Mapping[str, Any], metadata: Mapping[str, str] | None = None
    ) -> int:
        """Register a JSON channel with its JSON Schema (once per topic; returns its id)."""
        cid = self._channels.get(topic)
        if cid is not None:
            return cid
        sid = self._schemas.get(schema_name)
        if sid is None:
            data = json.dumps(schema, separators=(",", ":")).encode()
            sid = self._schemas[schema_name] = self._mcap.register_schema(schema_name, "jsonschema", data)
        cid = self._channels[topic] = self._mcap.register_channel(topic, "json", sid, dict(metadata or {}))
        self.counts.setdefault(topic, 0)
        return cid

    def channel_for_key(self, key: str) -> int:
        """The channel of a registry key `harpia/<uav>/<name>` (registered on first use)."""
        cid = self._channels.get(key)
        if cid is not None:
            return cid
        r = reg.split_key(key)
        if r is None:
            raise InputError(f"{key}: key outside the topic registry")
        uav, t = r
        schema = registry_schema(t)
        return self.add_channel(key, schema["title"], schema, {"uav": uav, "topic": t.name})

    # messages ---------------------------------------------------------------------------------
    def write(self, topic: str, log_time_ns: int, payload: bytes) -> None:
        """Write a payload on an already registered channel, stamped with sim time (ns)."""
        self._write(self._channels[topic], topic, log_time_ns, payload)

    def write_key(self, key: str, log_time_ns: int, payload: bytes) -> None:
        """Write the bytes received on a registry key as they are (no decode, no re-encode)."""
        cid = self._channels.get(key)
        if cid is None:
            cid = self.channel_for_key(key)
        self._write(cid, key, log_time_ns, payload)

    def _write(self, cid: int, topic: str, log_time_ns: int, payload: bytes) -> None:
        # sequence = write order (mod 2**32), so a reader can keep arrival order among equal times.
        self._mcap.add_message(cid, log_time_ns, payload, log_time_ns, self.written & 0xFFFFFFFF)
        self.written += 1
        self.counts[topic] += 1
        self._pending += len(payload) + len(topic) + _RECORD_OVERHEAD
        if self._pending >= self.chunk_bytes:
            self.flush()

    def write_malformed(self, key: str, log_time_ns: int, payload: bytes, reason: str) -> None:
        if MALFORMED_TOPIC not in self._channels:
            self.add_channel(MALFORMED_TOPIC, MALFORMED_SCHEMA["title"], MALFORMED_SCHEMA)
        doc = {"key": key, "reason": reason, "payload": payload.decode("utf-8", "replace"), "size": len(payload)}
        self.write(MALFORMED_TOPIC, log_time_ns, json.dumps(doc).encode())

    def metadata(self, name: str, data: Mapping[str, str]) -> None:
        self._mcap.add_metadata(name, {str(k): str(v) for k, v in data.items()})
        self._stream.flush()

    def flush(self) -> None:
        """Complete the chunk in progress (if any) and hand everything to the OS."""
        if self._pending:
            self._mcap.flush()  # type: ignore[no-untyped-call]
            self._pending = 0

    @property
    def pending(self) -> bool:
        return self._pending > 0

    def close(self) -> int:
        """Finish the file (summary, indexes, statistics); returns the number of messages written."""
        if not self._closed:
            self._closed = True
            self._mcap.finish()  # type: ignore[no-untyped-call]
            self._stream.flush()
            if self._owns:
                self._stream.close()
        return self.written

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def recording_metadata(
    *,
    uav: str,
    seed: int,
    map_name: str = "",
    map_geojson: Mapping[str, Any] | None = None,
    mission_json: str = "",
    mission_source: str = "",
    drone_json: str = "",
    health: float | None = None,
    extra: Mapping[str, str] | None = None,
) -> dict[str, dict[str, str]]:
    """The metadata records that make a recording self-describing (DESIGN.md §3).

    `harpia`: software version, uav, seed, health and the extra KEY=VALUE pairs; `environment`:
    Python, platform and the versions of the numeric libraries (replay/environment.py); `map`: the
    GeoJSON as written on disk; `mission`: the mission file's text; `drone`: the profile as JSON.
    """
    head = {"version": software_version(), "uav": uav, "seed": str(seed)}
    if health is not None:
        head["health"] = repr(health)
    for k, v in (extra or {}).items():
        if k in head:
            raise InputError(f"--meta {k}: reserved metadata key")
        head[k] = v
    out: dict[str, dict[str, str]] = {"harpia": head, ENV_RECORD: environment()}
    if map_geojson is not None:
        out["map"] = {"name": map_name, "geojson": json.dumps(map_geojson, separators=(",", ":"))}
    if mission_json:
        out["mission"] = {"source": mission_source, "json": mission_json}
    if drone_json:
        out["drone"] = {"json": drone_json}
    return out
