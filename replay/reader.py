"""Read a recording back: metadata, channels and every message in sim-time order, typed on demand.

The file is read sequentially, record by record (chunks decompressed and CRC-checked), so the same
code reads a finished file and one cut by `kill -9`: a truncated file yields every message of its
complete chunks and `complete` is False. Messages come sorted by log time; equal times keep the
order they were written in (the recorder's arrival order), which replay relies on.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import msgspec
from harpia.schemas import topics as reg
from harpia.schemas.errors import InputError
from harpia.services.mesh.bus import DecodeFailure
from mcap.exceptions import McapError
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

MAGIC = b"\x89MCAP0\r\n"
# Failures that mean "the file ends (or is damaged) here": everything before it is kept.
_TRUNCATION = (McapError, EOFError, struct.error, ValueError, zlib.error, KeyError, IndexError)


@dataclass(frozen=True)
class ChannelInfo:
    id: int
    topic: str
    message_encoding: str
    schema_name: str
    schema_encoding: str
    schema: bytes
    metadata: dict[str, str]


@dataclass(frozen=True)
class Recorded:
    """One recorded message: the bytes as received on `key`, stamped with sim time."""

    key: str  # the channel's topic: a Zenoh key, or a non-registry channel such as /foxglove/log
    topic: str  # the registry topic name ("vehicle/telemetry"), "" for non-registry channels
    uav: str  # "" for non-registry channels
    log_time_ns: int
    payload: bytes
    index: int  # position in the file (write order)

    @property
    def t(self) -> float:
        return self.log_time_ns / 1e9

    @cached_property
    def message(self) -> Any:
        """The typed message (registry decoder); plain JSON for non-registry channels.
        Raises DecodeFailure naming key and path when the payload does not decode."""
        try:
            if self.topic:
                return reg.decode(reg.topic(self.topic), self.payload)
            return msgspec.json.decode(self.payload)
        except (msgspec.ValidationError, msgspec.DecodeError) as e:
            raise DecodeFailure(f"{self.key}: {e}") from None


@dataclass
class Recording:
    path: str
    metadata: dict[str, dict[str, str]]
    messages: list[Recorded]
    complete: bool
    channels: dict[str, ChannelInfo] = field(default_factory=dict)
    truncation: str = ""  # why reading stopped early ("" when complete)

    def select(self, topics: Iterable[str], uav: str | None = None) -> Iterator[Recorded]:
        """Messages of the given registry topic names (optionally one uav), in recorded order."""
        wanted = set(topics)
        for r in self.messages:
            if r.topic in wanted and (uav is None or r.uav == uav):
                yield r

    def on_key(self, key: str) -> list[Recorded]:
        """Messages of one channel (a Zenoh key or e.g. "/foxglove/location"), in order."""
        return [r for r in self.messages if r.key == key]

    def counts(self) -> dict[str, int]:
        out: dict[str, int] = {k: 0 for k in self.channels}
        for r in self.messages:
            out[r.key] = out.get(r.key, 0) + 1
        return out

    def uavs(self) -> list[str]:
        return sorted({r.uav for r in self.messages if r.uav})


def _check_path(p: str) -> None:
    if not os.path.exists(p):
        raise InputError(f"{p}: no such file")
    if os.path.isdir(p):
        raise InputError(f"{p}: is a directory, not a recording")
    with open(p, "rb") as f:
        head = f.read(len(MAGIC))
    if head != MAGIC:
        raise InputError(f"{p}: not an MCAP file" if head else f"{p}: empty file, not a recording")


def read_recording(path: str | os.PathLike[str]) -> Recording:
    """Read a whole recording. Bad files (missing, not MCAP) raise InputError; a truncated one
    gives what its complete chunks hold, with `complete=False`."""
    p = os.fspath(path)
    _check_path(p)
    schemas: dict[int, Schema] = {}
    channels: dict[int, ChannelInfo] = {}
    metadata: dict[str, dict[str, str]] = {}
    raw: list[tuple[int, int, Recorded]] = []
    complete = False
    why = ""
    routes: dict[int, tuple[str, str]] = {}  # channel id -> (topic name, uav)
    with open(p, "rb") as f:
        try:
            for rec in StreamReader(f, validate_crcs=True).records:
                if isinstance(rec, Message):
                    ch = channels[rec.channel_id]
                    name, uav = routes[rec.channel_id]
                    raw.append(
                        (rec.log_time, len(raw), Recorded(ch.topic, name, uav, rec.log_time, bytes(rec.data), len(raw)))
                    )
                elif isinstance(rec, Channel):
                    s = schemas.get(rec.schema_id)
                    channels[rec.id] = ChannelInfo(
                        rec.id,
                        rec.topic,
                        rec.message_encoding,
                        s.name if s else "",
                        s.encoding if s else "",
                        bytes(s.data) if s else b"",
                        dict(rec.metadata),
                    )
                    r = reg.split_key(rec.topic)
                    routes[rec.id] = (r[1].name, r[0]) if r else ("", "")
                elif isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Metadata):
                    metadata[rec.name] = dict(rec.metadata)
                elif isinstance(rec, Footer):
                    complete = True
        except _TRUNCATION as e:
            why = f"{type(e).__name__}: {e}" if str(e) else type(e).__name__
            complete = False
    raw.sort(key=lambda x: (x[0], x[1]))
    by_topic = {c.topic: c for c in channels.values()}
    return Recording(p, metadata, [r for _, _, r in raw], complete, by_topic, "" if complete else why or "no footer")
