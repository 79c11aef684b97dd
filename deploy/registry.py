"""The service registry: which processes make up a drone's mesh, in launch order.

Declared once, in deploy/services.toml (data: see there why); everything that needs the list
reads it here. `shell(name)` imports a service's module only when asked, so that the launcher
and `harpia run` never load pgmpy or unified-planning themselves.

    services()          the standard mesh in launch order (vehicle ... mission, recorder)
    get(name)           one entry, alternatives included
    alternative(name)   the process that can stand in for a service (the MAVLink bridge)
    core_services()     names of the services whose module exports a SHELL, in launch order
    shell(name)         that SHELL (services/mesh/shell.py ShellDef)
"""

from __future__ import annotations

import importlib
import tomllib
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING

import msgspec

if TYPE_CHECKING:
    from harpia.services.mesh.shell import ShellDef

REGISTRY_FILE = Path(__file__).with_name("services.toml")
# The recorder's service name: it goes last in the default config and first in `harpia run`
# (which gives it the others' command lines), so callers pick it out by name.
RECORDER = "recorder"


class ServiceDef(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    name: str
    module: str
    shell: bool = False  # the module exports SHELL: a core `harpia replay --check` rebuilds
    stands_in_for: str = ""  # an alternative: runs under that service's name, instead of it


class _File(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    service: list[ServiceDef]


@cache
def _all() -> tuple[ServiceDef, ...]:
    # The file ships with the package: a fault in it is a bug of this tree, not a user's input.
    defs = msgspec.convert(tomllib.loads(REGISTRY_FILE.read_text(encoding="utf-8")), _File).service
    names = [d.name for d in defs]
    if len(set(names)) != len(names):
        raise RuntimeError(f"{REGISTRY_FILE}: a service is listed twice: {names}")
    for d in defs:
        if d.stands_in_for and d.stands_in_for not in names:
            raise RuntimeError(f"{REGISTRY_FILE}: {d.name} stands in for unknown service {d.stands_in_for!r}")
    return tuple(defs)


def services() -> tuple[ServiceDef, ...]:
    """The standard mesh, in launch order: every entry but the alternatives."""
    return tuple(d for d in _all() if not d.stands_in_for)


def get(name: str) -> ServiceDef:
    for d in _all():
        if d.name == name:
            return d
    raise KeyError(f"no service {name!r} in the registry")


def alternative(name: str) -> ServiceDef:
    """The process that stands in for service `name` (KeyError if none does)."""
    for d in _all():
        if d.stands_in_for == name:
            return d
    raise KeyError(f"nothing in the registry stands in for {name!r}")


def core_services() -> tuple[str, ...]:
    return tuple(d.name for d in services() if d.shell)


def shell(name: str) -> ShellDef:
    """The SHELL of service `name`'s module (imported now, not before)."""
    from harpia.services.mesh.shell import ShellDef

    d = get(name)
    if not d.shell:
        raise KeyError(f"service {name!r} ({d.module}) has no SHELL: it runs no replayable core")
    sh = getattr(importlib.import_module(d.module), "SHELL", None)
    if not isinstance(sh, ShellDef) or sh.name != name:
        raise RuntimeError(f"{d.module}: SHELL is not the ShellDef of service {name!r}: {sh!r}")
    return sh
