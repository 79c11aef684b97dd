"""The paths service as a real process behind a real router, over Zenoh on loopback."""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest
from harpia.schemas.base import GeoPoint
from harpia.schemas.geo import resolve_map
from harpia.schemas.paths import CoverageRequest, RouteReply, RouteRequest
from harpia.schemas.topics import decode, topic
from harpia.services.mesh.zenoh_bus import ZenohBus
from harpia.testing import WAIT_S, router, service_process

pytestmark = pytest.mark.integration


@pytest.fixture
def mesh() -> Iterator[str]:
    # A real router and the service as real processes on a free loopback port, both stopped after.
    with (
        router() as ep,
        service_process(
            [
                "-m",
                "harpia.services.paths.service",
                "--endpoint",
                ep,
                "--map",
                "campus",
                "--max-seconds",
                "60",
            ]
        ),
    ):
        yield ep


def test_route_and_coverage_over_zenoh(mesh: str) -> None:
    fmap = resolve_map("campus")

    def geo(name: str) -> GeoPoint:
        lon, lat = fmap.to_wgs84(*fmap.location(name))
        return GeoPoint(lon=lon, lat=lat)

    with ZenohBus(endpoint=mesh) as bus:
        bus.subscribe(topic("paths/reply"))
        assert not bus.wait_for({"uav1/paths"}, timeout=WAIT_S), "paths service did not come up"
        bus.publish(topic("paths/request"), RouteRequest(req_id=11, origin=geo("base_1"), dest=geo("region_4")))
        bus.publish(topic("paths/request"), CoverageRequest(req_id=12, region="region_1", task="survey"))
        got = {}
        deadline = time.monotonic() + WAIT_S  # ends at the answers
        while len(got) < 2 and time.monotonic() < deadline:
            env = bus.recv(0.2)
            if env is not None:
                rep = decode(topic("paths/reply"), env.payload)
                got[rep.req_id] = rep
    assert set(got) == {11, 12}
    r = got[11]
    assert isinstance(r, RouteReply) and r.ok and r.waypoints[0] == geo("base_1") and r.waypoints[-1] == geo("region_4")
    assert got[12].ok and got[12].length_m > 0
