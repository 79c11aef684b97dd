"""Every planner: valid routes by an independent shapely check, never shorter than the optimum,
straight when free, "no route" when the destination is enclosed; regression on shipped maps."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import shapely
from harpia.schemas.geo import resolve_map
from harpia.schemas.routing import visgraph
from harpia.schemas.routing.collision import CollisionModel, collision_model
from harpia.schemas.routing.route import NoRoute, Route
from harpia.services.paths import planners
from hypothesis import given, settings
from hypothesis import strategies as st
from test_paths_maps import free_pair, make_map, random_map
from test_paths_visgraph import independent_ok

PLANNERS = ["rrt", "hga", "pfp"]
# Small budgets keep the property tests fast; validity must hold at any budget.
FAST = {"rrt": {"trials": 3}, "hga": {"population": 24, "generations": 12}, "pfp": {"cells": 120}}


@pytest.mark.parametrize("name", PLANNERS)
@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_random_maps_valid_and_not_shorter_than_optimum(name: str, seed: int) -> None:
    fmap = random_map(seed, n=6)
    cm = CollisionModel(fmap, 10.0)
    rng = np.random.default_rng(seed)
    o, d = free_pair(fmap, rng, 10.0)
    opt = visgraph.plan(cm, o, d)
    r = planners.run(name, cm, o, d, np.random.default_rng(seed), **FAST[name])
    if isinstance(opt, NoRoute):
        assert isinstance(r, NoRoute)
        return
    if isinstance(r, NoRoute):
        return  # allowed (counted in the benchmark), never an invalid route
    assert r.planner == name and r.points[0] == o and r.points[-1] == d
    assert cm.route_ok(r.points) and independent_ok(cm, r.points)
    assert r.length_m >= opt.length_m - 1e-6


@pytest.mark.parametrize("name", PLANNERS)
def test_straight_line_when_free(name: str) -> None:
    cm = CollisionModel(make_map([shapely.box(300, 300, 400, 400)], [(-690, -690)]), 10.0)
    r = planners.run(name, cm, (-500.0, -500.0), (-100.0, 200.0), np.random.default_rng(0))
    assert isinstance(r, Route) and len(r.points) == 2


@pytest.mark.parametrize("name", PLANNERS)
def test_enclosed_destination(name: str) -> None:
    bars = [
        shapely.box(-300, -300, 300, -200),
        shapely.box(-300, 200, 300, 300),
        shapely.box(-300, -300, -200, 300),
        shapely.box(200, -300, 300, 300),
    ]
    cm = CollisionModel(make_map(bars, [(-690, -690)]), 10.0)
    r = planners.run(name, cm, (-600.0, -600.0), (0.0, 0.0), np.random.default_rng(0), **FAST[name])
    assert isinstance(r, NoRoute) and r.planner == name


@pytest.mark.parametrize("name", PLANNERS)
def test_star_and_u_zones(name: str) -> None:
    from test_paths_maps import star, u_shape

    # The pocket of a U and the arms of a star: the original's per-edge chance constraint failed here.
    cm = CollisionModel(make_map([u_shape(0, 0, 200, 0.0), star(400, -400, 200, 0.3)], [(-690, -690)]), 10.0)
    for o, d in (((0.0, 60.0), (0.0, -400.0)), ((150.0, -650.0), (650.0, -150.0))):
        r = planners.run(name, cm, o, d, np.random.default_rng(1))
        assert isinstance(r, Route), r
        assert independent_ok(cm, r.points)
        assert r.length_m <= 1.5 * visgraph.shortest_length(cm, o, d)


@pytest.mark.parametrize("name", PLANNERS)
def test_same_seed_same_route(name: str) -> None:
    fmap = random_map(11)
    cm = CollisionModel(fmap, 10.0)
    o, d = free_pair(fmap, np.random.default_rng(5), 10.0, 900.0)
    a = planners.run(name, cm, o, d, np.random.default_rng(3), **FAST[name])
    b = planners.run(name, cm, o, d, np.random.default_rng(3), **FAST[name])
    assert a == b


@pytest.mark.parametrize("mapname", ["campus", "campus_field"])
@pytest.mark.parametrize("name", PLANNERS)
def test_shipped_campus_pairs(mapname: str, name: str) -> None:
    fmap = resolve_map(mapname)
    cm = collision_model(fmap)
    names = fmap.names()
    for i, (a, b) in enumerate(itertools.combinations(names, 2)):
        o, d = fmap.location(a), fmap.location(b)
        r = planners.run(name, cm, o, d, np.random.default_rng(i), **FAST[name])
        assert isinstance(r, Route), (a, b, r)
        assert independent_ok(cm, r.points), (a, b)
        assert r.length_m >= visgraph.shortest_length(cm, o, d) - 1e-6


@pytest.mark.parametrize("name", PLANNERS)
def test_shipped_farm_pairs(name: str) -> None:
    fmap = resolve_map("farm")
    cm = collision_model(fmap)
    for i, (a, b) in enumerate(itertools.combinations(fmap.names(), 2)):
        o, d = fmap.location(a), fmap.location(b)
        r = planners.run(name, cm, o, d, np.random.default_rng(i), **FAST[name])
        assert isinstance(r, Route), (a, b, r)
        assert cm.route_ok(r.points) and independent_ok(cm, r.points)
        assert math.isfinite(r.length_m)


def test_selector_model_is_data_and_answers_with_a_known_planner() -> None:
    import json
    from importlib import resources

    from harpia.services.paths import selector
    from sklearn.neighbors import KNeighborsClassifier

    text = resources.files("harpia.services.paths").joinpath("selector.json").read_text()
    doc = json.loads(text)
    m = selector.model_from_dict(doc)
    assert m.k == 3 and set(m.classes) <= {"hga", "rrt", "pfp"}
    knn = KNeighborsClassifier(n_neighbors=3).fit(m.points, [m.classes[i] for i in m.labels])
    rng = np.random.default_rng(0)
    x = np.column_stack([rng.integers(0, 4, 50), rng.uniform(0, 6000, 50), rng.uniform(0, 100, 50)])
    assert [m.predict(v) for v in x] == list(knn.predict((x - m.mean) / m.scale))
    cm = collision_model(resolve_map("campus"))
    o, d = cm.fmap.location("base_1"), cm.fmap.location("region_3")
    # Its speed (target < 1 ms a query) is no test's business: a loaded machine fails any bound.
    choices = {selector.choose(m, cm, o, d, 50.0) for _ in range(3)}
    assert len(choices) == 1 and choices <= set(m.classes)  # one answer, a known planner


def test_labels_follow_equations_13_to_16() -> None:
    from harpia.bench.selector_train import BATTERY, label

    def row(pair: str, straight: float, **runs: dict[str, float] | None) -> dict[str, object]:
        return {"pair": pair, "crossed": 1, "straight": straight, **runs}

    rows = [
        # Pair a: rrt is as short as hga and much faster -> rrt; pfp has no route and never wins.
        row("a", 100.0, hga={"t": 0.5, "l": 110.0, "q": 4}, rrt={"t": 0.01, "l": 110.0, "q": 4}, pfp=None),
        # Pair b: all equal -> the tie goes to the first of hga, rrt, pfp.
        row(
            "b",
            100.0,
            hga={"t": 0.0, "l": 100.0, "q": 2},
            rrt={"t": 0.0, "l": 100.0, "q": 2},
            pfp={"t": 0.0, "l": 100.0, "q": 2},
        ),
        # Pair c: pfp much shorter (and the only difference) -> pfp.
        row(
            "c",
            100.0,
            hga={"t": 0.1, "l": 300.0, "q": 3},
            rrt={"t": 0.1, "l": 300.0, "q": 3},
            pfp={"t": 0.1, "l": 120.0, "q": 3},
        ),
    ]
    out = label(rows)
    assert len(out) == 3 * len(BATTERY)
    got = {(d["pair"], d["battery"]): d["label"] for d in out}
    assert all(got[("a", b)] == "rrt" for b in BATTERY)
    assert all(got[("b", b)] == "hga" for b in BATTERY)
    assert all(got[("c", b)] == "pfp" for b in BATTERY)
    # The fitness is a sum of five terms each normalised to [0, 1].
    assert all(0.0 <= f <= 5.0 for d in out for f in d["fit"].values())
    assert "pfp" not in next(d for d in out if d["pair"] == "a")["fit"]
