"""Gymnasium single-agent envs: one learner, every other agent driven by a policy.

Registered on import of :mod:`pursuit_env` (ids already registered are skipped):

=============================  =========  ==================================
id                             learner    opponents
=============================  =========  ==================================
``PursuitEnv/Evade-v0``        evader_0   :class:`agents.WavePursuer`
``PursuitEnv/EvadeHarmonic-v0``  evader_0   :class:`agents.HarmonicPursuer`
``PursuitEnv/Pursue-v0``       pursuer_0  :class:`agents.HarmonicEvader`
=============================  =========  ==================================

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

from .env import PursuitEvasionEnv
from .rollout import policy_rng

__all__ = ["GYM_IDS", "SingleAgentEnv"]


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
            A policy name from :data:`agents.POLICIES` (one instance per other agent), a
            single policy instance (one other agent only), or a mapping agent id -> name or
            instance.
        opponent_kwargs : dict
            Parameters for policies given by name.
        **cfg
            Configuration keys of the multi-agent env.

    Version History
        * v0: initial release.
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
        import agents

        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.penv = PursuitEvasionEnv(render_mode=render_mode, **cfg)
        if learner not in self.penv.possible_agents:
            raise ValueError(
                f"learner {learner!r} is not an agent; agents: {self.penv.possible_agents}"
            )
        self.learner = learner
        others = [a for a in self.penv.possible_agents if a != learner]
        kwargs = dict(opponent_kwargs or {})
        if isinstance(opponents, Mapping):
            missing = [a for a in others if a not in opponents]
            if missing:
                raise ValueError(f"opponents has no policy for {missing}")
            self.policies = {
                a: agents.make_policy(opponents[a], **kwargs)
                if isinstance(opponents[a], str)
                else agents.make_policy(opponents[a])
                for a in others
            }
        elif isinstance(opponents, str):
            self.policies = {a: agents.make_policy(opponents, **kwargs) for a in others}
        else:
            if len(others) != 1:
                raise ValueError(
                    "a single policy instance can drive one other agent; give a name or a mapping"
                )
            self.policies = {others[0]: agents.make_policy(opponents)}
        self.observation_space = self.penv.observation_space(learner)
        self.action_space = self.penv.action_space(learner)
        self._obs: dict[str, np.ndarray] = {}
        self._last_obs: np.ndarray | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        # Seed s is the episode that run_episode(env, policies, seed=s) plays: the same env
        # seed and the same per-agent policy streams. Unseeded resets continue the sequence.
        env_seed = seed if seed is not None else int(self.np_random.integers(2**31 - 1))
        self._obs, infos = self.penv.reset(seed=env_seed, options=options)
        for k, aid in enumerate(self.penv.possible_agents):
            if aid in self.policies:
                self.policies[aid].reset(self.penv, aid, rng=policy_rng(env_seed, k))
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

    def view(self):
        """The multi-agent env's snapshot of the true state."""
        return self.penv.view()

    @property
    def workspace(self):
        return self.penv.workspace


#: Gymnasium ids registered on import, with their default keywords.
GYM_IDS: dict[str, dict[str, Any]] = {
    "PursuitEnv/Evade-v0": {"learner": "evader_0", "opponents": "WavePursuer"},
    "PursuitEnv/EvadeHarmonic-v0": {"learner": "evader_0", "opponents": "HarmonicPursuer"},
    "PursuitEnv/Pursue-v0": {"learner": "pursuer_0", "opponents": "HarmonicEvader"},
}


def register_gym_ids() -> None:
    """Register :data:`GYM_IDS` with Gymnasium, skipping ids already there."""
    for env_id, kwargs in GYM_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                env_id, entry_point="pursuit_env.single_agent:SingleAgentEnv", kwargs=kwargs
            )
