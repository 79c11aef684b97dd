"""The launcher's typed config: the shipped file loads; every fault is one line naming the key."""

from __future__ import annotations

from pathlib import Path

import pytest
from harpia.deploy.config import DEFAULT_CONFIG, LauncherConfig, load_config, parse_config
from harpia.schemas.errors import InputError

STANDARD = ["vehicle", "paths", "planning", "fault", "goals", "mission", "recorder"]


def test_the_shipped_config_lists_the_standard_services() -> None:
    cfg = load_config()
    assert [s.name for s in cfg.services] == STANDARD
    assert cfg.mesh.endpoint == "tcp/127.0.0.1:7447" and cfg.mesh.uav == "uav1" and cfg.mesh.router
    assert cfg.services[0].module == "harpia.services.vehicle.service"
    assert cfg.services[-1].module == "harpia.replay.recorder"
    assert all(s.restart for s in cfg.services)
    assert load_config(DEFAULT_CONFIG) == cfg


def test_defaults_fill_what_a_file_leaves_out() -> None:
    cfg = parse_config('[[services]]\nname = "a"\nmodule = "pkg.mod"\nargs = ["--x", "1"]\nrestart = false\n')
    assert cfg.mission.map == "farm" and cfg.mission.health == 1.0 and cfg.mission.seed == 0
    assert cfg.services[0].args == ["--x", "1"] and not cfg.services[0].restart


@pytest.mark.parametrize(
    ("text", "names"),
    [
        ("[mission]\nhealth = 0.0", "mission.health"),
        ("[mission]\nhealth = 1.5", "mission.health"),
        ("[mission]\nseed = -1", "mission.seed"),
        ('[mission]\nmap = ""', "mission.map"),
        ('[mesh]\nendpoint = "localhost"', "mesh.endpoint"),
        ('[mesh]\nuav = "a b"', "mesh.uav"),
        ("[mesh]\nrouter = 3", "mesh.router"),
        ("[launcher]\nmax_restarts = -2", "launcher.max_restarts"),
        ("[launcher]\nbackoff_initial_s = 5.0\nbackoff_max_s = 1.0", "launcher.backoff_max_s"),
        ('[mision]\nmap = "farm"', "mision"),
        ("[mesh]\nendpont = 1", "endpont"),
        ('[[services]]\nname = "a"', "services[0]"),
        ('[[services]]\nname = "a"\nmodule = "not a module"', "services[0].module"),
        ('[[services]]\nname = "a/b"\nmodule = "m"', "services[0].name"),
        ('[[services]]\nname = "router"\nmodule = "m"', "services[0].name"),
        ('[[services]]\nname = "a"\nmodule = "m"\nargs = "--x"', "services[0].args"),
        ('[[services]]\nname = "a"\nmodule = "m"\n[[services]]\nname = "a"\nmodule = "n"', "services[1].name"),
        ("mesh = [", "invalid TOML"),
    ],
)
def test_bad_config_names_the_key_in_one_line(text: str, names: str) -> None:
    with pytest.raises(InputError) as err:
        parse_config(text, "x.toml")
    msg = str(err.value)
    assert msg.startswith("x.toml: ") and names in msg and "\n" not in msg


def test_file_faults(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="cannot read"):
        load_config(tmp_path / "missing.toml")
    with pytest.raises(InputError, match="is a directory"):
        load_config(tmp_path)
    (tmp_path / "bin.toml").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(InputError, match="not UTF-8"):
        load_config(tmp_path / "bin.toml")


def test_overrides_are_validated_like_the_file() -> None:
    cfg = LauncherConfig()
    new = cfg.with_overrides({"map": "campus", "seed": 4, "mesh.uav": "uav2", "launcher.max_restarts": 1})
    assert (new.mission.map, new.mission.seed, new.mesh.uav, new.launcher.max_restarts) == ("campus", 4, "uav2", 1)
    assert cfg.mission.map == "farm"  # the original is unchanged
    with pytest.raises(InputError, match=r"mission\.health"):
        cfg.with_overrides({"health": 2.0})
    with pytest.raises(InputError, match="'colour': unknown key"):
        cfg.with_overrides({"colour": "red"})
    with pytest.raises(InputError, match=r"'services\.x': unknown key"):
        cfg.with_overrides({"services.x": 1})
