"""`python -m harpia.bench.coverage`: coverage patterns against their lower bound and their swath.

    python -m harpia.bench.coverage [--out docs/bench/coverage.md]

Fields: every region of the shipped maps (`maps/*.geojson`) and synthetic ones (rectangles,
trapezoids, rotated copies, fields cut by a no-fly zone, L and U shapes), in one synthetic map
per field. Per pattern (services/paths/coverage.pattern, the default sprayer's 20 m swath
unless said otherwise): length against the swath lower bound (area / swath plus one swath per
transition between the fewest lines that span the field's least width; target within 10 % on
convex fields), turns (vertices turning more than 45°), modelled flight time of the chosen
sweep against the long side's (services/paths/kinematics.py, both with straight connections),
the share covered by the mission's own meter (schemas/routing/covered.py: the working swath or
the photos' footprints, of the region minus the raw zones), cells, and wall time (the pattern
alone: the map's visibility graph, built once per map and shared by every route, is built first). Writes
docs/bench/coverage.md; every figure in it is measured in that run.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from harpia.bench.report import header
from harpia.schemas.drone import DEFAULT_PROFILE
from harpia.schemas.frame import EnuFrame
from harpia.schemas.geo import FarmMap, load_map, map_from_geojson
from harpia.schemas.planning import PatternSpec
from harpia.schemas.routing import visgraph
from harpia.schemas.routing.collision import CollisionModel, collision_model
from harpia.schemas.routing.covered import GoalKind
from harpia.schemas.sensors import survey_geometry
from harpia.services.mesh.outpaths import atomic_write_text, parse_check
from harpia.services.paths import choice, quality
from harpia.services.paths.cells import is_convex
from harpia.services.paths.coverage import Pattern, line_spacing, long_side_angle, pattern, pattern_speed, ref_accel
from harpia.services.paths.kinematics import polyline_time_s
from shapely import affinity
from shapely.geometry import Polygon

REPO = Path(__file__).resolve().parent.parent
SHIPPED = ("farm", "campus", "campus_field")
TARGET = 1.10  # length / lower bound on convex fields
FRAME = EnuFrame(-47.9, -22.0)


def _ring(poly: Polygon) -> list[list[float]]:
    xs, ys = np.asarray(poly.exterior.coords).T
    lon, lat = FRAME.to_wgs84_arrays(xs, ys)
    r = [[float(a), float(b)] for a, b in zip(lon, lat, strict=True)]
    r[-1] = r[0]
    return r


def field_map(name: str, region: Polygon, zones: Sequence[Polygon] = ()) -> FarmMap:
    """A 2 km map holding one region `name`, its zones, and a base in a corner."""
    feats: list[dict[str, Any]] = [
        {
            "type": "Feature",
            "properties": {"kind": "boundary", "name": "fence"},
            "geometry": {"type": "Polygon", "coordinates": [_ring(shapely.box(-1000, -1000, 1000, 1000))]},
        },
        {
            "type": "Feature",
            "properties": {"kind": "region", "name": name},
            "geometry": {"type": "Polygon", "coordinates": [_ring(region)]},
        },
    ]
    for i, z in enumerate(zones):
        feats.append(
            {
                "type": "Feature",
                "properties": {"kind": "nfz", "name": f"z{i}"},
                "geometry": {"type": "Polygon", "coordinates": [_ring(z)]},
            }
        )
    lon, lat = FRAME.to_wgs84(-990.0, -990.0)
    feats.append(
        {
            "type": "Feature",
            "properties": {"kind": "base", "name": "b0"},
            "geometry": {"type": "Point", "coordinates": [lon, lat]},
        }
    )
    return map_from_geojson({"type": "FeatureCollection", "name": name, "features": feats}, name)


def _rot(g: Polygon, deg: float) -> Polygon:
    out = affinity.rotate(g, deg, origin=(0, 0))
    assert isinstance(out, Polygon)
    return out


TRAPEZOID = Polygon([(-200, -75), (200, -75), (100, 75), (-120, 75)])
SYNTHETIC_CONVEX: dict[str, Polygon] = {
    "rect 400x100": shapely.box(-200, -50, 200, 50),
    "rect 400x205": shapely.box(-200, -102.5, 200, 102.5),
    "rect 1000x300": shapely.box(-500, -150, 500, 150),
    "square 200": shapely.box(-100, -100, 100, 100),
    "rect 400x100 @ 37°": _rot(shapely.box(-200, -50, 200, 50), 37.0),
    "trapezoid": TRAPEZOID,
    "trapezoid @ 63°": _rot(TRAPEZOID, 63.0),
    "parallelogram": Polygon([(-300, -100), (200, -100), (300, 100), (-200, 100)]),
    "triangle": Polygon([(-250, -120), (250, -120), (40, 150)]),
}
SYNTHETIC_CUT: dict[str, tuple[Polygon, list[Polygon]]] = {
    "field + central zone": (shapely.box(-400, -300, 400, 300), [shapely.box(-50, -40, 60, 70)]),
    "field + off-centre zone": (shapely.box(-400, -300, 400, 300), [shapely.box(100, 50, 200, 150)]),
    "field cut across": (shapely.box(-400, -200, 400, 200), [_rot(shapely.box(-30, -400, 30, 400), 20.0)]),
    "field + two zones": (
        shapely.box(-400, -300, 400, 300),
        [shapely.box(-250, -150, -150, 0), _rot(shapely.box(100, 0, 200, 120), 30.0)],
    ),
    "L-shaped field": (Polygon([(-300, -300), (300, -300), (300, -100), (-100, -100), (-100, 300), (-300, 300)]), []),
    "U-shaped field": (
        Polygon([(-300, -200), (300, -200), (300, 200), (150, 200), (150, -50), (-150, -50), (-150, 200), (-300, 200)]),
        [],
    ),
}


@dataclass(frozen=True)
class Row:
    field: str
    task: str
    headland: int  # passes asked for (the pattern says how many fit)
    area_ha: float
    pat: Pattern
    bound_m: float
    chosen_s: float  # modelled, choice's straight connections
    long_s: float
    pattern_s: float  # modelled, the pattern as flown (routed connections)
    covered: float
    covered_raw: float  # of region minus the raw zones, by the mission's meter
    wall_ms: float

    @property
    def ratio(self) -> float:
        return self.pat.length_m / self.bound_m if self.bound_m > 0 else math.inf


def measure(field: str, fmap: FarmMap, cm: CollisionModel, region: str, task: str, headland: int = 0) -> Row | str:
    spec = PatternSpec(region=region, task=task, headland=headland)  # type: ignore[arg-type]
    visgraph.graph_for(cm)  # built once per map and margin, shared by every route: not timed here
    t0 = time.perf_counter()
    pat = pattern(fmap, region, task, DEFAULT_PROFILE, cm, spec)  # type: ignore[arg-type]
    wall = (time.perf_counter() - t0) * 1e3
    if not isinstance(pat, Pattern):
        return f"{field}: {pat.reason}"
    spacing = line_spacing(DEFAULT_PROFILE, task, spec)  # type: ignore[arg-type]
    speed = pattern_speed(DEFAULT_PROFILE, task, spec)  # type: ignore[arg-type]
    accel = ref_accel(DEFAULT_PROFILE)
    area = shapely.make_valid(fmap.regions[region].intersection(cm.free))
    start = fmap.location(region)
    best = choice.choose(area, spacing, speed, accel, start)
    long = choice.evaluate(area, long_side_angle(area), spacing, speed, accel, start)
    survey = survey_geometry(DEFAULT_PROFILE, None) if task == "survey" else None
    m = quality.flown_meter(fmap, pat.points, pat.working, DEFAULT_PROFILE.camera, DEFAULT_PROFILE.tank.swath_m, survey)
    kind: GoalKind = "take_image" if survey is not None else "pulverize"
    covered_geom = m.covered_geometry(kind)
    return Row(
        field,
        task,
        headland,
        area.area / 1e4,
        pat,
        quality.lower_bound_m(area, spacing),
        best.time_s,
        long.time_s,
        polyline_time_s(pat.points, speed, accel),
        quality.fraction(covered_geom, area),
        m.fraction(region, kind),
        wall,
    )


def _lines(pat: Pattern) -> int:
    return len(quality.working_runs(pat.points, pat.working))


def convex_table(rows: list[Row]) -> list[str]:
    out = [
        "| field | task | area ha | working runs | turns | length m | lower bound m | length / bound | "
        "direction ° | modelled s | long side s | saved | covered (meter) | ms |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        miss = "" if r.ratio <= TARGET else " **misses 1.10**"
        saved = (r.long_s - r.chosen_s) / r.long_s * 100.0
        out.append(
            f"| {r.field} | {r.task} | {r.area_ha:.2f} | {_lines(r.pat)} | {quality.turns(r.pat.points)} | "
            f"{r.pat.length_m:,.0f} | {r.bound_m:,.0f} | {r.ratio:.3f}{miss} | "
            f"{math.degrees(r.pat.angle_rad):.1f} | {r.chosen_s:,.0f} | {r.long_s:,.0f} | {saved:.1f} % | "
            f"{r.covered_raw * 100:.2f} % | {r.wall_ms:.0f} |"
        )
    return out


def cut_table(rows: list[Row]) -> list[str]:
    out = [
        "| field | headland asked / flown | cells | cell directions ° | length m | length / bound | non-working | "
        "covered, free part | covered (meter) | ms |",
        "|---|---:|---:|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        dirs = ", ".join(f"{math.degrees(a):.0f}" for a in r.pat.cell_angles) or "–"
        idle = 1.0 - r.pat.working_m / r.pat.length_m
        out.append(
            f"| {r.field} | {r.headland} / {r.pat.headland} | {r.pat.cells} | {dirs} | {r.pat.length_m:,.0f} | "
            f"{r.ratio:.3f} | "
            f"{idle * 100:.1f} % | {r.covered * 100:.2f} % | {r.covered_raw * 100:.2f} % | {r.wall_ms:.0f} |"
        )
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m harpia.bench.coverage")
    ap.add_argument("--out", default=str(REPO / "docs" / "bench" / "coverage.md"))
    args = ap.parse_args(argv)
    parse_check(ap, args, files=["--out"])
    t_all = time.perf_counter()
    cmd = ["python", "-m", "harpia.bench.coverage", *(argv if argv is not None else sys.argv[1:])]
    failures: list[str] = []
    convex: list[Row] = []
    survey: list[Row] = []
    cut: list[Row] = []
    headland: list[Row] = []

    def keep(into: list[Row], got: Row | str) -> None:
        if isinstance(got, str):
            failures.append(got)
        else:
            into.append(got)

    for name in SHIPPED:
        fmap = load_map(REPO / "maps" / f"{name}.geojson")
        cm = collision_model(fmap)
        for region in fmap.regions:
            area = shapely.make_valid(fmap.regions[region].intersection(cm.free))
            uncut = area.area >= fmap.regions[region].area * (1.0 - 1e-9)
            label = f"{name} {region}"
            if uncut and is_convex(area):
                keep(convex, measure(label, fmap, cm, region, "spray"))
                keep(survey, measure(label, fmap, cm, region, "survey"))
            else:
                for h in (0, 1):
                    keep(cut, measure(label, fmap, cm, region, "spray", h))
    for label, poly in SYNTHETIC_CONVEX.items():
        fmap = field_map("field", poly)
        keep(convex, measure(label, fmap, collision_model(fmap), "field", "spray"))
    for label, (poly, zones) in SYNTHETIC_CUT.items():
        fmap = field_map("field", poly, zones)
        cm = collision_model(fmap)
        for h in (0, 1):
            keep(cut, measure(label, fmap, cm, "field", "spray", h))
    for label in ("rect 1000x300", "trapezoid @ 63°", "triangle"):
        fmap = field_map("field", SYNTHETIC_CONVEX[label])
        cm = collision_model(fmap)
        for h in (0, 1, 2):
            keep(headland, measure(label, fmap, cm, "field", "spray", h))

    every = convex + survey + cut + headland
    walls = [r.wall_ms for r in every]
    ratios = [r.ratio for r in convex]
    misses = [r for r in convex if r.ratio > TARGET]
    spacing = line_spacing(DEFAULT_PROFILE, "survey")
    lines = [
        header("Coverage patterns: benchmark", cmd),
        f"shapely {shapely.__version__}, GEOS {'.'.join(map(str, shapely.geos_version))}. Default profile: "
        f"spray swath {DEFAULT_PROFILE.tank.swath_m:g} m at {pattern_speed(DEFAULT_PROFILE, 'spray'):g} m/s, "
        f"survey line spacing {spacing:.1f} m at {pattern_speed(DEFAULT_PROFILE, 'survey'):g} m/s, "
        f"reference acceleration {ref_accel(DEFAULT_PROFILE):g} m/s². How these are computed and what "
        "they mean: [coverage-analysis.md](coverage-analysis.md).",
        "",
        "## Convex fields, spraying",
        "",
        f"{len(convex)} fields: the shipped maps' regions that are convex and that no zone margin cuts, and "
        f"synthetic ones. Length / lower bound: median {np.median(ratios):.3f}, max {max(ratios):.3f}; "
        f"{len(convex) - len(misses)} of {len(convex)} within the 10 % target"
        + (f" (missed: {', '.join(r.field for r in misses)})." if misses else "."),
        "`saved`: modelled time of the chosen direction against the long side's "
        "(the long side of the least-area bounding rectangle).",
        "",
        *convex_table(convex),
        "",
        "## Convex shipped fields, survey (photo footprints)",
        "",
        "Covered: the union of the photos' footprints (a photo at the start of each working run, then every "
        "trigger distance along it, as the simulated vehicle fires), by the mission's meter. Survey lines "
        "stop short of the field's edge by what the footprint reaches beyond them (half its height back "
        "from the first photo, half its height less a trigger distance on from the last), so the swath "
        "lower bound, which assumes lines that reach the edge, is not one here: a ratio below 1 is a "
        "field that fewer metres of line photograph whole.",
        "",
        *convex_table(survey),
        "",
        "## Fields that a no-fly zone cuts, or not convex (spraying)",
        "",
        "Shipped regions that a zone's margin cuts and synthetic fields, without and with one headland pass. "
        "`covered, free part`: of the region minus the buffered zones (where the drone may fly); "
        "`covered (meter)`: of the region minus the raw zones, margin band included, by the mission's own "
        "meter (schemas/routing/covered.py), which must say 99 % before a goal counts as achieved. "
        "Length / bound is against the free part's bound.",
        "",
        *cut_table(cut),
        "",
        "## Headland passes",
        "",
        *cut_table(headland),
        "",
        "## Summary",
        "",
        f"- Patterns: {len(every)} built, {len(failures)} failed"
        + (": " + "; ".join(failures) if failures else "")
        + ".",
        f"- Covered by the mission's meter (region minus raw zones): spraying min "
        f"{min(r.covered_raw for r in every if r.task == 'spray') * 100:.2f} % over every spray pattern above "
        f"(free part: min {min(r.covered for r in every if r.task == 'spray') * 100:.2f} %); survey photos min "
        f"{min(r.covered_raw for r in survey) * 100:.2f} %.",
        f"- Wall time per pattern: median {np.median(walls):.0f} ms, max {max(walls):.0f} ms.",
        f"- Modelled time saved over the long side (convex spray fields): median "
        f"{np.median([(r.long_s - r.chosen_s) / r.long_s * 100 for r in convex]):.1f} %, max "
        f"{max((r.long_s - r.chosen_s) / r.long_s * 100 for r in convex):.1f} %.",
        f"- Total bench time: {time.perf_counter() - t_all:.0f} s.",
    ]
    atomic_write_text("--out", args.out, "\n".join(lines) + "\n")
    print(f"[bench] wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
