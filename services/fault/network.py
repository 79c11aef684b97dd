"""The Bayesian network over the remaining plan: built once per plan, queried before every action.

Variables (one chain per plan, discretised):
    R        ratio of the real (effective) discharge rate to the plan's rate (root; its CPD is the
             estimators' posterior, replaced at each query: the evidence from telemetry and from
             what the actions flown so far really cost)
    Y        Table 2's band of the battery observed now (root; hard evidence)
    B0       battery now (root; soft evidence: the observed value split over two bins)
    Bk       battery after action k-1, given B(k-1) and R: the plan's expected consumption of the
             action scaled by R, plus noise; a recharge_battery resets it to its target
    Km       "every check up to m holds", Km = K(m-1) AND [B after the action passes]: after each
             go_to_base and the last action B >= reserve (a base reached with the reserve); after
             an action that ends in the air with more to come, B > abort_pct (else the next query
             must answer `return`: the plan would not complete)
    C        the next action completes without replanning: Table 2's CPD on Y (the prior),
             AND the first check (the next action can still end at a base with the reserve)

p_plan = P(K_last = 1): the whole remaining plan completes and lands with the reserve.
p_reach = P(K at the first base = 1): the next action can still end at a base with the reserve.
p_next = P(C = 1).

Two engines answer the same network: `query` runs exact forward elimination along the chain in
numpy (the CPD tensors are built once per plan, so a query is one small batched product per
action); `to_pgmpy` builds the same model as a pgmpy DiscreteBayesianNetwork, and
`query_pgmpy` answers it with pgmpy's VariableElimination (tests check both agree; the benchmark
times both). pgmpy is imported lazily, once per process.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from harpia.schemas.errors import InputError
from harpia.schemas.planning import PlanAction
from harpia.services.fault.table2 import BANDS, band

F64 = np.ndarray[Any, np.dtype[np.float64]]

STEP = 2.0  # % per battery bin
NB = int(100 / STEP) + 1  # bins centred on 0, 2, ..., 100
CENTRES: F64 = np.arange(NB, dtype=np.float64) * STEP
RATIOS: F64 = np.geomspace(0.4, 5.0, 25)  # R's states: health ~2.5 down to 0.2
NR = len(RATIOS)
FLYING = frozenset({"go_to", "go_to_base", "take_image", "pulverize_region"})
ENDS_AIRBORNE = frozenset({"go_to", "take_image", "pulverize_region"})
# Gauss-Hermite (probabilists') nodes and weights: 5 sigma points of the rate posterior.
_GH_Z = (-2.856970013872806, -1.355626179974266, 0.0, 1.355626179974266, 2.856970013872806)
_GH_W = (0.011257411327721, 0.222075922005613, 0.533333333333333, 0.222075922005613, 0.011257411327721)


@dataclass(frozen=True)
class NetParams:
    noise_rel: float = 0.08  # sd of an action's consumption as a fraction of its mean (wind, route)
    reserve_pct: float = 5.0
    abort_pct: float = 20.0


@dataclass(frozen=True)
class Answer:
    p_plan: float
    p_reach: float  # the first check: the next action can end at a base with the reserve
    p_next: float
    p_home: float  # a flight to the nearest base from here keeps the reserve


def _interp(values: F64, grid: F64) -> F64:
    """Weights on `grid` for each value (linear interpolation: mean preserving inside the grid)."""
    v = np.clip(values, grid[0], grid[-1])
    hi = np.clip(np.searchsorted(grid, v, side="right"), 1, len(grid) - 1)
    lo = hi - 1
    frac = (v - grid[lo]) / (grid[hi] - grid[lo])
    out = np.zeros((*v.shape, len(grid)))
    np.put_along_axis(out, lo[..., None], (1.0 - frac)[..., None], axis=-1)
    hi_w = np.take_along_axis(out, hi[..., None], axis=-1) + frac[..., None]
    np.put_along_axis(out, hi[..., None], hi_w, axis=-1)
    return out


def soft_battery(pct: float) -> F64:
    """Soft evidence on B0: the observed battery split over its two neighbouring bins."""
    return np.asarray(_interp(np.array([float(pct)]), CENTRES)[0], dtype=np.float64)


def ratio_prior(mean: float, sd: float) -> F64:
    """R's CPD from the estimator's posterior N(mean, sd^2) of the ratio: 5 sigma points on the grid."""
    pts = np.array([max(mean + sd * z, 1e-6) for z in _GH_Z])
    w = _interp(pts, RATIOS) * np.array(_GH_W)[:, None]
    p = w.sum(axis=0)
    return np.asarray(p / p.sum(), dtype=np.float64)


@lru_cache(maxsize=4096)
def _noise_matrix(sd: float) -> F64:
    """G[b, b'] = P(bin b' | mass at centre b, Gaussian noise sd); the ends absorb the tails."""
    if sd < 0.25 * STEP:
        return np.eye(NB)
    edges = (CENTRES[:-1] + CENTRES[1:]) / 2
    z = (edges[None, :] - CENTRES[:, None]) / sd
    cdf = 0.5 * (1.0 + _erf(z / math.sqrt(2.0)))
    cdf = np.concatenate([np.zeros((NB, 1)), cdf, np.ones((NB, 1))], axis=1)
    return np.asarray(np.diff(cdf, axis=1), dtype=np.float64)


def _erf(x: F64) -> F64:
    """Abramowitz & Stegun 7.1.26 (|error| < 1.5e-7), vectorised: no per-element Python calls."""
    s = np.sign(x)
    a = np.abs(x)
    t = 1.0 / (1.0 + 0.3275911 * a)
    poly = t * (0.254829592 + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027 + t * 1.061405429))))
    return np.asarray(s * (1.0 - poly * np.exp(-a * a)), dtype=np.float64)


def _reserve_weights(reserve: float) -> F64:
    """P(battery >= reserve | bin), the bin's mass spread evenly over [c - STEP/2, c + STEP/2]."""
    return np.asarray(np.clip((CENTRES + STEP / 2 - reserve) / STEP, 0.0, 1.0), dtype=np.float64)


def consumption(a: PlanAction, planned_rate: float) -> tuple[str, float]:
    """('drain', planned % used) or ('reset', target %) for one action."""
    if a.name == "recharge_battery":
        target = a.battery_after_pct if a.battery_after_pct > a.battery_before_pct else 100.0
        return "reset", min(target, 100.0)
    if a.battery_before_pct == 0.0 and a.battery_after_pct == 0.0:  # planner left them unset
        return "drain", planned_rate * a.duration_s if a.name in FLYING else 0.0
    return "drain", max(a.battery_before_pct - a.battery_after_pct, 0.0)


class PlanNetwork:
    """The network of one plan, from a first action index on; queries take a suffix of it."""

    def __init__(
        self, plan_id: str, first_index: int, actions: Sequence[PlanAction], planned_rate: float, params: NetParams
    ) -> None:
        if planned_rate <= 0.0:
            raise InputError(f"planned_discharge_pct_s {planned_rate}: must be > 0")
        self.plan_id = plan_id
        self.first_index = first_index
        self.actions = tuple(actions)
        self.planned_rate = planned_rate
        self.params = params
        n = len(self.actions)
        self.kinds = [consumption(a, planned_rate) for a in self.actions]
        w_reserve, w_abort = _reserve_weights(params.reserve_pct), _reserve_weights(params.abort_pct)
        # Checks after action k: (weights P(pass | B), is it a base arrival?).
        self.checks: dict[int, tuple[F64, bool]] = {}
        for k, a in enumerate(self.actions):
            if a.name == "go_to_base" or k == n - 1:
                self.checks[k] = (w_reserve, True)
            elif a.name in ENDS_AIRBORNE:
                self.checks[k] = (w_abort, False)
        self.trans: list[F64 | None] = [self._transition(kind, v) for kind, v in self.kinds]

    def _transition(self, kind: str, v: float) -> F64 | None:
        """T[j, b, b'] = P(B' = b' | B = b, R = j); None for an action that uses nothing."""
        if kind == "reset":
            row = _interp(np.array([v]), CENTRES)[0]
            return np.broadcast_to(row, (NR, NB, NB)).copy()
        if v <= 0.0:
            return None
        shifted = CENTRES[None, :] - RATIOS[:, None] * v  # (j, b)
        t = _interp(shifted, CENTRES)  # (j, b, b')
        # The noise grows with what the action really uses: sd = noise_rel x R x planned.
        g = np.stack([_noise_matrix(round(self.params.noise_rel * v * r, 2)) for r in RATIOS])
        return np.asarray(np.matmul(t, g), dtype=np.float64)

    def suffix(self, next_index: int, remaining: Sequence[PlanAction]) -> int:
        """Offset of `next_index` in this network, or -1 when `remaining` is not its suffix."""
        off = next_index - self.first_index
        if off < 0 or off > len(self.actions) or len(remaining) != len(self.actions) - off:
            return -1
        for a, b in zip(remaining, self.actions[off:], strict=True):
            if a.name != b.name or a.args != b.args:
                return -1
            # Mid-route the mission asks about what is left of the action: same name, less to
            # use. The network's transitions hold each action's consumption, so it must match.
            if abs((a.battery_before_pct - a.battery_after_pct) - (b.battery_before_pct - b.battery_after_pct)) > 1e-6:
                return -1
        return off

    def query(self, offset: int, battery_pct: float, ratio_p: F64, nearest_base_pct: float, t2_applies: bool) -> Answer:
        """Exact inference on the chain from action `offset` on (forward elimination of B and R)."""
        p = ratio_p[:, None] * soft_battery(battery_pct)[None, :]  # joint P(R, B, all checks so far ok)
        p_reach = -1.0
        for k in range(offset, len(self.actions)):
            t = self.trans[k]
            if t is not None:
                p = np.matmul(p[:, None, :], t)[:, 0, :]
            check = self.checks.get(k)
            if check is not None:
                p = p * check[0][None, :]
                if check[1] and p_reach < 0.0:
                    p_reach = float(p.sum())
        p_plan = float(p.sum())
        if p_reach < 0.0:  # no action left
            p_reach = p_plan = 1.0
        t2 = BANDS[band(battery_pct)][1] if t2_applies else 1.0
        # p_home: battery - R * nearest >= reserve (continuous, interpolated like the checks).
        left = battery_pct - RATIOS * nearest_base_pct
        p_home = float((ratio_p * np.clip((left - self.params.reserve_pct) / STEP + 0.5, 0.0, 1.0)).sum())
        return Answer(
            p_plan=min(p_plan, 1.0), p_reach=min(p_reach, 1.0), p_next=min(t2 * p_reach, 1.0), p_home=min(p_home, 1.0)
        )

    # --- the same network in pgmpy ------------------------------------------------------------

    def to_pgmpy(self, offset: int) -> Any:
        """A pgmpy DiscreteBayesianNetwork of the chain from `offset` (roots R, B0, Y uniform)."""
        pg = load_pgmpy()
        TabularCPD = pg["TabularCPD"]
        edges: list[tuple[str, str]] = []
        cpds: list[Any] = [
            TabularCPD("R", NR, np.full((NR, 1), 1.0 / NR)),
            TabularCPD("B0", NB, np.full((NB, 1), 1.0 / NB)),
            TabularCPD("Y", len(BANDS), np.full((len(BANDS), 1), 1.0 / len(BANDS))),
        ]
        prev, k_prev, first_check = "B0", "", ""
        for i, k in enumerate(range(offset, len(self.actions)), start=1):
            node = f"B{i}"
            t = self.trans[k]
            t = t if t is not None else np.broadcast_to(np.eye(NB), (NR, NB, NB))
            # pgmpy wants values[b', (b, j)] with the last evidence varying fastest.
            vals = np.transpose(t, (2, 1, 0)).reshape(NB, NB * NR)
            cpds.append(TabularCPD(node, NB, vals, evidence=[prev, "R"], evidence_card=[NB, NR]))
            edges += [(prev, node), ("R", node)]
            check = self.checks.get(k)
            if check is not None:
                kn = f"K{i}"
                w = check[0]
                if check[1] and not first_check:
                    first_check = kn
                if k_prev:
                    ok = np.concatenate([np.zeros(NB), w])  # (k_prev, b) with b fastest
                    vals_k = np.vstack([1 - ok, ok])
                    cpds.append(TabularCPD(kn, 2, vals_k, evidence=[k_prev, node], evidence_card=[2, NB]))
                    edges += [(k_prev, kn), (node, kn)]
                else:
                    cpds.append(TabularCPD(kn, 2, np.vstack([1 - w, w]), evidence=[node], evidence_card=[NB]))
                    edges.append((node, kn))
                k_prev = kn
            prev = node
        if first_check:
            t2 = np.array([p for _, p in BANDS])
            ok = np.concatenate([np.zeros(len(BANDS)), t2])  # (K, Y) with Y fastest
            cpds.append(
                TabularCPD("C", 2, np.vstack([1 - ok, ok]), evidence=[first_check, "Y"], evidence_card=[2, len(BANDS)])
            )
            edges += [(first_check, "C"), ("Y", "C")]
        model = pg["DiscreteBayesianNetwork"](edges)
        model.add_nodes_from(["R", "B0", "Y"])
        model.add_cpds(*cpds)
        model.check_model()
        model.graph["harpia_last_check"] = k_prev
        model.graph["harpia_first_check"] = first_check
        return model

    def query_pgmpy(self, model: Any, battery_pct: float, ratio_p: F64) -> tuple[float, float, float]:
        """(p_plan, p_reach, p_next) by pgmpy's VariableElimination, R and B0 as virtual evidence."""
        pg = load_pgmpy()
        TabularCPD = pg["TabularCPD"]
        last, first = model.graph["harpia_last_check"], model.graph["harpia_first_check"]
        if not last:
            return 1.0, 1.0, 1.0
        infer = pg["VariableElimination"](model)
        virtual = [
            TabularCPD("R", NR, ratio_p.reshape(NR, 1)),
            TabularCPD("B0", NB, soft_battery(battery_pct).reshape(NB, 1)),
        ]
        ev = {"Y": band(battery_pct)}
        out = []
        for var in (last, first, "C"):
            f = infer.query([var], evidence=ev, virtual_evidence=virtual, show_progress=False)
            out.append(float(f.values[1]))
        return out[0], out[1], out[2]


_PG: dict[str, Any] = {}


def load_pgmpy() -> dict[str, Any]:
    """pgmpy, imported on first use only (~2 s): once per process, never per query."""
    if not _PG:
        with warnings.catch_warnings():
            # pgmpy 1.1 warns about its own deprecated estimators on import.
            warnings.simplefilter("ignore", FutureWarning)
            warnings.simplefilter("ignore", DeprecationWarning)
            from pgmpy.factors.discrete import TabularCPD
            from pgmpy.inference import VariableElimination
            from pgmpy.models import DiscreteBayesianNetwork
        _PG.update(
            TabularCPD=TabularCPD,
            VariableElimination=VariableElimination,
            DiscreteBayesianNetwork=DiscreteBayesianNetwork,
        )
    return _PG
