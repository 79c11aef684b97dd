"""The service registry (deploy/registry.py) is the one list of the mesh's services, and every
place that needs the list reads it: the launcher's default config, `harpia run`, the replay
checker."""

from __future__ import annotations

import argparse
import importlib
from pathlib import Path

import pytest
from harpia.commands import run as run_cmd
from harpia.deploy import registry
from harpia.deploy.config import load_config, parse_config
from harpia.replay import check
from harpia.schemas.goals import MissionSpec
from harpia.services.mesh.shell import ShellDef

ROOT = Path(__file__).resolve().parents[2]
STANDARD = ["vehicle", "paths", "planning", "fault", "goals", "mission", "recorder"]


def test_the_registry_lists_each_service_once_in_launch_order() -> None:
    names = [d.name for d in registry.services()]
    assert names == STANDARD
    every = [registry.get(n).name for n in [*names, "bridge"]]
    assert len(set(every)) == len(every)
    bridge = registry.alternative("vehicle")
    assert bridge.name == check.BRIDGE and bridge.module.endswith(".bridge") and not bridge.shell
    with pytest.raises(KeyError):
        registry.get("nope")


@pytest.mark.parametrize("name", registry.core_services())
def test_every_core_services_module_exports_its_shell(name: str) -> None:
    d = registry.get(name)
    sh = getattr(importlib.import_module(d.module), "SHELL", None)
    assert isinstance(sh, ShellDef) and sh.name == name and sh.inputs
    assert registry.shell(name) is sh


def test_only_the_recorder_and_the_bridge_have_no_shell() -> None:
    assert {d.name for d in registry.services() if not d.shell} == {"recorder"}
    for name in ("recorder", "bridge"):
        with pytest.raises(KeyError, match="no SHELL"):
            registry.shell(name)


def test_the_default_config_runs_the_registrys_services() -> None:
    cfg = load_config()
    assert [(s.name, s.module) for s in cfg.services] == [(d.name, d.module) for d in registry.services()]
    # The shipped file lists none itself: the registry is the one list.
    shipped = (ROOT / "deploy" / "harpia.toml").read_text().splitlines()
    assert not [line for line in shipped if line.startswith("[[services]]")]
    # A config that lists services replaces the standard mesh (an override, not an addition).
    assert [s.name for s in parse_config('[[services]]\nname = "a"\nmodule = "m"\n').services] == ["a"]


def test_replay_check_rebuilds_the_registrys_core_services() -> None:
    assert registry.core_services() == check.SERVICES
    assert list(check.SERVICES) == [n for n in STANDARD if n != "recorder"]


def _run_args(**kw: object) -> argparse.Namespace:
    base: dict[str, object] = dict(
        link_timeout=10.0, faults=None, wind_mean=0.0, wind_dir=0.0, wind_gust=0.0, path_planner="auto"
    )
    return argparse.Namespace(**(base | kw))


def test_harpia_run_starts_the_registrys_services() -> None:
    spec = MissionSpec(name="m", start="base_1", end="base_1", goals=[])
    got = run_cmd._services(_run_args(), spec)
    # The recorder is added last by _fly (it records the others' command lines).
    assert [(s.name, s.module) for s in got] == [(d.name, d.module) for d in registry.services()][:-1]
    bridged = run_cmd._services(_run_args(), spec, link="udpin:127.0.0.1:14550")
    assert bridged[0].name == "vehicle" and bridged[0].module == registry.alternative("vehicle").module
