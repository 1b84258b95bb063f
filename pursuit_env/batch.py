"""``B`` episodes of ``pursuit_evasion_v0`` on one map, stepped together, with no policy in them.

:class:`BatchedCopies` is the simulator core of the batched envs: the state of ``B``
copies in one :class:`~pursuit_env.sim.PursuitSim` of that many copies, where one compiled
call moves every agent of every copy (:meth:`PursuitSim.step_batch`), one builds every
observation (:func:`~pursuit_env.observations.batch_observations`), and the rewards and
infos come from :mod:`pursuit_env.step`, as in the PettingZoo env. Copy ``e`` reset with
seed ``s`` starts where ``parallel_env().reset(seed=s)`` starts, and every step it takes
from the same actions gives the same observations, rewards and infos, bit for bit.

Who plays the agents is not its concern: it steps all agents of all copies from the
actions it is given. :mod:`agents.envs` wraps it with a learner and scripted opponents
(``agents.envs.BatchedPursuitEnv`` for stable-baselines3,
``agents.envs.BatchedPursuitVectorEnv`` for Gymnasium); opponents are named there
(``"WavePursuer"``) and names are resolved by :mod:`agents`, which this package never
imports.

With ``observe_field=True`` the field features of every copy are solved in turn by one
:class:`~pursuit_env.observations.FieldFeatures` (quasi-stationary harmonic fields, re-solved
from each copy's positions), the same numbers as the single env's.

Not supported: rendering (use one env per copy for pictures) and ``map_seeds`` (every copy
plays one map; a ``ValueError`` names the key).
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from gymnasium import spaces

from . import motion
from ._validate import positive_int
from .config import EnvConfig
from .fields import HarmonicField
from .fields.base import _combine, _stencil
from .fields.green import _lookup_capacitance, _read_cells
from .fields.harmonic import DENSE_READ_CELLS, KAPPA, _operator, _rim_of_targets
from .observations import (
    FieldFeatures,
    RayCaster,
    batch_observations,
    box,
    observation_size,
)
from .sim import PursuitSim, build_workspace
from .step import advance, agent_infos, summaries

__all__ = ["BatchedCopies", "harmonic_copies"]


class BatchedCopies:
    """The state and the step of ``num_envs`` copies of the env on one map.

    Parameters
    ----------
    num_envs : int
        Copies ``B``.
    **cfg
        The env's configuration keys (:class:`~pursuit_env.config.EnvConfig`), shared by
        every copy; ``render_mode`` and ``map_seeds`` are refused (``ValueError``).

    Attributes
    ----------
    sim : PursuitSim
        The copies' state (``batch = B``).
    obs : (B, N, obs) float32 array
        Every agent's observation, as of the last :meth:`observe`.
    gone : (B, N) bool array
        Agents that left their copy's episode (terminated, or truncated with it).
    """

    def __init__(self, num_envs: int, **cfg: Any) -> None:
        B = positive_int("num_envs", num_envs)
        if cfg.get("render_mode") is not None:
            raise ValueError("the batched envs do not render; use SingleAgentEnv for pictures")
        if cfg.get("map_seeds") is not None:
            raise ValueError(
                "map_seeds is not supported by the batched envs yet (every copy plays one "
                "map); use SubprocVecEnv over SingleAgentEnv, or one map"
            )
        self.num_envs = B
        self.config = EnvConfig.from_kwargs(**cfg)
        self.workspace = build_workspace(self.config)
        self.sim = PursuitSim(self.config, self.workspace, batch=B)
        self.possible_agents = list(self.config.agent_ids)
        n = len(self.possible_agents)
        self._rays = RayCaster(self.sim, self.config.n_rays, self.config.ray_range)
        self._field = FieldFeatures(self.sim) if self.config.observe_field else None
        self._v_ref = float(max(self.config.speeds))
        self._horizon = self.config.max_cycles * self.config.dt
        self._every = np.ones(B, dtype=bool)
        self._every.setflags(write=False)
        self.gone = np.zeros((B, n), dtype=bool)
        self._d_nearest = np.zeros((B, self.config.n_evaders))
        cfg = self.config
        size = observation_size(n, cfg.n_rays, cfg.observe_field, cfg.observe_last_seen)
        self.obs = np.zeros((B, n, size), np.float32)
        self.observation_space = box(self.obs.shape[-1])
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)

    def reset_copy(self, e: int, seed: int) -> None:
        """Start copy ``e``'s episode as ``PursuitEvasionEnv.reset(seed=seed)`` starts one
        (the configured starts, the others drawn from ``default_rng(seed)``). Call
        :meth:`observe` after the resets."""
        rng = np.random.default_rng(seed)
        starts = dict(self.config.starts or {})
        self.sim.reset(self.sim.sample_starts(rng, starts), env=e)
        self.gone[e] = False
        n_p = self.sim.n_pursuers
        self._d_nearest[e] = summaries(self.sim)[0][e, n_p:]

    def observe(self) -> np.ndarray:
        """Every agent's observation ``(B, N, obs)`` float32 (kept in :attr:`obs`)."""
        self.obs = batch_observations(
            self.sim, self._rays, self._v_ref, self._horizon, dtype=np.float32, field=self._field
        )
        return self.obs

    def live(self, run: np.ndarray | None = None) -> np.ndarray:
        """``(B, N)``: the agents that act in a step of the copies with ``run`` (default
        all): those still in their copy's episode."""
        run = self._every if run is None else run
        return ~self.gone & run[:, None]

    def step(
        self, actions: np.ndarray, run: np.ndarray | None = None, live: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
        """One step of the copies with ``run`` (default all) from every agent's action.

        Parameters
        ----------
        actions : (B, N, 2) float64 array
            Checked actions (:func:`pursuit_env.step.check_actions`), changed in place:
            rows of agents not :meth:`live` become 0, the others are scaled onto the unit
            disc (:func:`pursuit_env.motion.limit_actions`).
        run : (B,) bool array, optional
            The copies that step; the others keep their state. Call :meth:`observe` after.
        live : (B, N) bool array, optional
            ``live(run)``, when the caller has it (it asked who acts before the step).

        Returns
        -------
        rewards : (B, N) array
            Zero in copies that did not run.
        terminated : (B, N) bool array
            Agents of the copies that ran that are no longer active (an evader captured,
            or every evader captured).
        truncated : (B,) bool array
            Copies that ran and reached ``max_cycles``.
        after : tuple
            The :func:`pursuit_env.step.summaries` after the step, for :meth:`infos`.
        """
        sim = self.sim
        run = self._every if run is None else np.asarray(run, dtype=bool)
        actions[~(self.live(run) if live is None else live)] = 0.0
        motion.limit_actions(actions)
        rew, d_after, after = advance(sim, actions, self._d_nearest, run)
        self._d_nearest[run] = d_after[run]
        truncated = run & (sim.batch_step_count >= self.config.max_cycles)
        terminated = ~sim.batch_active
        self.gone[run] |= terminated[run] | truncated[run, None]
        idle = ~run
        terminated[idle] = False
        rew[idle] = 0.0
        return rew, terminated, truncated, after

    def infos(
        self,
        envs: list[int] | None = None,
        agents: tuple[int, ...] | None = None,
        after: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> list[list[dict[str, Any]]]:
        """The info dicts of agent rows ``agents`` in copies ``envs`` (defaults: all),
        ``[copy][agent]`` (see :func:`pursuit_env.step.agent_infos`)."""
        return agent_infos(self.sim, envs, after, agents)


# ---------------------------------------------------------------- harmonic fields of copies


@numba.njit(cache=True, nogil=True)
def _solve_and_sample(centres, c_start, radius, unknown, index, kappa, C, arrays, tree,
                      points, p_start, sampling, capacity):  # fmt: skip
    """For each copy ``k``: the rim system of its sinks ``centres[c_start[k]:c_start[k+1]]``
    solved (:func:`~pursuit_env.fields.harmonic._rim_of_targets`, then
    :func:`~pursuit_env.fields.green._lookup_capacitance`) and ``U``, ``grad U`` sampled at
    its points ``points[p_start[k]:p_start[k+1]]`` (``_stencil``, ``_read_cells``,
    ``_combine``): the steps of ``HarmonicField._reset_trusted`` and ``_sample``, in one
    call. Returns ``(u, grad, ok, hits, misses)``; ``ok[k]`` False: copy ``k`` must take
    the field's own path (a request larger than the cache, or a failed solve, which that
    path reports as the field does)."""
    h = sampling[0]
    n_copies = c_start.size - 1
    u = np.zeros(points.shape[0])
    grad = np.zeros((points.shape[0], 2))
    ok = np.ones(n_copies, dtype=np.bool_)
    hits = 0
    misses = 0
    for k in range(n_copies):
        ids, w = _rim_of_targets(centres[c_start[k] : c_start[k + 1]], radius, h, unknown, index)
        p = points[p_start[k] : p_start[k + 1]]
        flat, wgt = _stencil(p, sampling)
        cells = flat.ravel()
        if ids.size > capacity or cells.size > DENSE_READ_CELLS or cells.size > capacity:
            ok[k] = False
            continue
        if ids.size == 0:  # every sink outside the unknowns: U = 0
            vals = np.zeros(cells.size)
        else:
            _, x, solved, hit, miss = _lookup_capacitance(ids, w, kappa, C, arrays, tree)
            if hit < 0 or not solved:
                ok[k] = False
                continue
            vals, hit2, miss2 = _read_cells(cells, index, x, arrays, tree)
            if hit2 < 0:
                ok[k] = False
                continue
            hits += hit + hit2
            misses += miss + miss2
        uk, gk = _combine(vals.reshape(flat.shape), flat, wgt, sampling)
        u[p_start[k] : p_start[k + 1]] = uk
        grad[p_start[k] : p_start[k + 1]] = gk
    return u, grad, ok, hits, misses


def harmonic_copies(
    field: HarmonicField, centres: np.ndarray, c_counts: np.ndarray, points: np.ndarray,
    p_counts: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """One quasi-stationary harmonic ``field`` solved for each of several copies' sinks and
    sampled at that copy's points, in one compiled call.

    Copy ``k`` has the next ``c_counts[k]`` rows of ``centres`` as sinks (free points from
    the simulator, at least one) and the next ``p_counts[k]`` rows of ``points``; its
    values are, bit for bit, ``field._reset_trusted(its sinks)`` followed by
    ``field.value`` and ``field.gradient`` at its points (the same kernels in the same
    order; a copy the fused call cannot take goes through those methods themselves).

    Parameters
    ----------
    field : HarmonicField
        Without a pinned start (BVP-1, or reflecting walls with screening); its state
        afterwards is unspecified.
    centres : (C, 2) float array
    c_counts : (K,) int array
    points : (P, 2) float array
    p_counts : (K,) int array

    Returns
    -------
    value : (P,) array
        ``V`` at the points.
    gradient : (P, 2) array
        ``grad V`` at the points.
    """
    if field.boundary == "neumann" and field._start is not None:
        raise ValueError("harmonic_copies takes a field without a pinned start (BVP-2)")
    if field.boundary == "neumann":  # reflecting walls: fetched as HarmonicField._reset does
        field._op = _operator(field.workspace, "neumann", None, field.screening)
    op = field.operator
    cache = op.cache
    c_start = np.concatenate([[0], np.cumsum(c_counts)]).astype(np.int64)
    p_start = np.concatenate([[0], np.cumsum(p_counts)]).astype(np.int64)
    pts = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
    with cache._lock:
        u, grad, ok, hits, misses = _solve_and_sample(
            np.ascontiguousarray(centres, dtype=float).reshape(-1, 2), c_start,
            float(field.target_radius), op.unknown, op.cells.index.ravel(), KAPPA,
            float(field.C), cache._arrays, cache.factor.tree, pts, p_start,
            field._sampling, cache.capacity,
        )  # fmt: skip
        cache.hits += hits
        cache.misses += misses
    value, gradient = field.C - u, -grad
    for k in np.flatnonzero(~ok):  # the field's own path (it raises where the field does)
        field._reset_trusted(np.ascontiguousarray(centres[c_start[k] : c_start[k + 1]]))
        rows = slice(p_start[k], p_start[k + 1])
        value[rows] = field.value(pts[rows])
        gradient[rows] = field.gradient(pts[rows])
    return value, gradient
