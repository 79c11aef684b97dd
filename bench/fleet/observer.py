"""The observer: a passive process on the mesh that timestamps every control message it sees,
for the request -> answer latencies (analysis.latencies pairs them after the run)."""

from __future__ import annotations

import json
import time

from harpia.schemas.topics import VEHICLE_COMMAND, VEHICLE_REPLY
from harpia.services.mesh.outpaths import atomic_write_text
from harpia.services.mesh.signals import StopOnSignal

# Key expressions (below harpia/<uav>/) whose arrivals the observer keeps.
OBSERVED = ("fault/*", "planning/*", "paths/*", VEHICLE_COMMAND, VEHICLE_REPLY)


def observe(endpoint: str, out: str, lease_ms: int = 0) -> int:
    """Subscribe to every drone's control keys, keep (monotonic time, key, payload) per sample,
    write them as JSON lines at SIGTERM. The callback only appends: the time is taken on Zenoh's
    thread as the sample arrives, not when some loop gets to it."""
    import zenoh
    from harpia.services.mesh.zenoh_bus import (
        LIVELINESS_PREFIX,
        close_session,
        make_config,
        open_session,
        undeclare,
    )

    got: list[tuple[float, str, bytes]] = []
    stop = StopOnSignal()

    def cb(s: zenoh.Sample) -> None:
        got.append((time.monotonic(), str(s.key_expr), s.payload.to_bytes()))

    extra = {"transport/link/tx/lease": lease_ms} if lease_ms else None
    session = open_session(make_config("client", [endpoint], extra=extra), endpoint)
    try:
        subs = [session.declare_subscriber(f"harpia/*/{k}", cb) for k in OBSERVED]
        token = session.liveliness().declare_token(f"{LIVELINESS_PREFIX}/fleet-observer/observer")
        print("ready", flush=True)
        stop.wait()
        undeclare(token)
        for s in subs:
            undeclare(s)
    finally:
        close_session(session)
    text = "".join(
        json.dumps({"t": t, "key": key, "p": p.decode("utf-8", "replace")}) + "\n" for t, key, p in list(got)
    )
    atomic_write_text("--out", out, text)
    return 0
