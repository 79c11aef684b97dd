"""`harpia replay FILE --check`: re-run every service core on its recorded inputs and compare.

For each service in the recording, its core is built the way its process built it (from the
command line the recording's metadata holds), fed the messages of its input topics in recorded
order through the same runner code (`Service.receive`), and what it publishes is compared with
what it published in flight (messages whose `src` is that service), payload for payload, fields
named `wall_*` excepted (wall-clock measurements). The first difference names the service,
topic, sequence number and field; the exit status is then 1.

Payloads compare exactly when the recording's `environment` metadata matches this process's;
otherwise the differing versions are printed and floats compare within a relative tolerance
(replay/compare.py), everything discrete still exactly. `--exact` and `--tolerance R` override.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass
from typing import Any

import msgspec
from harpia.deploy import registry
from harpia.replay.compare import DEFAULT_REL, Tolerance, first_diff
from harpia.replay.environment import RECORD as ENV_RECORD
from harpia.replay.environment import differences, environment
from harpia.replay.reader import Recorded, Recording, read_recording
from harpia.schemas.errors import InputError
from harpia.schemas.topics import BY_NAME, VEHICLE_REPLY, VEHICLE_TELEMETRY
from harpia.services.mesh.bus import Envelope
from harpia.services.mesh.capture import CaptureBus
from harpia.services.mesh.runner import Service
from harpia.services.mesh.shell import ServiceContext

# The services whose cores are rebuilt, in launch order: the registry's, each rebuilt from its
# module's SHELL (inputs, options, core factory) as its process built it.
SERVICES: tuple[str, ...] = registry.core_services()
# Topics a live vehicle streams on its own clock: with the MAVLink bridge in the vehicle's place
# (listed as `bridge` in the metadata), they reach each service interleaved with its other
# inputs in an order the recorder cannot see, so a core fed by them is not replayable.
LIVE_VEHICLE_TOPICS = frozenset({VEHICLE_TELEMETRY, VEHICLE_REPLY})
BRIDGE = "bridge"
# The `harpia` metadata record's key holding {name: argv} of every service process (JSON).
META_RECORD, META_KEY = "harpia", "services"


@dataclass(frozen=True)
class Difference:
    service: str
    topic: str
    seq: int
    field: str
    recorded: Any
    replayed: Any

    def __str__(self) -> str:
        return (
            f"{self.service}: {self.topic} seq {self.seq}: field {self.field!r} differs: "
            f"recorded {_short(self.recorded)}, replayed {_short(self.replayed)}"
        )


def _short(v: Any) -> str:
    s = json.dumps(v, sort_keys=True)
    return s if len(s) <= 120 else s[:117] + "..."


def _strip(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if not k.startswith("wall_")}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def _service_argv(rec: Recording) -> dict[str, list[str]]:
    raw = rec.metadata.get(META_RECORD, {}).get(META_KEY)
    if not raw:
        raise InputError(f"{rec.path}: no {META_RECORD}.{META_KEY} metadata: cannot rebuild the service cores")
    try:
        table = json.loads(raw)
    except ValueError:
        raise InputError(f"{rec.path}: {META_RECORD}.{META_KEY} metadata is not JSON") from None
    return {str(k): [str(a) for a in v] for k, v in table.items()}


def build_service(name: str, argv: list[str]) -> Service[Any]:
    shell = registry.shell(name)
    args = shell.parser(f"replay-{name}").parse_args(argv)
    step, state = shell.build(ServiceContext(args))
    # Strict: a core that raises on replay is a failed check, not a logged error to compare.
    return Service(name=name, inputs=list(shell.inputs), step=step, state=state, strict=True)


def check_service(
    rec: Recording, name: str, argv: list[str], uav: str, tol: Tolerance | None = None
) -> tuple[int, Difference | None]:
    svc = build_service(name, argv)
    bus = CaptureBus(uav=uav)
    inputs = set(svc.inputs)
    for m in rec.messages:
        if m.uav == uav and m.topic in inputs:
            svc.receive(bus, Envelope(m.key, m.payload))
    recorded: dict[str, list[Recorded]] = {}
    for m in rec.messages:
        if m.uav == uav and m.topic and _src(m) == name:
            recorded.setdefault(m.topic, []).append(m)
    replayed: dict[str, list[bytes]] = {}
    for topic_name, payload in bus.published:
        replayed.setdefault(topic_name, []).append(payload)
    compared = 0
    for topic_name in sorted(set(recorded) | set(replayed)):
        got = [_strip(msgspec.json.decode(p)) for p in replayed.get(topic_name, [])]
        want = [_strip(msgspec.json.decode(m.payload)) for m in sorted(recorded.get(topic_name, []), key=_seq)]
        for w, g in zip(want, got, strict=False):
            d = first_diff(w, g, tol)
            if d:
                return compared, Difference(name, topic_name, int(w.get("seq", -1)), d[0], d[1], d[2])
            compared += 1
        if len(want) != len(got):
            seq = len(min(want, got, key=len))
            return compared, Difference(name, topic_name, seq, "(message count)", len(want), len(got))
    return compared, None


def _src(m: Recorded) -> str:
    try:
        return str(msgspec.json.decode(m.payload).get("src", ""))
    except msgspec.DecodeError:
        return ""


def _seq(m: Recorded) -> int:
    return int(msgspec.json.decode(m.payload).get("seq", 0))


def comparison_mode(rec: Recording, exact: bool, tolerance: float | None, out: Any) -> Tolerance | None:
    """Exact where the recording was made (or when asked); else floats within a tolerance.

    Prints why: the versions that differ, one line each, and the tolerance used."""
    recorded = rec.metadata.get(ENV_RECORD)
    diffs = differences(recorded, environment()) if recorded is not None else []
    if recorded is None:
        print(f"{rec.path}: the recording does not say what environment made it", file=out)
    for line in diffs:
        print(f"environment differs: {line}", file=out)
    if exact:
        print("comparing exactly (--exact)", file=out)
        return None
    if tolerance is None and recorded is not None and not diffs:
        print("same environment as the recording: comparing exactly", file=out)
        return None
    tol = Tolerance(rel=DEFAULT_REL if tolerance is None else tolerance)
    why = (
        "--tolerance" if tolerance is not None else "unknown environment" if recorded is None else "another environment"
    )
    print(
        f"{why}: comparing floats within relative {tol.rel:g} (absolute floor {tol.abs_floor:g}); "
        "everything else exactly",
        file=out,
    )
    return tol


def run_check(path: str, out: Any = sys.stdout, exact: bool = False, tolerance: float | None = None) -> int:
    return check_recording(read_recording(path), out, exact, tolerance)


def check_recording(rec: Recording, out: Any = sys.stdout, exact: bool = False, tolerance: float | None = None) -> int:
    """`run_check` on a recording already read: 0 when every core gave what it gave, else 1."""
    if tolerance is not None and not (math.isfinite(tolerance) and 0 <= tolerance < 1):
        raise InputError(f"--tolerance {tolerance}: must be a relative tolerance in [0, 1)")
    if not rec.complete:
        print(f"{rec.path}: recording is truncated ({rec.truncation}); checking what is there", file=sys.stderr)
    services = _service_argv(rec)
    tol = comparison_mode(rec, exact, tolerance, out)
    uavs = rec.uavs() or ["uav1"]
    for uav in uavs:
        for name in SERVICES:
            if name not in services:
                continue
            if BRIDGE in services and LIVE_VEHICLE_TOPICS & set(registry.shell(name).inputs):
                print(f"{uav}/{name:<9} skipped: fed by a live vehicle through the MAVLink bridge", file=out)
                continue
            n, diff = check_service(rec, name, services[name], uav, tol)
            if diff is not None:
                print(f"replay check FAILED: {diff}", file=out)
                return 1
            same = "identical" if tol is None else "within tolerance"
            print(f"{uav}/{name:<9} {n:6d} messages {same}", file=out)
    print("replay check passed", file=out)
    return 0


def known_topics() -> list[str]:
    return sorted(BY_NAME)
