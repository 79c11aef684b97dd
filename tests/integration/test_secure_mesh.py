"""The secure profile on real processes: a mutual-TLS router with access control, real client
sessions and a real service process on 127.0.0.1, certificates made by deploy/secure/make-certs.sh.

The refusals shown: no certificate (or one from another CA) cannot connect; a certificate whose
common name has no policy can neither publish nor read; a service publishing outside its keys is
dropped by the router while its own keys pass; the mission manager's command reaches the vehicle.
Subscribers always sit in another session than the publisher: a session's own publications reach
its own subscribers without passing the router's rules.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

import msgspec
import pytest
import zenoh
from harpia.deploy.secure.gen_configs import generate
from harpia.schemas import topics as reg
from harpia.schemas.errors import MeshError
from harpia.schemas.vehicle import Arm, CommandAck
from harpia.services.mesh.bus import Envelope, decode_envelope
from harpia.services.mesh.zenoh_bus import ZenohBus, make_config
from harpia.testing import WAIT_S, free_port, service_process, stop_process, wait_routed

pytestmark = pytest.mark.integration

MAKE_CERTS = Path(__file__).resolve().parents[2] / "deploy" / "secure" / "make-certs.sh"


def make_certs(out: Path, *args: str) -> None:
    subprocess.run(["bash", str(MAKE_CERTS), str(out), *args], check=True, capture_output=True, timeout=30)


@dataclass
class Mesh:
    endpoint: str
    certs: Path
    configs: Path

    def bus(self, identity: str, timeout_ms: int = 5000) -> ZenohBus:
        conf = zenoh.Config.from_file(str(self.configs / f"{identity}.json5"))
        conf.insert_json5("connect/timeout_ms", json.dumps(timeout_ms))
        return ZenohBus(uav="uav1", endpoint=self.endpoint, config=conf)


@pytest.fixture(scope="module")
def mesh(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Mesh]:
    tmp = tmp_path_factory.mktemp("secure")
    certs, configs = tmp / "certs", tmp / "configs"
    make_certs(certs, "--client", "intruder")
    ep = f"tls/127.0.0.1:{free_port()}"
    generate(certs, configs, ep, ["uav1"])
    log = open(tmp / "router.log", "wb")  # noqa: SIM115 - closed below
    p = subprocess.Popen(
        [sys.executable, "-m", "harpia.deploy.router", "--config", str(configs / "router.json5"), "--listen", ep],
        stdin=subprocess.DEVNULL,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    try:
        yield Mesh(ep, certs, configs)
    finally:
        stop_process(p)
        log.close()


def drain(bus: ZenohBus, seconds: float) -> list[tuple[str, bytes]]:
    out: list[tuple[str, bytes]] = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        env = bus.recv(0.05)
        if env is not None:
            out.append((env.key, env.payload))
    return out


def wait_key(bus: ZenohBus, key: str, seconds: float) -> list[tuple[str, bytes]]:
    """Everything received until `key` arrives (bounded); the last item is the `key` sample."""
    out: list[tuple[str, bytes]] = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        env = bus.recv(0.05)
        if env is not None:
            out.append((env.key, env.payload))
            if env.key == key:
                return out
    raise AssertionError(f"{key} never arrived; got {[k for k, _ in out]}")


def _open_fails(conf: zenoh.Config) -> str:
    t0 = time.monotonic()
    with pytest.raises(MeshError) as ei:
        ZenohBus(config=conf).close()
    assert time.monotonic() - t0 < WAIT_S  # refused, not left hanging (how soon: not timed here)
    return str(ei.value)


def test_a_client_without_a_certificate_is_refused(mesh: Mesh) -> None:
    # TLS that trusts the deployment's CA, but shows no client certificate: mutual TLS says no.
    conf = make_config("client", [mesh.endpoint], connect_timeout_ms=1000)
    conf.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(str(mesh.certs / "ca.pem")))
    assert "Unable to connect" in _open_fails(conf)
    # Plain TCP to the TLS port: no handshake, no session.
    plain = make_config("client", ["tcp/" + mesh.endpoint.removeprefix("tls/")], connect_timeout_ms=1000)
    _open_fails(plain)


def test_a_certificate_from_another_ca_is_refused(mesh: Mesh, tmp_path: Path) -> None:
    make_certs(tmp_path / "rogue")  # a whole other deployment: its own CA, same service names
    generate(tmp_path / "rogue", tmp_path / "rogue-configs", mesh.endpoint, ["uav1"])
    conf = zenoh.Config.from_file(str(tmp_path / "rogue-configs" / "mission.json5"))
    conf.insert_json5("connect/timeout_ms", "1000")
    _open_fails(conf)


def test_a_certificate_without_a_policy_can_neither_command_nor_read(mesh: Mesh, tmp_path: Path) -> None:
    # Signed by the right CA, but its common name "intruder" has no policy: default deny.
    text = (mesh.configs / "operator.json5").read_text()
    text = text.replace(str(mesh.certs / "operator."), str(mesh.certs / "intruder."))
    (tmp_path / "intruder.json5").write_text(text)
    conf = zenoh.Config.from_file(str(tmp_path / "intruder.json5"))
    with mesh.bus("vehicle") as vehicle, mesh.bus("mission") as mission, ZenohBus(config=conf) as intruder:
        vehicle.subscribe(reg.topic("vehicle/command"))
        intruder.subscribe(reg.topic("vehicle/telemetry"))
        wait_routed(mission, "harpia/uav1/vehicle/command", "the vehicle's subscription reaching the mission")
        # The intruder's subscription is denied, so no event can say it was routed: the refusal
        # checks below keep their short waits (a slow machine can only make them pass more).
        time.sleep(0.3)
        intruder.publish(reg.topic("vehicle/command"), Arm(cmd_id=66))
        vehicle.publish_raw("harpia/uav1/vehicle/telemetry", b"{}")
        mission.publish(reg.topic("vehicle/command"), Arm(cmd_id=1))  # the control: this one passes
        got = wait_key(vehicle, "harpia/uav1/vehicle/command", WAIT_S)
        got += drain(vehicle, 0.3)
        cmds = [msgspec.json.decode(p)["cmd_id"] for k, p in got if k.endswith("vehicle/command")]
        assert cmds == [1]
        assert drain(intruder, 0.3) == []


def test_a_service_publishing_outside_its_keys_is_dropped_while_its_own_keys_pass(mesh: Mesh) -> None:
    with mesh.bus("paths") as paths, mesh.bus("vehicle") as vehicle, mesh.bus("mission") as mission:
        vehicle.subscribe(reg.topic("vehicle/command"))
        mission.subscribe(reg.topic("paths/reply"))
        mission.subscribe(reg.topic("mission/status"))
        mission.watch_liveliness(lambda n, alive: mission.inbox.put(_live_env(n, alive)), "uav1/*")
        # mission's one wildcard subscription takes paths/reply and mission/status alike; the
        # vehicle's is what the dropped command would reach.
        wait_routed(paths, "harpia/uav1/paths/reply", "the mission's subscription reaching paths")
        wait_routed(mission, "harpia/uav1/vehicle/command", "the vehicle's subscription reaching the mission")
        paths.publish(reg.topic("vehicle/command"), Arm(cmd_id=13))  # not its key: dropped
        paths.publish_raw("harpia/uav1/mission/status", b"{}")  # not its key either
        paths.declare_token("uav1/mission")  # liveliness under another service's name: dropped
        paths.declare_token("uav1/paths")  # its own name: passes
        paths.publish_raw("harpia/uav1/paths/reply", b"{}")  # its own key: passes
        got = wait_key(mission, "harpia/uav1/paths/reply", WAIT_S) + drain(mission, 0.3)
        keys = [k for k, _ in got]
        assert "harpia/uav1/mission/status" not in keys
        assert "live:uav1/paths" in keys and "live:uav1/mission" not in keys
        assert mission.live_services(timeout=5.0) == {"uav1/paths"}
        assert drain(vehicle, 0.3) == []


def _live_env(name: str, alive: bool) -> Envelope:
    return Envelope(f"live:{name}" if alive else f"gone:{name}", b"")


def test_the_mission_managers_command_reaches_a_real_vehicle_service_and_its_ack_returns(
    mesh: Mesh, tmp_path: Path
) -> None:
    # The echo service stands in for the vehicle: subscribes vehicle/command, answers on
    # vehicle/reply, token uav1/vehicle: exactly the vehicle identity's rights.
    args = ["-m", "harpia.testing.echo", "--name", "vehicle", "--max-seconds", "30"]
    args += ["--zenoh-config", str(mesh.configs / "vehicle.json5")]
    with service_process(args, tmp_path / "vehicle.log"), mesh.bus("mission") as mission:
        mission.subscribe(reg.topic("vehicle/reply"))
        assert not mission.wait_for({"uav1/vehicle"}, timeout=WAIT_S), (tmp_path / "vehicle.log").read_text()
        for i in range(5):
            mission.publish(reg.topic("vehicle/command"), Arm(cmd_id=i))
        acks: list[CommandAck] = []
        deadline = time.monotonic() + WAIT_S  # ends at the fifth ack
        while len(acks) < 5 and time.monotonic() < deadline:
            env = mission.recv(0.1)
            if env is not None:
                msg = decode_envelope(env)[1]
                if isinstance(msg, CommandAck):
                    acks.append(msg)
        assert [a.cmd_id for a in acks] == list(range(5))
        assert {a.reason for a in acks} == {"vehicle"}


def test_a_late_joiner_cache_serves_its_owners_keys_only(mesh: Mesh) -> None:
    # zenoh.ext advanced publishers keep the last sample for late subscribers (crash recovery):
    # their cache queryable and tokens live under <key>/@adv/, which the rules open per owner.
    import zenoh.ext as zx

    with mesh.bus("mission") as mission, mesh.bus("paths") as paths, mesh.bus("vehicle") as vehicle:
        status = zx.declare_advanced_publisher(
            mission.session, "harpia/uav1/mission/status", cache=zx.CacheConfig(max_samples=1)
        )
        forged = zx.declare_advanced_publisher(
            paths.session, "harpia/uav1/vehicle/command", cache=zx.CacheConfig(max_samples=1)
        )
        got: list[str] = []
        subs: list[zx.AdvancedSubscriber[None]] = []
        try:
            status.put(b"status-1")
            forged.put(b"forged")
            time.sleep(0.2)
            for key in ("harpia/uav1/mission/status", "harpia/uav1/vehicle/command"):
                subs.append(
                    zx.declare_advanced_subscriber(
                        vehicle.session,
                        key,
                        lambda s: got.append(s.payload.to_bytes().decode()),
                        history=zx.HistoryConfig(detect_late_publishers=True),
                    )
                )
            deadline = time.monotonic() + WAIT_S
            while "status-1" not in got and time.monotonic() < deadline:
                time.sleep(0.05)
            time.sleep(0.3)
            assert got == ["status-1"]
        finally:
            for s in subs:
                s.undeclare()  # type: ignore[no-untyped-call]  # zenoh.ext stubs are untyped
            status.undeclare()  # type: ignore[no-untyped-call]
            forged.undeclare()  # type: ignore[no-untyped-call]


def test_two_site_routers_forward_each_others_clients_and_each_enforces_its_own_rules(
    mesh: Mesh, tmp_path: Path
) -> None:
    # Site A (the drone's) accepts other routers; site B (the farm office) dials A. Same CA.
    ep_a, ep_b = f"tls/127.0.0.1:{free_port()}", f"tls/127.0.0.1:{free_port()}"
    site_a, site_b = tmp_path / "a", tmp_path / "b"
    generate(mesh.certs, site_a, ep_a, ["uav1"], accept_peers=True)
    generate(mesh.certs, site_b, ep_b, ["uav1"], peers=[ep_a])
    with ExitStack() as stack:
        for site, ep in ((site_a, ep_a), (site_b, ep_b)):
            args = ["-m", "harpia.deploy.router", "--listen", ep, "--config", str(site / "router.json5")]
            stack.enter_context(service_process(args, tmp_path / f"router-{site.name}.log"))
        vehicle = stack.enter_context(ZenohBus(config=zenoh.Config.from_file(str(site_a / "vehicle.json5"))))
        mission = stack.enter_context(ZenohBus(config=zenoh.Config.from_file(str(site_b / "mission.json5"))))
        paths = stack.enter_context(ZenohBus(config=zenoh.Config.from_file(str(site_b / "paths.json5"))))
        vehicle.subscribe(reg.topic("vehicle/command"))
        vehicle.declare_token("uav1/vehicle")
        assert not mission.wait_for({"uav1/vehicle"}, timeout=WAIT_S)  # liveliness crosses the sites
        wait_routed(mission, "harpia/uav1/vehicle/command", "the vehicle's subscription routed across both sites")
        paths.publish(reg.topic("vehicle/command"), Arm(cmd_id=13))  # dropped at site B
        mission.publish(reg.topic("vehicle/command"), Arm(cmd_id=1))
        got = wait_key(vehicle, "harpia/uav1/vehicle/command", WAIT_S) + drain(vehicle, 0.3)
        assert [msgspec.json.decode(p)["cmd_id"] for _, p in got] == [1]
