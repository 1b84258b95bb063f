"""A parallel env in which scripted policies play some agents: :class:`ScriptedTeamEnv`.

RLlib trains one RLModule per team (:mod:`agents.rllib`); a team may instead be played by a
scripted policy of this package, which reads the true state through ``env.view()`` (an
RLModule, acting on observation batches, does not have it). This env plays those agents
inside ``step``, so RLlib sees only the learning agents. It needs no Ray.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from pursuit_env.sim import SimView

from .opponents import EpisodeSeeds, Opponents

__all__ = ["ScriptedTeamEnv"]


class ScriptedTeamEnv(ParallelEnv):
    """A parallel pursuit env in which scripted policies play some agents inside ``step``.

    The other agents (the learners) act from outside as in the wrapped env; the scripted
    ones vanish from ``possible_agents``, ``agents``, observations, rewards and infos.
    With nothing scripted it passes everything through.

    Parameters
    ----------
    env : PursuitEvasionEnv
        A ``pursuit_evasion_v0.parallel_env``.
    scripted : mapping
        Agent id -> policy (a name or spec string of :data:`agents.POLICIES`, e.g.
        ``"WavePursuer"`` or ``"LinearTarget:speed=0.4"``, or a :class:`~agents.Policy`).

    Notes
    -----
    Seeding follows :class:`agents.envs.SingleAgentEnv` (both through
    :class:`agents.envs.opponents.Opponents`): ``reset(seed=s)`` plays the episode
    :func:`pursuit_env.rollout.run_episode` plays with seed ``s`` (the same env seed, the
    same per-agent policy streams); unseeded resets draw the next episode seed from a
    generator seeded by the last seeded reset.
    """

    metadata = {"name": "pursuit_evasion_v0_scripted", "is_parallelizable": True}

    def __init__(self, env: Any, scripted: Mapping[str, Any] | None = None) -> None:
        self.env = env
        scripted = dict(scripted or {})
        unknown = [a for a in scripted if a not in env.possible_agents]
        if unknown:
            raise ValueError(f"scripted agent(s) {unknown} not in {env.possible_agents}")
        self._opponents = Opponents(env.possible_agents, list(scripted), scripted, what="scripted")
        self.scripted = self._opponents.policies()
        self.possible_agents = [a for a in env.possible_agents if a not in self.scripted]
        if not self.possible_agents:
            raise ValueError("every agent is scripted: nothing is left for RLlib to play")
        self.agents: list[str] = []
        self.render_mode = getattr(env, "render_mode", None)
        self._obs: dict[str, np.ndarray] = {}
        self._seeds = EpisodeSeeds()

    def observation_space(self, agent: str) -> spaces.Space:
        return self.env.observation_space(agent)

    def action_space(self, agent: str) -> spaces.Space:
        return self.env.action_space(agent)

    def _mine(self, d: Mapping[str, Any]) -> dict[str, Any]:
        return {a: v for a, v in d.items() if a not in self.scripted}

    def reset(self, seed: int | None = None, options: dict | None = None):
        env_seed = self._seeds.next(seed)
        self._obs, infos = self.env.reset(seed=env_seed, options=options)
        self._opponents.reset(self.env, self.scripted, env_seed)
        self.agents = [a for a in self.env.agents if a not in self.scripted]
        return self._mine(self._obs), self._mine(infos)

    def step(self, actions: Mapping[str, Any]):
        full = dict(actions)
        for aid, pol in self.scripted.items():
            if aid in self.env.agents:
                full[aid] = pol.act(self._obs[aid])
        obs, rewards, terms, truncs, infos = self.env.step(full)
        self._obs = obs
        self.agents = [a for a in self.env.agents if a not in self.scripted]
        return (
            self._mine(obs),
            self._mine(rewards),
            self._mine(terms),
            self._mine(truncs),
            self._mine(infos),
        )

    def view(self) -> SimView:
        """The wrapped env's snapshot of the true state."""
        return self.env.view()

    def state(self) -> np.ndarray:
        return self.env.state()

    def render(self):
        return self.env.render()

    def close(self) -> None:
        self.env.close()

    @property
    def unwrapped(self) -> Any:
        return self.env
