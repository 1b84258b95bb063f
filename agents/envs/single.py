"""Gymnasium single-agent envs: one learner, every other agent driven by a policy.

Registered on import of :mod:`pursuit_env` by string entry points
(:data:`pursuit_env.registration.GYM_IDS`; ids already registered are skipped), so
registering loads neither this module nor :mod:`agents`:

=================================  =========  ==================================
id                                 learner    opponents
=================================  =========  ==================================
``PursuitEnv/Evade-v0``            evader_0   :class:`agents.WavePursuer`
``PursuitEnv/EvadeHarmonic-v0``    evader_0   :class:`agents.HarmonicPursuer`
``PursuitEnv/Pursue-v0``           pursuer_0  :class:`agents.HarmonicEvader`
=================================  =========  ==================================

``gymnasium.make("pursuit_env:PursuitEnv/Evade-v0", map="maze")`` passes keywords on:
the env's configuration keys, ``opponents`` and ``opponent_kwargs``. ``reset(seed=s)``
plays the episode that ``pursuit_env.rollout.run_episode(..., seed=s)`` plays with the
same policies, so training seeds and benchmark seeds mean the same thing.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np

from pursuit_env.env import PursuitEvasionEnv
from pursuit_env.sim import SimView
from pursuit_env.workspace import Workspace

from .opponents import Opponents, episode_seed

__all__ = ["SingleAgentEnv"]


class SingleAgentEnv(gymnasium.Env):
    """One agent of ``pursuit_evasion_v0`` learns; policies from :mod:`agents` play the rest.

    Action Space
        ``Box(-1, 1, (2,), float32)``: the learner's desired velocity as a fraction of its
        top speed (as in the multi-agent env).

    Observation Space
        The learner's observation of the multi-agent env (see
        :mod:`pursuit_env.observations`), ``Box(-1, 1, (6 + 5 N + K,), float32)``.

    Rewards
        The learner's reward in the multi-agent env (zero-sum by default).

    Episode End
        Terminated when the learner terminates there (an evader captured, or a pursuer
        whose evaders are all captured); truncated at ``max_cycles``. No TimeLimit
        wrapper is needed.

    Arguments
        learner : str
            The learning agent's id, e.g. ``"evader_0"``.
        opponents : str, Policy or mapping
            A policy name or spec from :data:`agents.POLICIES` (one instance per other
            agent), a single policy instance (one other agent only), or a mapping agent
            id -> name, spec or instance (see :class:`agents.envs.opponents.Opponents`).
        opponent_kwargs : dict
            Parameters for policies given by name.
        **cfg
            Configuration keys of the multi-agent env.

    Version History
        * v0: initial release (``pursuit_env.single_agent`` before 0.4.0).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        learner: str = "evader_0",
        opponents: Any = "WavePursuer",
        opponent_kwargs: Mapping[str, Any] | None = None,
        render_mode: str | None = None,
        **cfg: Any,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.penv = PursuitEvasionEnv(render_mode=render_mode, **cfg)
        agents = self.penv.possible_agents
        if learner not in agents:
            raise ValueError(f"learner {learner!r} is not an agent; agents: {agents}")
        self.learner = learner
        others = [a for a in agents if a != learner]
        self.opponents = Opponents(agents, others, opponents, opponent_kwargs)
        self.policies = self.opponents.policies()
        self.observation_space = self.penv.observation_space(learner)
        self.action_space = self.penv.action_space(learner)
        self._obs: dict[str, np.ndarray] = {}
        self._last_obs: np.ndarray | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        # Seed s is the episode that run_episode(env, policies, seed=s) plays: the same env
        # seed and the same per-agent policy streams. Unseeded resets continue the sequence.
        env_seed = episode_seed(seed, self.np_random)
        self._obs, infos = self.penv.reset(seed=env_seed, options=options)
        self.opponents.reset(self.penv, self.policies, env_seed)
        self._last_obs = self._obs[self.learner]
        return self._last_obs, infos[self.learner]

    def step(self, action: np.ndarray):
        if self.learner not in self.penv.agents:
            raise RuntimeError("the learner's episode has ended: call reset()")
        actions = {
            a: self.policies[a].act(self._obs[a]) for a in self.penv.agents if a != self.learner
        }
        actions[self.learner] = action
        obs, rewards, terms, truncs, infos = self.penv.step(actions)
        self._obs = obs
        self._last_obs = obs[self.learner]
        return (
            self._last_obs,
            float(rewards[self.learner]),
            bool(terms[self.learner]),
            bool(truncs[self.learner]),
            infos[self.learner],
        )

    def render(self):
        return self.penv.render() if self.render_mode is not None else None

    def close(self) -> None:
        self.penv.close()

    def view(self) -> SimView:
        """The multi-agent env's snapshot of the true state."""
        return self.penv.view()

    @property
    def workspace(self) -> Workspace:
        return self.penv.workspace
