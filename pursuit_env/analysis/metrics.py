"""What an episode shows about a pursuit: closing in, locking on, and the evader's path.

The paper judges its pursuers by the relative distance over time (Figs. 14-17, 20): a
pursuer *closes in* when it first comes within the lock radius (1.5 m, "one and a half
meter or less", Fig. 17) and *holds a lock* when it stays close afterwards. Fig. 18 ties
sudden drops of the distance to peaks of the curvature of the evader's path. These
functions measure that on a :class:`pursuit_env.rollout.Episode`; they read the recorded
positions and distances only, so they apply to any pair of policies.

Unless said otherwise a function measures the first pursuer against the first evader
(``pursuer=0, evader=0``); a distance is NaN once either has left the episode.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from pursuit_env.rollout import Episode

__all__ = [
    "LOCK_RADIUS",
    "closing_step",
    "curvature_drop_correlation",
    "fraction_within",
    "late_evader_spread",
    "late_mean_distance",
    "lock_fraction",
    "max_distance_after_closing",
    "path_curvature",
    "post_closing_quantile",
    "relative_distance",
    "time_in_box",
    "x_reversals_in_box",
]

#: The paper's lock radius in metres: "one and a half meter or less" (Fig. 17).
LOCK_RADIUS = 1.5

#: Below this speed (m/s) a path's heading, so its curvature, is undefined.
AT_REST = 0.05

Box = tuple[float, float, float, float]


def relative_distance(ep: Episode, pursuer: int = 0, evader: int = 0) -> np.ndarray:
    """The pursuer-evader distance at every recorded step ``(T + 1,)``, in metres."""
    return ep.distances[:, pursuer, evader]


def closing_step(ep: Episode, radius: float = LOCK_RADIUS) -> int | None:
    """The first step at which the pursuer is within ``radius`` of the evader (None: never)."""
    hit = np.flatnonzero(relative_distance(ep) <= radius)
    return int(hit[0]) if hit.size else None


def max_distance_after_closing(ep: Episode, radius: float = LOCK_RADIUS) -> float:
    """The largest distance from the :func:`closing_step` on (``inf`` if it never closes).

    At most ``radius`` means the pursuer never lost the lock it took (Fig. 17's claim).
    """
    k = closing_step(ep, radius)
    return math.inf if k is None else float(np.nanmax(relative_distance(ep)[k:]))


def lock_fraction(ep: Episode, radius: float = LOCK_RADIUS) -> float:
    """The fraction of the steps from the :func:`closing_step` on with the distance <= ``radius``.

    A robust form of "it stays within ``radius`` after it closes in" (Fig. 17): one
    excursion of a few centimetres above the radius costs its duration, not the verdict.
    0 when the pursuer never closes in. Steps where either agent has left the episode
    (a NaN distance) do not count.
    """
    k = closing_step(ep, radius)
    if k is None:
        return 0.0
    d = relative_distance(ep)[k:]
    d = d[np.isfinite(d)]
    return float(np.mean(d <= radius)) if d.size else 0.0


def post_closing_quantile(ep: Episode, q: float = 0.95, radius: float = LOCK_RADIUS) -> float:
    """The ``q`` quantile of the distance from the :func:`closing_step` on, in metres.

    When the pursuer never closes in, the quantile of the whole episode's distance (then
    above ``radius`` by construction), so the number stays finite and ranks such an
    episode behind every one that closed in and stayed. NaN without a recorded distance.
    """
    k = closing_step(ep, radius)
    d = relative_distance(ep)[0 if k is None else k :]
    d = d[np.isfinite(d)]
    return float(np.quantile(d, q)) if d.size else math.nan


def fraction_within(ep: Episode, radius: float, after: float = 0.0) -> float:
    """The fraction of the steps from ``after`` seconds on with the distance <= ``radius``."""
    d = relative_distance(ep)
    d = d[ep.times >= after]
    return float(np.mean(d <= radius))


def late_mean_distance(ep: Episode) -> float:
    """The mean distance over the second half of the episode, in metres."""
    d = relative_distance(ep)
    return float(np.nanmean(d[len(d) // 2 :]))


def late_evader_spread(ep: Episode) -> float:
    """How far the evader roams in the second half: the RMS distance from its mean position."""
    xy = ep.positions[len(ep.times) // 2 :, ep.n_pursuers]
    return float(np.sqrt(np.nanmean(np.sum((xy - np.nanmean(xy, axis=0)) ** 2, axis=1))))


def _inside(xy: np.ndarray, box: Box) -> np.ndarray:
    x0, x1, y0, y1 = box
    return (xy[:, 0] > x0) & (xy[:, 0] < x1) & (xy[:, 1] > y0) & (xy[:, 1] < y1)


def time_in_box(ep: Episode, box: Box, agent: int = 0) -> float:
    """Seconds agent row ``agent`` spends strictly inside ``box = (x0, x1, y0, y1)``."""
    return float(np.count_nonzero(_inside(ep.positions[:, agent], box)) * ep.dt)


def x_reversals_in_box(ep: Episode, box: Box, agent: int = 0) -> int:
    """How often agent row ``agent`` reverses its x-motion inside ``box`` (a limit cycle).

    Steps that move less than 1 mm along x do not count as motion either way.
    """
    xy = ep.positions[:, agent]
    inside = _inside(xy, box)
    vx = np.diff(xy[:, 0])
    s = np.sign(vx[inside[1:] & (np.abs(vx) > 1e-3)])
    return int(np.count_nonzero(s[1:] != s[:-1]))


def path_curvature(xy: np.ndarray, dt: float, smooth: int = 5) -> np.ndarray:
    """The curvature ``|x' y'' - y' x''| / |v|^3`` of a path sampled every ``dt`` seconds.

    Parameters
    ----------
    xy : (T, 2) array
        The path, in metres.
    dt : float
        Seconds between samples.
    smooth : int
        Width of the moving average applied to x and y first (the derivatives amplify
        the noise of a sampled path).

    Returns
    -------
    (T,) array
        In 1/m; 0 where the path is at rest (speed below 0.05 m/s, no heading) and for the
        ``smooth`` samples at either end (the moving average's edges).
    """
    k = np.ones(smooth) / smooth
    x = np.convolve(xy[:, 0], k, mode="same")
    y = np.convolve(xy[:, 1], k, mode="same")
    dx, dy = np.gradient(x, dt), np.gradient(y, dt)
    ddx, ddy = np.gradient(dx, dt), np.gradient(dy, dt)
    speed = np.hypot(dx, dy)
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = np.abs(dx * ddy - dy * ddx) / speed**3
    kappa[speed < AT_REST] = 0.0
    kappa[:smooth] = kappa[-smooth:] = 0.0
    return np.nan_to_num(kappa)


def curvature_drop_correlation(
    ep: Episode, seed: int, n_perm: int = 500, moving_only: bool = True
) -> tuple[float, float]:
    """Do drops of the distance come with turns of the evader (Fig. 18)?

    The Spearman correlation of the evader path's :func:`path_curvature` with the drop of
    the distance over the next second (``d(t) - d(t + 1 s)``), and a one-sided (> 0)
    permutation p-value over circular shifts of the curvature, which keep each series'
    autocorrelation (a shuffle would not).

    Parameters
    ----------
    ep : Episode
        A 1 v 1 episode.
    seed : int
        Seeds the shifts.
    n_perm : int
        Shifts drawn for the null distribution.
    moving_only : bool
        Count only samples where the evader moves (speed > 0.05 m/s). Curvature is
        undefined at rest, and a harmonic evader rests exactly while a far pursuer closes
        in, which would tie "zero curvature" to "distance falling" by construction.
        ``False`` counts rest as zero curvature.

    Returns
    -------
    (float, float)
        ``(r, p)``; ``(nan, nan)`` with fewer than 20 samples or a constant series.
    """
    d = relative_distance(ep)
    ok = np.isfinite(d)
    d = d[ok]
    xy = ep.positions[ok, ep.n_pursuers]
    lag = max(1, round(1.0 / ep.dt))
    drop = np.zeros_like(d)
    drop[:-lag] = d[:-lag] - d[lag:]
    kappa = path_curvature(xy, ep.dt)
    speed = np.zeros(len(d))
    speed[1:] = np.hypot(*np.diff(xy, axis=0).T) / ep.dt
    keep = np.arange(len(d)) < len(d) - lag
    if moving_only:
        keep &= speed > AT_REST
    a, b = kappa[keep], drop[keep]
    n = a.size
    if n < 20 or np.ptp(a) == 0 or np.ptp(b) == 0:
        return (math.nan, math.nan)
    r = stats.spearmanr(a, b).statistic
    rng = np.random.default_rng(seed)
    lo = min(lag * 5, n // 4)
    shifts = rng.integers(max(lo, 1), n - max(lo, 1), size=n_perm)
    null = np.array([stats.spearmanr(np.roll(a, s), b).statistic for s in shifts])
    p = (1 + np.sum(null >= r)) / (1 + n_perm)
    return (float(r), float(p))
