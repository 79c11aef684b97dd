"""A whole mission under the secure profile: mutual TLS between every process and the router,
per-service access rules (deploy/secure/), the launcher, the recorder's queryables and the
operator's own identity included."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from harpia.testing import free_port, harpia_cli

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parent.parent.parent
MISSION = ROOT / "tests" / "missions" / "campus_2goals.json"
RUN = ("run", "--map", "campus", "--mission", str(MISSION))  # the mission both tests fly


def test_a_mission_flies_over_mutual_tls_with_access_rules(tmp_path: Path) -> None:
    certs, conf = tmp_path / "certs", tmp_path / "conf"
    subprocess.run(
        ["bash", str(ROOT / "deploy" / "secure" / "make-certs.sh"), str(certs)],
        check=True,
        capture_output=True,
        timeout=60,
    )
    endpoint = f"tls/127.0.0.1:{free_port()}"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "harpia.deploy.secure.gen_configs",
            "--certs",
            str(certs),
            "--out",
            str(conf),
            "--endpoint",
            endpoint,
            "--uav",
            "uav1",
        ],
        check=True,
        capture_output=True,
        timeout=60,
    )
    p = harpia_cli(
        *RUN,
        "--secure",
        str(conf),
        "--endpoint",
        endpoint,
        "--out",
        str(tmp_path / "runs"),
        "--json",
        timeout=180,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    s = json.loads(p.stdout)
    assert s["status"] == "completed" and s["nfz_violations"] == 0
    assert "did not confirm" not in p.stderr  # the recorder's counts queryable passed the rules


def test_secure_run_without_an_endpoint_is_bad_input(tmp_path: Path) -> None:
    p = harpia_cli(
        *RUN,
        "--secure",
        str(tmp_path),
        "--out",
        str(tmp_path / "runs"),
        timeout=60,
    )
    assert p.returncode == 2 and "--endpoint" in p.stderr and "Traceback" not in p.stderr
