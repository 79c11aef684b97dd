"""How well a pattern covers its area: swath and photo coverage, turns, the swath lower bound.

The swath is what a boom (or a camera's across-track footprint) `spacing` wide sweeps along the
working segments: each run of consecutive working segments buffered by spacing / 2 with flat
caps (nothing beyond a line's end) and round joins (the boom turning at a headland corner).
Photos: one at the start of every working run, then every trigger distance along it, each a
footprint_w x footprint_h rectangle aligned with its segment. `goal_fraction` asks the
mission's own meter (schemas/routing/covered.py), against the region minus the raw zones.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import shapely
from harpia.schemas.drone import CameraProfile
from harpia.schemas.geo import FarmMap
from harpia.schemas.routing.covered import CoverageMeter
from harpia.schemas.routing.route import XY
from harpia.schemas.sensors import SurveyGeometry
from harpia.services.paths.sweep import edge_angles
from shapely import affinity
from shapely.geometry.base import BaseGeometry

TURN_DEG = 45.0  # a vertex whose heading changes more than this is a turn


def working_runs(points: tuple[XY, ...], working: tuple[bool, ...]) -> list[list[XY]]:
    runs: list[list[XY]] = []
    for i, w in enumerate(working):
        if not w:
            continue
        if runs and runs[-1][-1] == points[i]:
            runs[-1].append(points[i + 1])
        else:
            runs.append([points[i], points[i + 1]])
    return runs


def swath(points: tuple[XY, ...], working: tuple[bool, ...], spacing: float) -> BaseGeometry:
    return swath_of_runs(working_runs(points, working), spacing)


def swath_of_runs(runs: Sequence[Sequence[XY]], spacing: float) -> BaseGeometry:
    lines = [shapely.LineString(r) for r in runs if len(r) > 1]
    return shapely.union_all(shapely.buffer(lines, spacing / 2.0, cap_style="flat", join_style="round"))


def fraction(covered: BaseGeometry, target: BaseGeometry) -> float:
    """Share of target's area inside covered (1 for an empty target)."""
    if target.area <= 0.0:
        return 1.0
    return float(shapely.intersection(target, covered).area / target.area)


def photo_points(points: tuple[XY, ...], working: tuple[bool, ...], trigger_m: float) -> list[tuple[XY, float]]:
    """Where the camera fires, and the heading (degrees clockwise from north): at the start of
    each working run, then every `trigger_m` flown along it (as the simulated vehicle does,
    services/vehicle/payload.py, and MAVLink's DO_SET_CAM_TRIGG_DIST)."""
    out: list[tuple[XY, float]] = []
    for run in working_runs(points, working):
        p = np.asarray(run, dtype=float)
        seg = np.hypot(*np.diff(p, axis=0).T)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        for t in np.arange(0.0, cum[-1] + 1e-9, trigger_m):
            k = max(0, min(int(np.searchsorted(cum, t, side="right")) - 1, len(seg) - 1))
            f = 0.0 if seg[k] <= 0.0 else (t - cum[k]) / seg[k]
            x, y = p[k] + f * (p[k + 1] - p[k])
            heading = 90.0 - math.degrees(math.atan2(p[k + 1, 1] - p[k, 1], p[k + 1, 0] - p[k, 0]))
            out.append(((float(x), float(y)), heading % 360.0))
    return out


def flown_meter(
    fmap: FarmMap,
    points: tuple[XY, ...],
    working: tuple[bool, ...],
    camera: CameraProfile,
    swath_m: float,
    survey: SurveyGeometry | None = None,
) -> CoverageMeter:
    """The mission's own meter (schemas/routing/covered.py) fed as if the pattern were flown:
    sprayed (agent "A") with a `swath_m` boom along the working segments, or (`survey` given)
    photographed where photo_points says, from the survey's altitude."""
    m = CoverageMeter(fmap, camera, swath_m)
    if survey is None:
        for i, w in enumerate(working):
            if w:
                m.spray("A", points[i], points[i + 1])
            else:
                m.spray_off("A")
    else:
        for (x, y), heading in photo_points(points, working, survey.trigger_m):
            m.photo(x, y, survey.alt_m, heading)
    return m


def goal_fraction(
    fmap: FarmMap,
    region: str,
    points: tuple[XY, ...],
    working: tuple[bool, ...],
    camera: CameraProfile,
    swath_m: float,
    survey: SurveyGeometry | None = None,
) -> float:
    """The share of `region` minus the raw no-fly zones that the meter counts as covered: what
    the mission requires (ACHIEVED_FRACTION) before it calls a coverage goal achieved."""
    m = flown_meter(fmap, points, working, camera, swath_m, survey)
    return m.fraction(region, "take_image" if survey is not None else "pulverize", "" if survey else "A")


def turns(points: tuple[XY, ...], min_deg: float = TURN_DEG) -> int:
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    d = np.diff(p, axis=0)
    d = d[np.hypot(d[:, 0], d[:, 1]) > 1e-9]
    if len(d) < 2:
        return 0
    u = d / np.hypot(d[:, 0], d[:, 1])[:, None]
    cos = np.einsum("ij,ij->i", u[:-1], u[1:])
    return int(np.sum(cos < math.cos(math.radians(min_deg))))


def min_width(area: BaseGeometry) -> float:
    """The convex hull's least width (attained across one of its edges: rotating calipers)."""
    hull = area.convex_hull
    best = math.inf
    for a in edge_angles(hull):
        b = affinity.rotate(hull, -a, origin=(0.0, 0.0), use_radians=True).bounds
        best = min(best, b[3] - b[1])
    return 0.0 if best == math.inf else best


def lower_bound_m(area: BaseGeometry, spacing: float) -> float:
    """Swath lower bound of a pattern's length: area / spacing of working line, plus one spacing
    per transition between the fewest lines that span the area's least width."""
    n = max(1, math.ceil(min_width(area) / spacing - 1e-9))
    return float(area.area / spacing + (n - 1) * spacing)
