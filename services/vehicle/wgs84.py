"""Fast local -> WGS84 for telemetry: the map's exact conversion, linearised per 50 m cell.

`FarmMap.to_wgs84` is exact but costs ~0.5 ms (numpy, Newton steps); a 40-minute flight reports
thousands of positions. Within a 50 m cell the tangent-plane -> geodetic map is linear to well
below a millimetre (the second-order term is ~d^2/R), so each cell's centre is converted exactly
once, with a finite-difference Jacobian, and positions inside it are interpolated. The result
depends only on the position (never on the flight's history): runs stay deterministic.
"""

from __future__ import annotations

import math
from collections.abc import Callable

CELL_M = 50.0
_H = 1.0  # finite-difference step (m)


class LocalToWgs84:
    def __init__(self, exact: Callable[[float, float], tuple[float, float]]) -> None:
        self.exact = exact
        self.cells: dict[tuple[int, int], tuple[float, float, float, float, float, float, float, float]] = {}

    def __call__(self, x: float, y: float) -> tuple[float, float]:
        key = (math.floor(x / CELL_M), math.floor(y / CELL_M))
        c = self.cells.get(key)
        if c is None:
            cx, cy = (key[0] + 0.5) * CELL_M, (key[1] + 0.5) * CELL_M
            lon0, lat0 = self.exact(cx, cy)
            lon_e, lat_e = self.exact(cx + _H, cy)
            lon_n, lat_n = self.exact(cx, cy + _H)
            c = (cx, cy, lon0, lat0, (lon_e - lon0) / _H, (lat_e - lat0) / _H, (lon_n - lon0) / _H, (lat_n - lat0) / _H)
            if len(self.cells) > 100_000:  # bounded memory on very long runs
                self.cells.clear()
            self.cells[key] = c
        cx, cy, lon0, lat0, dlon_dx, dlat_dx, dlon_dy, dlat_dy = c
        dx, dy = x - cx, y - cy
        return lon0 + dlon_dx * dx + dlon_dy * dy, lat0 + dlat_dx * dx + dlat_dy * dy
