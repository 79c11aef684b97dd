"""The launcher's typed configuration: a TOML file loaded once into msgspec Structs.

    [mesh]     endpoint = "tcp/127.0.0.1:7447", uav = "uav1", router = true
    [mission]  map, drone ("" = embedded profile), health, seed, start (base name, "" = the map's first)
    [launcher] start_timeout_s, backoff_initial_s, backoff_max_s, max_restarts
    [[services]] name, module, args = [...], restart = true
                 (none in the file: the registry's standard mesh, deploy/registry.py)

Every fault raises InputError with one line naming the file and the key (`mission.health`,
`services[2].module`); unknown keys are faults too, so a typo does not pass silently.
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any

import msgspec
from harpia.deploy import registry
from harpia.schemas.errors import InputError

DEFAULT_CONFIG = Path(__file__).with_name("harpia.toml")

_ENDPOINT = r"^(tcp|udp|tls|quic)/[A-Za-z0-9_.\-\[\]:]+:[0-9]{1,5}$"
_NAME = r"^[A-Za-z0-9_\-]{1,64}$"
_MODULE = r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$"


class _Section(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    pass


class MeshConfig(_Section, frozen=True, kw_only=True):
    endpoint: str = "tcp/127.0.0.1:7447"
    uav: Annotated[str, msgspec.Meta(pattern=_NAME)] = "uav1"
    # false: join a router someone else runs on `endpoint` instead of starting one.
    router: bool = True
    # The secure profile: a directory written by `python -m harpia.deploy.secure.gen_configs`
    # (router.json5, launcher.json5 and one <service>.json5 each: mutual TLS + access rules).
    # "" = the plain loopback mesh.
    zenoh_config_dir: str = ""


class MissionOptions(_Section, frozen=True, kw_only=True):
    map: Annotated[str, msgspec.Meta(min_length=1)] = "farm"
    drone: str = ""
    health: Annotated[float, msgspec.Meta(gt=0.0, le=1.0)] = 1.0
    seed: Annotated[int, msgspec.Meta(ge=0)] = 0
    start: str = ""  # base the mission starts from; read by `harpia run`, not passed to services


class LauncherOptions(_Section, frozen=True, kw_only=True):
    start_timeout_s: Annotated[float, msgspec.Meta(gt=0.0, le=600.0)] = 10.0
    backoff_initial_s: Annotated[float, msgspec.Meta(ge=0.0, le=60.0)] = 0.2
    backoff_max_s: Annotated[float, msgspec.Meta(ge=0.0, le=600.0)] = 5.0
    max_restarts: Annotated[int, msgspec.Meta(ge=0, le=1000)] = 5
    # A service up this long since its last start has its backoff reset to the initial delay.
    stable_after_s: Annotated[float, msgspec.Meta(gt=0.0)] = 10.0


class ServiceSpec(_Section, frozen=True, kw_only=True):
    name: Annotated[str, msgspec.Meta(pattern=_NAME)]
    module: Annotated[str, msgspec.Meta(pattern=_MODULE)]
    args: list[str] = []
    restart: bool = True


class LauncherConfig(_Section, frozen=True, kw_only=True):
    mesh: MeshConfig = MeshConfig()
    mission: MissionOptions = MissionOptions()
    launcher: LauncherOptions = LauncherOptions()
    services: list[ServiceSpec] = []

    def with_overrides(self, overrides: Mapping[str, Any]) -> LauncherConfig:
        """A copy with `section.key` (or a bare mission key: `map`, `seed`...) replaced, validated."""
        raw = msgspec.to_builtins(self)
        for key, value in overrides.items():
            section, _, field = key.rpartition(".")
            section = section or "mission"
            if section not in ("mesh", "mission", "launcher") or field not in raw[section]:
                raise InputError(f"override {key!r}: unknown key (use mesh.*, mission.*, launcher.*)")
            raw[section][field] = value
        return _convert(raw, "overrides")


def _where(err: str) -> str:
    # msgspec says "... - at `$.services[1].name`"; say `services[1].name: ...` instead.
    m = re.search(r" - at `\$\.?(.*)`$", err)
    if m is None:
        return err
    return f"{m.group(1) or 'top level'}: {err[: m.start()]}"


def _convert(raw: Any, what: str) -> LauncherConfig:
    try:
        cfg = msgspec.convert(raw, LauncherConfig)
    except msgspec.ValidationError as e:
        raise InputError(f"{what}: {_where(str(e))}") from None
    if not re.match(_ENDPOINT, cfg.mesh.endpoint):
        raise InputError(f"{what}: mesh.endpoint: {cfg.mesh.endpoint!r} is not PROTO/HOST:PORT (tcp/127.0.0.1:7447)")
    seen: set[str] = set()
    for i, s in enumerate(cfg.services):
        if s.name in seen:
            raise InputError(f"{what}: services[{i}].name: duplicate service {s.name!r}")
        if s.name == "router" or s.name == "launcher":
            raise InputError(f"{what}: services[{i}].name: {s.name!r} is reserved")
        seen.add(s.name)
    if cfg.launcher.backoff_max_s < cfg.launcher.backoff_initial_s:
        raise InputError(f"{what}: launcher.backoff_max_s: smaller than backoff_initial_s")
    return cfg


def parse_config(text: str, what: str = "config") -> LauncherConfig:
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{what}: invalid TOML: {e}") from None
    if "services" not in raw:
        # A file that lists no services (the shipped one among them) starts the standard mesh;
        # one that lists any replaces it whole.
        raw["services"] = [{"name": d.name, "module": d.module} for d in registry.services()]
    return _convert(raw, what)


def load_config(path: str | Path | None = None) -> LauncherConfig:
    """Load and validate a launcher config (default: the shipped deploy/harpia.toml)."""
    p = Path(path) if path is not None else DEFAULT_CONFIG
    if p.is_dir():
        raise InputError(f"{p}: is a directory, not a config file")
    try:
        data = p.read_bytes()
    except OSError as e:
        raise InputError(f"{p}: cannot read: {e.strerror}") from None
    if len(data) > 1_000_000:
        raise InputError(f"{p}: too large for a config file ({len(data)} bytes)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{p}: not UTF-8 text") from None
    return parse_config(text, str(p))
