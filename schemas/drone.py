"""The drone profile: speeds, battery, spray tank, camera, planning margins.

Defaults are the original Harpia's constants (../shared/reference/README.md): 3.5 m/s, 0.042 %/s
discharge (a full battery lasts ~40 min), 2.142 %/s recharge, its Mavic Pro camera, margins of
15 % to a region and 5 % to a base, abort at 20 %. The sprayer (40 L, 12 L/min, 10 L/ha over a
20 m swath) is a large agricultural drone's (the original counted "3 sprayings per tank").
"""

from __future__ import annotations

import os
import tomllib
from typing import Annotated, Any

import msgspec
from harpia.schemas.errors import InputError

Pos = Annotated[float, msgspec.Meta(gt=0.0)]
PctMargin = Annotated[float, msgspec.Meta(ge=0.0, lt=100.0)]


class BatteryProfile(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    capacity_pct: Annotated[float, msgspec.Meta(gt=0.0, le=100.0)] = 100.0
    discharge_pct_s: Pos = 0.042  # hover/cruise at cruise speed in still air, health 1.0
    recharge_pct_s: Pos = 2.142
    cells: Annotated[int, msgspec.Meta(ge=1, le=14)] = 4
    # Extra drain per (m/s of airspeed above cruise)^2, relative to the base rate: effort.
    speed_drag_coeff: Annotated[float, msgspec.Meta(ge=0.0)] = 0.02


class CameraProfile(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """A nadir camera: the sensor and lens fix the footprint and the ground sample distance at
    any altitude (defaults: the original Harpia's Mavic Pro camera, hardware.json)."""

    sensor_w_mm: Pos = 6.17  # across track (the image's width)
    sensor_h_mm: Pos = 4.55  # along track
    focal_mm: Pos = 4.73
    image_w_px: Annotated[int, msgspec.Meta(ge=16, le=100_000)] = 4000
    image_h_px: Annotated[int, msgspec.Meta(ge=16, le=100_000)] = 3000
    max_alt_m: Annotated[float, msgspec.Meta(gt=0.0, le=500.0)] = 120.0  # the legal ceiling
    min_alt_m: Annotated[float, msgspec.Meta(gt=0.0, le=500.0)] = 10.0
    # Survey defaults, overridden per goal: 3.9 cm/px is this camera at 120 m.
    gsd_cm: Annotated[float, msgspec.Meta(gt=0.0, le=100.0)] = 3.9
    front_overlap: Annotated[float, msgspec.Meta(ge=0.0, lt=1.0)] = 0.6
    side_overlap: Annotated[float, msgspec.Meta(ge=0.0, lt=1.0)] = 0.2
    trigger_min_s: Annotated[float, msgspec.Meta(ge=0.0, le=60.0)] = 1.0  # the fastest the camera shoots
    clean_s: Pos = 60.0


class TankProfile(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """A boom sprayer: litres in the tank, the pump's maximum flow, the swath it wets."""

    capacity_l: Annotated[float, msgspec.Meta(gt=0.0, le=1000.0)] = 40.0
    flow_l_min: Pos = 12.0
    rate_l_ha: Annotated[float, msgspec.Meta(gt=0.0, le=1000.0)] = 10.0  # default application rate
    agents: Annotated[list[str], msgspec.Meta(min_length=1)] = msgspec.field(default_factory=lambda: ["A", "B"])
    swath_m: Pos = 20.0
    spray_alt_m: Annotated[float, msgspec.Meta(gt=0.0, le=100.0)] = 5.0
    refill_s: Pos = 60.0


class DroneProfile(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    name: Annotated[str, msgspec.Meta(min_length=1)] = "harpia-quad"
    cruise_speed_mps: Annotated[float, msgspec.Meta(gt=0.0, le=100.0)] = 3.5
    max_speed_mps: Annotated[float, msgspec.Meta(gt=0.0, le=100.0)] = 18.0
    max_accel_mps2: Pos = 2.5
    climb_speed_mps: Pos = 2.0
    transit_alt_m: Annotated[float, msgspec.Meta(gt=0.0, le=500.0)] = 30.0
    battery: BatteryProfile = BatteryProfile()
    camera: CameraProfile = CameraProfile()
    tank: TankProfile = TankProfile()
    region_margin_pct: PctMargin = 15.0
    base_margin_pct: PctMargin = 5.0
    abort_pct: PctMargin = 20.0
    reserve_pct: PctMargin = 5.0

    def validate(self, source: str = "drone profile") -> DroneProfile:
        if self.max_speed_mps < self.cruise_speed_mps:
            raise InputError(f"{source}: max_speed_mps {self.max_speed_mps} is below cruise_speed_mps")
        return self


DEFAULT_PROFILE = DroneProfile()


MAX_PROFILE_BYTES = 2_000_000


def load_profile(path: str | os.PathLike[str] | None) -> DroneProfile:
    """A profile from JSON or TOML (by extension); None or "" (the configs' "embedded") gives the
    embedded defaults."""
    if path is None or os.fspath(path) == "":
        return DEFAULT_PROFILE
    from harpia.schemas.geo import check_finite, parse_json, read_text_file

    p = os.fspath(path)
    text = read_text_file(p, MAX_PROFILE_BYTES, "drone profile")
    data: Any
    if p.lower().endswith(".toml"):
        if not text.strip():
            raise InputError(f"{p}: empty file")
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise InputError(f"{p}: invalid TOML: {e}") from None
        except RecursionError:
            raise InputError(f"{p}: TOML nested too deeply") from None
    else:
        data = parse_json(text, p)
    check_finite(data, p)  # TOML accepts inf and nan, and `gt=0` lets inf through
    try:
        prof = msgspec.convert(data, DroneProfile)
    except msgspec.ValidationError as e:
        raise InputError(f"{p}: {e}") from None
    return _check_profile(prof.validate(p), p)


def _check_profile(prof: DroneProfile, source: str) -> DroneProfile:
    """Cross-field and element rules the Struct's constraints cannot say."""
    agents = prof.tank.agents
    for i, a in enumerate(agents):
        if not a.strip():
            raise InputError(f"{source}: tank.agents[{i}]: empty agent name")
        if a in agents[:i]:
            raise InputError(f"{source}: tank.agents[{i}]: duplicate agent {a!r}")
    cam = prof.camera
    if cam.min_alt_m > cam.max_alt_m:
        raise InputError(f"{source}: camera.min_alt_m {cam.min_alt_m} is above camera.max_alt_m {cam.max_alt_m}")
    if prof.abort_pct < prof.reserve_pct:
        raise InputError(f"{source}: abort_pct {prof.abort_pct} is below reserve_pct {prof.reserve_pct}")
    return prof
