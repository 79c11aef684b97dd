"""Map validation (issue 2 item 8): every bad map is refused with exit 2 and one line on stderr
naming the feature and the fault, never a traceback; the shipped maps load and match the
contract; the local frame round-trips exactly."""

from __future__ import annotations

import copy
import json
import math
import os
import subprocess
import sys
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import jsonschema
import pytest
from harpia.schemas import geo
from harpia.schemas.errors import InputError
from harpia.schemas.frame import EnuFrame
from hypothesis import given, settings
from hypothesis import strategies as st

CONTRACTS = Path(__file__).parent.parent / "fixtures" / "contracts"
SHIPPED = ["farm", "campus", "campus_field"]
LON0, LAT0 = -47.9, -22.0


def square(cx: float, cy: float, h: float) -> list[list[list[float]]]:
    return [[[cx - h, cy - h], [cx + h, cy - h], [cx + h, cy + h], [cx - h, cy + h], [cx - h, cy - h]]]


def feature(name: str, kind: str, gtype: str, coords: Any) -> dict[str, Any]:
    return {
        "type": "Feature",
        "properties": {"kind": kind, "name": name},
        "geometry": {"type": gtype, "coordinates": coords},
    }


def good_map() -> dict[str, Any]:
    """A small valid map: boundary ~2 km across, one zone, one region, two bases."""
    return {
        "type": "FeatureCollection",
        "name": "test farm",
        "features": [
            feature("fence", "boundary", "Polygon", square(LON0, LAT0, 0.01)),
            feature("zone_1", "nfz", "Polygon", square(LON0, LAT0, 0.002)),
            feature("region_1", "region", "Polygon", square(LON0 + 0.005, LAT0 + 0.005, 0.001)),
            feature("base_1", "base", "Point", [LON0 - 0.005, LAT0 - 0.005]),
            feature("base_2", "base", "Point", [LON0 + 0.007, LAT0 - 0.006, 540.0]),
        ],
    }


def edit(fn: Callable[[dict[str, Any]], None]) -> str:
    d = good_map()
    fn(d)
    return json.dumps(d)


def _feat(d: dict[str, Any], name: str) -> dict[str, Any]:
    return next(f for f in d["features"] if f["properties"]["name"] == name)


def _set(path: list[Any], value: Any) -> Callable[[dict[str, Any]], None]:
    """An edit that sets d[path...] = value, where path may start with a feature name."""

    def fn(d: dict[str, Any]) -> None:
        node: Any = _feat(d, path[0]) if isinstance(path[0], str) and path[0] in _names(d) else d
        rest = path[1:] if node is not d else path
        for k in rest[:-1]:
            node = node[k]
        node[rest[-1]] = value

    return fn


def _names(d: dict[str, Any]) -> set[str]:
    return {f["properties"]["name"] for f in d["features"] if isinstance(f, dict) and "properties" in f}


def _append(f: dict[str, Any]) -> Callable[[dict[str, Any]], None]:
    return lambda d: d["features"].append(f)


BOWTIE = [
    [
        [LON0 + 0.004, LAT0 + 0.004],
        [LON0 + 0.006, LAT0 + 0.006],
        [LON0 + 0.006, LAT0 + 0.004],
        [LON0 + 0.004, LAT0 + 0.006],
        [LON0 + 0.004, LAT0 + 0.004],
    ]
]
_NESTED = "[" * 100_000 + "]" * 100_000
_HOLE_OUTSIDE = square(LON0 + 0.005, LAT0 + 0.005, 0.001) + square(LON0 - 0.005, LAT0 + 0.005, 0.0005)

# (id, file content, words the one-line message must hold). Feature names appear where the fault
# belongs to a feature.
BAD_TEXT: list[tuple[str, str | bytes, list[str]]] = [
    ("invalid_json", '{"type": "FeatureCollection", "name": "x", "features": [', ["invalid JSON"]),
    ("trailing_garbage", json.dumps(good_map()) + " }", ["invalid JSON", "Extra data"]),
    ("nan_literal", json.dumps(good_map()).replace("-22.005", "NaN", 1), ["NaN"]),
    ("infinity_literal", json.dumps(good_map()).replace("-22.005", "-Infinity", 1), ["Infinity"]),
    ("huge_number", json.dumps(good_map()).replace("-22.005", "-1e999", 1), ["out of range"]),
    ("huge_integer", json.dumps(good_map()).replace("540.0", "9" * 5000, 1), ["invalid JSON"]),
    ("empty", "", ["empty file"]),
    ("blank", "  \n\t\n", ["empty file"]),
    ("nested", _NESTED, ["nested too deeply"]),
    (
        "non_utf8",
        json.dumps(good_map()).replace("test farm", "fazenda \udcff", 1).encode("utf-8", "surrogateescape"),
        ["not UTF-8", "byte"],
    ),
    ("bom_is_not_json", b"\xef\xbb\xbf" + json.dumps(good_map()).encode(), ["invalid JSON"]),
    ("top_level_list", "[]", ["FeatureCollection"]),
    ("wrong_geojson_type", edit(_set(["type"], "Feature")), ["FeatureCollection", "'Feature'"]),
    ("geometry_collection", edit(_set(["type"], "GeometryCollection")), ["FeatureCollection"]),
    ("missing_map_name", edit(lambda d: d.pop("name")), ["name"]),
    ("no_features", edit(_set(["features"], [])), ["features", "non-empty"]),
    ("features_not_list", edit(_set(["features"], {"a": 1})), ["features"]),
    ("feature_not_object", edit(lambda d: d["features"].insert(1, "zone")), ["features[1]", "object"]),
    ("feature_wrong_type", edit(_set(["zone_1", "type"], "Polygon")), ["features[1]", "'Feature'"]),
    (
        "missing_feature_name",
        edit(lambda d: d["features"][2]["properties"].pop("name")),
        ["features[2]", "properties.name"],
    ),
    ("empty_feature_name", edit(_set(["base_1", "properties", "name"], "  ")), ["features[3]", "name"]),
    ("name_not_string", edit(_set(["base_1", "properties", "name"], 7)), ["features[3]", "name"]),
    ("missing_properties", edit(lambda d: d["features"][3].pop("properties")), ["features[3]", "properties"]),
    (
        "duplicate_name",
        edit(_append(feature("region_1", "region", "Polygon", square(LON0 - 0.005, LAT0 + 0.005, 0.001)))),
        ["'region_1'", "duplicate name"],
    ),
    ("unknown_kind", edit(_set(["region_1", "properties", "kind"], "lake")), ["'region_1'", "unknown kind 'lake'"]),
    ("missing_kind", edit(lambda d: _feat(d, "region_1")["properties"].pop("kind")), ["'region_1'", "unknown kind"]),
    ("missing_geometry", edit(_set(["zone_1", "geometry"], None)), ["'zone_1'", "missing geometry"]),
    (
        "base_as_polygon",
        edit(_set(["base_1", "geometry"], {"type": "Polygon", "coordinates": square(LON0, LAT0, 1e-4)})),
        ["'base_1'", "must be a Point"],
    ),
    (
        "nfz_as_point",
        edit(_set(["zone_1", "geometry"], {"type": "Point", "coordinates": [LON0, LAT0]})),
        ["'zone_1'", "must be a Polygon"],
    ),
    (
        "multipolygon_region",
        edit(_set(["region_1", "geometry", "type"], "MultiPolygon")),
        ["'region_1'", "must be a Polygon", "MultiPolygon"],
    ),
    (
        "unclosed_ring",
        edit(lambda d: _feat(d, "zone_1")["geometry"]["coordinates"][0].pop()),
        ["'zone_1'", "not closed"],
    ),
    (
        "short_ring",
        edit(_set(["zone_1", "geometry", "coordinates"], [[[LON0, LAT0], [LON0 + 1e-3, LAT0], [LON0, LAT0]]])),
        ["'zone_1'", "at least 4"],
    ),
    ("no_rings", edit(_set(["zone_1", "geometry", "coordinates"], [])), ["'zone_1'", "rings"]),
    ("ring_not_list", edit(_set(["zone_1", "geometry", "coordinates"], [5])), ["'zone_1'", "ring"]),
    (
        "self_intersecting",
        edit(_set(["region_1", "geometry", "coordinates"], BOWTIE)),
        ["'region_1'", "Self-intersection"],
    ),
    (
        "collinear_ring",
        edit(
            _set(
                ["region_1", "geometry", "coordinates"],
                [
                    [
                        [LON0, LAT0 + 0.004],
                        [LON0 + 0.001, LAT0 + 0.004],
                        [LON0 + 0.002, LAT0 + 0.004],
                        [LON0, LAT0 + 0.004],
                    ]
                ],
            )
        ),
        ["'region_1'", "zero area"],
    ),
    (
        "hole_outside_shell",
        edit(_set(["region_1", "geometry", "coordinates"], _HOLE_OUTSIDE)),
        ["'region_1'", "invalid polygon"],
    ),
    ("lon_out_of_range", edit(_set(["base_1", "geometry", "coordinates"], [200.0, LAT0])), ["'base_1'", "longitude"]),
    ("lat_out_of_range", edit(_set(["base_1", "geometry", "coordinates"], [LON0, -95.0])), ["'base_1'", "latitude"]),
    (
        "coordinate_string",
        edit(_set(["base_1", "geometry", "coordinates"], ["-47.9", LAT0])),
        ["'base_1'", "not a number"],
    ),
    ("coordinate_bool", edit(_set(["base_1", "geometry", "coordinates"], [True, LAT0])), ["'base_1'", "not a number"]),
    ("coordinate_null", edit(_set(["base_1", "geometry", "coordinates"], [None, LAT0])), ["'base_1'", "not a number"]),
    (
        "position_too_long",
        edit(_set(["base_1", "geometry", "coordinates"], [LON0, LAT0, 0, 0])),
        ["'base_1'", "[lon, lat]"],
    ),
    (
        "position_in_ring_bad",
        edit(lambda d: _feat(d, "zone_1")["geometry"]["coordinates"][0].__setitem__(2, [LON0])),
        ["'zone_1'", "ring 0[2]"],
    ),
    (
        "base_in_nfz",
        edit(_set(["base_1", "geometry", "coordinates"], [LON0 + 0.0005, LAT0])),
        ["'base_1'", "inside no-fly zone 'zone_1'"],
    ),
    (
        "two_boundaries",
        edit(_append(feature("fence_2", "boundary", "Polygon", square(LON0, LAT0, 0.02)))),
        ["more than one boundary", "fence", "fence_2"],
    ),
    (
        "region_outside_boundary",
        edit(_set(["region_1", "geometry", "coordinates"], square(LON0 + 0.02, LAT0, 0.001))),
        ["'region_1'", "outside the boundary"],
    ),
    (
        "region_straddles_boundary",
        edit(_set(["region_1", "geometry", "coordinates"], square(LON0 + 0.01, LAT0, 0.001))),
        ["'region_1'", "outside the boundary"],
    ),
    (
        "nfz_outside_boundary",
        edit(_append(feature("zone_2", "nfz", "Polygon", square(LON0 - 0.05, LAT0, 0.001)))),
        ["'zone_2'", "outside the boundary"],
    ),
    (
        "base_outside_boundary",
        edit(_set(["base_2", "geometry", "coordinates"], [LON0 + 0.03, LAT0])),
        ["'base_2'", "outside the boundary"],
    ),
    (
        "no_base",
        edit(lambda d: d.__setitem__("features", [f for f in d["features"] if f["properties"]["kind"] != "base"])),
        ["no base"],
    ),
    (
        "map_too_wide",
        edit(
            lambda d: d.__setitem__(
                "features", [*d["features"][1:], feature("base_far", "base", "Point", [LON0 + 2.0, LAT0])]
            )
        ),
        ["spans", "km"],
    ),
    (
        "duplicate_json_key",
        json.dumps(good_map()).replace('"name": "test farm"', '"name": "a", "name": "b"', 1),
        ["duplicate key 'name'"],
    ),
    ("long_feature_name", edit(_set(["base_1", "properties", "name"], "b" * 500)), ["features[3]", "longer than"]),
]


def _write(tmp: Path, case_id: str, content: str | bytes) -> Path:
    p = tmp / f"{case_id}.geojson"
    if isinstance(content, bytes):
        p.write_bytes(content)
    else:
        p.write_text(content, encoding="utf-8")
    return p


def test_the_good_map_is_good() -> None:
    m = geo.map_from_geojson(good_map(), "good")
    assert sorted(m.bases) == ["base_1", "base_2"]
    assert list(m.regions) == ["region_1"] and list(m.nfz) == ["zone_1"]
    # 0.02 degrees square at 22 S: ~2214 m north-south x ~2064 m east-west.
    assert m.boundary.area == pytest.approx(0.02 * 110_700 * 0.02 * 111_320 * math.cos(math.radians(22)), rel=0.01)


@pytest.mark.parametrize(("case_id", "content", "words"), BAD_TEXT, ids=[c[0] for c in BAD_TEXT])
def test_bad_map_message_names_feature_and_fault(
    tmp_path: Path, case_id: str, content: str | bytes, words: list[str]
) -> None:
    p = _write(tmp_path, case_id, content)
    with pytest.raises(InputError) as ei:
        geo.load_map(p)
    msg = str(ei.value)
    assert "\n" not in msg and len(msg) < 400, msg
    assert msg.startswith(str(p)), msg
    for w in words:
        assert w in msg, (w, msg)


def _fs_cases(tmp: Path) -> list[tuple[str, Path, list[str]]]:
    d = tmp / "a_directory.geojson"
    d.mkdir()
    big = tmp / "big.geojson"
    with open(big, "wb") as f:  # sparse: the size check must fire before any read
        f.truncate(geo.MAX_MAP_BYTES + 1)
    fifo = tmp / "fifo.geojson"
    os.mkfifo(fifo)
    return [
        ("directory", d, ["is a directory"]),
        ("missing", tmp / "nope.geojson", ["no such"]),
        ("too_large", big, ["too large", str(geo.MAX_MAP_BYTES)]),
        ("fifo", fifo, ["not a regular file"]),
    ]


def test_file_system_faults(tmp_path: Path) -> None:
    for case_id, p, words in _fs_cases(tmp_path):
        with pytest.raises(InputError) as ei:
            geo.load_map(p)
        msg = str(ei.value)
        assert all(w in msg for w in words), (case_id, msg)


def test_really_large_file_is_refused(tmp_path: Path) -> None:
    # A real 20 MB + 1 byte map (valid JSON up to that size): refused by size, not parsed.
    d = good_map()
    d["padding"] = "x" * (geo.MAX_MAP_BYTES - len(json.dumps(d)) + 100)
    p = tmp_path / "huge.geojson"
    p.write_text(json.dumps(d))
    assert p.stat().st_size > geo.MAX_MAP_BYTES
    with pytest.raises(InputError, match="too large"):
        geo.load_map(p)
    d["padding"] = "x" * (geo.MAX_MAP_BYTES - len(json.dumps(d)) - 100)
    p.write_text(json.dumps(d))
    assert geo.load_map(p).name == "test farm"  # just under the limit: accepted


def test_unreadable_file(tmp_path: Path) -> None:
    # A path below a regular file (ENOTDIR) cannot be read by anyone, root included (CI runs as
    # root, which permission bits would not stop).
    p = _write(tmp_path, "locked", json.dumps(good_map()))
    with pytest.raises(InputError, match="cannot read"):
        geo.load_map(p / "map.geojson")


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_nan_from_python_objects(bad: float) -> None:
    d = good_map()
    _feat(d, "base_1")["geometry"]["coordinates"] = [LON0, bad]
    with pytest.raises(InputError, match=r"'base_1'.*NaN or infinite"):
        geo.map_from_geojson(d, "m")
    d = good_map()
    _feat(d, "base_2")["geometry"]["coordinates"][2] = bad  # altitude too
    with pytest.raises(InputError, match="'base_2'"):
        geo.map_from_geojson(d, "m")


def test_features_may_touch_the_boundary() -> None:
    d = good_map()
    _feat(d, "region_1")["geometry"]["coordinates"] = square(LON0 + 0.009, LAT0, 0.001)  # edge on the fence
    _feat(d, "base_2")["geometry"]["coordinates"] = [LON0 + 0.01, LAT0 - 0.006]
    m = geo.map_from_geojson(d, "m")
    assert "region_1" in m.regions


def test_map_without_boundary_gets_a_margin() -> None:
    d = good_map()
    d["features"] = d["features"][1:]
    m = geo.map_from_geojson(d, "m")
    for p in [*m.nfz.values(), *m.regions.values()]:
        assert m.boundary.contains(p.buffer(150.0))


def _run_cli(path: Path | str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "harpia", "map", "check", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
    )


def assert_clean_refusal(r: subprocess.CompletedProcess[str], words: list[str], what: str) -> None:
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, (what, r.returncode, r.stderr)
    assert len(lines) == 1, (what, r.stderr)
    assert "Traceback" not in r.stderr and r.stdout == "", (what, r.stdout, r.stderr)
    for w in words:
        assert w in lines[0], (what, w, lines[0])


def test_cli_main_refuses_every_bad_map_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # The CLI's own main() in this process for every case (fast); a subprocess for a sample below.
    from harpia.cli import main

    cases = [(c, _write(tmp_path, c, content), words) for c, content, words in BAD_TEXT]
    cases += _fs_cases(tmp_path)
    for case_id, p, words in cases:
        rc = main(["map", "check", str(p)])
        out = capsys.readouterr()
        assert_clean_refusal(subprocess.CompletedProcess([], rc, out.out, out.err), words, case_id)


# A real process for a few faults of each layer (file system, JSON, geometry, map rules); the
# corpus test (test_inputs_corpus.py) runs every corpus map through a process too.
CLI_SAMPLE = ["missing", "too_large", "nan_literal", "self_intersecting", "base_in_nfz", "feature_not_object"]


@pytest.mark.integration  # `python -m harpia` processes
def test_cli_process_refuses_bad_maps_in_one_line(tmp_path: Path) -> None:
    cases = [(c, _write(tmp_path, c, content), words) for c, content, words in BAD_TEXT if c in CLI_SAMPLE]
    cases += [c for c in _fs_cases(tmp_path) if c[0] in CLI_SAMPLE]
    assert len(cases) == len(CLI_SAMPLE)
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(lambda c: _run_cli(c[1]), cases))
    for (case_id, _, words), r in zip(cases, results, strict=True):
        assert_clean_refusal(r, words, case_id)


@pytest.mark.integration  # `python -m harpia` processes
@pytest.mark.parametrize("name", SHIPPED)
def test_cli_accepts_shipped_maps(name: str) -> None:
    r = subprocess.run(
        [sys.executable, "-m", "harpia", "map", "check", "--json", name], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["bases"] and s["regions"] and s["nfz"]


@pytest.mark.integration  # `python -m harpia` processes
def test_cli_usage_errors_are_exit_2() -> None:
    r = subprocess.run([sys.executable, "-m", "harpia", "map"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    r = subprocess.run(
        [sys.executable, "-m", "harpia", "map", "check", "no_such_map"], capture_output=True, text=True, timeout=60
    )
    assert_clean_refusal(r, ["no_such_map", "no such map"], "unknown name")


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_maps_match_contract(name: str) -> None:
    schema = json.loads((CONTRACTS / "map.schema.json").read_text())
    path = geo.shipped_maps()[name]
    doc = json.loads(Path(path).read_text())
    jsonschema.validate(doc, schema)
    m = geo.load_map(path)
    assert len(m.bases) >= 3 and len(m.regions) >= 6 and m.nfz
    for n, poly in [*m.regions.items(), *m.nfz.items()]:
        assert poly.is_valid, n
        assert m.boundary.buffer(0.01).covers(poly), n


def test_good_test_map_matches_contract_and_bad_ones_the_validator_catches() -> None:
    # Schema and validator agree on the good map; the schema alone misses faults the validator finds.
    schema = json.loads((CONTRACTS / "map.schema.json").read_text())
    jsonschema.validate(good_map(), schema)
    d = good_map()
    _feat(d, "region_1")["geometry"]["coordinates"] = BOWTIE
    jsonschema.validate(d, schema)
    with pytest.raises(InputError):
        geo.map_from_geojson(d, "m")


# The frame: exact to < 1 mm over 10 km, anywhere a farm can be.
@settings(max_examples=300, deadline=None)
@given(
    lon0=st.floats(-179.0, 179.0),
    lat0=st.floats(-85.0, 85.0),
    x=st.floats(-10_000.0, 10_000.0),
    y=st.floats(-10_000.0, 10_000.0),
)
def test_frame_round_trip_local_first(lon0: float, lat0: float, x: float, y: float) -> None:
    f = EnuFrame(lon0, lat0)
    lon, lat = f.to_wgs84(x, y)
    x2, y2 = f.to_local(lon, lat)
    assert math.hypot(x2 - x, y2 - y) < 1e-3


@settings(max_examples=300, deadline=None)
@given(
    lon0=st.floats(-179.0, 179.0),
    lat0=st.floats(-85.0, 85.0),
    dlon=st.floats(-0.09, 0.09),
    dlat=st.floats(-0.09, 0.09),
)
def test_frame_round_trip_wgs84_first(lon0: float, lat0: float, dlon: float, dlat: float) -> None:
    f = EnuFrame(lon0, lat0)
    # |offsets| <= 0.09 degrees of arc: within 10 km of the origin at any latitude.
    lon, lat = lon0 + dlon / math.cos(math.radians(lat0)), lat0 + dlat
    x, y = f.to_local(lon, lat)
    lon2, lat2 = f.to_wgs84(x, y)
    # 1 mm is ~9e-9 degrees of latitude; longitude shrinks with cos(lat).
    assert abs(lat2 - lat) * 111_320 < 1e-3
    assert abs(lon2 - lon) * 111_320 * math.cos(math.radians(lat)) < 1e-3


def test_frame_distances_are_metric() -> None:
    f = EnuFrame(LON0, LAT0)
    # One minute of latitude near 22 S is ~1845.5 m on WGS84 (meridian arc).
    x, y = f.to_local(LON0, LAT0 + 1 / 60)
    assert abs(x) < 0.01 and y == pytest.approx(1845.5, abs=0.1)


def test_shipped_map_round_trip_through_its_frame() -> None:
    m = geo.resolve_map("farm")
    for name, (x, y) in m.bases.items():
        lon, lat = m.to_wgs84(x, y)
        src = next(ft["geometry"]["coordinates"] for ft in m.geojson["features"] if ft["properties"]["name"] == name)
        assert abs(lon - src[0]) < 1e-8 and abs(lat - src[1]) < 1e-8, name


def test_good_map_is_not_mutated_by_loading() -> None:
    d = good_map()
    before = copy.deepcopy(d)
    geo.map_from_geojson(d, "m")
    assert d == before
