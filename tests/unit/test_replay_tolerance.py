"""The replay check across environments: exact at home, floats within a tolerance elsewhere.

Built on a real golden recording: one recorded float nudged within and beyond the tolerance, the
recording's environment metadata rewritten to name other versions, and discrete changes (a plan
action, a fault decision) that must fail even in tolerant mode.
"""

from __future__ import annotations

import dataclasses
import io
import math
from pathlib import Path

import msgspec
import pytest
from harpia.replay.check import _service_argv, check_recording, check_service
from harpia.replay.compare import Tolerance, first_diff
from harpia.replay.environment import RECORD, differences, environment
from harpia.replay.reader import Recording, read_recording
from harpia.schemas.errors import InputError

GOLDEN = Path(__file__).parent.parent / "golden" / "campus_2goals_h1.0.mcap"


@pytest.fixture(scope="module")
def golden() -> Recording:
    return read_recording(GOLDEN)


def _copy(rec: Recording) -> Recording:
    return dataclasses.replace(rec, metadata={k: dict(v) for k, v in rec.metadata.items()}, messages=list(rec.messages))


def _edit(rec: Recording, topic: str, edit: object, field: bytes = b"") -> Recording:
    """A copy of `rec` whose first recorded `topic` message (holding `field`) goes through `edit`."""
    out = _copy(rec)
    i = next(i for i, m in enumerate(out.messages) if m.topic == topic and field in m.payload)
    obj = msgspec.json.decode(out.messages[i].payload)
    edit(obj)  # type: ignore[operator]
    out.messages[i] = dataclasses.replace(out.messages[i], payload=msgspec.json.encode(obj))
    return out


def _scale_length(factor: float) -> object:
    def f(obj: dict[str, object]) -> None:
        obj["length_m"] = float(obj["length_m"]) * factor  # type: ignore[arg-type]

    return f


def test_tolerance_rule() -> None:
    tol = Tolerance(rel=1e-9, abs_floor=1e-9)
    assert tol.close(171.59910484145695, 171.59910484145692)  # the last-bit change seen across numpy releases
    assert not tol.close(171.6, 171.6 * (1 + 1e-8))
    assert tol.close(0.0, 5e-10) and not tol.close(0.0, 2e-9)  # the floor, near zero
    assert tol.close(math.nan, math.nan) and not tol.close(math.nan, 1.0)
    assert not tol.close(math.inf, 1e308)


def test_discrete_values_stay_exact_in_tolerant_mode() -> None:
    tol = Tolerance()
    assert first_diff({"a": [1.0, 2.0]}, {"a": [1.0, 2.0 + 1e-14]}, tol) is None
    assert first_diff({"a": 1.0}, {"a": 1.0 + 1e-14}) == ("$.a", 1.0, 1.0 + 1e-14)  # exact mode
    assert first_diff({"n": 3}, {"n": 3.0}, tol) == ("$.n", 3, 3.0)  # an integer is not a float
    assert first_diff({"b": True}, {"b": 1}, tol) == ("$.b", True, 1)
    assert first_diff({"s": "go_to"}, {"s": "go_to_base"}, tol) == ("$.s", "go_to", "go_to_base")
    assert first_diff({"l": [1.0]}, {"l": [1.0, 2.0]}, tol) == ("$.l (length)", 1, 2)
    assert first_diff({"k": 1.0}, {"j": 1.0}, tol) is not None


def test_a_float_nudged_within_tolerance_passes_and_beyond_fails(golden: Recording) -> None:
    argv = _service_argv(golden)["paths"]
    within = _edit(golden, "paths/reply", _scale_length(1 + 1e-12), b'"type":"route_reply"')
    assert check_service(within, "paths", argv, "uav1", Tolerance())[1] is None
    _n, exact = check_service(within, "paths", argv, "uav1", None)
    assert exact is not None and exact.field == "$.length_m"
    beyond = _edit(golden, "paths/reply", _scale_length(1 + 1e-6), b'"type":"route_reply"')
    _n, diff = check_service(beyond, "paths", argv, "uav1", Tolerance())
    assert diff is not None and diff.topic == "paths/reply" and diff.field == "$.length_m"
    assert "paths: paths/reply seq" in str(diff)


def test_a_recording_of_other_versions_switches_to_tolerant_mode_and_says_so(golden: Recording) -> None:
    rec = _copy(golden)
    here = environment()
    rec.metadata[RECORD] = {**here, "numpy": "1.26.0", "shapely": "2.0.1"}
    nudged = _edit(rec, "paths/reply", _scale_length(1 + 1e-12), b'"type":"route_reply"')
    out = io.StringIO()
    assert check_recording(nudged, out=out) == 0, out.getvalue()
    text = out.getvalue()
    assert f"environment differs: numpy: recorded 1.26.0, here {here['numpy']}" in text
    assert f"environment differs: shapely: recorded 2.0.1, here {here['shapely']}" in text
    assert "another environment: comparing floats within relative 1e-09" in text
    assert "messages within tolerance" in text and "replay check passed" in text
    forced = io.StringIO()
    assert check_recording(nudged, out=forced, exact=True) == 1  # --exact overrides
    assert "comparing exactly (--exact)" in forced.getvalue()
    assert "field '$.length_m' differs" in forced.getvalue()


def test_the_same_environment_compares_exactly(golden: Recording) -> None:
    rec = _copy(golden)
    rec.metadata[RECORD] = environment()
    nudged = _edit(rec, "paths/reply", _scale_length(1 + 1e-12), b'"type":"route_reply"')
    out = io.StringIO()
    assert check_recording(nudged, out=out) == 1
    assert "same environment as the recording: comparing exactly" in out.getvalue()
    loose = io.StringIO()
    assert check_recording(nudged, out=loose, tolerance=1e-6) == 0  # --tolerance R asks for it
    assert "--tolerance: comparing floats within relative 1e-06" in loose.getvalue()


def test_a_discrete_change_fails_even_in_tolerant_mode(golden: Recording) -> None:
    argv = _service_argv(golden)

    def rename_action(plan: dict[str, list[dict[str, object]]]) -> None:
        plan["actions"][0]["name"] = "clean_camera"

    bad_plan = _edit(golden, "planning/plan", rename_action)
    _n, diff = check_service(bad_plan, "planning", argv["planning"], "uav1", Tolerance(rel=0.5))
    assert diff is not None and diff.topic == "planning/plan" and diff.field == "$.actions[0].name"

    def flip(decision: dict[str, object]) -> None:
        decision["decision"] = "replan"

    bad_decision = _edit(golden, "fault/decision", flip)
    _n, diff = check_service(bad_decision, "fault", argv["fault"], "uav1", Tolerance(rel=0.5))
    assert diff is not None and diff.field == "$.decision"


def test_bad_tolerance_is_refused(golden: Recording) -> None:
    with pytest.raises(InputError, match="--tolerance"):
        check_recording(golden, out=io.StringIO(), tolerance=-1.0)


def test_differences_name_each_version_once() -> None:
    a = {"numpy": "2.4.6", "scipy": "1.17.1", "platform": "Linux-6.1"}
    b = {"numpy": "2.2.0", "scipy": "1.17.1", "platform": "Linux-6.18", "pgmpy": "1.1.2"}
    assert differences(a, b) == ["numpy: recorded 2.4.6, here 2.2.0", "pgmpy: recorded (not recorded), here 1.1.2"]
