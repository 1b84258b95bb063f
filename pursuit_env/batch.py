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

import numpy as np
from gymnasium import spaces

from . import motion
from ._validate import positive_int
from .config import EnvConfig
from .observations import (
    FieldFeatures,
    RayCaster,
    batch_observations,
    box,
    observation_size,
)
from .sim import PursuitSim, build_workspace
from .step import advance, agent_infos, summaries

__all__ = ["BatchedCopies"]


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
        size = observation_size(n, self.config.n_rays, self.config.observe_field)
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
