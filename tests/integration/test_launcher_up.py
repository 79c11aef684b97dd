"""`harpia up` as a subprocess: it says when the mesh is up and leaves no process behind on exit."""

from __future__ import annotations

import os
import selectors
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from harpia.testing import WAIT_S, children_of, endpoint, eventually, free_port, pid_alive

pytestmark = pytest.mark.integration


def write_config(tmp: Path, n: int) -> Path:
    # start_timeout_s: the launcher's own start deadline (10 s by default), generous here so that
    # a loaded machine cannot make "mesh up" miss it.
    text = f'[mesh]\nendpoint = "{endpoint(free_port())}"\n[launcher]\nstart_timeout_s = {WAIT_S}\n'
    for i in range(n):
        text += f'[[services]]\nname = "e{i}"\nmodule = "harpia.testing.echo"\nargs = ["--name", "e{i}"]\n'
    p = tmp / "mesh.toml"
    p.write_text(text)
    return p


def read_line(p: subprocess.Popen[bytes], timeout: float) -> str:
    assert p.stdout is not None
    sel = selectors.DefaultSelector()
    sel.register(p.stdout, selectors.EVENT_READ)
    try:
        if not sel.select(timeout):
            return ""
        return p.stdout.readline().decode()
    finally:
        sel.close()


@pytest.fixture
def up(tmp_path: Path) -> Iterator[tuple[subprocess.Popen[bytes], list[int]]]:
    cfg = write_config(tmp_path, 3)
    cmd = [sys.executable, "-m", "harpia", "up", "--config", str(cfg), "--log-dir", str(tmp_path / "logs")]
    p = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    kids: list[int] = []
    try:
        line = read_line(p, WAIT_S)
        assert line.startswith("mesh up: 3 services live in "), line
        kids = children_of(p.pid)
        assert len(kids) == 4  # router + 3 services
        yield p, kids
    finally:
        if p.poll() is None:
            p.kill()
        p.wait()
        assert p.stdout is not None
        p.stdout.close()
        for k in kids:  # never leave a process behind, even when the test failed
            if pid_alive(k):
                os.killpg(k, signal.SIGKILL)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_everything(up: tuple[subprocess.Popen[bytes], list[int]], sig: int) -> None:
    p, kids = up
    p.send_signal(sig)
    # The event is the launcher's exit; its 2 s stop budget is the launcher's own (SIGKILL at
    # the deadline), not something a loaded machine lets a test time. A launcher that ignored
    # the signal still fails here, at the bound.
    rc = p.wait(timeout=WAIT_S)
    assert rc == 0
    assert not [k for k in kids if pid_alive(k)]


def test_services_do_not_outlive_a_killed_launcher(up: tuple[subprocess.Popen[bytes], list[int]]) -> None:
    p, kids = up
    p.kill()  # no chance to clean up: the children's parent-death signal does it
    p.wait()
    try:
        eventually(lambda: not any(pid_alive(k) for k in kids), "every service gone after the launcher was killed")
    except AssertionError as e:
        left = {k: _cmdline(k) for k in kids if pid_alive(k)}
        raise AssertionError(f"{e}; still running: {left}") from None


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace").strip()
    except OSError:
        return "?"


@pytest.mark.parametrize(
    ("args", "names"),
    [
        (["--config", "{bad}"], "mission.health"),
        (["--config", "{missing}"], "cannot read"),
        (["--health", "abc"], "--health"),
        (["--seed", "-3"], "mission.seed"),
        (["--endpoint", "nowhere"], "mesh.endpoint"),
    ],
)
def test_bad_input_is_exit_2_with_one_line(tmp_path: Path, args: list[str], names: str) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[mission]\nhealth = 3.0\n")
    argv = [a.format(bad=bad, missing=tmp_path / "none.toml") for a in args]
    r = subprocess.run([sys.executable, "-m", "harpia", "up", *argv], capture_output=True, text=True, timeout=WAIT_S)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and names in r.stderr and "Traceback" not in r.stderr
