"""Write the secure profile's Zenoh configs: the router's and one client config per identity.

    python -m harpia.deploy.secure.gen_configs --certs DIR --out DIR --endpoint tls/127.0.0.1:7447
        [--uav uav1]... [--listen tls/0.0.0.0:7447] [--peer tls/HOST:PORT]... [--accept-peers]

DIR (from deploy/secure/make-certs.sh) holds ca.pem, router.{pem,key} and <name>.{pem,key} for
every identity of acl.IDENTITIES. Writes OUT/router.json5 (mutual-TLS listener, access control:
default deny, each identity may put only on its own keys) and OUT/<name>.json5 (mutual TLS with
that identity's certificate, connecting to --endpoint). Certificate paths are written absolute.
Several sites: each router dials the others given with --peer and lets in links from routers of
the same CA (common name "router") when --peer or --accept-peers is given.
Bad input: exit 2 and one line naming it.
"""

from __future__ import annotations

import json
import re
import sys
from collections.abc import Sequence
from pathlib import Path

from harpia.deploy.secure.acl import IDENTITIES, Commented, access_control, plain
from harpia.schemas.errors import InputError
from harpia.services.mesh.argparsing import ArgParser, guarded
from harpia.services.mesh.outpaths import atomic_write_text, check_out_dir, check_outputs, make_out_dir

HERE = Path(__file__).parent
ROUTER_TEMPLATE = HERE / "router.template.json5"
CLIENT_TEMPLATE = HERE / "client.template.json5"
_TLS_ENDPOINT = re.compile(r"^tls/[A-Za-z0-9_.\-\[\]:]+:[0-9]{1,5}$")
_UAV = re.compile(r"^[A-Za-z0-9_\-]{1,64}$")
_PLACEHOLDER = re.compile(r'"@[A-Z_]+@"')


def render(template: str, values: dict[str, str]) -> str:
    """Replace every `"@NAME@"` of the template by values[NAME] (already JSON5 text)."""

    def sub(m: re.Match[str]) -> str:
        name = m.group(0)[2:-2]
        if name not in values:
            raise InputError(f"template placeholder {name}: no value")
        return values[name]

    return _PLACEHOLDER.sub(sub, template)


def _indent(text: str, pad: str) -> str:
    return "\n".join(pad + line if line else line for line in text.splitlines())


def access_control_json5(sections: dict[str, list[Commented]]) -> str:
    """The access_control object as JSON5, each rule/subject/policy under a comment saying why."""
    head = {k: v for k, v in plain(sections).items() if k not in sections}
    lines = ["{", "  // Default deny: a put, declaration or query that no rule below allows is dropped."]
    lines += [f"  {json.dumps(k)}: {json.dumps(v)}," for k, v in head.items()]
    for key, items in sections.items():
        lines.append(f"  {json.dumps(key)}: [")
        for why, obj in items:
            lines.append(f"    // {why}")
            lines.append(f"    {json.dumps(obj)},")
        lines.append("  ],")
    lines.append("}")
    return _indent("\n".join(lines), "  ").lstrip()


def _need(path: Path) -> str:
    if not path.is_file():
        raise InputError(f"--certs: {path} is missing (run deploy/secure/make-certs.sh)")
    return json.dumps(str(path.resolve()))


def check(text: str, what: str) -> None:
    """Parse a config with Zenoh itself, so that a file we write is one Zenoh accepts."""
    import zenoh

    try:
        zenoh.Config.from_json5(text)
    except zenoh.ZError as e:
        raise InputError(f"{what}: Zenoh refuses the generated config: {e}") from None


def generate(
    certs: Path,
    out: Path,
    endpoint: str,
    uavs: Sequence[str],
    listen: str = "",
    peers: Sequence[str] = (),
    accept_peers: bool = False,
) -> list[Path]:
    """Write router.json5 and one <identity>.json5 into `out`; returns the files written."""
    for ep, what in [(endpoint, "--endpoint"), *((p, "--peer") for p in peers)] + (
        [(listen, "--listen")] if listen else []
    ):
        if not _TLS_ENDPOINT.match(ep):
            raise InputError(f"{what} {ep!r}: must be tls/HOST:PORT (the secure profile has no plain listener)")
    for u in uavs:
        if not _UAV.match(u):
            raise InputError(f"--uav {u!r}: letters, digits, _ and - only")
    if not certs.is_dir():
        raise InputError(f"--certs {certs}: not a directory")
    check_out_dir("--out", str(out))
    ca = _need(certs / "ca.pem")
    router_values = {
        "LISTEN": json.dumps([listen or endpoint]),
        "CONNECT": json.dumps(list(peers)),
        "CA": ca,
        "CERT": _need(certs / "router.pem"),
        "KEY": _need(certs / "router.key"),
        "ACCESS_CONTROL": access_control_json5(access_control(list(uavs), peer_routers=bool(peers) or accept_peers)),
    }
    texts = {"router": render(ROUTER_TEMPLATE.read_text(), router_values)}
    client_template = CLIENT_TEMPLATE.read_text()
    for ident in IDENTITIES:
        values = {
            "CONNECT": json.dumps([endpoint]),
            "CA": ca,
            "CERT": _need(certs / f"{ident.name}.pem"),
            "KEY": _need(certs / f"{ident.name}.key"),
        }
        texts[ident.name] = render(client_template, values)
    for name, text in texts.items():
        check(text, f"{name}.json5")
    make_out_dir("--out", str(out))
    written = []
    for name, text in texts.items():
        path = out / f"{name}.json5"
        atomic_write_text("--out", str(path), text)  # a full disk leaves no half config
        written.append(path)
    return written


def main(argv: Sequence[str] | None = None, prog: str = "harpia-secure-configs") -> int:
    ap = ArgParser(prog=prog, description="Write the secure profile's router and client Zenoh configs.")
    ap.add_argument("--certs", required=True, help="directory made by deploy/secure/make-certs.sh")
    ap.add_argument("--out", required=True, help="directory to write router.json5 and <service>.json5 into")
    ap.add_argument("--endpoint", required=True, help="the router's endpoint as clients dial it: tls/HOST:PORT")
    ap.add_argument("--listen", default="", help="the router's listening endpoint (default: --endpoint)")
    ap.add_argument("--uav", action="append", default=None, help="drone id whose keys the rules cover (repeat)")
    ap.add_argument("--peer", action="append", default=[], help="another site's router to connect to (repeat)")
    ap.add_argument(
        "--accept-peers", action="store_true", help="let other sites' routers (certificate CN router) link in"
    )
    args = ap.parse_args(argv)

    def body() -> int:
        check_outputs(args, dirs=["--out"])
        files = generate(
            Path(args.certs),
            Path(args.out),
            args.endpoint,
            args.uav or ["uav1"],
            args.listen,
            args.peer,
            args.accept_peers,
        )
        for f in files:
            print(f"wrote {f}")
        return 0

    code: int = guarded(prog, body)
    return code


if __name__ == "__main__":
    sys.exit(main())
