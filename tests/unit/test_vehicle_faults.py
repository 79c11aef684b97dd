"""Fault scenarios: loading, firing at their scheduled simulated time, and their effects."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from harpia.schemas.drone import DEFAULT_PROFILE
from harpia.schemas.errors import InputError
from harpia.schemas.geo import resolve_map
from harpia.schemas.telemetry import Telemetry, VehicleEvent
from harpia.schemas.vehicle import (
    Arm,
    CommandAck,
    CommandDone,
    FlyRoute,
    GeoPoint,
    GpsNoise,
    HealthDrop,
    Hold,
    MotorOut,
    Takeoff,
    TelemetryDropout,
    WindChange,
)
from harpia.services.vehicle.core import make_core
from harpia.services.vehicle.fault_file import load_scenario

FARM = resolve_map("farm")


def run(faults: list[Any], cmds: list[Any], **kw: Any) -> list[Any]:
    step, state = make_core(FARM, DEFAULT_PROFILE, 1.0, 0, faults=faults, **kw)
    out: list[Any] = []
    for c in cmds:
        state, o = step(state, "vehicle/command", c, 0.0)
        out += [m for _, m in o]
    return out


def up(hold_s: float) -> list[Any]:
    return [Arm(cmd_id=1), Takeoff(cmd_id=2, alt_m=20.0), Hold(cmd_id=3, duration_s=hold_s)]


def test_scenario_files_toml_and_json(tmp_path: Path) -> None:
    toml = tmp_path / "s.toml"
    toml.write_text(
        'name = "x"\n[[faults]]\nkind = "motor_out"\nt = 5\n[[faults]]\nkind = "health_drop"\nt = 1\nhealth = 0.5\n'
    )
    sc = load_scenario(toml)
    assert sc.name == "x" and [type(f) for f in sc.faults] == [MotorOut, HealthDrop]
    js = tmp_path / "s.json"
    js.write_text('{"faults": [{"kind": "gps_noise", "t": 2, "sigma_m": 3}]}')
    assert load_scenario(js).faults == [GpsNoise(t=2.0, sigma_m=3.0)]
    bad = tmp_path / "bad.json"
    bad.write_text('{"faults": [{"kind": "health_drop", "t": 2, "health": 1.5}]}')
    with pytest.raises(InputError, match=r"health"):
        load_scenario(bad)
    bad.write_text('{"faults": [{"kind": "meteor", "t": 2}]}')
    with pytest.raises(InputError, match=r"meteor|kind"):
        load_scenario(bad)
    with pytest.raises(InputError, match="no such file"):
        load_scenario(tmp_path / "none.toml")


def test_faults_fire_at_their_time_and_change_the_drain() -> None:
    out = run([HealthDrop(t=60.0, health=0.5), WindChange(t=90.0, mean_mps=6.0, dir_deg=0.0)], up(120.0))
    ev = [m for m in out if isinstance(m, VehicleEvent) and m.kind == "fault"]
    assert [e.t for e in ev] == [60.0, 90.0]
    assert ev[0].text.startswith("health_drop at t=60")
    tel = {m.t: m for m in out if isinstance(m, Telemetry)}
    before = tel[40.0].battery_pct - tel[50.0].battery_pct
    after = tel[70.0].battery_pct - tel[80.0].battery_pct
    assert after == pytest.approx(2 * before, rel=1e-6)
    assert tel[100.0].wind_north_mps == pytest.approx(-6.0)


def test_motor_out_forces_landing_and_blocks_takeoff() -> None:
    out = run([MotorOut(t=30.0)], [*up(100.0), Arm(cmd_id=4), Takeoff(cmd_id=5)])
    done = next(m for m in out if isinstance(m, CommandDone) and m.cmd_id == 3)
    assert not done.ok and "motor out" in done.reason
    assert done.t < 30.0 + 20.0 / 3.0 + 3.0
    kinds = [m.kind for m in out if isinstance(m, VehicleEvent)]
    assert kinds.index("fault") < kinds.index("landed")
    acks = {m.cmd_id: m for m in out if isinstance(m, CommandAck)}
    assert not acks[4].accepted and not acks[5].accepted and "motor" in acks[5].reason


def test_telemetry_dropout_suppresses_samples_for_its_window() -> None:
    out = run([TelemetryDropout(t=20.0, duration_s=15.0)], up(60.0))
    ts = [m.t for m in out if isinstance(m, Telemetry)]
    assert not [t for t in ts if 20.0 <= t < 35.0]
    assert 19.0 in ts and 35.0 in ts
    kinds = [(m.kind, m.t) for m in out if isinstance(m, VehicleEvent)]
    assert ("link_lost", 20.0) in kinds and ("link_restored", 35.0) in kinds


def test_gps_noise_moves_reported_positions_only() -> None:
    quiet = run([], up(30.0))
    noisy = run([GpsNoise(t=10.0, sigma_m=5.0, duration_s=10.0)], up(30.0))
    q = {m.t: m for m in quiet if isinstance(m, Telemetry)}
    n = {m.t: m for m in noisy if isinstance(m, Telemetry)}
    assert q[5.0] == n[5.0] and q[25.0] == n[25.0]  # before and after the noise window
    moved = [abs(n[t].lon - q[t].lon) + abs(n[t].lat - q[t].lat) for t in (12.0, 15.0, 18.0)]
    assert all(d > 1e-7 for d in moved)


def test_route_flown_is_identical_with_and_without_gps_noise_draws() -> None:
    # the GPS noise has its own random stream: the wind (and so the flight) does not change
    from harpia.services.vehicle.wind import WindConfig

    x, y = FARM.bases["base_1"]
    lon, lat = FARM.to_wgs84(x, y + 300)
    cmds = [*up(1.0), FlyRoute(cmd_id=4, waypoints=[GeoPoint(lon=lon, lat=lat)], speed_mps=5.0)]
    w = WindConfig(mean_mps=3.0, gust_mps=1.0)
    a = run([], cmds, wind=w)
    b = run([GpsNoise(t=0.0, sigma_m=2.0)], cmds, wind=w)
    ba = [m.battery_pct for m in a if isinstance(m, Telemetry)]
    bb = [m.battery_pct for m in b if isinstance(m, Telemetry)]
    assert ba == bb
