"""One env step around the kinematics of :class:`~pursuit_env.sim.PursuitSim`: the checks of
the actions that go in, and the rewards and infos that come out.

The PettingZoo env (:mod:`pursuit_env.env`, one copy) and the batch of copies
(:mod:`pursuit_env.batch`) both step through these functions, so a copy of a batch and a
single env compute the same numbers by construction. Nothing here knows PettingZoo,
Gymnasium or any policy.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from . import regions
from .rewards import step_rewards
from .sim import PursuitSim, closest_approach

__all__ = ["advance", "agent_infos", "check_actions", "summaries", "with_captures"]


def check_actions(who: str, actions: Any, shape: tuple[int, ...]) -> np.ndarray:
    """``actions`` as a new float64 array of ``shape``, or a ValueError naming ``who``.

    Actions are desired velocities as fractions of the agents' top speeds (a scripted
    heading has norm 1, eq. 39-40; a norm above 1 is scaled back to 1 by the step, see
    :func:`pursuit_env.motion.limit_actions`). Accepted: integer or float arrays (and
    what ``np.asarray`` makes one of) of exactly ``shape``, every entry finite. Refused:
    bool, complex, strings, objects, another shape, NaN or inf (a long double beyond
    float64 becomes inf and is refused too).
    """
    try:
        u = np.asarray(actions)
    except (ValueError, TypeError) as exc:  # ragged sequences and the like
        raise ValueError(f"{who} is not an array of {shape} numbers: {exc}") from None
    if u.dtype.kind not in "iuf":  # not bool, complex, timedelta, object, str...
        raise ValueError(f"{who} must be a real number array, got dtype {u.dtype}")
    if u.shape != shape:
        raise ValueError(f"{who} must have shape {shape}, got {u.shape}")
    if u.dtype.itemsize > 8:  # a long double: beyond float64 it becomes inf, refused below
        with np.errstate(over="ignore"):
            u = u.astype(float)
    else:  # exact (or rounded, for large integers), never an overflow
        u = u.astype(float)
    finite = np.isfinite(u)
    if not finite.all():
        if u.ndim == 1:
            got = u.tolist()
        else:
            row = int(np.flatnonzero(~finite.reshape(len(u), -1).all(axis=1))[0])
            got = f"{u[row].tolist()} in row {row}"
        raise ValueError(f"{who} must be finite, got {got}")
    return u


def advance(
    sim: PursuitSim, actions: np.ndarray, d_nearest: np.ndarray, run: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """Step the copies of ``sim`` with ``run`` (default all) by valid ``actions`` ``(B, N, 2)``.

    Parameters
    ----------
    sim : PursuitSim
    actions : (B, N, 2) array
        Checked (:func:`check_actions`) and scaled onto the unit disc
        (:func:`pursuit_env.motion.limit_actions`); zeros for agents that left.
    d_nearest : (B, n_evaders) array
        Each evader's distance to its nearest active pursuer before the step (for the
        distance shaping of :func:`pursuit_env.rewards.step_rewards`).
    run : (B,) bool array, optional
        The copies that step; the others keep their state.

    Returns
    -------
    rewards : (B, N) array
        Every agent's reward (:func:`pursuit_env.rewards.step_rewards`).
    d_after : (B, n_evaders) array
        Each evader's distance to its nearest active pursuer after the step.
    after : tuple of two (B, N) arrays
        The :func:`summaries` after the step (for :func:`agent_infos`).
    """
    n_p = sim.n_pursuers
    uncaptured_before = sim.batch_active[:, n_p:] & ~sim.batch_captured
    before = sim.batch_positions.copy(), sim.batch_active[:, :n_p].copy()
    newly = sim.step_batch(actions, run)
    after = summaries(sim)
    # an evader's nearest opponent is its nearest active pursuer
    d_after = after[0][:, n_p:]
    rewards = step_rewards(sim.config, uncaptured_before, newly, d_nearest, d_after)
    if newly.any():
        after = with_captures(sim, before, newly, after)
    return rewards, d_after, after


def with_captures(
    sim: PursuitSim,
    before: tuple[np.ndarray, np.ndarray],
    newly: np.ndarray,
    after: tuple[np.ndarray, np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """The :func:`summaries` for the infos of a step with captures.

    A captured evader leaves the game, so :func:`summaries` sees no opponent for it (and,
    when it was the last, none for the pursuers either): distance inf and ``no_path``
    True, which would read as "no path" on every capture. For the capture step's infos
    instead:

    - each evader captured in it and its captor (the pursuer whose segment came closest
      to the evader's during the step, :func:`pursuit_env.sim.closest_approach`, as the
      capture rule measures) get that closest approach as
      ``distance_to_nearest_opponent`` (at most ``capture_radius``; the captor keeps a
      nearer remaining evader's distance) and ``no_path`` False;
    - a pursuer left with no evader (the step ended the episode) gets its closest
      approach to the evaders captured in the step, and ``no_path`` False when it shares
      a free component with one of them.

    The rewards and the next step's distance shaping use the unpatched summaries.

    Parameters
    ----------
    sim : PursuitSim
        After the step.
    before : tuple of a (B, N, 2) and a (B, n_pursuers) array
        The positions and the active pursuers before the step (the pursuers leave too
        when the last evader is captured).
    newly : (B, n_evaders) bool array
        The captures of the step (:meth:`PursuitSim.step_batch`).
    after : tuple of two (B, N) arrays
        The :func:`summaries` after the step; not modified.
    """
    nearest, no_path = after[0].copy(), after[1].copy()
    n_p = sim.n_pursuers
    pos = sim.batch_positions
    start, active = before
    for b in np.flatnonzero(newly.any(axis=1)):
        pursuers = np.flatnonzero(active[b])
        evaders = n_p + np.flatnonzero(newly[b])
        d = closest_approach(
            start[b, pursuers], pos[b, pursuers], start[b, evaders], pos[b, evaders]
        )
        for j, e in enumerate(evaders):
            k = int(np.argmin(d[:, j]))
            captor, dist = int(pursuers[k]), float(d[k, j])
            nearest[b, e], no_path[b, e] = dist, False
            nearest[b, captor], no_path[b, captor] = min(nearest[b, captor], dist), False
        left = [k for k, i in enumerate(pursuers) if np.isinf(nearest[b, i])]
        if left:  # no evader left for them: the ones just captured count
            comps = sim.workspace.component_of(np.concatenate([pos[b, pursuers], pos[b, evaders]]))
            for k in left:
                i = pursuers[k]
                nearest[b, i] = float(d[k].min())
                no_path[b, i] = comps[k] not in comps[len(pursuers) :]
    return nearest, no_path


def summaries(sim: PursuitSim) -> tuple[np.ndarray, np.ndarray]:
    """Per copy and agent ``(B, N)``: the distance to the nearest active opponent (inf if
    none) and whether no active opponent shares the agent's free component."""
    pos = sim.batch_positions
    nearest = np.empty(pos.shape[:2])
    no_path = np.empty(pos.shape[:2], dtype=bool)
    space = regions.free_space(sim.workspace)
    regions.agent_summaries(pos, sim.batch_active, sim.n_pursuers, space, nearest, no_path)
    return nearest, no_path


def agent_infos(
    sim: PursuitSim,
    envs: Sequence[int] | None = None,
    after: tuple[np.ndarray, np.ndarray] | None = None,
    agents: Sequence[int] | None = None,
) -> list[list[dict[str, Any]]]:
    """The info dicts of agents ``agents`` (rows; default all) in copies ``envs`` of ``sim``
    (default all), ``[copy][agent]``.

    Each holds ``position`` (metres, a ``(2,)`` copy), ``captured``,
    ``distance_to_nearest_opponent`` (metres, inf when no opponent is left) and ``no_path``;
    on a capture step, the captured evader and its captor get the capture's distance and
    ``no_path`` False (:func:`with_captures`). ``after`` is the :func:`summaries` of the current state when the caller has them
    (from :func:`advance`), else they are computed.
    """
    nearest, no_path = summaries(sim) if after is None else after
    n_p = sim.n_pursuers
    rows = range(len(sim.agent_ids)) if agents is None else agents
    captured, near, blocked = (a.tolist() for a in (sim.batch_captured, nearest, no_path))
    pos = sim.batch_positions
    return [
        [
            {
                "position": pos[k, i].copy(),
                "captured": captured[k][i - n_p] if i >= n_p else False,
                "distance_to_nearest_opponent": near[k][i],
                "no_path": blocked[k][i],
            }
            for i in rows
        ]
        for k in (range(sim.batch) if envs is None else envs)
    ]
