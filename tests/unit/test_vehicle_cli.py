"""Command lines of the vehicle: bad input exits 2 with one line, no traceback."""

from __future__ import annotations

import subprocess
import sys

import pytest
from harpia.commands import sim as cli
from harpia.services.vehicle.mavlink_common import parse_key


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--mavlink", "udpout:127.0.0.1:1", "--mavlink-key", "abc"], "64 hex"),
        (["--mavlink", "udpout:127.0.0.1:1", "--mavlink-key", "zz" * 32], "not hexadecimal"),
        (["--mavlink", "carrier-pigeon"], "expected udpin"),
        (["--mavlink", "udpout:127.0.0.1:1", "--health", "0"], "--health"),
        (["--mavlink", "udpout:127.0.0.1:1", "--start", "mars"], "no such base"),
        (["--mavlink", "udpout:127.0.0.1:1", "--map", "atlantis"], "no such map"),
        (["--mavlink", "udpout:127.0.0.1:1", "--speedup", "-1"], "--speedup"),
    ],
)
def test_harpia_sim_bad_input_exits_2(args: list[str], needle: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(args, "harpia sim") == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_parse_key() -> None:
    assert parse_key(None) is None
    assert parse_key("00" * 32) == bytes(32)


@pytest.mark.integration  # service and bridge processes
def test_service_and_bridge_bad_input_exit_2() -> None:
    for args in (
        ["-m", "harpia.services.vehicle.service", "--faults", "/nonexistent.toml"],
        ["-m", "harpia.services.vehicle.service", "--telemetry-hz", "0"],
        ["-m", "harpia.services.vehicle.service", "--wind-mean", "-3"],
        ["-m", "harpia.services.vehicle.bridge", "--mavlink", "udpin:127.0.0.1:1", "--mavlink-key", "12"],
    ):
        r = subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=30)
        assert r.returncode == 2, (args, r.stderr)
        assert "Traceback" not in r.stderr and r.stderr.strip()
