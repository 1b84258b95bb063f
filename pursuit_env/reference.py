"""Readable numpy twins of the step's compiled rewards, reachability and line of sight.

The kernels of :mod:`~pursuit_env.rewards` and :mod:`~pursuit_env.regions` are the
implementations; these functions repeat their maths with whole-array numpy, share no
code with them, and are what ``tests/test_fast_paths.py`` checks them against, bit for
bit. (The fields' twins are in :mod:`pursuit_env.fields.reference`.)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .config import EnvConfig
    from .workspace import Workspace

__all__ = ["blocked_run", "component_labels", "reachable", "step_rewards", "summaries"]


def step_rewards(
    cfg: EnvConfig,
    uncaptured_before: np.ndarray,
    newly_captured: np.ndarray,
    d_before: np.ndarray,
    d_after: np.ndarray,
) -> np.ndarray:
    """:func:`pursuit_env.rewards.step_rewards`: per evader ``reward_alive dt`` while
    uncaptured, ``- capture_penalty`` when caught, ``distance_shaping (d_after -
    d_before)`` (finite distances only) while uncaptured; each pursuer minus the evaders'
    total over the number of pursuers. Flags are bool ``(..., n_evaders)``."""
    r_e = np.where(uncaptured_before, cfg.reward_alive * cfg.dt, 0.0)
    r_e = r_e - cfg.capture_penalty * newly_captured
    if cfg.distance_shaping:
        change = np.where(np.isfinite(d_before) & np.isfinite(d_after), d_after - d_before, 0.0)
        r_e = r_e + cfg.distance_shaping * change * uncaptured_before
    r_p = np.repeat(-r_e.sum(axis=-1, keepdims=True) / cfg.n_pursuers, cfg.n_pursuers, axis=-1)
    return np.concatenate([r_p, r_e], axis=-1)


def component_labels(ws: Workspace, points: np.ndarray) -> np.ndarray:
    """Free-space component of each point ``(..., 2)``: the label of its cell, 0 where the
    point is outside the map's rectangle, not finite, or in a blocked cell."""
    p = np.asarray(points, dtype=float)
    x, y = p[..., 0], p[..., 1]
    with np.errstate(invalid="ignore"):
        inside = (x >= 0.0) & (x < ws.width) & (y >= 0.0) & (y < ws.height)
    ny, nx = ws.shape
    ix = np.clip(np.floor(np.where(inside, x, 0.0) / ws.cell_size), 0, nx - 1).astype(int)
    iy = np.clip(np.floor(np.where(inside, y, 0.0) / ws.cell_size), 0, ny - 1).astype(int)
    free = inside & ~ws.occupancy[iy, ix]
    return np.where(free, ws.components[iy, ix], 0)


def reachable(
    ws: Workspace, points: np.ndarray, targets: np.ndarray, start: np.ndarray | None = None
) -> np.ndarray:
    """Per point ``(m, 2)``: free, in the component of some target ``(k, 2)``, and (BVP-2)
    in that of ``start`` ``(2,)``."""
    c = component_labels(ws, points)
    ok = (c > 0) & np.isin(c, component_labels(ws, targets))
    if start is not None:
        ok &= c == component_labels(ws, np.reshape(start, (1, 2)))[0]
    return ok


def summaries(
    ws: Workspace, positions: np.ndarray, active: np.ndarray, n_pursuers: int
) -> tuple[np.ndarray, np.ndarray]:
    """Per copy and agent of ``positions`` ``(B, N, 2)``: the distance to the nearest
    active opponent (inf if none) and whether no active opponent shares the agent's
    component (the env's ``no_path``)."""
    B, N = active.shape
    team = np.arange(N) < n_pursuers
    opponent = team[:, None] != team[None, :]
    d = positions[:, None, :, :] - positions[:, :, None, :]  # [b, i, j] = p_j - p_i
    dist = np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1])
    live = opponent[None] & active[:, None, :]
    nearest = np.where(live, dist, np.inf).min(axis=-1)
    c = component_labels(ws, positions)
    no_path = ~(live & (c[:, :, None] == c[:, None, :])).any(axis=-1)
    return nearest, no_path


def blocked_run(ws: Workspace, a: np.ndarray, b: np.ndarray, per_cell: int = 64) -> float:
    """The longest stretch of the segment from ``a`` to ``b`` that lies in clutter, metres,
    from a dense sampling (``per_cell`` points per cell length; 0.0: every sample free).

    The dense reference of :func:`pursuit_env.regions.line_of_sight`, which samples every
    quarter cell: a stretch longer than a quarter cell always hides, one shorter (a
    corner clipped) may not. The estimate is within two sample spacings of the truth.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    length = float(np.hypot(*(b - a)))
    n = max(2, int(np.ceil(length * per_cell / ws.cell_size)) + 1)
    t = np.linspace(0.0, 1.0, n)
    blocked = component_labels(ws, a + t[:, None] * (b - a)) == 0
    if not blocked.any():
        return 0.0
    edges = np.diff(np.concatenate([[0], blocked.astype(int), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return float((stops - starts).max()) * length / (n - 1)
