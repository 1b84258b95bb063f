"""A batch of single-agent envs on one map, stepped together: one learner and its scripted
opponents in ``B`` copies (:class:`LearnerCopies`), and that batch as a Gymnasium
``VectorEnv`` (:class:`BatchedPursuitVectorEnv`; the stable-baselines3 ``VecEnv`` over the
same copies is :class:`agents.envs.sb3.BatchedPursuitEnv`).

The copies live in :class:`pursuit_env.batch.BatchedCopies`, which steps every agent of
every copy in one compiled call and builds every observation in another. The opponents
play through their batch hook (:meth:`agents.base.Policy.batch_player`): the wave and
diffusion pursuers advance the fields of all copies in one call of the substep kernel
(Dirichlet walls; BVP-2 pins each copy's own start, a different stencil per copy); the
harmonic pursuer, the harmonic and random evaders and the passive targets play through
one player for all copies (quasi-stationary fields re-solved per copy, distance tests and
constant motions as arrays). Every other policy runs as one object per copy, bound to that
copy's state, with the same results and no batch speed-up, and the env says so once, in
one log line of the ``agents.envs.batched`` logger: a warning when the policy is a
:class:`~agents.LearnedPolicy` (one forward pass per copy and step: a pass over all
copies rounds differently in torch, so it would not be bit-identical), info otherwise.

The single env is the same code with one copy, so copy ``i`` of a batch seeded ``s``
plays exactly the episodes of :class:`~agents.envs.SingleAgentEnv` seeded ``s + i``
(``tests/agents/test_envs_batched.py`` checks observations, rewards, dones and infos for
equality, not closeness).

``observe_field=True`` is supported: the field features of every copy are solved in turn
(:class:`pursuit_env.observations.FieldFeatures`), the same numbers as the single env's.
Not supported here (use one ``SingleAgentEnv`` per copy): rendering and ``map_seeds``
(refused with a ``ValueError`` naming the key).

Example
-------
>>> from agents.envs import BatchedPursuitVectorEnv
>>> envs = BatchedPursuitVectorEnv(8, learner="evader_0", opponents="WavePursuer", map="open")
>>> obs, infos = envs.reset(seed=0)
>>> obs.shape
(8, 24)
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium
import numpy as np

from pursuit_env._validate import positive_int
from pursuit_env.batch import BatchedCopies
from pursuit_env.step import check_actions

from ..base import CopyPlayer
from .opponents import EpisodeSeeds, Opponents, PerCopy

__all__ = ["BatchedPursuitVectorEnv", "LearnerCopies"]


class LearnerCopies:
    """``num_envs`` single-agent envs on one map: a learner and scripted opponents in every
    copy of :class:`pursuit_env.batch.BatchedCopies`, with no vector-env API. What
    :class:`~agents.envs.sb3.BatchedPursuitEnv` (stable-baselines3) and
    :class:`BatchedPursuitVectorEnv` (Gymnasium) share.

    Parameters
    ----------
    num_envs : int
        Copies ``B``.
    learner : str
        The learning agent's id.
    opponents : str, Policy or mapping
        The policies of the other agents, as for :class:`~agents.envs.SingleAgentEnv`
        (:class:`~agents.envs.opponents.Opponents`). An instance is a template: its batch
        hook reads its parameters, or each copy plays a deep copy of it.
    opponent_kwargs : mapping, optional
        Their parameters.
    threads : int, optional
        Threads for the batched fields' substeps (default: the CPUs this process may use);
        results do not depend on it.
    batch_opponents : bool
        Play each opponent through its batch hook where it has one (default); False plays
        every opponent as one policy object per copy (the same results, slower: for
        measuring the hooks and for debugging one).
    **cfg
        The env's configuration keys.
    """

    def __init__(
        self,
        num_envs: int,
        learner: str = "evader_0",
        opponents: Any = "WavePursuer",
        opponent_kwargs: Mapping[str, Any] | None = None,
        threads: int | None = None,
        batch_opponents: bool = True,
        **cfg: Any,
    ) -> None:
        self.core = core = BatchedCopies(num_envs, **cfg)
        if threads is None:
            threads = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
        self.threads = positive_int("threads", threads)
        self.num_envs, self.sim = core.num_envs, core.sim
        self.possible_agents = core.possible_agents
        if learner not in self.possible_agents:
            raise ValueError(f"learner {learner!r} is not an agent; agents: {self.possible_agents}")
        self.learner = learner
        self.learner_row = self.possible_agents.index(learner)
        others = [a for a in self.possible_agents if a != learner]
        self._opponents = Opponents(self.possible_agents, others, opponents, opponent_kwargs)
        if not isinstance(batch_opponents, bool):
            raise ValueError(f"batch_opponents must be True or False, got {batch_opponents!r}")
        self.opponents: dict[str, CopyPlayer] = self._opponents.players(
            self.sim, self.threads, batched=batch_opponents
        )
        self._rows = [(self.possible_agents.index(a), p) for a, p in self.opponents.items()]
        _say_per_copy(self.opponents)
        self._seeds = [EpisodeSeeds() for _ in range(self.num_envs)]
        self._every = np.ones(self.num_envs, dtype=bool)  # run: every copy (never written)
        self.observation_space = core.observation_space
        self.action_space = core.action_space

    def reset_copy(self, e: int, seed: int | None) -> dict[str, Any]:
        """Start copy ``e``'s next episode as ``SingleAgentEnv.reset(seed=seed)`` does (the
        episode's env seed is ``seed``, or the copy's generator's next draw); returns the
        learner's info. Call :meth:`observe` after the resets."""
        env_seed = self._seeds[e].next(seed)
        self.core.reset_copy(e, env_seed)
        self._opponents.reset_copy(self.opponents, e, env_seed)
        return self.core.infos([e], agents=(self.learner_row,))[0][0]

    def observe(self) -> np.ndarray:
        """The learner's observation in every copy ``(B, obs)`` float32 (a new array)."""
        return self.core.observe()[:, self.learner_row].copy()

    def step(self, actions: np.ndarray, run: np.ndarray | None = None):
        """One step of the copies with ``run`` (default all), the learner playing
        ``actions`` ``(B, 2)``: ``(rewards, terminated, truncated, infos)``, with zeros,
        False and the current infos for the others. Call :meth:`observe` after."""
        core, learner = self.core, self.learner_row
        B = self.num_envs
        a = check_actions("actions", actions, (B, 2))
        run = self._every if run is None else np.asarray(run, dtype=bool)
        live = core.live(run)
        u = np.zeros((B, len(self.possible_agents), 2))
        for i, player in self._rows:
            u[:, i] = player.act(core.obs[:, i], live[:, i])
        u[:, learner] = a
        rewards, terminated, truncated, after = core.step(u, run, live)
        infos = [row[0] for row in core.infos(agents=(learner,), after=after)]
        return rewards[:, learner].copy(), terminated[:, learner].copy(), truncated, infos


#: Where the batched envs say which opponents run one policy object per copy.
log = logging.getLogger("agents.envs.batched")


def _say_per_copy(players: Mapping[str, CopyPlayer]) -> None:
    """One log line naming the opponents that play one policy object per copy: a warning
    when one is learned (a model's forward pass per copy and step), else info."""
    per_copy = {a: p.policies[0] for a, p in players.items() if isinstance(p, PerCopy)}
    if not per_copy:
        return
    names = ", ".join(f"{a}: {pol!r}" for a, pol in per_copy.items())
    learned = [a for a, pol in per_copy.items() if type(pol).__name__ == "LearnedPolicy"]
    if learned:
        log.warning(
            "the batched env plays %s one policy object per copy (%s): a learned opponent "
            "runs one forward pass per copy and step, since a pass over all copies rounds "
            "differently and would not be bit-identical to SingleAgentEnv",
            ", ".join(learned),
            names,
        )
    else:
        log.info("the batched env plays one policy object per copy for %s (no batch hook)", names)


class BatchedPursuitVectorEnv(gymnasium.vector.VectorEnv):
    """``num_envs`` copies of :class:`~agents.envs.SingleAgentEnv` on one map, as one
    Gymnasium ``VectorEnv``: the copies and step of :class:`LearnerCopies`, Gymnasium's API
    and autoreset.

    Parameters
    ----------
    num_envs, learner, opponents, opponent_kwargs, threads, batch_opponents, **cfg
        As for :class:`LearnerCopies`.
    autoreset_mode : gymnasium.vector.AutoresetMode
        ``NEXT_STEP`` (Gymnasium's default: the step after an episode's end resets that
        copy, ignores its action and returns reward 0) or ``SAME_STEP`` (the copy resets
        at once; its last observation and info in ``infos["final_obs"]`` and
        ``infos["final_info"]``). Copy ``i`` equals ``SingleAgentEnv`` ``i`` of a
        ``SyncVectorEnv`` in the same mode, seeded alike (``reset(seed=s)`` seeds copy
        ``i`` with ``s + i``), bit for bit.
    """

    def __init__(
        self,
        num_envs: int,
        learner: str = "evader_0",
        opponents: Any = "WavePursuer",
        opponent_kwargs: Mapping[str, Any] | None = None,
        threads: int | None = None,
        autoreset_mode: gymnasium.vector.AutoresetMode = gymnasium.vector.AutoresetMode.NEXT_STEP,
        batch_opponents: bool = True,
        **cfg: Any,
    ) -> None:
        modes = (gymnasium.vector.AutoresetMode.NEXT_STEP, gymnasium.vector.AutoresetMode.SAME_STEP)
        if autoreset_mode not in modes:
            raise ValueError(f"autoreset_mode must be one of {modes}, got {autoreset_mode!r}")
        self.copies = c = LearnerCopies(
            num_envs, learner, opponents, opponent_kwargs, threads, batch_opponents, **cfg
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
        return self.copies.observe(), infos

    def step(self, actions: np.ndarray):
        c = self.copies
        infos: dict[str, Any] = {}
        if self.autoreset_mode == gymnasium.vector.AutoresetMode.NEXT_STEP:
            again = self._autoreset.copy()
            rewards, terminated, truncated, per = c.step(actions, run=~again)
            for e in np.flatnonzero(again):
                per[e] = c.reset_copy(e, None)
            obs = c.observe()
            for e in range(self.num_envs):
                infos = self._add_info(infos, per[e], e)
        else:
            rewards, terminated, truncated, per = c.step(actions)
            obs = c.observe()
            done = terminated | truncated
            for e in range(self.num_envs):
                if done[e]:
                    infos = self._add_info(infos, {"final_obs": obs[e], "final_info": per[e]}, e)
                    per[e] = c.reset_copy(e, None)
                infos = self._add_info(infos, per[e], e)
            if done.any():
                obs = c.observe()
        self._autoreset = terminated | truncated
        return obs, rewards, terminated, truncated, infos
