"""Fuzzing the file loaders: any mutation of a valid map, mission or drone profile, and any text,
gives a valid object or an InputError in one line, never another exception."""

from __future__ import annotations

import copy
import functools
import json
import tempfile
from pathlib import Path
from typing import Any

from harpia.schemas import geo
from harpia.schemas.drone import DEFAULT_PROFILE, load_profile
from harpia.schemas.errors import InputError
from harpia.schemas.missionfile import parse_mission
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

json_values = st.recursive(
    st.one_of(
        st.none(),
        st.booleans(),
        st.integers(-(10**6), 10**6),
        st.floats(-1e3, 1e3),
        st.floats(allow_nan=True, allow_infinity=True),
        st.text(max_size=10),
        st.sampled_from(["base_1", "region_1", "nfz", "base", "region", "Polygon", "Point", "take_image"]),
    ),
    lambda inner: st.one_of(st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=6), inner, max_size=4)),
    max_leaves=12,
)


def _paths(node: Any, here: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [here]
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, (*here, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _paths(v, (*here, i))
    return out


@st.composite
def mutated(draw: st.DrawFn, doc: Any, n_max: int = 3) -> Any:
    """`doc` with 1..n_max edits at random places: replace a value, delete it, or duplicate it."""
    d = copy.deepcopy(doc)
    for _ in range(draw(st.integers(1, n_max))):
        paths = [p for p in _paths(d) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = d
        for k in path[:-1]:
            parent = parent[k]
        op = draw(st.sampled_from(["replace", "delete", "copy_here"]))
        if op == "replace":
            parent[path[-1]] = draw(json_values)
        elif op == "delete":
            del parent[path[-1]]
        elif isinstance(parent, list):
            parent.insert(path[-1], copy.deepcopy(parent[path[-1]]))
    return d


def _one_line(e: InputError) -> None:
    assert "\n" not in str(e) and str(e), str(e)


SMALL_MAP = {
    "type": "FeatureCollection",
    "name": "fuzz",
    "features": [
        {
            "type": "Feature",
            "properties": {"kind": "boundary", "name": "fence"},
            "geometry": {
                "type": "Polygon",
                "coordinates": [
                    [[-47.91, -22.01], [-47.89, -22.01], [-47.89, -21.99], [-47.91, -21.99], [-47.91, -22.01]]
                ],
            },
        },
        {
            "type": "Feature",
            "properties": {"kind": "nfz", "name": "barn"},
            "geometry": {
                "type": "Polygon",
                "coordinates": [[[-47.902, -22.002], [-47.898, -22.002], [-47.898, -21.998], [-47.902, -22.002]]],
            },
        },
        {
            "type": "Feature",
            "properties": {"kind": "region", "name": "field"},
            "geometry": {
                "type": "Polygon",
                "coordinates": [
                    [
                        [-47.896, -21.996],
                        [-47.894, -21.996],
                        [-47.894, -21.994],
                        [-47.896, -21.994],
                        [-47.896, -21.996],
                    ],
                    [[-47.8955, -21.9955], [-47.8945, -21.9955], [-47.895, -21.9945], [-47.8955, -21.9955]],
                ],
            },
        },
        {
            "type": "Feature",
            "properties": {"kind": "base", "name": "home"},
            "geometry": {"type": "Point", "coordinates": [-47.905, -22.005]},
        },
    ],
}


def test_small_map_is_valid() -> None:
    m = geo.map_from_geojson(SMALL_MAP, "fuzz")
    assert list(m.regions) == ["field"] and list(m.nfz) == ["barn"] and list(m.bases) == ["home"]


@FUZZ
@given(doc=mutated(SMALL_MAP))
def test_mutated_maps(doc: Any) -> None:
    try:
        m = geo.map_from_geojson(doc, "fuzz")
    except InputError as e:
        _one_line(e)
        return
    # Accepted: then it must really be a sound map.
    assert m.bases and m.boundary.is_valid
    for p in [*m.nfz.values(), *m.regions.values()]:
        assert p.is_valid and p.area >= geo.MIN_POLYGON_AREA_M2


@settings(max_examples=40, deadline=None)
@given(doc=mutated(json.loads(Path(geo.shipped_maps()["campus"]).read_text()), n_max=2))
def test_mutated_shipped_map(doc: Any) -> None:
    try:
        geo.map_from_geojson(doc, "campus")
    except InputError as e:
        _one_line(e)


GOOD_MISSION = json.loads((FIXTURES / "missions" / "campus_events.json").read_text())


@functools.cache
def campus() -> geo.FarmMap:
    return geo.resolve_map("campus")


@FUZZ
@given(doc=mutated(GOOD_MISSION))
def test_mutated_missions(doc: Any) -> None:
    fmap = campus()
    try:
        spec = parse_mission(doc, fmap, DEFAULT_PROFILE, "m")
    except InputError as e:
        _one_line(e)
        return
    assert spec.start in fmap.bases and all(g.region in fmap.regions for g in spec.goals)


GOOD_PROFILE = json.loads((FIXTURES / "profiles" / "heavy_quad.json").read_text())


@FUZZ
@given(doc=mutated(GOOD_PROFILE), toml=st.booleans())
def test_mutated_profiles(doc: Any, toml: bool) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / ("p.toml" if toml else "p.json")
        p.write_text(_toml(doc) if toml and isinstance(doc, dict) else json.dumps(doc))
        try:
            prof = load_profile(p)
        except InputError as e:
            _one_line(e)
            return
    assert prof.cruise_speed_mps <= prof.max_speed_mps and prof.battery.discharge_pct_s > 0


def _toml(d: dict[str, Any]) -> str:
    """Enough TOML for the fuzzer: tables of scalars and arrays; other values as JSON text."""
    top = [f"{json.dumps(k)} = {_tv(v)}" for k, v in d.items() if not isinstance(v, dict)]
    tables = [f"[{json.dumps(k)}]\n" + "\n".join(f"{json.dumps(k2)} = {_tv(v2)}" for k2, v2 in v.items())
              for k, v in d.items() if isinstance(v, dict)]  # fmt: skip
    return "\n".join(top) + "\n" + "\n".join(tables) + "\n"


def _tv(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float) and v != v:
        return "nan"
    if isinstance(v, float) and v in (float("inf"), float("-inf")):
        return "inf" if v > 0 else "-inf"
    return json.dumps(v)  # may be invalid TOML (null, nested objects): refusing it is the point


@FUZZ
@given(text=st.text(max_size=200))
def test_random_text_as_json(text: str) -> None:
    try:
        geo.parse_map(text, "t")
    except InputError as e:
        _one_line(e)
