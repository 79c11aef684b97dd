"""The launcher on real processes: start, liveliness wait, restart of a dead or frozen service, stop."""

from __future__ import annotations

import os
import re
import signal
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from harpia.deploy.config import LauncherConfig, parse_config
from harpia.deploy.launcher import Launcher
from harpia.schemas import topics as reg
from harpia.schemas.errors import MeshError
from harpia.schemas.mission import LogMessage
from harpia.schemas.vehicle import Arm, CommandAck
from harpia.services.mesh.bus import decode_envelope
from harpia.services.mesh.zenoh_bus import ZenohBus
from harpia.testing import WAIT_S, endpoint, eventually, free_port, pid_alive

pytestmark = pytest.mark.integration


def echo_config(names: list[str], extra: str = "", port: int | None = None) -> LauncherConfig:
    ep = endpoint(port if port is not None else free_port())
    text = f'[mesh]\nendpoint = "{ep}"\n[launcher]\nbackoff_initial_s = 0.05\nbackoff_max_s = 0.2\n{extra}\n'
    for n in names:
        text += f'[[services]]\nname = "{n}"\nmodule = "harpia.testing.echo"\nargs = ["--name", "{n}"]\n'
    return parse_config(text, "test config")


@pytest.fixture
def launched(tmp_path: Path) -> Iterator[tuple[Launcher, ZenohBus]]:
    launcher = Launcher(echo_config(["echo1", "echo2", "echo3"]), log_dir=str(tmp_path))
    pids: dict[str, int] = {}
    try:
        launcher.start(timeout_s=WAIT_S)
        pids = launcher.pids()
        with ZenohBus(endpoint=launcher.config.mesh.endpoint) as bus:
            bus.subscribe(reg.topic("vehicle/reply"))
            bus.subscribe(reg.topic("log"))
            yield launcher, bus
    finally:
        pids |= launcher.pids()
        launcher.stop()
        assert not [n for n, p in pids.items() if pid_alive(p)], "processes left behind"


ALL = {"echo1", "echo2", "echo3"}


def answering(
    bus: ZenohBus, cmd_id: int, wait: float = 0.5, want: set[str] | None = None
) -> tuple[set[str], list[LogMessage]]:
    """Send one command; the names of the echoes that acknowledged it, and log lines seen meanwhile.
    With `want`, returns as soon as those have answered (`wait` is then the bound, not a sleep)."""
    bus.publish(reg.topic("vehicle/command"), Arm(cmd_id=cmd_id))
    names: set[str] = set()
    logs: list[LogMessage] = []
    deadline = time.monotonic() + wait
    while time.monotonic() < deadline and not (want is not None and names >= want):
        env = bus.recv(0.05)
        if env is None:
            continue
        m: Any = decode_envelope(env)[1]
        if isinstance(m, CommandAck) and m.cmd_id == cmd_id:
            names.add(m.reason)
        elif isinstance(m, LogMessage):
            logs.append(m)
    return names, logs


def test_start_brings_every_service_up(launched: tuple[Launcher, ZenohBus]) -> None:
    launcher, bus = launched
    assert launcher.live() == {"echo1", "echo2", "echo3"}
    assert set(launcher.pids()) == {"router", "echo1", "echo2", "echo3"}
    assert answering(bus, 1, WAIT_S, ALL)[0] == ALL
    assert launcher.restarts() == {"echo1": 0, "echo2": 0, "echo3": 0}


def test_kill_9_is_detected_the_service_restarted_and_traffic_resumes(launched: tuple[Launcher, ZenohBus]) -> None:
    launcher, bus = launched
    old = launcher.pids()["echo2"]
    os.kill(old, signal.SIGKILL)
    logs: list[LogMessage] = []
    cmd = 100
    answered: set[str] = set()
    deadline = time.monotonic() + WAIT_S
    while "echo2" not in answered and time.monotonic() < deadline:  # bounded: a command per 0.2 s
        cmd += 1
        answered, seen = answering(bus, cmd, 0.2, {"echo2"})
        logs += seen
    assert "echo2" in answered, "echo2 did not answer again after its restart"
    assert launcher.restarts()["echo2"] == 1 and launcher.pids()["echo2"] != old
    assert answering(bus, 999, WAIT_S, ALL)[0] == ALL
    texts = [m.text for m in logs if m.service == "launcher"]
    assert any("echo2" in t and "killed by signal 9" in t and "restarting" in t for t in texts), texts


def test_a_frozen_service_loses_its_token_and_is_replaced(launched: tuple[Launcher, ZenohBus]) -> None:
    launcher, _ = launched
    old = launcher.pids()["echo3"]
    os.kill(old, signal.SIGSTOP)  # alive but silent: only the 1 s lease can tell
    try:
        eventually(lambda: launcher.restarts()["echo3"] == 1, "the frozen echo3 replaced")
        eventually(lambda: "echo3" in launcher.live(), "the new echo3 live")
        assert not pid_alive(old)
    finally:
        if pid_alive(old):
            os.kill(old, signal.SIGKILL)


def test_a_service_that_keeps_dying_is_given_up_and_start_names_it(
    tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    cfg = echo_config(["echo1"], "max_restarts = 2")
    bad = parse_config('[[services]]\nname = "broken"\nmodule = "harpia.services.mesh.no_such_module"\n')
    cfg = LauncherConfig(mesh=cfg.mesh, launcher=cfg.launcher, services=[*cfg.services, *bad.services])
    launcher = Launcher(cfg, log_dir=str(tmp_path))
    t0 = time.monotonic()
    with pytest.raises(MeshError, match=r"not live after .*: broken \(logs in") as err:
        launcher.start(timeout_s=WAIT_S)
    # Gave up early, did not sit out the deadline: start() returned before it (sitting it out
    # takes WAIT_S at least, so this is no speed bound), on the give-up the launcher said.
    assert time.monotonic() - t0 < WAIT_S
    assert re.search(r"service broken .*; not restarted \(gave up after 2 restarts\)", capfd.readouterr().err)
    assert "echo1" not in str(err.value)
    assert launcher.restarts()["broken"] == 2
    assert not [p for p in launcher.pids().values() if pid_alive(p)]
    assert "No module named" in (tmp_path / "broken.log").read_text()


def test_a_service_that_never_goes_live_is_named_at_the_deadline(tmp_path: Path) -> None:
    dead_end = endpoint(free_port())  # the service connects there, and never reaches the mesh
    text = (
        '[[services]]\nname = "lost"\nmodule = "harpia.testing.echo"\n'
        f'args = ["--name", "lost", "--endpoint", "{dead_end}"]\n'
    )
    cfg = echo_config(["echo1"])
    cfg = LauncherConfig(mesh=cfg.mesh, launcher=cfg.launcher, services=[*cfg.services, *parse_config(text).services])
    launcher = Launcher(cfg, log_dir=str(tmp_path))
    # The deadline is the event here, so it cannot be WAIT_S; 10 s leaves echo1 time to come
    # up on a loaded machine (else it would be named too).
    with pytest.raises(MeshError, match=r"not live after 10 s: lost \("):
        launcher.start(timeout_s=10.0)
    assert not [p for p in launcher.pids().values() if pid_alive(p)]


def test_overrides_reach_the_command_line_and_the_context_manager_stops(tmp_path: Path) -> None:
    cfg = echo_config(["echo1"])
    launcher = Launcher(cfg, log_dir=str(tmp_path), overrides={"map": "campus", "seed": 7, "health": 0.5})
    cmd = launcher.command(launcher.config.services[0])
    assert cmd[cmd.index("--map") + 1] == "campus" and cmd[cmd.index("--seed") + 1] == "7"
    assert cmd[cmd.index("--health") + 1] == "0.5" and "--drone" not in cmd
    with launcher as running:
        pids = running.pids()
        assert running.live() == {"echo1"}
    eventually(lambda: not any(pid_alive(p) for p in pids.values()), "every process gone after the with block")


def test_a_killed_router_is_restarted_and_the_services_reconnect(launched: tuple[Launcher, ZenohBus]) -> None:
    launcher, bus = launched
    old = launcher.pids()["router"]
    os.kill(old, signal.SIGKILL)
    answered: set[str] = set()
    deadline = time.monotonic() + WAIT_S
    cmd = 500
    while answered != ALL and time.monotonic() < deadline:  # bounded: a command per 0.2 s
        cmd += 1
        answered = answering(bus, cmd, 0.2, ALL)[0]
    assert answered == {"echo1", "echo2", "echo3"}
    assert launcher.pids()["router"] != old
    time.sleep(1.0)  # tokens went with the router: that must not count against the services
    assert launcher.restarts() == {"echo1": 0, "echo2": 0, "echo3": 0}


def test_an_endpoint_already_taken_is_refused_before_anything_starts(tmp_path: Path) -> None:
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        launcher = Launcher(echo_config(["echo1"], port=port), log_dir=str(tmp_path))
        with pytest.raises(MeshError, match=r"cannot listen there .*another mesh up"):
            launcher.start(timeout_s=WAIT_S)  # refused at once: the bound is never reached
        assert launcher.pids() == {}
