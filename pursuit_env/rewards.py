"""Rewards: zero-sum by default, pure functions of what happened in a step.

An evader earns ``reward_alive * dt`` for each step it starts uncaptured, pays
``capture_penalty`` in the step it is captured, and with ``distance_shaping = c`` earns
``c * (d_after - d_before)`` (its distance in metres to the nearest active pursuer).
Each pursuer receives minus the evaders' total divided by the number of pursuers, so the
rewards of all agents sum to zero at every step.

The compiled :func:`_step_rewards` is the one implementation; its readable numpy twin,
which it equals bit for bit, is :func:`pursuit_env.reference.step_rewards`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numba
import numpy as np

if TYPE_CHECKING:
    from .config import EnvConfig

__all__ = ["RewardRules", "step_rewards"]

_BOOL = np.dtype(bool)


class RewardRules(NamedTuple):
    """The configuration's reward terms (the kernel takes the plain tuple of them)."""

    #: ``reward_alive * dt``: an uncaptured evader's reward per step.
    alive_dt: float
    capture_penalty: float
    distance_shaping: float
    n_pursuers: int


def step_rewards(
    cfg: EnvConfig,
    uncaptured_before: np.ndarray,
    newly_captured: np.ndarray,
    d_before: np.ndarray,
    d_after: np.ndarray,
) -> np.ndarray:
    """Rewards of all agents ``(..., n_pursuers + n_evaders)``, pursuers first.

    Inputs are ``(..., n_evaders)`` (broadcast together): the flags ``uncaptured_before``
    and ``newly_captured`` (read as bool) and each evader's distance to its nearest active
    pursuer before and after the step. Leading axes are envs of a batch, each computed
    alone.
    """
    unc, newly = uncaptured_before, newly_captured
    if getattr(unc, "dtype", None) is not _BOOL or getattr(newly, "dtype", None) is not _BOOL:
        unc, newly = np.asarray(unc, dtype=bool), np.asarray(newly, dtype=bool)
    d0, d1 = np.asarray(d_before, dtype=float), np.asarray(d_after, dtype=float)
    shape = unc.shape
    if not (unc.ndim == 2 and newly.shape == d0.shape == d1.shape == shape):  # not (B, n_e)
        shape = np.broadcast_shapes(unc.shape, newly.shape, d0.shape, d1.shape)
        unc, newly, d0, d1 = (
            np.broadcast_to(a, shape).reshape(-1, shape[-1]) for a in (unc, newly, d0, d1)
        )
    out = np.empty((unc.shape[0], cfg.n_pursuers + shape[-1]))
    rules = (
        cfg.reward_alive * cfg.dt, float(cfg.capture_penalty), float(cfg.distance_shaping),
        cfg.n_pursuers,
    )  # a RewardRules, plain  # fmt: skip
    _step_rewards(unc, newly, d0, d1, rules, out)
    return out if len(shape) == 2 else out.reshape(shape[:-1] + out.shape[-1:])


@numba.njit(cache=True, nogil=True)
def _block_sum(a, lo, n):
    """``a[lo:lo + n].sum()`` for ``n <= 128`` as numpy adds it: in order from 0.0 below
    8 terms, else in 8 interleaved partial sums, combined pairwise, then the rest."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - n % 8:
        r0, r1 = r0 + a[lo + i], r1 + a[lo + i + 1]
        r2, r3 = r2 + a[lo + i + 2], r3 + a[lo + i + 3]
        r4, r5 = r4 + a[lo + i + 4], r5 + a[lo + i + 5]
        r6, r7 = r6 + a[lo + i + 6], r7 + a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@numba.njit(cache=True, nogil=True)
def _pairwise_sum(a):
    """``a.sum()`` as numpy adds it (``a`` 1-D): :func:`_block_sum` up to 128 terms, above
    that the sum of the two halves (cut at a multiple of 8), evaluated on a stack (numba's
    on-disk cache does not hold recursive functions)."""
    if a.size <= 128:
        return _block_sum(a, 0, a.size)
    todo_lo = np.empty(192, dtype=np.int64)  # a halving's depth is below 64
    todo_n = np.empty(192, dtype=np.int64)  # n < 0: add the two sums on top of ``done``
    done = np.empty(96)
    todo_lo[0], todo_n[0] = 0, a.size
    t, d = 1, 0
    while t > 0:
        t -= 1
        lo, n = todo_lo[t], todo_n[t]
        if n < 0:
            d -= 1
            done[d - 1] = done[d - 1] + done[d]
        elif n <= 128:
            done[d] = _block_sum(a, lo, n)
            d += 1
        else:
            half = n // 2
            half -= half % 8
            todo_lo[t], todo_n[t] = 0, -1  # then add: left + right
            todo_lo[t + 1], todo_n[t + 1] = lo + half, n - half  # then the right half
            todo_lo[t + 2], todo_n[t + 2] = lo, half  # the left half first
            t += 3
    return done[0]


@numba.njit(cache=True, nogil=True)
def _step_rewards(uncaptured, newly, d_before, d_after, rules, out):
    """The rewards of the module docstring for ``(B, n_evaders)`` inputs into ``out``
    ``(B, N)``, pursuers first. The pursuers' share sums the evaders' rewards as
    ``np.sum`` does (:func:`_pairwise_sum`, from 0.0), so the numpy formula of
    :func:`pursuit_env.reference.step_rewards` gives the same bits."""
    alive_dt, penalty, shaping, n_pursuers = rules
    B, n_e = uncaptured.shape
    for b in range(B):
        for e in range(n_e):
            alive = 1.0 if uncaptured[b, e] else 0.0
            re = (alive_dt if uncaptured[b, e] else 0.0) - penalty * (1.0 if newly[b, e] else 0.0)
            if shaping != 0.0:
                change = 0.0
                if math.isfinite(d_before[b, e]) and math.isfinite(d_after[b, e]):
                    change = d_after[b, e] - d_before[b, e]
                re = re + shaping * change * alive
            out[b, n_pursuers + e] = re
        share = -(0.0 + _pairwise_sum(out[b, n_pursuers:])) / n_pursuers
        for p in range(n_pursuers):
            out[b, p] = share
