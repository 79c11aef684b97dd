"""Camera and sprayer arithmetic: what a goal's wanted resolution, overlap and dose mean in
altitude, line spacing, trigger distance, speed and litres.

Survey (as QGroundControl's and Pix4Dcapture's survey planners do it): the ground sample
distance fixes the altitude, `alt = gsd * focal * image_w / sensor_w`; the footprint at that
altitude is `sensor * alt / focal` on each axis; lines are a footprint width apart times
(1 - side overlap) and photos a footprint height apart times (1 - front overlap).

Spray: a boom wets `swath_m` across track; `rate_l_ha` litres per hectare over that swath is
`rate * swath / 10_000` litres per metre flown, and the pump's maximum flow caps the speed.
"""

from __future__ import annotations

from dataclasses import dataclass

from harpia.schemas.drone import DroneProfile
from harpia.schemas.errors import InputError
from harpia.schemas.goals import Goal, MissionSpec
from harpia.schemas.planning import PatternSpec

M2_PER_HA = 10_000.0


@dataclass(frozen=True)
class SurveyGeometry:
    alt_m: float
    gsd_cm: float
    footprint_w_m: float  # across track
    footprint_h_m: float  # along track
    spacing_m: float  # between lines
    trigger_m: float  # between photos
    speed_mps: float  # cruise, capped so the camera can shoot every trigger_m


@dataclass(frozen=True)
class SprayGeometry:
    swath_m: float
    rate_l_ha: float
    litres_per_m: float  # while the sprayer is on
    speed_mps: float  # cruise, capped by the pump's flow


def survey_geometry(profile: DroneProfile, goal: Goal | None = None, source: str = "goal") -> SurveyGeometry:
    """The survey a goal asks for (its gsd_cm and overlaps, else the camera's defaults)."""
    cam = profile.camera
    gsd = goal.gsd_cm if goal is not None and goal.gsd_cm > 0.0 else cam.gsd_cm
    ov = goal.overlap if goal is not None else None
    front = ov.front / 100.0 if ov is not None and ov.front >= 0.0 else cam.front_overlap
    side = ov.side / 100.0 if ov is not None and ov.side >= 0.0 else cam.side_overlap
    alt = gsd / 100.0 * cam.focal_mm * cam.image_w_px / cam.sensor_w_mm
    if alt > cam.max_alt_m + 1e-9:
        best = cam.max_alt_m * cam.sensor_w_mm / (cam.focal_mm * cam.image_w_px) * 100.0
        raise InputError(
            f"{source}: gsd_cm {gsd:g} needs {alt:.0f} m of altitude, above the camera's max_alt_m "
            f"{cam.max_alt_m:g} (the coarsest it can give is {best:.2f} cm)"
        )
    if alt < cam.min_alt_m - 1e-9:
        raise InputError(f"{source}: gsd_cm {gsd:g} needs {alt:.1f} m of altitude, below min_alt_m {cam.min_alt_m:g}")
    w = cam.sensor_w_mm * alt / cam.focal_mm
    h = cam.sensor_h_mm * alt / cam.focal_mm
    trigger = h * (1.0 - front)
    speed = profile.cruise_speed_mps
    if cam.trigger_min_s > 0.0:
        speed = min(speed, trigger / cam.trigger_min_s)
    return SurveyGeometry(alt, gsd, w, h, w * (1.0 - side), trigger, speed)


def spray_geometry(profile: DroneProfile, goal: Goal | None = None) -> SprayGeometry:
    tank = profile.tank
    rate = goal.rate_l_ha if goal is not None and goal.rate_l_ha > 0.0 else tank.rate_l_ha
    per_m = rate * tank.swath_m / M2_PER_HA
    speed = min(profile.cruise_speed_mps, tank.flow_l_min / 60.0 / per_m)
    return SprayGeometry(tank.swath_m, rate, per_m, speed)


def pattern_spec(goal: Goal) -> PatternSpec:
    """The pattern a goal flies: its region, task and (survey) resolution and overlaps."""
    if goal.action == "take_image":
        return PatternSpec(
            region=goal.region,
            task="survey",
            gsd_cm=goal.gsd_cm,
            front_overlap=goal.overlap.front / 100.0 if goal.overlap.front >= 0.0 else -1.0,
            side_overlap=goal.overlap.side / 100.0 if goal.overlap.side >= 0.0 else -1.0,
            headland=goal.headland,
        )
    return PatternSpec(region=goal.region, task="spray", headland=goal.headland, rate_l_ha=goal.rate_l_ha)


def mission_patterns(spec: MissionSpec) -> list[PatternSpec]:
    """The patterns a mission's goals (and its timed goal events) fly, each once, in order."""
    out: list[PatternSpec] = []
    for g in [*spec.goals, *(e.goal for e in spec.events)]:
        p = pattern_spec(g)
        if p not in out:
            out.append(p)
    return out
