"""The batch of single-agent envs as a stable-baselines3 ``VecEnv``: :class:`BatchedPursuitEnv`.

The copies and their step are :class:`agents.envs.batched.LearnerCopies` (see
:mod:`agents.envs.batched` for what runs batched and what is bit for bit the same as
separate envs). Importing this module needs the ``train`` extra (stable-baselines3).

Example
-------
>>> from agents.envs import BatchedPursuitEnv
>>> venv = BatchedPursuitEnv(64, learner="evader_0", opponents="WavePursuer")  # doctest: +SKIP
>>> from stable_baselines3 import PPO                                            # doctest: +SKIP
>>> PPO("MlpPolicy", venv).learn(100_000)                                        # doctest: +SKIP
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv
except ImportError as exc:  # pragma: no cover - exercised only without the train extra
    raise ImportError(
        "agents.envs.BatchedPursuitEnv needs stable-baselines3: pip install -e '.[train]'"
    ) from exc

from .batched import LearnerCopies

__all__ = ["BatchedPursuitEnv", "step_copies"]


def step_copies(
    copies: LearnerCopies, actions: np.ndarray, reset_infos: list[dict], first: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
    """One SB3 step of ``copies``: ``(obs, rewards float32, dones, infos)``.

    SB3's semantics: ``infos[e]["TimeLimit.truncated"]`` on a truncation; a copy whose
    episode ends is reset at once, its last observation in
    ``infos[e]["terminal_observation"]`` and its reset info in ``reset_infos[first + e]``
    (the env index of copy ``e``).
    """
    rewards, terminated, truncated, infos = copies.step(actions)
    obs = copies.observe()
    dones = terminated | truncated
    for e, info in enumerate(infos):
        info["TimeLimit.truncated"] = bool(truncated[e] and not terminated[e])
    if dones.any():
        for e in np.flatnonzero(dones):
            infos[e]["terminal_observation"] = obs[e]
            reset_infos[first + e] = copies.reset_copy(e, None)
        obs = copies.observe()
    return obs, rewards.astype(np.float32), dones, infos


class BatchedPursuitEnv(VecEnv):
    """``num_envs`` copies of :class:`~agents.envs.SingleAgentEnv` on one map, as one SB3
    ``VecEnv``.

    Parameters
    ----------
    num_envs : int
        Copies ``B``.
    threads : int, optional
        Threads for the batched fields' substeps (default: the CPUs this process may use);
        results do not depend on it.
    batch_opponents : bool
        The opponents' batch hooks (default) or one policy object per copy
        (:class:`~agents.envs.batched.LearnerCopies`).
    learner, opponents, opponent_kwargs, **cfg
        As for :class:`~agents.envs.SingleAgentEnv`: the learning agent's id, the policies
        of the others (a name or spec, an instance, or a mapping agent id -> either; see
        :class:`~agents.envs.batched.LearnerCopies`), their parameters, and the env's
        configuration keys.

    Notes
    -----
    SB3 semantics: ``seed(s)`` seeds copy ``i`` with ``s + i`` at the next ``reset()``; a
    copy whose episode ends is reset at once (its last observation in
    ``infos[i]["terminal_observation"]``; ``infos[i]["TimeLimit.truncated"]`` is True on a
    truncation), and later episodes draw their seeds from the copy's own generator, as
    ``SingleAgentEnv`` does.

    Version History
        * 0.4.0: moved from ``pursuit_env.vector`` to :mod:`agents.envs`.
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
        self.copies = c = LearnerCopies(
            num_envs, learner, opponents, opponent_kwargs, threads, batch_opponents, **cfg
        )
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
        return c.observe()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        a, self._actions = self._actions, None
        return step_copies(self.copies, a, self.reset_infos)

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
