"""Summary statistics the benchmark reports share."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def percentile(xs: Sequence[float], q: float) -> float:
    """The q-th percentile of `xs`, q in percent (50: the median, 99: p99), linearly interpolated
    between the order statistics (numpy's default method). No samples: 0.0, so that a report row
    of a run that measured nothing still prints."""
    if not xs:
        return 0.0
    return float(np.percentile(np.asarray(xs, dtype=float), q))
