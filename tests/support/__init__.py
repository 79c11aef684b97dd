"""Helpers for integration tests and benchmarks on real processes and real Zenoh on 127.0.0.1.

A router on a free port, process liveness without psutil (/proc), bounded waits. Every helper
that starts a process stops it, also on failure.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

# Re-exported: tests and benchmarks take them from here with the rest of their support.
from harpia.services.mesh.ports import free_port as free_port
from harpia.services.mesh.ports import free_udp_port as free_udp_port

if TYPE_CHECKING:  # typing only: importing zenoh here would load it for every user of this module
    from harpia.services.mesh.zenoh_bus import ZenohBus


def endpoint(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


def pid_alive(pid: int) -> bool:
    """True if `pid` runs and is not a zombie (os.kill(pid, 0) alone says yes to zombies)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return False
    except OSError:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        return True
    # The state letter follows the parenthesised command name, which may itself hold spaces.
    return stat[stat.rindex(")") + 2] not in "ZX"


def children_of(pid: int) -> list[int]:
    """Direct children of `pid`, read from /proc."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()
        if int(fields[1]) == pid:
            out.append(int(d.name))
    return out


# The bound of an event wait in tests. Generous on purpose: a wait returns as soon as its event
# happens, so a long bound costs nothing when all is well and only keeps a loaded 2-core machine
# (CI, a benchmark running alongside) from failing a test that is merely slow. Speed itself is
# measured by the benchmarks (bench/, services/*/bench.py), not asserted by tests.
WAIT_S = 60.0


def wait_until(pred: Callable[[], bool], timeout: float, step: float = 0.02) -> bool:
    """Poll `pred` until it holds or `timeout` s pass; bounded in polls as well as in time
    (a clock that stalls cannot make it spin forever). The caller asserts the result."""
    deadline = time.monotonic() + timeout
    for _ in range(int(timeout / step) + 1):
        if pred():
            return True
        if time.monotonic() >= deadline:
            break
        time.sleep(step)
    return pred()


def eventually(pred: Callable[[], bool], what: str, timeout: float = WAIT_S, step: float = 0.05) -> None:
    """Wait for an event: poll `pred` (bounded, as wait_until); AssertionError naming `what`
    (the event that did not happen) if it never held."""
    if not wait_until(pred, timeout, step):
        raise AssertionError(f"{what}: did not happen within {timeout:g} s")


def wait_routed(bus: ZenohBus, key: str, what: str = "", timeout: float = WAIT_S) -> None:
    """Wait until a subscription on another session matches `key` (Zenoh's matching status, as
    seen by a publisher of this bus that reaches remote sessions only): the event a fixed
    "let the subscription reach the router" sleep only hoped for."""
    import zenoh

    # Any: the wheel's stubs type matching_status as a bool and undeclare() as untyped.
    pub: Any = bus.session.declare_publisher(key, allowed_destination=zenoh.Locality.REMOTE)
    try:
        eventually(lambda: bool(pub.matching_status.matching), what or f"a remote subscriber for {key}", timeout)
    finally:
        pub.undeclare()


def stop_process(p: subprocess.Popen[bytes], timeout: float = 2.0) -> None:
    """SIGTERM, then SIGKILL at the deadline; always reaped."""
    if p.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            p.send_signal(signal.SIGTERM)
        try:
            p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


@contextlib.contextmanager
def router(port: int | None = None, log: Path | None = None) -> Iterator[str]:
    """A router process on 127.0.0.1 (a free port by default); yields its endpoint."""
    ep = endpoint(port if port is not None else free_port())
    out = open(log, "ab") if log is not None else subprocess.DEVNULL  # noqa: SIM115 - closed below
    p = subprocess.Popen(
        [sys.executable, "-m", "harpia.deploy.router", "--listen", ep],
        stdin=subprocess.DEVNULL,
        stdout=out,
        stderr=subprocess.STDOUT,
    )
    try:
        yield ep
    finally:
        stop_process(p)
        if log is not None and not isinstance(out, int):
            out.close()


@contextlib.contextmanager
def service_process(args: list[str], log: Path | None = None) -> Iterator[subprocess.Popen[bytes]]:
    """`python ARGS...` as a child process, stopped at the end."""
    out = open(log, "ab") if log is not None else subprocess.DEVNULL  # noqa: SIM115 - closed below
    p = subprocess.Popen([sys.executable, *args], stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT)
    try:
        yield p
    finally:
        stop_process(p)
        if log is not None and not isinstance(out, int):
            out.close()


def harpia_cli(*args: str, timeout: float = 180.0) -> subprocess.CompletedProcess[str]:
    """`python -m harpia ARGS` as a user runs it, output captured; bounded by `timeout`."""
    return subprocess.run(
        [sys.executable, "-m", "harpia", *args], capture_output=True, text=True, timeout=timeout, check=False
    )
