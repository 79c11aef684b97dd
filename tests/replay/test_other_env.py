"""A real recording from another environment: the 2-goal campus mission flown with numpy 2.2.6
and shapely 2.1.2 (GEOS 3.13.1) instead of the locked releases (tools/check_other_env.sh with
HARPIA_RECORD_FIXTURE=1 made it). Replayed here, the checker must name the versions that
differ, switch to the tolerant comparison and pass.
"""

from __future__ import annotations

import io
from pathlib import Path

from harpia.replay.check import SERVICES, run_check
from harpia.replay.environment import environment
from harpia.replay.reader import read_recording

OTHER = Path(__file__).parent / "other_env" / "campus_2goals_h1.0_numpy2.2.6-shapely2.1.2.mcap"


def test_the_fixture_names_the_environment_it_was_made_in() -> None:
    env = read_recording(OTHER).metadata["environment"]
    assert env["numpy"] == "2.2.6" and env["shapely"] == "2.1.2" and env["geos"] == "3.13.1"


def test_another_environment_is_compared_within_tolerance_and_said() -> None:
    out = io.StringIO()
    assert run_check(str(OTHER), out=out) == 0, out.getvalue()
    text = out.getvalue()
    here = environment()
    if here["numpy"] != "2.2.6":  # the locked environment: numpy 2.4.6
        assert f"environment differs: numpy: recorded 2.2.6, here {here['numpy']}" in text
    if here["shapely"] != "2.1.2":
        assert f"environment differs: shapely: recorded 2.1.2, here {here['shapely']}" in text
    assert "another environment: comparing floats within relative 1e-09" in text
    for name in SERVICES:
        assert f"uav1/{name:<9}" in text
    assert "skipped" not in text and "replay check passed" in text
