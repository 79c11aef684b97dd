"""The farm map: GeoJSON on disk (DESIGN.md §4), shapely geometry in a local ENU frame in memory.

`load_map(path)` and `parse_map(text, source)` validate everything `harpia map check` promises and
raise `InputError` with one line naming the feature and the fault. Nothing here does network I/O.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from harpia.schemas.errors import InputError
from harpia.schemas.frame import EnuFrame
from shapely.geometry import Point, Polygon
from shapely.validation import explain_validity

MAX_MAP_BYTES = 20 * 1024 * 1024
KINDS = ("boundary", "nfz", "region", "base")
# Features may touch the boundary; this tolerance (m) absorbs the float error of the projection.
_INSIDE_TOLERANCE_M = 0.01


@dataclass(frozen=True)
class FarmMap:
    """A validated map in the local metric frame (x east, y north, metres)."""

    name: str
    frame: EnuFrame
    boundary: Polygon
    nfz: Mapping[str, Polygon]
    regions: Mapping[str, Polygon]
    bases: Mapping[str, tuple[float, float]]
    geojson: Mapping[str, Any] = field(repr=False)

    def location(self, name: str) -> tuple[float, float]:
        """The point a name stands for: a base, or a region's representative point (its centroid
        when that lies inside the region)."""
        if name in self.bases:
            return self.bases[name]
        if name in self.regions:
            poly = self.regions[name]
            c = poly.centroid
            p = c if poly.contains(c) else poly.representative_point()
            return (float(p.x), float(p.y))
        raise InputError(f"map {self.name!r}: no base or region named {name!r}")

    def names(self) -> list[str]:
        return [*self.bases, *self.regions]

    def to_local(self, lon: float, lat: float) -> tuple[float, float]:
        return self.frame.to_local(lon, lat)

    def to_wgs84(self, x: float, y: float) -> tuple[float, float]:
        return self.frame.to_wgs84(x, y)

    def summary(self) -> dict[str, Any]:
        minx, miny, maxx, maxy = self.boundary.bounds
        return {
            "name": self.name,
            "origin": [self.frame.lon0, self.frame.lat0],
            "size_m": [round(maxx - minx, 1), round(maxy - miny, 1)],
            "bases": sorted(self.bases),
            "regions": sorted(self.regions),
            "nfz": sorted(self.nfz),
            "region_area_m2": {k: round(v.area, 1) for k, v in sorted(self.regions.items())},
        }


def load_map(path: str | os.PathLike[str]) -> FarmMap:
    """Read and validate a map file; every failure is an `InputError` naming file and fault."""
    p = os.fspath(path)
    if not os.path.exists(p):
        raise InputError(f"{p}: no such file")
    if os.path.isdir(p):
        raise InputError(f"{p}: is a directory, not a map file")
    size = os.path.getsize(p)
    if size > MAX_MAP_BYTES:
        raise InputError(f"{p}: file too large ({size} bytes > {MAX_MAP_BYTES})")
    with open(p, "rb") as f:
        raw = f.read()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise InputError(f"{p}: not UTF-8 text (byte {e.start})") from None
    return parse_map(text, p)


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a valid JSON number")


def parse_json(text: str, source: str) -> Any:
    """Strict JSON: NaN/Infinity refused, depth bounded (a deeply nested file is refused, not a crash)."""
    if not text.strip():
        raise InputError(f"{source}: empty file")
    try:
        return json.loads(text, parse_constant=_reject_constant)
    except RecursionError:
        raise InputError(f"{source}: JSON nested too deeply") from None
    except ValueError as e:
        raise InputError(f"{source}: invalid JSON: {e}") from None


def parse_map(text: str, source: str = "<map>") -> FarmMap:
    doc = parse_json(text, source)
    return map_from_geojson(doc, source)


def _position(obj: Any, where: str) -> tuple[float, float]:
    if not isinstance(obj, list) or len(obj) not in (2, 3):
        raise InputError(f"{where}: a position must be [lon, lat] or [lon, lat, alt]")
    for v in obj:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise InputError(f"{where}: coordinate {v!r} is not a number")
        if not math.isfinite(v):
            raise InputError(f"{where}: coordinate is NaN or infinite")
    lon, lat = float(obj[0]), float(obj[1])
    if not -180.0 <= lon <= 180.0:
        raise InputError(f"{where}: longitude {lon} out of range [-180, 180]")
    if not -90.0 <= lat <= 90.0:
        raise InputError(f"{where}: latitude {lat} out of range [-90, 90]")
    return lon, lat


def _ring(obj: Any, where: str) -> list[tuple[float, float]]:
    if not isinstance(obj, list):
        raise InputError(f"{where}: a ring must be a list of positions")
    pts = [_position(p, f"{where}[{i}]") for i, p in enumerate(obj)]
    if len(pts) < 4:
        raise InputError(f"{where}: a ring needs at least 4 positions (closed), got {len(pts)}")
    if pts[0] != pts[-1]:
        raise InputError(f"{where}: ring is not closed (first position must be repeated last)")
    return pts


def _feature_name(feat: Any, i: int) -> str:
    if not isinstance(feat, dict):
        raise InputError(f"features[{i}]: a feature must be an object")
    if feat.get("type") != "Feature":
        raise InputError(f"features[{i}]: type must be 'Feature', got {feat.get('type')!r}")
    props = feat.get("properties")
    if not isinstance(props, dict):
        raise InputError(f"features[{i}]: missing 'properties' object")
    name = props.get("name")
    if not isinstance(name, str) or not name.strip():
        raise InputError(f"features[{i}]: missing or empty properties.name")
    return name


def map_from_geojson(doc: Any, source: str = "<map>") -> FarmMap:
    if not isinstance(doc, dict):
        raise InputError(f"{source}: a map must be a GeoJSON FeatureCollection object")
    if doc.get("type") != "FeatureCollection":
        raise InputError(f"{source}: type must be 'FeatureCollection', got {doc.get('type')!r}")
    mname = doc.get("name")
    if not isinstance(mname, str) or not mname.strip():
        raise InputError(f"{source}: missing map 'name'")
    feats = doc.get("features")
    if not isinstance(feats, list) or not feats:
        raise InputError(f"{source}: 'features' must be a non-empty list")

    raw: dict[str, tuple[str, Any]] = {}
    seen: set[str] = set()
    for i, feat in enumerate(feats):
        name = _feature_name(feat, i)
        where = f"{source}: feature {name!r}"
        if name in seen:
            raise InputError(f"{where}: duplicate name")
        seen.add(name)
        kind = feat["properties"].get("kind")
        if kind not in KINDS:
            raise InputError(f"{where}: unknown kind {kind!r} (expected one of {', '.join(KINDS)})")
        geom = feat.get("geometry")
        if not isinstance(geom, dict):
            raise InputError(f"{where}: missing geometry")
        gtype = geom.get("type")
        want = "Point" if kind == "base" else "Polygon"
        if gtype != want:
            raise InputError(f"{where}: a {kind} must be a {want}, got {gtype!r}")
        coords = geom.get("coordinates")
        if kind == "base":
            raw[name] = (kind, _position(coords, f"{where} coordinates"))
        else:
            if not isinstance(coords, list) or not coords:
                raise InputError(f"{where}: polygon coordinates must be a non-empty list of rings")
            rings = [_ring(r, f"{where} ring {j}") for j, r in enumerate(coords)]
            raw[name] = (kind, rings)

    boundaries = [n for n, (k, _) in raw.items() if k == "boundary"]
    if len(boundaries) > 1:
        raise InputError(f"{source}: more than one boundary ({', '.join(boundaries)})")

    # The frame's origin: the centre of the bounding box of every position in the map.
    lons: list[float] = []
    lats: list[float] = []
    for kind, g in raw.values():
        if kind == "base":
            lons.append(g[0])
            lats.append(g[1])
        else:
            for ring in g:
                lons.extend(p[0] for p in ring)
                lats.extend(p[1] for p in ring)
    frame = EnuFrame((min(lons) + max(lons)) / 2.0, (min(lats) + max(lats)) / 2.0)

    def local_ring(ring: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
        x, y = frame.to_local_arrays(np.array([p[0] for p in ring]), np.array([p[1] for p in ring]))
        return list(zip(x.tolist(), y.tolist(), strict=True))

    polys: dict[str, tuple[str, Polygon]] = {}
    bases: dict[str, tuple[float, float]] = {}
    for name, (kind, g) in raw.items():
        where = f"{source}: feature {name!r}"
        if kind == "base":
            bases[name] = frame.to_local(g[0], g[1])
            continue
        poly = Polygon(local_ring(g[0]), [local_ring(r) for r in g[1:]])
        if poly.area <= 0.0:
            raise InputError(f"{where}: polygon has zero area")
        if not poly.is_valid:
            raise InputError(f"{where}: invalid polygon ({explain_validity(poly)})")
        polys[name] = (kind, poly)

    nfz = {n: p for n, (k, p) in polys.items() if k == "nfz"}
    regions = {n: p for n, (k, p) in polys.items() if k == "region"}
    if boundaries:
        boundary = polys[boundaries[0]][1]
        fence = boundary.buffer(_INSIDE_TOLERANCE_M)
        for name, (kind, p) in polys.items():
            if kind != "boundary" and not fence.covers(p):
                raise InputError(f"{source}: feature {name!r}: {kind} lies outside the boundary")
        for name, xy in bases.items():
            if not fence.covers(Point(xy)):
                raise InputError(f"{source}: feature {name!r}: base lies outside the boundary")
    else:
        # No declared geofence: the hull of everything with a 200 m margin keeps planners bounded.
        allg = [p for _, p in polys.values()] + [Point(xy) for xy in bases.values()]
        boundary = shapely.convex_hull(shapely.GeometryCollection(allg)).buffer(200.0, join_style="mitre")
    for name, xy in bases.items():
        for zname, z in nfz.items():
            if z.contains(Point(xy)):
                raise InputError(f"{source}: feature {name!r}: base lies inside no-fly zone {zname!r}")
    if not bases:
        raise InputError(f"{source}: the map has no base")
    return FarmMap(mname.strip(), frame, boundary, nfz, regions, bases, doc)


def shipped_maps() -> dict[str, str]:
    """Names of the maps shipped as package data -> their file paths."""
    from importlib import resources

    out: dict[str, str] = {}
    for entry in resources.files("harpia.maps").iterdir():
        if entry.name.endswith(".geojson"):
            out[entry.name.removesuffix(".geojson")] = str(entry)
    return dict(sorted(out.items()))


def resolve_map(arg: str) -> FarmMap:
    """A map argument is a path, or the name of a shipped map (`farm`, `campus`, `campus_field`)."""
    if os.path.exists(arg):
        return load_map(arg)
    shipped = shipped_maps()
    if arg in shipped:
        return load_map(shipped[arg])
    raise InputError(f"{arg}: no such map file or shipped map (shipped: {', '.join(shipped)})")
