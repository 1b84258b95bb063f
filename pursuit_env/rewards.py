"""Rewards: zero-sum by default, pure functions of what happened in a step.

An evader earns ``reward_alive * dt`` for each step it starts uncaptured, pays
``capture_penalty`` in the step it is captured, and with ``distance_shaping = c`` earns
``c * (d_after - d_before)`` (its distance in metres to the nearest active pursuer).
Each pursuer receives minus the evaders' total divided by the number of pursuers, so the
rewards of all agents sum to zero at every step.
"""

from __future__ import annotations

import numpy as np

from . import kernels
from .config import EnvConfig

__all__ = ["nearest_pursuer_distance", "step_rewards"]


def nearest_pursuer_distance(distances: np.ndarray, pursuer_active: np.ndarray) -> np.ndarray:
    """Per evader, the distance to the nearest active pursuer (inf if none).

    ``distances`` ``(..., n_pursuers, n_evaders)``, ``pursuer_active`` ``(..., n_pursuers)``:
    leading axes are envs of a batch.
    """
    d = np.where(pursuer_active[..., :, None], distances, np.inf)
    return d.min(axis=-2)


def step_rewards(
    cfg: EnvConfig,
    uncaptured_before: np.ndarray,
    newly_captured: np.ndarray,
    d_before: np.ndarray,
    d_after: np.ndarray,
) -> np.ndarray:
    """Rewards of all agents ``(..., n_pursuers + n_evaders)``, pursuers first.

    Inputs are ``(..., n_evaders)``; leading axes are envs of a batch, each computed alone.
    """
    if (
        uncaptured_before.ndim == 2
        and uncaptured_before.shape[1] <= kernels.SEQUENTIAL_SUM
        and newly_captured.dtype == bool
        and uncaptured_before.dtype == bool
    ):  # the env's case: one compiled loop, the same operations
        out = np.empty((uncaptured_before.shape[0], cfg.n_pursuers + uncaptured_before.shape[1]))
        kernels.step_rewards(
            uncaptured_before, newly_captured, np.asarray(d_before, dtype=float),
            np.asarray(d_after, dtype=float), cfg.reward_alive * cfg.dt,
            float(cfg.capture_penalty), float(cfg.distance_shaping), cfg.n_pursuers, out,
        )  # fmt: skip
        return out
    r_e = np.where(uncaptured_before, cfg.reward_alive * cfg.dt, 0.0)
    r_e = r_e - cfg.capture_penalty * newly_captured
    if cfg.distance_shaping:
        change = np.where(np.isfinite(d_before) & np.isfinite(d_after), d_after - d_before, 0.0)
        r_e = r_e + cfg.distance_shaping * change * uncaptured_before
    r_p = np.repeat(-r_e.sum(axis=-1, keepdims=True) / cfg.n_pursuers, cfg.n_pursuers, axis=-1)
    return np.concatenate([r_p, r_e], axis=-1)
