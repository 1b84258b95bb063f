"""Small statistics for experiment reports: binomial and bootstrap confidence intervals."""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

__all__ = ["bootstrap_mean_ci", "wilson_interval"]


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n`` (95% for ``z = 1.96``)."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, mid - half), min(1.0, mid + half))


def bootstrap_mean_ci(
    values: Iterable[float | None], seed: int = 0, n_boot: int = 2000
) -> tuple[float, float, float]:
    """Mean and a percentile-bootstrap 95% interval; None and non-finite values are dropped."""
    x = np.asarray([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    if x.size == 0:
        return (math.nan, math.nan, math.nan)
    if x.size == 1:
        return (float(x[0]), float(x[0]), float(x[0]))
    rng = np.random.default_rng(seed)
    boots = rng.choice(x, size=(n_boot, x.size)).mean(axis=1)
    return (float(x.mean()), float(np.percentile(boots, 2.5)), float(np.percentile(boots, 97.5)))
