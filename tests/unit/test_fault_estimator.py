"""The in-flight discharge-rate estimate: converges, ignores the ground, survives recharges."""

from __future__ import annotations

import numpy as np
import pytest
from harpia.schemas.errors import InputError
from harpia.services.fault.estimator import EstimatorParams, initial, update

P = EstimatorParams()


def fly(est, t0: float, soc0: float, rate: float, secs: float, rng: np.random.Generator, dt: float = 2.0):  # type: ignore[no-untyped-def]
    t, soc = t0, soc0
    for _ in range(int(secs / dt)):
        t += dt
        soc -= rate * dt
        est = update(est, t, soc + float(rng.normal(0, 0.1)), True, P)
    return est, t, soc


@pytest.mark.parametrize("health", [1.0, 0.7, 0.5, 0.3])
def test_converges_to_the_real_rate_within_a_leg(health: float) -> None:
    true = 0.042 / health
    est, _, _ = fly(initial(P), 0.0, 100.0, true, 120.0, np.random.default_rng(1))
    assert est.rate == pytest.approx(true, rel=0.08)
    assert est.rate_sd < 0.15 * true
    assert est.airborne_s == pytest.approx(118.0)


def test_ground_and_recharge_samples_do_not_feed_the_rate() -> None:
    rng = np.random.default_rng(2)
    est, t, soc = fly(initial(P), 0.0, 100.0, 0.084, 200.0, rng)
    before = est.rate
    for k in range(30):  # landed, recharging: the battery rises
        est = update(est, t + k, soc + 2.0 * k, False, P)
    assert est.rate == before and est.airborne_s == pytest.approx(198.0)
    est, _, _ = fly(est, t + 30, 100.0, 0.084, 100.0, rng)  # re-anchored at the new charge
    assert est.rate == pytest.approx(0.084, rel=0.05)


def test_follows_a_fault_in_flight() -> None:
    rng = np.random.default_rng(3)
    est, t, soc = fly(initial(P), 0.0, 100.0, 0.042, 300.0, rng)
    est, _, _ = fly(est, t, soc, 0.084, 300.0, rng)
    assert est.rate == pytest.approx(0.084, rel=0.1)


def test_deterministic_and_validated() -> None:
    a, _, _ = fly(initial(P), 0.0, 100.0, 0.06, 100.0, np.random.default_rng(4))
    b, _, _ = fly(initial(P), 0.0, 100.0, 0.06, 100.0, np.random.default_rng(4))
    assert a == b
    with pytest.raises(InputError, match="reading_sd"):
        EstimatorParams(reading_sd=0.0).validate()


def test_effective_rate_follows_what_actions_really_cost() -> None:
    from harpia.services.fault.estimator import ActionEstimate, ActionParams, effective_rate, observe_action

    a = ActionParams()
    est = ActionEstimate()
    assert effective_rate(0.042, 0.002, est, a)[0] == pytest.approx(0.042)
    for _ in range(3):  # each action used 1.4x what it was planned to (turns, climbs)
        est = observe_action(est, used_pct=1.4 * 8.0, planned_s=8.0 / 0.042, params=a, ref_rate=0.042)
    mean, sd = effective_rate(0.042, 0.002, est, a)
    assert mean == pytest.approx(1.4 * 0.042, rel=0.05) and sd < 0.1 * mean
    assert observe_action(est, -1.0, 100.0, a, 0.042) == est  # a recharge in between: not an observation
    # The same overrun at a telemetry rate that has since doubled (the battery weakened): the
    # effective rate follows the telemetry at once, scaled by the overrun learnt before.
    assert effective_rate(0.084, 0.002, est, a)[0] == pytest.approx(2 * mean, rel=0.02)


def test_a_capacity_jump_is_not_read_as_a_faster_drain() -> None:
    from harpia.services.fault.estimator import EstimatorParams, initial, update

    p = EstimatorParams()
    est = initial(p)
    soc = 90.0
    for k in range(300):  # five minutes at the nominal drain, 1 Hz
        est = update(est, float(k), soc - 0.042 * k, True, p)
    before = est.rate
    # A cell fails: 30 points gone between two samples; then the drain goes on as before.
    est = update(est, 300.0, soc - 0.042 * 300 - 30.0, True, p)
    for k in range(301, 360):
        est = update(est, float(k), soc - 0.042 * k - 30.0, True, p)
    assert before == pytest.approx(0.042, rel=0.1)
    assert est.rate == pytest.approx(0.042, rel=0.1)  # unlike the 5x a drain reading gave
