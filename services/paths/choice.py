"""Which cells, which sweep direction in each, in which order: the least modelled flight time.

For every candidate direction (sweep.candidate_angles: each edge of the area and a uniform
grid), the area is decomposed for that direction (cells.decompose: one cell if convex), every
cell is swept in that direction, the cells are ordered (order.order_parts, from `start`), and
the whole polyline, straight connections included, is timed with kinematics.polyline_time_s.
The least time wins; then each cell of the winner may take its own direction, kept only if the
whole pattern's time drops. Times within a relative 1e-7 are a tie, won by the smaller folded
angle, so float noise between GEOS releases cannot flip the choice.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from harpia.schemas.routing.route import XY
from harpia.services.paths.cells import decompose
from harpia.services.paths.kinematics import polyline_time_s
from harpia.services.paths.order import order_parts
from harpia.services.paths.sweep import Sweep, candidate_angles, sweep
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

TIE = 1e-7
VARIANTS = (0, 1, 2, 3)


@dataclass(frozen=True)
class CellSweep:
    cell: Polygon
    sweep: Sweep
    variant: int


@dataclass(frozen=True)
class Choice:
    parts: tuple[CellSweep, ...]  # in flight order
    time_s: float  # modelled, connections straight

    @property
    def angle(self) -> float:
        """The direction of the largest cell."""
        return max(self.parts, key=lambda p: p.cell.area).sweep.angle if self.parts else 0.0


def polyline(parts: Sequence[CellSweep], start: XY | None = None) -> list[XY]:
    pts: list[XY] = [start] if start is not None else []
    for p in parts:
        for a, b in p.sweep.legs(p.variant):
            pts.extend((a, b))
    return pts


def _arrange(sweeps: Sequence[tuple[Polygon, Sweep]], start: XY, speed: float, accel: float) -> Choice:
    live = [(c, s) for c, s in sweeps if s.lines]
    if not live:
        return Choice((), float("inf"))
    opts = [[s.ends(v) for v in VARIANTS] for _, s in live]
    order = order_parts(opts, start)
    parts = tuple(CellSweep(live[i][0], live[i][1], v) for i, v in order)
    return Choice(parts, polyline_time_s(polyline(parts), speed, accel))


def _better(t: float, angle: float, best: tuple[float, float] | None) -> bool:
    if best is None:
        return True
    bt, ba = best
    if t < bt * (1.0 - TIE):
        return True
    return t <= bt * (1.0 + TIE) and angle < ba


def evaluate(area: BaseGeometry, angle: float, spacing: float, speed: float, accel: float, start: XY) -> Choice:
    """The area decomposed for, and every cell swept at, one direction (no per-cell refinement)."""
    return _arrange([(cell, sweep(cell, angle, spacing)) for cell in decompose(area, angle)], start, speed, accel)


def choose(area: BaseGeometry, spacing: float, speed: float, accel: float, start: XY) -> Choice:
    """The cells and sweeps over `area` with the least modelled time (empty if nothing fits)."""
    best: Choice | None = None
    key: tuple[float, float] | None = None
    for angle in candidate_angles(area):
        c = evaluate(area, angle, spacing, speed, accel, start)
        if c.parts and _better(c.time_s, angle, key):
            best, key = c, (c.time_s, angle)
    if best is None or len(best.parts) < 2:
        return best if best is not None else Choice((), float("inf"))
    return _refine(best, spacing, speed, accel, start)


def _refine(base: Choice, spacing: float, speed: float, accel: float, start: XY) -> Choice:
    """Give each cell the direction that sweeps it alone fastest; keep it if the whole gains."""
    own: list[tuple[Polygon, Sweep]] = []
    for p in base.parts:
        pick, pkey = p.sweep, (polyline_time_s(polyline([CellSweep(p.cell, p.sweep, 0)]), speed, accel), p.sweep.angle)
        for angle in candidate_angles(p.cell):
            s = sweep(p.cell, angle, spacing)
            if not s.lines:
                continue
            t = polyline_time_s(polyline([CellSweep(p.cell, s, 0)]), speed, accel)
            if _better(t, angle, pkey):
                pick, pkey = s, (t, angle)
        own.append((p.cell, pick))
    c = _arrange(own, start, speed, accel)
    return c if c.time_s < base.time_s * (1.0 - TIE) else base
