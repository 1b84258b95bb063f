"""Small statistics for experiment reports: binomial and bootstrap confidence intervals.

The benchmark and the paper's reproduction report a capture rate ``k / n`` with its Wilson
score interval (a difference of two rates with Newcombe's, :func:`newcombe_interval`), and a mean over seeds with a percentile-bootstrap interval; both are 95%
intervals and are printed the same way by :func:`format_rate` and :func:`format_mean_ci`.
Two policies played on the same seeds are compared by :func:`paired_contrast`: the mean
per-seed difference with a paired-bootstrap interval and a Wilcoxon signed-rank test.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Literal, NamedTuple

import numpy as np

__all__ = [
    "PairedContrast",
    "bootstrap_mean_ci",
    "format_contrast",
    "format_mean_ci",
    "format_rate",
    "newcombe_interval",
    "paired_contrast",
    "wilson_interval",
]


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n`` (95% for ``z = 1.96``).

    Parameters
    ----------
    k, n : int
        Successes and trials; ``n = 0`` gives ``(nan, nan)``.
    z : float
        The normal quantile of the interval's level.

    Returns
    -------
    (float, float)
        The interval's bounds, clipped to ``[0, 1]``.
    """
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, mid - half), min(1.0, mid + half))


def newcombe_interval(k1: int, n1: int, k2: int, n2: int, z: float = 1.96) -> tuple[float, float]:
    """Newcombe's hybrid score interval of a difference of two independent proportions,
    ``k1 / n1 - k2 / n2`` (his method 10: the two Wilson intervals combined).

    Parameters
    ----------
    k1, n1, k2, n2 : int
        Successes and trials of each sample; an empty sample gives ``(nan, nan)``.
    z : float
        The normal quantile of the interval's level (1.96: 95%).

    Returns
    -------
    (float, float)
        The interval's bounds, within ``[-1, 1]``.

    References
    ----------
    R. G. Newcombe, "Interval estimation for the difference between independent
    proportions: comparison of eleven methods", Statistics in Medicine 17 (1998) 873-890.
    """
    if n1 == 0 or n2 == 0:
        return (math.nan, math.nan)
    p1, p2 = k1 / n1, k2 / n2
    l1, u1 = wilson_interval(k1, n1, z)
    l2, u2 = wilson_interval(k2, n2, z)
    d = p1 - p2
    lo = d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2)
    hi = d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2)
    return (max(-1.0, lo), min(1.0, hi))


def bootstrap_mean_ci(
    values: Iterable[float | None], seed: int = 0, n_boot: int = 2000
) -> tuple[float, float, float]:
    """Mean and a percentile-bootstrap 95% interval; None and non-finite values are dropped.

    Parameters
    ----------
    values : iterable of float or None
        One number per seed (None: undefined for that seed, e.g. never captured).
    seed : int
        Seeds the resampling, so a report repeats.
    n_boot : int
        Bootstrap resamples.

    Returns
    -------
    (float, float, float)
        ``(mean, low, high)``; all NaN without a finite value, all the value with one.
    """
    x = np.asarray([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    if x.size == 0:
        return (math.nan, math.nan, math.nan)
    if x.size == 1:
        return (float(x[0]), float(x[0]), float(x[0]))
    rng = np.random.default_rng(seed)
    boots = rng.choice(x, size=(n_boot, x.size)).mean(axis=1)
    return (float(x.mean()), float(np.percentile(boots, 2.5)), float(np.percentile(boots, 97.5)))


def format_mean_ci(m: tuple[float, float, float], unit: str = "", digits: int = 2) -> str:
    """``"1.23 [0.98, 1.51]"`` for a :func:`bootstrap_mean_ci` result (``"-"`` if undefined)."""
    if not np.isfinite(m[0]):
        return "-"
    return f"{m[0]:.{digits}f}{unit} [{m[1]:.{digits}f}, {m[2]:.{digits}f}]"


def format_rate(k: int, n: int) -> str:
    """``"7/10 [0.40, 0.89]"``: ``k`` of ``n`` with the :func:`wilson_interval`."""
    lo, hi = wilson_interval(k, n)
    return f"{k}/{n} [{lo:.2f}, {hi:.2f}]"


class PairedContrast(NamedTuple):
    """``a - b`` over matched seeds (:func:`paired_contrast`)."""

    #: Mean of the per-seed differences ``a_i - b_i``.
    mean: float
    #: Paired-bootstrap 95% interval of that mean (seeds resampled together).
    low: float
    high: float
    #: Wilcoxon signed-rank p-value in the stated direction (1.0: all differences zero).
    p: float
    #: Pairs with both values finite.
    n: int
    #: The alternative tested: "greater" (a > b), "less" (a < b) or "two-sided".
    alternative: str


def paired_contrast(
    a: Iterable[float],
    b: Iterable[float],
    alternative: Literal["greater", "less", "two-sided"] = "greater",
    seed: int = 0,
    n_boot: int = 2000,
) -> PairedContrast:
    """Compare ``a`` and ``b``, one value per seed in the same seed order.

    The mean difference ``a - b`` with a percentile paired-bootstrap 95% interval (the
    seeds are resampled, each keeping its pair), and ``scipy.stats.wilcoxon`` on the
    differences with ``zero_method="wilcox"`` (zero differences are dropped). Pairs
    where either value is not finite are dropped first.

    Returns
    -------
    PairedContrast
        ``p = 1.0`` when every difference is zero (no evidence either way); all NaN but
        ``n`` without a finite pair; ``p`` NaN with a single pair.
    """
    x, y = np.asarray(list(a), dtype=float), np.asarray(list(b), dtype=float)
    if x.shape != y.shape:
        raise ValueError(f"paired samples differ in length: {x.size} and {y.size}")
    ok = np.isfinite(x) & np.isfinite(y)
    diff = x[ok] - y[ok]
    n = int(diff.size)
    if n == 0:
        return PairedContrast(math.nan, math.nan, math.nan, math.nan, 0, alternative)
    mean, low, high = bootstrap_mean_ci(diff, seed=seed, n_boot=n_boot)
    if not np.any(diff != 0):
        p = 1.0
    elif n < 2:
        p = math.nan
    else:
        import warnings

        from scipy import stats

        with warnings.catch_warnings():
            # old scipy (1.10, our floor) warns when zero differences move it from the
            # exact distribution to the normal approximation, and when that approximation
            # has few samples: notes on its method, not on the data
            warnings.filterwarnings("ignore", "Exact p-value calculation does not work")
            warnings.filterwarnings("ignore", "Sample size too small for normal approximation")
            p = float(stats.wilcoxon(diff, zero_method="wilcox", alternative=alternative).pvalue)
    return PairedContrast(mean, low, high, p, n, alternative)


def format_contrast(c: PairedContrast, digits: int = 2) -> str:
    """``"+0.31 [0.12, 0.50], p = 0.004 (n = 20)"`` for a :func:`paired_contrast`."""
    if not np.isfinite(c.mean):
        return f"- (n = {c.n})"
    p = "-" if not np.isfinite(c.p) else f"{c.p:.2g}"
    return f"{c.mean:+.{digits}f} [{c.low:.{digits}f}, {c.high:.{digits}f}], p = {p} (n = {c.n})"
