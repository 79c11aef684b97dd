"""A Bus that keeps what a service publishes instead of sending it (replay check, recovery)."""

from __future__ import annotations

from dataclasses import dataclass, field

import msgspec
from harpia.schemas.topics import Topic, encode
from harpia.services.mesh.bus import Envelope


@dataclass
class CaptureBus:
    uav: str
    published: list[tuple[str, bytes]] = field(default_factory=list)  # (topic name or key, payload)

    def publish(self, topic: Topic, msg: msgspec.Struct, uav: str | None = None) -> None:
        self.published.append((topic.name, encode(msg)))

    def publish_raw(self, key: str, payload: bytes) -> None:
        self.published.append((key, payload))

    def subscribe(self, topic: Topic, uav: str | None = None) -> None:
        pass

    def subscribe_raw(self, key_expr: str) -> None:
        pass

    def recv(self, timeout: float) -> Envelope | None:
        return None

    def declare_token(self, name: str) -> None:
        pass

    def close(self) -> None:
        pass
