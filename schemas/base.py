"""Fields every bus message carries, and the msgspec conventions of the project.

Every message is a frozen msgspec Struct with keyword-only fields. `t` is *simulated* mission
time in seconds (the vehicle owns the clock; DESIGN.md §3); `seq` counts messages per publisher
and topic; `src` names the publishing service. No field is Optional: absent values are empty
strings or lists, so that payloads never hold JSON `null` (Foxglove's JSON Schema reader rejects it).
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

Lat = Annotated[float, msgspec.Meta(ge=-90.0, le=90.0)]
Lon = Annotated[float, msgspec.Meta(ge=-180.0, le=180.0)]
Pct = Annotated[float, msgspec.Meta(ge=0.0, le=100.0)]
Health = Annotated[float, msgspec.Meta(gt=0.0, le=1.0)]
NonNeg = Annotated[float, msgspec.Meta(ge=0.0)]
Name = Annotated[str, msgspec.Meta(min_length=1, max_length=128)]
UavId = Annotated[str, msgspec.Meta(pattern=r"^[A-Za-z0-9_\-]{1,64}$")]
# The task planners a mission or a problem may ask for; command-line choices derive from it.
EngineName = Literal["fast", "tamer", "kairos", "auto"]


class Message(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=False):
    """Base of every bus message."""

    uav: UavId = "uav1"
    t: NonNeg = 0.0
    seq: Annotated[int, msgspec.Meta(ge=0)] = 0
    # The publishing service; several services publish on some topics (log, planning/problem),
    # and the replay checker compares each service's own outputs.
    src: str = ""


class GeoPoint(msgspec.Struct, frozen=True, array_like=False):
    lon: Lon
    lat: Lat
