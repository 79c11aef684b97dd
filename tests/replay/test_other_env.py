"""A real recording from another environment: the golden made before the lock, with numpy,
shapely and scipy releases older than the locked ones and no `environment` metadata.

Replayed here, three of its floats differ in the last bit (paths/reply seq 3 `length_m`:
171.59910484145695 recorded, 171.59910484145692 here): exact comparison fails on them, the
tolerant comparison the checker uses for an unknown environment passes, and says why.
"""

from __future__ import annotations

import io
from pathlib import Path

from harpia.replay.check import SERVICES, run_check

PRELOCK = Path(__file__).parent / "other_env" / "campus_2goals_h1.0_prelock.mcap"


def test_an_unknown_environment_is_compared_within_tolerance() -> None:
    out = io.StringIO()
    assert run_check(str(PRELOCK), out=out) == 0, out.getvalue()
    text = out.getvalue()
    assert "does not say what environment made it" in text
    assert "unknown environment: comparing floats within relative 1e-09" in text
    for name in SERVICES:
        assert f"uav1/{name:<9}" in text and "skipped" not in text


def test_exact_comparison_names_the_last_bit_that_moved() -> None:
    out = io.StringIO()
    assert run_check(str(PRELOCK), out=out, exact=True) == 1
    assert "replay check FAILED: paths: paths/reply seq 3: field '$.length_m' differs" in out.getvalue()
