"""Helpers for integration tests and benchmarks on real processes and real Zenoh on 127.0.0.1.

A router on a free port, process liveness without psutil (/proc), bounded waits. Every helper
that starts a process stops it, also on failure.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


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


def wait_until(pred: Callable[[], bool], timeout: float, step: float = 0.02) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(step)
    return pred()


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
