"""The farm map: GeoJSON on disk (DESIGN.md §4), shapely geometry in a local ENU frame in memory.

`load_map(path)` and `parse_map(text, source)` validate everything `harpia map check` promises and
raise `InputError` with one line naming the feature and the fault. Nothing here does network I/O.
"""

from __future__ import annotations

import json
import math
import os
import stat
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from harpia.schemas.errors import InputError
from harpia.schemas.frame import EnuFrame
from shapely.geometry import Polygon
from shapely.validation import explain_validity

MAX_MAP_BYTES = 20 * 1024 * 1024
MAX_MAP_SPAN_M = 100_000.0
MIN_POLYGON_AREA_M2 = 1.0
MAX_NAME_LEN = 128  # the bus's Name type (schemas/base.py): a longer name could not be sent
_M_PER_DEG = 111_320.0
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
        x, y = self.frame.to_local(lon, lat)
        return float(x), float(y)

    def to_wgs84(self, x: float, y: float) -> tuple[float, float]:
        lon, lat = self.frame.to_wgs84(x, y)
        return float(lon), float(lat)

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
    return parse_map(read_text_file(p, MAX_MAP_BYTES, "map file"), p)


def read_text_file(path: str, max_bytes: int, what: str) -> str:
    """The UTF-8 text of a regular file of at most `max_bytes`, or an `InputError` in one line.

    The read is bounded and only regular files are opened, so that a FIFO or /dev/zero given by
    mistake is refused instead of blocking or filling memory.
    """
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (OSError, ValueError) as e:
        raise InputError(f"{path}: cannot read: {_os_reason(e)}") from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(f"{path}: is a directory, not a {what}")
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"{path}: not a regular file")
    if st.st_size > max_bytes:
        raise InputError(f"{path}: file too large ({st.st_size} bytes > {max_bytes})")
    try:
        with open(path, "rb") as f:
            raw = f.read(max_bytes + 1)
    except OSError as e:
        raise InputError(f"{path}: cannot read: {_os_reason(e)}") from None
    if len(raw) > max_bytes:  # grew since stat
        raise InputError(f"{path}: file too large (> {max_bytes} bytes)")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise InputError(f"{path}: not UTF-8 text (byte {e.start})") from None


def _os_reason(e: BaseException) -> str:
    return e.strerror if isinstance(e, OSError) and e.strerror else type(e).__name__


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a valid JSON number")


def _finite_float(text: str) -> float:
    v = float(text)
    if not math.isfinite(v):  # 1e999 parses as inf: as bad as a literal Infinity
        raise ValueError(f"number {_short(text)} is out of range")
    return v


def _no_duplicate_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:  # json keeps the last silently; a duplicated key is almost always a mistake
            raise ValueError(f"duplicate key {_short(k)}")
        out[k] = v
    return out


def _short(v: Any, limit: int = 60) -> str:
    """repr of a value from a file, cut so that an error message stays one short line."""
    r = repr(v)
    return r if len(r) <= limit else r[: limit - 3] + "..."


def check_finite(obj: Any, source: str, path: str = "$") -> None:
    """Refuse NaN and infinities anywhere in a parsed document (TOML allows `inf` and `nan`)."""
    if isinstance(obj, float):
        if not math.isfinite(obj):
            raise InputError(f"{source}: {path}: {obj} is not a finite number")
    elif isinstance(obj, dict):
        for k, v in obj.items():
            check_finite(v, source, f"{path}.{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            check_finite(v, source, f"{path}[{i}]")


def parse_json(text: str, source: str) -> Any:
    """Strict JSON: NaN/Infinity and out-of-range numbers refused, duplicate keys refused, depth
    bounded (a deeply nested file is refused, not a crash)."""
    if not text.strip():
        raise InputError(f"{source}: empty file")
    try:
        return json.loads(
            text,
            parse_constant=_reject_constant,
            parse_float=_finite_float,
            object_pairs_hook=_no_duplicate_keys,
        )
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
            raise InputError(f"{where}: coordinate {_short(v)} is not a number")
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


def _feature_name(feat: Any, i: int, source: str) -> str:
    where = f"{source}: features[{i}]"
    if not isinstance(feat, dict):
        raise InputError(f"{where}: a feature must be an object")
    if feat.get("type") != "Feature":
        raise InputError(f"{where}: type must be 'Feature', got {_short(feat.get('type'))}")
    props = feat.get("properties")
    if not isinstance(props, dict):
        raise InputError(f"{where}: missing 'properties' object")
    name = props.get("name")
    if not isinstance(name, str) or not name.strip():
        raise InputError(f"{where}: missing or empty properties.name")
    if len(name) > MAX_NAME_LEN:
        raise InputError(f"{where}: properties.name longer than {MAX_NAME_LEN} characters")
    return name


def map_from_geojson(doc: Any, source: str = "<map>") -> FarmMap:
    if not isinstance(doc, dict):
        raise InputError(f"{source}: a map must be a GeoJSON FeatureCollection object")
    if doc.get("type") != "FeatureCollection":
        raise InputError(f"{source}: type must be 'FeatureCollection', got {_short(doc.get('type'))}")
    mname = doc.get("name")
    if not isinstance(mname, str) or not mname.strip():
        raise InputError(f"{source}: missing map 'name'")
    if len(mname.strip()) > MAX_NAME_LEN:
        raise InputError(f"{source}: map 'name' longer than {MAX_NAME_LEN} characters")
    feats = doc.get("features")
    if not isinstance(feats, list) or not feats:
        raise InputError(f"{source}: 'features' must be a non-empty list")

    raw: dict[str, tuple[str, Any]] = {}
    seen: set[str] = set()
    for i, feat in enumerate(feats):
        name = _feature_name(feat, i, source)
        where = f"{source}: feature {_short(name)}"
        if name in seen:
            raise InputError(f"{where}: duplicate name")
        seen.add(name)
        kind = feat["properties"].get("kind")
        if kind not in KINDS:
            raise InputError(f"{where}: unknown kind {_short(kind)} (expected one of {', '.join(KINDS)})")
        geom = feat.get("geometry")
        if not isinstance(geom, dict):
            raise InputError(f"{where}: missing geometry")
        gtype = geom.get("type")
        want = "Point" if kind == "base" else "Polygon"
        if gtype != want:
            raise InputError(f"{where}: a {kind} must be a {want}, got {_short(gtype)}")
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
    # A tangent plane is a farm-scale frame: far from its origin distances and shapes go wrong
    # (and across the antimeridian the bounding-box centre is on the other side of the Earth).
    span_m = max(
        (max(lats) - min(lats)) * _M_PER_DEG,
        (max(lons) - min(lons)) * _M_PER_DEG * math.cos(math.radians(frame.lat0)),
    )
    if span_m > MAX_MAP_SPAN_M:
        raise InputError(
            f"{source}: the map spans {span_m / 1000:.0f} km, more than the {MAX_MAP_SPAN_M / 1000:.0f} km"
            " a local metric frame supports"
        )

    def local_ring(ring: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
        x, y = frame.to_local_arrays(np.array([p[0] for p in ring]), np.array([p[1] for p in ring]))
        return list(zip(x.tolist(), y.tolist(), strict=True))

    # Bases in one vectorised pass: a 20 MB map can hold 10^5 of them.
    base_names = [n for n, (k, _) in raw.items() if k == "base"]
    bx, by = frame.to_local_arrays(
        np.array([raw[n][1][0] for n in base_names], dtype=float),
        np.array([raw[n][1][1] for n in base_names], dtype=float),
    )
    bases: dict[str, tuple[float, float]] = {
        n: (x, y) for n, x, y in zip(base_names, bx.tolist(), by.tolist(), strict=True)
    }
    polys: dict[str, tuple[str, Polygon]] = {}
    for name, (kind, g) in raw.items():
        where = f"{source}: feature {_short(name)}"
        if kind == "base":
            continue
        poly = Polygon(local_ring(g[0]), [local_ring(r) for r in g[1:]])
        # Validity first: a symmetric bow-tie has zero signed area but its fault is the crossing.
        if not poly.is_valid:
            raise InputError(f"{where}: invalid polygon ({explain_validity(poly)})")
        # Curvature makes a ring drawn along a parallel a sliver, not a line, in the tangent
        # plane: anything under a square metre is a drawing mistake, not a farm feature.
        if poly.area < MIN_POLYGON_AREA_M2:
            raise InputError(f"{where}: polygon has (almost) zero area ({poly.area:.3g} m2)")
        polys[name] = (kind, poly)

    nfz = {n: p for n, (k, p) in polys.items() if k == "nfz"}
    regions = {n: p for n, (k, p) in polys.items() if k == "region"}
    if boundaries:
        boundary = polys[boundaries[0]][1]
        fence = boundary.buffer(_INSIDE_TOLERANCE_M)
        for name, (kind, p) in polys.items():
            if kind != "boundary" and not fence.covers(p):
                raise InputError(f"{source}: feature {name!r}: {kind} lies outside the boundary")
        outside = ~shapely.covers(fence, shapely.points(bx, by)) if base_names else np.zeros(0, bool)
        if outside.any():
            name = base_names[int(np.argmax(outside))]
            raise InputError(f"{source}: feature {name!r}: base lies outside the boundary")
    else:
        # No declared geofence: the hull of everything with a 200 m margin keeps planners bounded.
        allg = [p for _, p in polys.values()] + list(shapely.points(bx, by))
        boundary = shapely.convex_hull(shapely.GeometryCollection(allg)).buffer(200.0, join_style="mitre")
    if not bases:
        raise InputError(f"{source}: the map has no base")
    inside = {zname: shapely.contains_xy(z, bx, by) for zname, z in nfz.items()}
    for i, name in enumerate(base_names):  # the first offending base in file order
        for zname, hits in inside.items():
            if hits[i]:
                raise InputError(f"{source}: feature {name!r}: base lies inside no-fly zone {zname!r}")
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
