"""The Zenoh configuration every session gets: explicit endpoints, no scouting, connect retries."""

from __future__ import annotations

import json
import time
from typing import Any

import pytest
from harpia.schemas.errors import MeshError
from harpia.services.mesh.zenoh_bus import ZenohBus, make_config
from harpia.testing import WAIT_S, endpoint, free_port


def get(c: Any, key: str) -> Any:
    return json.loads(c.get_json(key))


def test_client_config_is_explicit_and_retries() -> None:
    c = make_config("client", ["tcp/127.0.0.1:7447"], connect_timeout_ms=1234)
    assert get(c, "mode") == "client"
    assert get(c, "scouting/multicast/enabled") is False
    assert get(c, "connect/endpoints") == ["tcp/127.0.0.1:7447"]
    assert get(c, "connect/timeout_ms") == 1234
    assert get(c, "connect/exit_on_failure") is True
    assert get(c, "connect/retry")["period_init_ms"] == 50
    assert get(c, "transport/link/tx/lease") == 1000


def test_router_config_listens_and_gossips() -> None:
    c = make_config("router", None, ["tcp/127.0.0.1:7500"])
    assert get(c, "mode") == "router"
    assert get(c, "listen/endpoints") == ["tcp/127.0.0.1:7500"]
    assert get(c, "scouting/gossip/enabled") is True
    assert get(c, "scouting/multicast/enabled") is False


def test_extra_keys_are_inserted() -> None:
    c = make_config("client", ["tcp/127.0.0.1:7447"], extra={"timestamping/enabled": {"router": True}})
    assert get(c, "timestamping/enabled") == {"router": True}


@pytest.mark.integration  # opens (tries to open) a real Zenoh session
def test_no_router_is_a_mesh_error_after_the_connect_timeout() -> None:
    ep = endpoint(free_port())  # nothing listens there
    t0 = time.monotonic()
    with pytest.raises(MeshError, match="cannot open Zenoh session"):
        ZenohBus(endpoint=ep, connect_timeout_ms=300)
    took = time.monotonic() - t0
    # It retried for the connect timeout (a load only lengthens that) and then gave up: the
    # upper bound only says it did not hang; how promptly is not a test's business.
    assert 0.25 <= took < WAIT_S
