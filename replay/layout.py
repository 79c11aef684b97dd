"""The Foxglove layout of a recording: the shipped `foxglove_layout.json` (map with the per-kind
layers, routes, track and drone; battery plot; mission phases; latest status), its topic paths
moved to the recording's drone and its map centred on the drone's first position.

Import it in Foxglove or Lichtblick (Layouts -> Import from file), then open the recording.
"""

from __future__ import annotations

import json
from importlib import resources
from typing import Any

from harpia.replay.reader import Recording
from harpia.schemas.telemetry import Telemetry
from harpia.schemas.topics import VEHICLE_TELEMETRY

SHIPPED_UAV = "uav1"  # the drone the shipped layout's paths name


def shipped() -> dict[str, Any]:
    doc: dict[str, Any] = json.loads(resources.files("harpia.replay").joinpath("foxglove_layout.json").read_text())
    return doc


def for_recording(rec: Recording) -> dict[str, Any]:
    uav = (rec.uavs() or [SHIPPED_UAV])[0]
    # Every path that names the drone names it as `harpia/uav1/...`: a textual move is exact.
    text = json.dumps(shipped()).replace(f'"harpia/{SHIPPED_UAV}/', f'"harpia/{uav}/')
    text = text.replace(f"harpia/{SHIPPED_UAV}/", f"harpia/{uav}/")
    doc: dict[str, Any] = json.loads(text)
    first = next((m.message for m in rec.select([VEHICLE_TELEMETRY], uav) if isinstance(m.message, Telemetry)), None)
    if first is not None:
        doc["configById"]["map!harpia"]["center"] = {"lat": first.lat, "lon": first.lon}
    return doc
