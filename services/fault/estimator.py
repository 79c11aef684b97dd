"""In-flight estimate of the battery's real discharge rate, from telemetry (pure, deterministic).

A two-state Kalman filter on x = [state of charge %, discharge rate %/s]:

    predict over dt airborne:  soc -= rate * dt,  rate random-walks (q_rate * dt: wind, effort,
                               a fault can change the rate in flight)
    update with each reading:  z = soc + noise (reading noise of the SoC estimate)

Only airborne samples (mode != "landed") feed the rate: on the ground the battery does not drain,
and while recharging it rises. A landing, a rising reading or a gap in time re-anchors the SoC
(large SoC variance) while the rate and its uncertainty are kept: the battery is the same battery.
The filter is plain floats (2x2), so one update costs a few microseconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from harpia.schemas.errors import InputError


@dataclass(frozen=True)
class EstimatorParams:
    nominal_rate: float = 0.042  # %/s: the prior mean (the profile's discharge rate at health 1.0)
    prior_rel_sd: float = 0.6  # prior sd of the rate as a fraction of nominal: health 0.3..1.0 plausible
    reading_sd: float = 0.3  # % : noise of one SoC reading
    soc_walk: float = 0.002  # %^2/s: SoC process noise (gusts: consumption not explained by the rate)
    rate_walk_rel: float = 1e-4  # (fraction of nominal)^2 / s: how fast the true rate may drift
    max_gap_s: float = 30.0  # longer gaps between airborne samples re-anchor the SoC

    def validate(self) -> EstimatorParams:
        for name in ("nominal_rate", "prior_rel_sd", "reading_sd", "max_gap_s"):
            if not getattr(self, name) > 0.0:
                raise InputError(f"estimator params: {name} must be > 0, got {getattr(self, name)}")
        for name in ("soc_walk", "rate_walk_rel"):
            if getattr(self, name) < 0.0:
                raise InputError(f"estimator params: {name} must be >= 0, got {getattr(self, name)}")
        return self


@dataclass(frozen=True)
class RateEstimate:
    """The filter's state. `rate`/`rate_var` are the posterior of the discharge rate (%/s)."""

    rate: float
    rate_var: float
    soc: float = 0.0
    soc_var: float = 1e6  # not anchored yet
    cov: float = 0.0  # cov(soc, rate)
    last_t: float = -1.0  # time of the last airborne sample used; -1: none
    last_pct: float = -1.0
    airborne_s: float = 0.0  # airborne time that fed the rate
    samples: int = 0
    airborne: bool = False  # mode of the last telemetry
    battery_pct: float = -1.0  # last reading

    @property
    def rate_sd(self) -> float:
        return math.sqrt(max(self.rate_var, 0.0))


JUMP_PCT = 2.0  # % below the prediction in one sample: a capacity jump, not a drain
JUMP_SD = 6.0  # ... or this many sd of the prediction, whichever is larger


def initial(params: EstimatorParams) -> RateEstimate:
    sd = params.prior_rel_sd * params.nominal_rate
    return RateEstimate(rate=params.nominal_rate, rate_var=sd * sd)


def _anchor(est: RateEstimate, t: float, pct: float, params: EstimatorParams, airborne: bool) -> RateEstimate:
    """Restart the SoC track at a reading (keep what is known about the rate)."""
    return replace(
        est,
        soc=pct,
        soc_var=params.reading_sd**2,
        cov=0.0,
        last_t=t if airborne else -1.0,
        last_pct=pct,
        airborne=airborne,
        battery_pct=pct,
    )


def update(est: RateEstimate, t: float, battery_pct: float, airborne: bool, params: EstimatorParams) -> RateEstimate:
    """Fold one telemetry sample (time s, SoC %, airborne?) into the estimate."""
    if not airborne:
        # On the ground the battery holds or recharges: nothing to learn about the drain.
        return replace(est, last_t=-1.0, last_pct=battery_pct, airborne=False, battery_pct=battery_pct)
    dt = t - est.last_t
    if est.last_t < 0.0 or dt <= 0.0 or dt > params.max_gap_s or battery_pct > est.last_pct + 3 * params.reading_sd:
        return _anchor(est, t, battery_pct, params, True)
    # Predict: soc' = soc - rate*dt; rate' = rate.
    s = est.soc - est.rate * dt
    p_ss = est.soc_var - 2 * dt * est.cov + dt * dt * est.rate_var + params.soc_walk * dt
    p_sr = est.cov - dt * est.rate_var
    p_rr = est.rate_var + params.rate_walk_rel * params.nominal_rate**2 * dt
    # Update with z = soc + v.
    innov = battery_pct - s
    denom = p_ss + params.reading_sd**2
    if innov < -max(JUMP_PCT, JUMP_SD * math.sqrt(denom)):
        # Charge gone at once (a cell lost) is not a faster drain: re-anchor, keep the rate. Since
        # the rate reaches the planner directly (ratio to completed actions, core.py), a jump
        # read as drain would call a healthy battery 5x weak (measured: 30 points lost in flight).
        return _anchor(est, t, battery_pct, params, True)
    k_s = p_ss / denom
    k_r = p_sr / denom
    soc = s + k_s * innov
    rate = est.rate + k_r * innov
    return replace(
        est,
        soc=soc,
        rate=max(rate, 0.0),
        soc_var=(1 - k_s) * p_ss,
        cov=(1 - k_s) * p_sr,
        rate_var=max(p_rr - k_r * p_sr, 1e-12),
        last_t=t,
        last_pct=battery_pct,
        airborne_s=est.airborne_s + dt,
        samples=est.samples + 1,
        airborne=True,
        battery_pct=battery_pct,
    )


# --- what whole actions really cost ---------------------------------------------------------
#
# The telemetry rate is %/s of flight; a plan predicts each action's cost as rate x its *planned*
# duration. Actions take longer than planned (turns of a survey, climbs, headwind at a ground
# speed), so what the network and the planner need is the *effective* rate: the battery an action
# really used per second of its planned duration. Consecutive queries of one plan bracket one
# action, so each completed action is one observation of it.


@dataclass(frozen=True)
class ActionParams:
    obs_rel_sd: float = 0.08  # sd of one action's effective rate around the true one, relative
    forget: float = 0.85  # weight kept by older actions at each new one: the rate may drift
    overrun_rel_sd: float = 0.15  # prior: effective vs telemetry rate, relative sd
    min_planned_pct: float = 0.5  # actions planned to cost less than this are not observed


@dataclass(frozen=True)
class ActionEstimate:
    """Discounted sufficient statistics of the overrun: an action's effective rate (%/s of its
    planned duration) over the telemetry rate when it ended. Kept as a ratio so that a battery
    that weakens suddenly shows at once through the telemetry rate, instead of being outvoted by
    actions flown before the drop (measured: a drop to health 0.55 mid-sortie, telemetry 0.076
    %/s, while absolute action statistics kept the estimate at 0.048 %/s for two sorties)."""

    weight: float = 0.0  # sum of precisions
    weighted: float = 0.0  # sum of precision x observation
    n: int = 0


def observe_action(
    est: ActionEstimate, used_pct: float, planned_s: float, params: ActionParams, ref_rate: float
) -> ActionEstimate:
    """Fold in one completed action: `used_pct` observed over `planned_s` planned seconds, while
    the telemetry rate was `ref_rate` (%/s)."""
    if planned_s <= 0.0 or used_pct < 0.0 or ref_rate <= 0.0:
        return est
    eff = used_pct / planned_s / ref_rate
    var = max(params.obs_rel_sd * eff, 1e-6) ** 2
    return ActionEstimate(
        weight=params.forget * est.weight + 1.0 / var, weighted=params.forget * est.weighted + eff / var, n=est.n + 1
    )


def effective_rate(
    prior_rate: float, prior_sd: float, est: ActionEstimate, params: ActionParams
) -> tuple[float, float]:
    """Posterior (mean, sd) of the effective rate: the telemetry rate times the overrun ratio,
    whose prior is 1 (with the telemetry rate's own uncertainty) and whose data are the actions."""
    if prior_rate <= 0.0:
        return 0.0, prior_sd
    var0 = (prior_sd / prior_rate) ** 2 + params.overrun_rel_sd**2
    prec = 1.0 / var0 + est.weight
    ratio = (1.0 / var0 + est.weighted) / prec
    return max(ratio * prior_rate, 0.0), prior_rate * math.sqrt(1.0 / prec)
