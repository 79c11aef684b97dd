"""Wind: a mean vector plus gusts, each horizontal gust component an Ornstein-Uhlenbeck process.

The process is seeded and advanced only by the simulator's ticks, so that the same seed gives the
same wind. `dir_deg` is where the wind comes FROM (meteorological convention, degrees clockwise
from north): `--wind-dir 90` is an easterly wind, blowing towards the west.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

GUST_TAU_S = 8.0  # correlation time of gusts


@dataclass(frozen=True)
class WindConfig:
    mean_mps: float = 0.0
    dir_deg: float = 0.0
    gust_mps: float = 0.0  # standard deviation of each gust component

    def mean_vector(self) -> tuple[float, float]:
        """(east, north) m/s the air moves towards."""
        d = math.radians(self.dir_deg)
        return (-self.mean_mps * math.sin(d), -self.mean_mps * math.cos(d))


class Wind:
    def __init__(self, config: WindConfig, rng: random.Random) -> None:
        self.rng = rng
        self.ge = 0.0
        self.gn = 0.0
        self.set_config(config)

    def set_config(self, config: WindConfig) -> None:
        self.config = config
        self.me, self.mn = config.mean_vector()

    @property
    def east(self) -> float:
        return self.me + self.ge

    @property
    def north(self) -> float:
        return self.mn + self.gn

    def step(self, dt: float) -> tuple[float, float]:
        """Advance dt seconds; returns the change of the wind vector (the gust the drone feels)."""
        s = self.config.gust_mps
        if s <= 0.0:
            de, dn = -self.ge, -self.gn  # gusts die out at once when switched off
            self.ge = self.gn = 0.0
            return de, dn
        a = dt / GUST_TAU_S
        k = s * math.sqrt(2.0 * a)
        de = -self.ge * a + k * self.rng.gauss(0.0, 1.0)
        dn = -self.gn * a + k * self.rng.gauss(0.0, 1.0)
        self.ge += de
        self.gn += dn
        return de, dn
