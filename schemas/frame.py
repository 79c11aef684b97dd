"""WGS84 <-> local ENU tangent-plane frame (metres), exact to sub-millimetre on farm scales.

Geometry runs in the local frame inside the services; positions on the wire stay WGS84.
Points are taken on the ellipsoid (h = 0): the frame's x is east, y is north, both in the
tangent plane at the origin. The inverse is a few Newton steps started from the
equirectangular guess, so that `to_wgs84(to_local(p)) == p` to ~1e-9 degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

_A = 6378137.0  # WGS84 semi-major axis (m)
_F = 1.0 / 298.257223563
_E2 = _F * (2.0 - _F)

FloatArray = npt.NDArray[np.float64]


def _ecef(lon_deg: FloatArray, lat_deg: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    lon = np.radians(lon_deg)
    lat = np.radians(lat_deg)
    n = _A / np.sqrt(1.0 - _E2 * np.sin(lat) ** 2)
    return n * np.cos(lat) * np.cos(lon), n * np.cos(lat) * np.sin(lon), n * (1.0 - _E2) * np.sin(lat)


@dataclass(frozen=True)
class EnuFrame:
    """A tangent plane at (lon0, lat0)."""

    lon0: float
    lat0: float

    def _basis(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        lo, la = math.radians(self.lon0), math.radians(self.lat0)
        east = np.array([-math.sin(lo), math.cos(lo), 0.0])
        north = np.array([-math.sin(la) * math.cos(lo), -math.sin(la) * math.sin(lo), math.cos(la)])
        x0, y0, z0 = _ecef(np.array([self.lon0]), np.array([self.lat0]))
        return east, north, np.array([x0[0], y0[0], z0[0]])

    def to_local_arrays(self, lon: FloatArray, lat: FloatArray) -> tuple[FloatArray, FloatArray]:
        east, north, origin = self._basis()
        x, y, z = _ecef(lon, lat)
        d = np.stack([x - origin[0], y - origin[1], z - origin[2]], axis=-1)
        return d @ east, d @ north

    def to_wgs84_arrays(self, ex: FloatArray, ny: FloatArray) -> tuple[FloatArray, FloatArray]:
        # Metres per degree at the origin: the start point and the (fixed) Jacobian of Newton.
        la0 = math.radians(self.lat0)
        m_lat = _A * (1 - _E2) / (1 - _E2 * math.sin(la0) ** 2) ** 1.5 * math.pi / 180.0
        m_lon = _A / math.sqrt(1 - _E2 * math.sin(la0) ** 2) * math.cos(la0) * math.pi / 180.0
        lon = self.lon0 + ex / m_lon
        lat = self.lat0 + ny / m_lat
        for _ in range(6):
            e, n = self.to_local_arrays(lon, lat)
            de, dn = ex - e, ny - n
            lon = lon + de / m_lon
            lat = lat + dn / m_lat
            if float(np.max(np.abs(de), initial=0.0)) < 1e-7 and float(np.max(np.abs(dn), initial=0.0)) < 1e-7:
                break
        return lon, lat

    def to_local(self, lon: float, lat: float) -> tuple[float, float]:
        x, y = self.to_local_arrays(np.array([lon]), np.array([lat]))
        return float(x[0]), float(y[0])

    def to_wgs84(self, x: float, y: float) -> tuple[float, float]:
        lon, lat = self.to_wgs84_arrays(np.array([x]), np.array([y]))
        return float(lon[0]), float(lat[0])
