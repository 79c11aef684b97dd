"""The secure profile's parts without a mesh: the identity table against the topic registry, the
config generator (output Zenoh accepts, refusals with exit 2), and make-certs.sh."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path
from typing import Any

import pytest
import zenoh
from harpia.deploy.secure import acl
from harpia.deploy.secure.gen_configs import main as gen_main
from harpia.schemas import topics as reg

MAKE_CERTS = Path(__file__).resolve().parents[2] / "deploy" / "secure" / "make-certs.sh"
SERVICES = {"vehicle", "paths", "planning", "fault", "goals", "mission", "recorder"}


def make_certs(out: Path, *args: str) -> list[str]:
    r = subprocess.run(["bash", str(MAKE_CERTS), str(out), *args], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    return r.stdout.splitlines()


@pytest.fixture(scope="module")
def certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("certs")
    make_certs(d, "10.203.0.1", "router.example")
    return d


def _doc_publishers(t: reg.Topic) -> set[str]:
    head = t.doc.split("->")[0] if "->" in t.doc else t.doc.split(":")[0]
    names = {n.strip() for n in head.split(",")}
    return SERVICES if names == {"every service"} else names


def test_each_topic_is_put_by_exactly_the_identities_its_registry_doc_names() -> None:
    for t in reg.TOPICS:
        allowed = {i.name for i in acl.IDENTITIES if t.name in i.publishes} - {"launcher"}
        assert allowed == _doc_publishers(t), t.name
    for i in acl.IDENTITIES:
        assert set(i.publishes) <= set(reg.BY_NAME), i.name


def _gen(certs: Path, out: Path, *extra: str) -> int:
    code: int = gen_main(["--certs", str(certs), "--out", str(out), "--endpoint", "tls/127.0.0.1:7447", *extra])
    return code


def _section(path: Path, key: str) -> Any:
    return json.loads(zenoh.Config.from_file(str(path)).get_json(key))


@pytest.mark.integration  # runs make-certs.sh / openssl (the certs fixture)
def test_the_router_config_denies_by_default_and_listens_on_tls_only(certs: Path, tmp_path: Path) -> None:
    assert _gen(certs, tmp_path, "--uav", "uav1", "--uav", "uav2") == 0
    router = tmp_path / "router.json5"
    assert _section(router, "listen/endpoints") == ["tls/127.0.0.1:7447"]
    assert _section(router, "transport/link/tls/enable_mtls") is True
    ac = _section(router, "access_control")
    assert ac["enabled"] is True and ac["default_permission"] == "deny"
    rules = {r["id"]: r for r in ac["rules"]}
    assert {"harpia/uav1/vehicle/command", "harpia/uav2/vehicle/command"} <= set(rules["publish-mission"]["key_exprs"])
    # nobody but the mission manager may put a vehicle command
    holders = [rid for rid, r in rules.items() if "put" in r["messages"] and "ingress" in r["flows"]]
    assert [rid for rid in holders if any(k.endswith("/vehicle/command") for k in rules[rid]["key_exprs"])] == [
        "publish-mission"
    ]
    policies = {p["id"]: p for p in ac["policies"]}
    assert policies["policy-operator"]["rules"] == [
        "read",
        "read-history",
        "deliver",
        "publish-operator",
        "cache-operator",
    ]  # no token
    assert {s["id"] for s in ac["subjects"]} == {i.name for i in acl.IDENTITIES}
    assert "router" not in {s["id"] for s in ac["subjects"]}  # no peer routers asked for


@pytest.mark.integration  # runs make-certs.sh / openssl (the certs fixture)
def test_each_client_config_shows_its_own_certificate(certs: Path, tmp_path: Path) -> None:
    assert _gen(certs, tmp_path) == 0
    for i in acl.IDENTITIES:
        tls = _section(tmp_path / f"{i.name}.json5", "transport/link/tls")
        assert tls["enable_mtls"] is True
        assert tls["connect_certificate"] == str((certs / f"{i.name}.pem").resolve())
        assert _section(tmp_path / f"{i.name}.json5", "mode") == "client"


@pytest.mark.integration  # runs make-certs.sh / openssl (the certs fixture)
def test_peer_routers_get_a_connect_list_and_a_policy(certs: Path, tmp_path: Path) -> None:
    assert _gen(certs, tmp_path, "--listen", "tls/0.0.0.0:7447", "--peer", "tls/10.0.0.9:7447") == 0
    router = tmp_path / "router.json5"
    assert _section(router, "connect/endpoints") == ["tls/10.0.0.9:7447"]
    assert _section(router, "listen/endpoints") == ["tls/0.0.0.0:7447"]
    assert "policy-router" in {p["id"] for p in _section(router, "access_control")["policies"]}
    # The site being dialled lets peer routers in without dialling anyone itself.
    assert _gen(certs, tmp_path / "a", "--accept-peers") == 0
    assert _section(tmp_path / "a" / "router.json5", "connect/endpoints") == []
    assert "policy-router" in {p["id"] for p in _section(tmp_path / "a" / "router.json5", "access_control")["policies"]}


@pytest.mark.integration  # runs make-certs.sh / openssl (the certs fixture)
@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--endpoint", "tcp/127.0.0.1:7447"], "must be tls/HOST:PORT"),
        (["--peer", "udp/1.2.3.4:1"], "--peer"),
        (["--uav", "uav 1"], "--uav"),
    ],
)
def test_bad_options_exit_2_with_one_line(
    certs: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], says: str
) -> None:
    assert _gen(certs, tmp_path, *args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and says in err
    assert not (tmp_path / "router.json5").exists()


@pytest.mark.integration  # runs make-certs.sh / openssl (the certs fixture)
def test_a_missing_certificate_is_named(certs: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    partial = tmp_path / "partial"
    partial.mkdir()
    for f in certs.iterdir():
        if f.name != "fault.key":
            (partial / f.name).write_bytes(f.read_bytes())
    assert _gen(partial, tmp_path / "out") == 2
    assert "fault.key is missing" in capsys.readouterr().err
    assert _gen(tmp_path / "nope", tmp_path / "out") == 2


def _openssl(*args: str) -> str:
    return subprocess.run(["openssl", *args], capture_output=True, text=True, check=True, timeout=10).stdout


@pytest.mark.integration  # runs make-certs.sh / openssl (the certs fixture)
def test_make_certs_names_each_client_by_its_service_and_the_router_by_its_addresses(certs: Path) -> None:
    for name in ("vehicle", "mission", "operator"):
        assert f"CN = {name}" in _openssl("x509", "-in", str(certs / f"{name}.pem"), "-noout", "-subject")
        assert ": OK" in _openssl("verify", "-CAfile", str(certs / "ca.pem"), str(certs / f"{name}.pem"))
    san = _openssl("x509", "-in", str(certs / "router.pem"), "-noout", "-ext", "subjectAltName")
    for want in ("IP Address:127.0.0.1", "DNS:localhost", "IP Address:10.203.0.1", "DNS:router.example"):
        assert want in san
    assert (certs / "mission.key").stat().st_mode & 0o077 == 0  # private keys: owner only


@pytest.mark.integration  # runs make-certs.sh / openssl (the certs fixture)
def test_make_certs_is_idempotent_and_reissues_what_went_stale(tmp_path: Path) -> None:
    first = make_certs(tmp_path)
    assert first and all(line.startswith("made") for line in first)
    again = make_certs(tmp_path)
    assert len(again) == len(first) and all(line.startswith("kept") for line in again)
    before = (tmp_path / "mission.pem").read_bytes()
    # A new router name reissues the router certificate only.
    third = make_certs(tmp_path, "10.9.9.9")
    assert [line.split()[1] for line in third if line.startswith("made")] == [str(tmp_path / "router.pem")]
    assert (tmp_path / "mission.pem").read_bytes() == before
    # A new CA makes every leaf signed by the old one stale.
    (tmp_path / "ca.pem").unlink()
    assert all(line.startswith("made") for line in make_certs(tmp_path))


@pytest.mark.integration  # runs make-certs.sh / openssl (the certs fixture)
def test_make_certs_refuses_bad_arguments(tmp_path: Path) -> None:
    for args in ([], [str(tmp_path), "--days", "zero"], [str(tmp_path), "--client", "a b"], [str(tmp_path), "--x"]):
        r = subprocess.run(["bash", str(MAKE_CERTS), *args], capture_output=True, text=True, timeout=10)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, args
