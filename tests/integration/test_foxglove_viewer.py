"""A mission recording opened in Foxglove Studio's open-source core (@foxglove/studio-base 1.48,
the code Lichtblick forked) in headless Chromium, through tools/foxglove/shot.mjs.

The viewer must read every channel without a problem, draw the drone's position, the map layers
and the routes on its Map panel, plot the battery and show the mission's status messages. A file
that holds nothing a viewer can draw must fail the same check (so the check can fail).

Needs Node.js, Chromium and `npm ci --prefix tools/foxglove`; `.ci/run` installs them.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from harpia.replay import foxglove as fx
from mcap.writer import Writer

ROOT = Path(__file__).resolve().parents[2]
TOOL = ROOT / "tools" / "foxglove"
CHROMIUM = Path("/usr/bin/chromium")

_missing = [
    what
    for what, ok in (
        ("node", shutil.which("node") is not None),
        (str(CHROMIUM), CHROMIUM.exists()),
        ("tools/foxglove/node_modules (npm ci --prefix tools/foxglove)", (TOOL / "node_modules").is_dir()),
    )
    if not ok
]
pytestmark = [
    pytest.mark.integration,
    pytest.mark.skipif(bool(_missing), reason=f"viewer check needs {', '.join(_missing)}"),
]


def shot(recording: Path, out: Path, *extra: str) -> tuple[int, dict[str, object]]:
    p = subprocess.run(
        ["node", str(TOOL / "shot.mjs"), str(recording), str(out), "--timeout", "60", *extra],
        capture_output=True,
        text=True,
        timeout=150,
        check=False,
    )
    assert p.returncode in (0, 1), p.stderr
    return p.returncode, json.loads(p.stdout)


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("fox")
    p = subprocess.run(
        [
            *(sys.executable, "-m", "harpia", "run", "--map", "campus", "--seed", "0", "--json", "--quiet"),
            *("--mission", str(ROOT / "tests" / "missions" / "campus_2goals.json"), "--out", str(out)),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert p.returncode == 0, p.stderr
    return Path(json.loads(p.stdout)["mcap"])


def test_viewer_reads_and_draws_a_mission(recording: Path, tmp_path: Path) -> None:
    png = tmp_path / "shot.png"
    rc, seen = shot(recording, png, "--time", "100000")  # past the end: the final state
    assert rc == 0, seen
    assert seen["errors"] == [] and seen["no_problems"] is True, seen["problems_tab"]
    assert seen["map_has_position"] is True
    # At least the map layers' features plus routes and the track are drawn as vector paths.
    assert isinstance(seen["map_vector_paths"], int) and seen["map_vector_paths"] > 10
    assert isinstance(seen["plot_canvases"], int) and seen["plot_canvases"] >= 2  # battery, phases
    assert seen["status_shows_summary"] is True  # the last mission/status message
    # Only the tile server (no internet here) may fail to load; nothing of ours. (The viewer
    # aborts its first whole-file read of the recording once it has the summary: not a failure.)
    errors, failed = seen["console_errors"], seen["failed_requests"]
    assert isinstance(errors, list) and all("tile.openstreetmap.org" in e for e in errors), errors
    assert isinstance(failed, list), seen
    assert all("tile.openstreetmap.org" in f or f.startswith("net::ERR_ABORTED") for f in failed), failed
    assert png.stat().st_size > 50_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_recording_cut_short_still_opens(recording: Path, tmp_path: Path) -> None:
    """What a recorder killed with -9 leaves (no summary, no index): the viewer reads it
    sequentially and draws what is there; its only problem is the missing index."""
    cut = tmp_path / "cut.mcap"
    data = recording.read_bytes()
    cut.write_bytes(data[: len(data) * 6 // 10])
    rc, seen = shot(cut, tmp_path / "cut.png", "--time", "100000")
    assert rc == 1  # a problem is reported: the missing index
    problems = str(seen["problems_tab"])
    assert "This file is unindexed" in problems and "Error" not in problems, problems
    assert seen["map_has_position"] is True and seen["errors"] == []
    assert isinstance(seen["map_vector_paths"], int) and seen["map_vector_paths"] > 10


def test_a_file_with_nothing_to_draw_fails_the_check(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    with bad.open("wb") as f:
        w = Writer(f)
        w.start("", "harpia-test")
        # A LocationFix channel whose messages are not JSON: the viewer reports them.
        sid = w.register_schema(
            "foxglove.LocationFix", "jsonschema", json.dumps(fx.schema("foxglove.LocationFix")).encode()
        )
        cid = w.register_channel(fx.LOCATION, "json", sid)
        for i in range(3):
            w.add_message(cid, log_time=i * 10**9, publish_time=i * 10**9, data=b"{not json", sequence=i)
        w.finish()  # type: ignore[no-untyped-call]
    rc, seen = shot(bad, tmp_path / "bad.png")
    assert rc == 1
    assert seen["map_has_position"] is False and seen["status_shows_mission"] is False
    assert seen["no_problems"] is False
    assert "Error decoding message on /foxglove/location" in str(seen["problems_tab"])
