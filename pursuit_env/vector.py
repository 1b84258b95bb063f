"""A batch of single-agent envs on one map, stepped together: a stable-baselines3 ``VecEnv``
(:class:`BatchedPursuitEnv`) and a Gymnasium ``VectorEnv`` (:class:`BatchedPursuitVectorEnv`)
over one core (:class:`BatchedCopies`).

:class:`BatchedPursuitEnv` holds ``num_envs`` copies of
:class:`~pursuit_env.single_agent.SingleAgentEnv` (one learner, scripted opponents) in
one :class:`~pursuit_env.sim.PursuitSim` of that many copies: one compiled call moves every
agent of every copy, one builds every observation, and the wave and diffusion pursuers'
fields of all copies advance in one call of the substep kernel. The single env is the
same code with one copy, so copy ``i`` of a batch seeded ``s`` plays exactly the episodes
of ``SingleAgentEnv`` seeded ``s + i`` in a ``DummyVecEnv`` (``tests/test_vector.py``
checks observations, rewards, dones and infos for equality, not closeness).

Opponents. :class:`agents.WavePursuer` and :class:`agents.DiffusionPursuer` (the fields the
paper steps in time) run batched, with Dirichlet walls (BVP-1; BVP-2 pins each copy's own
start, a different stencil per copy). Every other policy (harmonic fields, learned policies,
...) runs as one policy object per copy, bound to that copy's state: the same results,
without the batch speed-up for that policy.

Not supported here (use ``SubprocVecEnv`` over ``SingleAgentEnv``): rendering and
``observe_field=True``. Importing the module needs the ``train`` extra (stable-baselines3).

Example
-------
>>> from pursuit_env.vector import BatchedPursuitEnv
>>> venv = BatchedPursuitEnv(64, learner="evader_0", opponents="WavePursuer")  # doctest: +SKIP
>>> from stable_baselines3 import PPO                                            # doctest: +SKIP
>>> PPO("MlpPolicy", venv).learn(100_000)                                        # doctest: +SKIP
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv
except ImportError as exc:  # pragma: no cover - exercised only without the train extra
    raise ImportError(
        "pursuit_env.vector needs stable-baselines3: pip install -e '.[train]'"
    ) from exc

from . import kernels
from ._validate import positive_int
from .config import EnvConfig
from .observations import RayCaster, batch_observations, box, observation_size
from .rewards import nearest_pursuer_distance
from .rollout import policy_rng
from .sim import PursuitSim, SimView, build_workspace
from .step import advance, agent_infos, check_actions

__all__ = ["BatchedCopies", "BatchedPursuitEnv", "BatchedPursuitVectorEnv"]


class _Copy:
    """What a policy bound to copy ``e`` of a batch sees: that copy's ``view()``."""

    def __init__(self, sim: PursuitSim, e: int) -> None:
        self.sim, self.e = sim, e

    def view(self) -> SimView:
        return self.sim.view(self.e)


class _PerCopy:
    """Any policy: one instance per copy, each bound to its copy (no batch speed-up)."""

    def __init__(self, make, sim: PursuitSim, agent_id: str) -> None:
        self.sim, self.agent_id = sim, agent_id
        self.policies = [make() for _ in range(sim.batch)]
        self.copies = [_Copy(sim, e) for e in range(sim.batch)]

    def reset_copy(self, e: int, rng: np.random.Generator) -> None:
        self.policies[e].reset(self.copies[e], self.agent_id, rng=rng)

    def act(self, obs: np.ndarray, live: np.ndarray) -> np.ndarray:
        out = np.zeros((self.sim.batch, 2), dtype=np.float32)
        for e in np.flatnonzero(live):
            out[e] = self.policies[e].act(obs[e])
        return out


class BatchedCopies:
    """The state and the step of ``num_envs`` single-agent envs on one map, with no
    vector-env API: what :class:`BatchedPursuitEnv` (stable-baselines3) and
    :class:`BatchedPursuitVectorEnv` (Gymnasium) share.

    Parameters are those of :class:`BatchedPursuitEnv`.
    """

    def __init__(
        self,
        num_envs: int,
        learner: str = "evader_0",
        opponents: str | Mapping[str, str] = "WavePursuer",
        opponent_kwargs: Mapping[str, Any] | None = None,
        threads: int | None = None,
        **cfg: Any,
    ) -> None:
        import agents

        B = positive_int("num_envs", num_envs)
        if threads is None:
            threads = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
        threads = positive_int("threads", threads)
        if cfg.get("render_mode") is not None:
            raise ValueError("the batched envs do not render; use SingleAgentEnv for pictures")
        self.num_envs = B
        self.threads = threads
        self.config = EnvConfig.from_kwargs(**cfg)
        if self.config.observe_field:
            raise ValueError(
                "observe_field=True is not supported by the batched envs; use SubprocVecEnv "
                "over SingleAgentEnv"
            )
        self.workspace = build_workspace(self.config)
        self.sim = PursuitSim(self.config, self.workspace, batch=B)
        self.possible_agents = list(self.config.agent_ids)
        if learner not in self.possible_agents:
            raise ValueError(f"learner {learner!r} is not an agent; agents: {self.possible_agents}")
        self.learner = learner
        self.li = self.possible_agents.index(learner)
        kwargs = dict(opponent_kwargs or {})
        others = [a for a in self.possible_agents if a != learner]
        if isinstance(opponents, Mapping):
            missing = [a for a in others if a not in opponents]
            if missing:
                raise ValueError(f"opponents has no policy for {missing}")
            names = {a: opponents[a] for a in others}
        elif isinstance(opponents, str):
            names = dict.fromkeys(others, opponents)
        else:
            raise TypeError("opponents must be a policy name or a mapping agent id -> name")
        self.opponents: dict[str, Any] = {}
        for a, name in names.items():
            template = agents.make_policy(name, **kwargs)
            player = template.batch_player(self.sim, a, threads=threads)
            if player is not None:
                self.opponents[a] = player
            else:
                self.opponents[a] = _PerCopy(
                    lambda name=name: agents.make_policy(name, **kwargs), self.sim, a
                )
        n = len(self.possible_agents)
        self._rays = RayCaster(self.sim, self.config.n_rays, self.config.ray_range)
        self._v_ref = float(max(self.config.speeds))
        self._horizon = self.config.max_cycles * self.config.dt
        self._rngs: list[np.random.Generator | None] = [None] * B
        self._gone = np.zeros((B, n), dtype=bool)  # left env.agents this episode
        self._d_nearest = np.zeros((B, self.config.n_evaders))
        self.obs = np.zeros((B, n, observation_size(n, self.config.n_rays)), np.float32)
        self.observation_space = box(self.obs.shape[-1])
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)

    def reset_copy(self, e: int, seed: int | None) -> dict[str, Any]:
        """Start copy ``e``'s next episode as ``SingleAgentEnv.reset(seed=seed)`` does
        (gymnasium seeds the copy's generator with ``seed``; the episode's env seed is
        ``seed``, or the generator's next draw); returns the learner's info. Call
        :meth:`observe` after the resets."""
        if seed is not None:
            self._rngs[e], _ = gymnasium.utils.seeding.np_random(seed)
        elif self._rngs[e] is None:
            self._rngs[e], _ = gymnasium.utils.seeding.np_random()
        env_seed = seed if seed is not None else int(self._rngs[e].integers(2**31 - 1))
        rng = np.random.default_rng(env_seed)
        starts = dict(self.config.starts or {})
        self.sim.reset(self.sim.sample_starts(rng, starts), env=e)
        self._gone[e] = False
        np_ = self.sim.n_pursuers
        self._d_nearest[e] = nearest_pursuer_distance(
            self.sim.batch_distances()[e], self.sim.batch_active[e, :np_]
        )
        for k, aid in enumerate(self.possible_agents):
            if aid in self.opponents:
                self.opponents[aid].reset_copy(e, policy_rng(env_seed, k))
        return agent_infos(self.sim, [e], agents=(self.li,))[0][0]

    def observe(self) -> np.ndarray:
        """Every agent's observation ``(B, N, obs)`` float32 (kept in :attr:`obs`)."""
        self.obs = batch_observations(
            self.sim, self._rays, self._v_ref, self._horizon, dtype=np.float32
        )
        return self.obs

    def step(self, actions: np.ndarray, run: np.ndarray | None = None):
        """One step of the copies with ``run`` (default all), the learner playing
        ``actions`` ``(B, 2)``: ``(rewards, terminated, truncated, infos)``, with zeros,
        False and the current infos for the others. Call :meth:`observe` after."""
        B, n = self.num_envs, len(self.possible_agents)
        a = check_actions("actions", actions, (B, 2))
        run = np.ones(B, dtype=bool) if run is None else np.asarray(run, dtype=bool)
        sim = self.sim
        live = ~self._gone & run[:, None]
        u = np.zeros((B, n, 2))
        for aid, pol in self.opponents.items():
            i = self.possible_agents.index(aid)
            u[:, i] = pol.act(self.obs[:, i], live[:, i])
        u[:, self.li] = a
        u[~live] = 0.0
        kernels.limit_actions(u)
        rew, d_after, after = advance(sim, u, self._d_nearest, run)
        self._d_nearest[run] = d_after[run]
        truncated = run & (sim.batch_step_count >= self.config.max_cycles)
        terminated = run & ~sim.batch_active[:, self.li]
        self._gone[run] |= ~sim.batch_active[run] | truncated[run, None]
        rewards = np.where(run, rew[:, self.li], 0.0)
        infos = [row[0] for row in agent_infos(sim, after=after, agents=(self.li,))]
        return rewards, terminated, truncated, infos


class BatchedPursuitEnv(VecEnv):
    """``num_envs`` copies of ``SingleAgentEnv`` on one map, as one SB3 ``VecEnv``.

    Parameters
    ----------
    num_envs : int
        Copies ``B``.
    threads : int, optional
        Threads for the batched fields' substeps (default: the CPUs this process may use);
        results do not depend on it.
    learner, opponents, opponent_kwargs, **cfg
        As for :class:`~pursuit_env.single_agent.SingleAgentEnv`: the learning agent's id,
        the policies of the others (a name, or a mapping agent id -> name), their
        parameters, and the env's configuration keys.

    Notes
    -----
    SB3 semantics: ``seed(s)`` seeds copy ``i`` with ``s + i`` at the next ``reset()``; a
    copy whose episode ends is reset at once (its last observation in
    ``infos[i]["terminal_observation"]``; ``infos[i]["TimeLimit.truncated"]`` is True on a
    truncation), and later episodes draw their seeds from the copy's own generator, as
    ``SingleAgentEnv`` does.
    """

    def __init__(
        self,
        num_envs: int,
        learner: str = "evader_0",
        opponents: str | Mapping[str, str] = "WavePursuer",
        opponent_kwargs: Mapping[str, Any] | None = None,
        threads: int | None = None,
        **cfg: Any,
    ) -> None:
        self.copies = BatchedCopies(num_envs, learner, opponents, opponent_kwargs, threads, **cfg)
        c = self.copies
        self.sim, self.opponents, self.learner, self.threads = (
            c.sim,
            c.opponents,
            c.learner,
            c.threads,
        )
        self._actions: np.ndarray | None = None
        self.render_mode = None
        super().__init__(c.num_envs, c.observation_space, c.action_space)

    def reset(self) -> np.ndarray:
        c = self.copies
        for e in range(self.num_envs):
            self.reset_infos[e] = c.reset_copy(e, self._seeds[e])
        self._reset_seeds()
        self._reset_options()
        return c.observe()[:, c.li].copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        a, self._actions = self._actions, None
        c = self.copies
        rewards, terminated, truncated, infos = c.step(a)
        obs = c.observe()[:, c.li].copy()
        dones = terminated | truncated
        for e, info in enumerate(infos):
            info["TimeLimit.truncated"] = bool(truncated[e] and not terminated[e])
        if dones.any():
            for e in np.flatnonzero(dones):
                infos[e]["terminal_observation"] = obs[e]
                self.reset_infos[e] = c.reset_copy(e, None)
            obs = c.observe()[:, c.li].copy()
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        pass

    # ---------------------------------------------------------------- VecEnv plumbing

    def _indices(self, indices) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int | np.integer):
            return [int(indices)]
        return list(indices)

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        if attr_name == "render_mode":
            return [None for _ in self._indices(indices)]
        value = getattr(self, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise AttributeError(
            f"BatchedPursuitEnv shares one configuration across copies; cannot set {attr_name!r}"
        )

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        raise AttributeError(f"BatchedPursuitEnv copies have no separate method {method_name!r}")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._indices(indices)]


class BatchedPursuitVectorEnv(gymnasium.vector.VectorEnv):
    """The batch as a Gymnasium ``VectorEnv``: the same copies and step as
    :class:`BatchedPursuitEnv`, Gymnasium's API and autoreset.

    Parameters
    ----------
    num_envs, learner, opponents, opponent_kwargs, threads, **cfg
        As for :class:`BatchedPursuitEnv`.
    autoreset_mode : gymnasium.vector.AutoresetMode
        ``NEXT_STEP`` (Gymnasium's default: the step after an episode's end resets that
        copy, ignores its action and returns reward 0) or ``SAME_STEP`` (the copy resets
        at once; its last observation and info in ``infos["final_obs"]`` and
        ``infos["final_info"]``). Copy ``i`` equals ``SingleAgentEnv`` ``i`` of a
        ``SyncVectorEnv`` in the same mode, seeded alike (``reset(seed=s)`` seeds copy
        ``i`` with ``s + i``), bit for bit (``tests/test_vector.py``).
    """

    def __init__(
        self,
        num_envs: int,
        learner: str = "evader_0",
        opponents: str | Mapping[str, str] = "WavePursuer",
        opponent_kwargs: Mapping[str, Any] | None = None,
        threads: int | None = None,
        autoreset_mode: gymnasium.vector.AutoresetMode = gymnasium.vector.AutoresetMode.NEXT_STEP,
        **cfg: Any,
    ) -> None:
        modes = (gymnasium.vector.AutoresetMode.NEXT_STEP, gymnasium.vector.AutoresetMode.SAME_STEP)
        if autoreset_mode not in modes:
            raise ValueError(f"autoreset_mode must be one of {modes}, got {autoreset_mode!r}")
        self.copies = c = BatchedCopies(
            num_envs, learner, opponents, opponent_kwargs, threads, **cfg
        )
        self.num_envs = c.num_envs
        self.single_observation_space = c.observation_space
        self.single_action_space = c.action_space
        self.observation_space = gymnasium.vector.utils.batch_space(c.observation_space, c.num_envs)
        self.action_space = gymnasium.vector.utils.batch_space(c.action_space, c.num_envs)
        self.metadata = {"autoreset_mode": autoreset_mode}
        self.autoreset_mode = autoreset_mode
        self.render_mode = None
        self._autoreset = np.zeros(c.num_envs, dtype=bool)

    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict | None = None):
        if options:
            raise ValueError(f"reset options are not supported by the batched env, got {options}")
        n = self.num_envs
        seeds = (
            [None] * n
            if seed is None
            else [seed + i for i in range(n)]
            if isinstance(seed, int)
            else list(seed)
        )
        if len(seeds) != n:
            raise ValueError(f"seed must be an int or a list of {n} seeds, got {len(seeds)}")
        infos: dict[str, Any] = {}
        for e in range(n):
            infos = self._add_info(infos, self.copies.reset_copy(e, seeds[e]), e)
        self._autoreset[:] = False
        return self.copies.observe()[:, self.copies.li].copy(), infos

    def step(self, actions: np.ndarray):
        c = self.copies
        infos: dict[str, Any] = {}
        if self.autoreset_mode == gymnasium.vector.AutoresetMode.NEXT_STEP:
            again = self._autoreset.copy()
            rewards, terminated, truncated, per = c.step(actions, run=~again)
            for e in np.flatnonzero(again):
                per[e] = c.reset_copy(e, None)
            obs = c.observe()[:, c.li].copy()
            for e in range(self.num_envs):
                infos = self._add_info(infos, per[e], e)
        else:
            rewards, terminated, truncated, per = c.step(actions)
            obs = c.observe()[:, c.li].copy()
            done = terminated | truncated
            for e in range(self.num_envs):
                if done[e]:
                    infos = self._add_info(infos, {"final_obs": obs[e], "final_info": per[e]}, e)
                    per[e] = c.reset_copy(e, None)
                infos = self._add_info(infos, per[e], e)
            if done.any():
                obs = c.observe()[:, c.li].copy()
        self._autoreset = terminated | truncated
        return obs, rewards, terminated, truncated, infos
