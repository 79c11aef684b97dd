"""Across machines, on one machine: two network namespaces joined by a veth pair stand for two hosts.

The router runs in one namespace (10.203.0.1), a service process and a probe client in the other
(10.203.0.2); their messages can only cross the veth link (the test's own namespace has no route to
10.203.0.0/24, and the test checks that). Once on plain TCP, once with the secure profile (mutual TLS
and access control, the router's certificate naming 10.203.0.1). Needs root and `ip netns`; skipped
with the reason otherwise. Namespaces and links are deleted in a finally.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from harpia.deploy.secure.gen_configs import generate
from harpia.schemas.errors import MeshError
from harpia.services.mesh.zenoh_bus import ZenohBus
from harpia.testing import WAIT_S, stop_process

pytestmark = pytest.mark.integration

ROUTER_IP, CLIENT_IP, PORT = "10.203.0.1", "10.203.0.2", 7447
MAKE_CERTS = Path(__file__).resolve().parents[2] / "deploy" / "secure" / "make-certs.sh"

# The probe: a client process on the "drone" host that waits for the service, sends 20 commands
# and prints what came back as one JSON line.
PROBE = r"""
import json, sys, time, zenoh
from harpia.schemas import topics as reg
from harpia.schemas.vehicle import Arm, CommandAck
from harpia.services.mesh.bus import decode_envelope
from harpia.services.mesh.zenoh_bus import ZenohBus
ep, conf_file, name = sys.argv[1:4]
conf = zenoh.Config.from_file(conf_file) if conf_file else None
with ZenohBus(endpoint=ep, config=conf) as bus:
    bus.subscribe(reg.topic("vehicle/reply"))
    missing = bus.wait_for({"uav1/" + name}, timeout=60.0)
    for i in range(20):
        bus.publish(reg.topic("vehicle/command"), Arm(cmd_id=i))
    acks, deadline = [], time.monotonic() + 60.0
    while len(acks) < 20 and time.monotonic() < deadline:
        env = bus.recv(0.1)
        if env is not None:
            msg = decode_envelope(env)[1]
            if isinstance(msg, CommandAck):
                acks.append([msg.cmd_id, msg.reason])
    print(json.dumps({"missing": sorted(missing), "acks": acks}), flush=True)
"""


def _ip(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=10)


@pytest.fixture
def hosts() -> Iterator[tuple[str, str]]:
    """Two namespaces joined by a veth pair: (router namespace, client namespace)."""
    if shutil.which("ip") is None:
        pytest.skip("no `ip` command (iproute2): network namespaces cannot be made here")
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root (CAP_SYS_ADMIN); run the test as root")
    tag = f"{os.getpid() % 100000}"
    ns_r, ns_c = f"harpia-r{tag}", f"harpia-c{tag}"
    veth_r, veth_c = f"hpr{tag}", f"hpc{tag}"  # at most 15 characters (IFNAMSIZ)
    made: list[str] = []
    try:
        for ns in (ns_r, ns_c):
            r = _ip("netns", "add", ns)
            if r.returncode != 0:
                pytest.skip(f"`ip netns add` impossible in this sandbox: {r.stderr.strip()}")
            made.append(ns)
        steps = [
            ("link", "add", veth_r, "type", "veth", "peer", "name", veth_c),
            ("link", "set", veth_r, "netns", ns_r),
            ("link", "set", veth_c, "netns", ns_c),
            ("-n", ns_r, "addr", "add", f"{ROUTER_IP}/24", "dev", veth_r),
            ("-n", ns_c, "addr", "add", f"{CLIENT_IP}/24", "dev", veth_c),
            ("-n", ns_r, "link", "set", veth_r, "up"),
            ("-n", ns_c, "link", "set", veth_c, "up"),
            ("-n", ns_r, "link", "set", "lo", "up"),
            ("-n", ns_c, "link", "set", "lo", "up"),
        ]
        for step in steps:
            r = _ip(*step)
            assert r.returncode == 0, f"ip {' '.join(step)}: {r.stderr.strip()}"
        yield ns_r, ns_c
    finally:
        _ip("link", "del", veth_r)  # normally gone with its namespace; here if a step failed midway
        for ns in made:
            _ip("netns", "del", ns)


def _in_ns(ns: str, args: list[str], log: Path) -> subprocess.Popen[bytes]:
    with open(log, "ab") as out:
        return subprocess.Popen(
            ["ip", "netns", "exec", ns, sys.executable, *args],
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=subprocess.STDOUT,
        )


@pytest.mark.parametrize("profile", ["tcp", "secure"])
def test_messages_cross_between_two_network_namespaces(hosts: tuple[str, str], tmp_path: Path, profile: str) -> None:
    ns_r, ns_c = hosts
    ep = f"tcp/{ROUTER_IP}:{PORT}"
    router_args = ["-m", "harpia.deploy.router", "--listen", ep]
    name, service_conf, probe_conf = "echo-remote", [], ""
    if profile == "secure":
        ep = f"tls/{ROUTER_IP}:{PORT}"
        certs, configs = tmp_path / "certs", tmp_path / "configs"
        subprocess.run(["bash", str(MAKE_CERTS), str(certs), ROUTER_IP], check=True, capture_output=True, timeout=30)
        generate(certs, configs, ep, ["uav1"])
        router_args = ["-m", "harpia.deploy.router", "--listen", ep, "--config", str(configs / "router.json5")]
        # The echo answers vehicle/command on vehicle/reply: the vehicle identity's rights.
        name, service_conf = "vehicle", ["--zenoh-config", str(configs / "vehicle.json5")]
        probe_conf = str(configs / "mission.json5")
    procs: list[subprocess.Popen[bytes]] = []
    try:
        procs.append(_in_ns(ns_r, router_args, tmp_path / "router.log"))
        service = ["-m", "harpia.testing.echo", "--name", name, "--endpoint", ep, "--max-seconds", "30"]
        procs.append(_in_ns(ns_c, service + service_conf, tmp_path / "service.log"))
        probe = subprocess.run(
            ["ip", "netns", "exec", ns_c, sys.executable, "-c", PROBE, ep, probe_conf, name],
            capture_output=True,
            text=True,
            timeout=3 * WAIT_S,  # the probe's own waits end at their events, bounded at 60 s each
        )
        logs = "".join(p.read_text() for p in tmp_path.glob("*.log"))
        assert probe.returncode == 0, probe.stderr + logs
        out = json.loads(probe.stdout.strip().splitlines()[-1])
        assert out["missing"] == [], logs
        assert out["acks"] == [[i, name] for i in range(20)]
        # The test's own namespace has no route to the router: what flowed went over the veth.
        t0 = time.monotonic()
        with pytest.raises(MeshError):
            ZenohBus(endpoint=f"tcp/{ROUTER_IP}:{PORT}", connect_timeout_ms=500).close()
        assert time.monotonic() - t0 < WAIT_S  # refused, not left hanging
    finally:
        for p in reversed(procs):
            stop_process(p)
