"""`harpia up` as a subprocess: it says when the mesh is up and leaves no process behind on exit."""

from __future__ import annotations

import os
import selectors
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from harpia.services.mesh.testing import children_of, endpoint, free_port, pid_alive, wait_until

pytestmark = pytest.mark.integration


def write_config(tmp: Path, n: int) -> Path:
    text = f'[mesh]\nendpoint = "{endpoint(free_port())}"\n'
    for i in range(n):
        text += f'[[services]]\nname = "e{i}"\nmodule = "harpia.services.mesh.echo"\nargs = ["--name", "e{i}"]\n'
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
        line = read_line(p, 15.0)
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
def test_a_signal_stops_everything_within_2_s(up: tuple[subprocess.Popen[bytes], list[int]], sig: int) -> None:
    p, kids = up
    t0 = time.monotonic()
    p.send_signal(sig)
    rc = p.wait(timeout=5.0)
    took = time.monotonic() - t0
    assert rc == 0
    assert took < 2.5  # 2 s budget plus interpreter exit
    assert not [k for k in kids if pid_alive(k)]


def test_services_do_not_outlive_a_killed_launcher(up: tuple[subprocess.Popen[bytes], list[int]]) -> None:
    p, kids = up
    p.kill()  # no chance to clean up: the children's parent-death signal does it
    p.wait()
    assert wait_until(lambda: not any(pid_alive(k) for k in kids), 5.0)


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
    r = subprocess.run([sys.executable, "-m", "harpia", "up", *argv], capture_output=True, text=True, timeout=20)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and names in r.stderr and "Traceback" not in r.stderr
