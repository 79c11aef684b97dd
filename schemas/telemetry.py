"""Telemetry from the vehicle (simulator or MAVLink bridge), and its events."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec
from harpia.schemas.base import Lat, Lon, Message, NonNeg, Pct

FlightMode = Literal["landed", "takeoff", "hold", "mission", "guided", "rtl", "land", "failsafe"]


class Telemetry(Message, frozen=True, kw_only=True, tag="telemetry"):
    lon: Lon
    lat: Lat
    alt_m: float
    vx_mps: float = 0.0  # east
    vy_mps: float = 0.0  # north
    vz_mps: float = 0.0  # up
    battery_pct: Pct
    voltage_v: NonNeg = 0.0
    tank_l: NonNeg = 0.0  # litres of agent left
    tank_agent: str = ""
    sprayer_on: bool = False
    camera_clean: bool = True
    mode: FlightMode = "landed"
    armed: bool = False
    at_base: str = ""  # name of the base the vehicle is on, "" when elsewhere
    distance_m: NonNeg = 0.0  # odometer since the mission started
    wind_east_mps: float = 0.0
    wind_north_mps: float = 0.0


class Photo(Message, frozen=True, kw_only=True, tag="photo"):
    """The camera fired (MAVLink CAMERA_FEEDBACK): where, how high above the ground, heading of
    the image's top edge (degrees clockwise from north). The footprint follows from the camera."""

    index: Annotated[int, msgspec.Meta(ge=0)]
    lon: Lon
    lat: Lat
    alt_m: float
    heading_deg: float


class GeofenceViolation(Message, frozen=True, kw_only=True, tag="geofence_violation"):
    """The simulator's own, independent check: the drone entered a zone or left the boundary."""

    lon: Lon
    lat: Lat
    zone: str  # the no-fly zone's name, or "boundary"


class VehicleEvent(Message, frozen=True, kw_only=True, tag="vehicle_event"):
    """Something the vehicle did on its own: a failsafe, a fault injected, a low battery."""

    kind: Literal["fault", "failsafe", "low_battery", "link_lost", "link_restored", "landed", "info"]
    text: str


VehicleStatus = Telemetry | Photo | GeofenceViolation | VehicleEvent
