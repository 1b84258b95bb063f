"""Groups of batched copies, each on its own map and against its own opponents, as one
stable-baselines3 ``VecEnv``: :class:`GroupedPursuitEnv`.

A :class:`~agents.envs.BatchedPursuitEnv` steps ``B`` copies on one map against one set of
opponents, which is fast but teaches one layout. This env holds ``groups`` of them
(:class:`~agents.envs.batched.LearnerCopies`, ``copies`` each) and concatenates them:

* **maps** (``map_seeds``): each group plays one layout of a pool of seeds of a seeded
  preset. The pool is shuffled once by ``layout_seed``; group ``g`` starts on the ``g``-th
  layout of that order, and every ``rotate_every`` vector steps one group (round robin)
  moves to the next layout not yet played in the cycle, so a long run visits the whole
  pool. The moved group's running episodes end there as truncations
  (``TimeLimit.truncated``, with the ``terminal_observation``, as a time limit would),
  and its copies start new ones with seeds drawn from ``layout_seed``'s generator.
* **opponents** (a list): group ``g`` plays ``opponents[g % len(opponents)]``, so a mixture
  of scripted and learned opponents (a league, fictitious play) is one env.

Within a group everything is the batched env's: its copies are bit-identical to
``SingleAgentEnv``s on that layout (``tests/agents/test_envs_grouped.py``). The groups are
stepped one after another in this process; each group's map, factorisations and fields
are its own, so memory grows with ``groups``.

Example
-------
>>> from agents.envs.grouped import GroupedPursuitEnv
>>> venv = GroupedPursuitEnv(4, 8, opponents=["WavePursuer", "HarmonicPursuer"],
...                          map="cluttered", map_seeds=range(100, 164), rotate_every=2048)
>>> venv.num_envs                                                      # doctest: +SKIP
32
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from pursuit_env._validate import positive_int
from pursuit_env.config import check_map_seeds

from .batched import LearnerCopies
from .sb3 import BatchedPursuitEnv, step_copies

__all__ = ["GroupedPursuitEnv"]


def _as_list(value: Any, what: str) -> list[Any]:
    if isinstance(value, (str, Mapping)) or not isinstance(value, Iterable):
        return [value]
    items = list(value)
    if not items:
        raise ValueError(f"{what} must not be an empty list")
    return items


class GroupedPursuitEnv(BatchedPursuitEnv):
    """``groups`` x ``copies`` single-agent envs: groups on their own layouts and opponents.

    Parameters
    ----------
    groups : int
        Groups of batched copies (>= 1).
    copies : int
        Copies per group (>= 1); ``num_envs = groups * copies``, env ``g * copies + j``
        being copy ``j`` of group ``g``.
    learner : str
        The learning agent's id.
    opponents : str, Policy, mapping, or a list of them
        The opponents of each group as for :class:`~agents.envs.batched.LearnerCopies`;
        a list gives group ``g`` entry ``g % len(list)``.
    opponent_kwargs : mapping or list of mappings, optional
        Their parameters (a list: aligned with ``opponents``).
    map_seeds : sequence of int, optional
        The pool of layout seeds (``cfg["map"]`` must be a seeded preset, as for the env's
        own ``map_seeds`` key); None: every group plays ``cfg``'s map.
    rotate_every : int
        Vector steps between two moves of a group to the next layout (0: never). Needs
        ``map_seeds``.
    layout_seed : int
        Seeds the pool's order and the seeds of episodes begun by a move.
    threads, batch_opponents, **cfg
        As for :class:`~agents.envs.BatchedPursuitEnv`.

    Attributes
    ----------
    group_map_seeds : list of int or None
        The layout each group plays now.
    """

    def __init__(
        self,
        groups: int,
        copies: int,
        learner: str = "evader_0",
        opponents: Any = "WavePursuer",
        opponent_kwargs: Mapping[str, Any] | Sequence[Mapping[str, Any]] | None = None,
        *,
        map_seeds: Sequence[int] | None = None,
        rotate_every: int = 0,
        layout_seed: int = 0,
        threads: int | None = None,
        batch_opponents: bool = True,
        **cfg: Any,
    ) -> None:
        self.groups, self.copies_per_group = (
            positive_int("groups", groups),
            positive_int("copies", copies),
        )
        if not isinstance(rotate_every, int | np.integer) or rotate_every < 0:
            raise ValueError(f"rotate_every must be an integer >= 0, got {rotate_every!r}")
        if rotate_every and map_seeds is None:
            raise ValueError("rotate_every moves groups between layouts and needs map_seeds")
        if cfg.get("map_seeds") is not None:
            raise ValueError("give the layout pool as GroupedPursuitEnv(map_seeds=...)")
        self.rotate_every = int(rotate_every)
        self._opp = _as_list(opponents, "opponents")
        kws = [None] if opponent_kwargs is None else _as_list(opponent_kwargs, "opponent_kwargs")
        if len(kws) not in (1, len(self._opp)):
            raise ValueError(
                f"opponent_kwargs: give one mapping or one per opponent ({len(self._opp)}), "
                f"got {len(kws)}"
            )
        self._opp_kw = kws * len(self._opp) if len(kws) == 1 else kws
        self._rng = np.random.default_rng(layout_seed)
        if map_seeds is not None:
            pool = check_map_seeds(
                map_seeds, cfg.get("map", "cluttered"), cfg.get("map_options", {})
            )
            self._order = [int(s) for s in self._rng.permutation(np.asarray(pool))]
        else:
            self._order = []
        self._next_layout = 0
        self._next_group = 0
        self._steps = 0
        self._learner, self._threads, self._batch = learner, threads, batch_opponents
        self._cfg = cfg
        self.group_map_seeds: list[int | None] = [None] * self.groups
        self.parts = [self._build(g) for g in range(self.groups)]
        first = self.parts[0]
        self.learner, self.threads = first.learner, first.threads
        self.opponents = [p.opponents for p in self.parts]
        self.sim = None  # one per group: self.parts[g].sim
        self._actions = None
        self.render_mode = None
        n = self.groups * self.copies_per_group
        super(BatchedPursuitEnv, self).__init__(n, first.observation_space, first.action_space)

    # ------------------------------------------------------------------ the groups

    def _build(self, g: int) -> LearnerCopies:
        cfg = dict(self._cfg)
        if self._order:
            layout = self._order[self._next_layout % len(self._order)]
            self._next_layout += 1
            cfg["map_options"] = {**cfg.get("map_options", {}), "seed": layout}
            self.group_map_seeds[g] = layout
        k = g % len(self._opp)
        return LearnerCopies(
            self.copies_per_group, self._learner, self._opp[k], self._opp_kw[k],
            self._threads, self._batch, **cfg,
        )  # fmt: skip

    def _slice(self, g: int) -> slice:
        c = self.copies_per_group
        return slice(g * c, (g + 1) * c)

    def _observe(self) -> np.ndarray:
        return np.concatenate([p.observe() for p in self.parts])

    # ------------------------------------------------------------------ VecEnv

    def reset(self) -> np.ndarray:
        c = self.copies_per_group
        for g, part in enumerate(self.parts):
            for j in range(c):
                e = g * c + j
                self.reset_infos[e] = part.reset_copy(j, self._seeds[e])
                self.reset_infos[e]["map_seed"] = self.group_map_seeds[g]
        self._reset_seeds()
        self._reset_options()
        return self._observe()

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        a, self._actions = np.asarray(self._actions), None
        c, n = self.copies_per_group, self.num_envs
        rewards = np.zeros(n, dtype=np.float32)
        dones = np.zeros(n, dtype=bool)
        infos: list[dict[str, Any]] = [{}] * n
        obs = np.empty((n, *self.observation_space.shape), dtype=np.float32)
        for g, part in enumerate(self.parts):
            s = self._slice(g)
            o, r, done, inf = step_copies(part, a[s], self.reset_infos, first=g * c)
            for info in inf:
                info["map_seed"] = self.group_map_seeds[g]
            rewards[s], dones[s], obs[s], infos[s] = r, done, o, inf
        self._steps += 1
        if self.rotate_every and self._steps % self.rotate_every == 0:
            self._rotate(obs, dones, infos)
        return obs, rewards, dones, infos

    def _rotate(self, obs: np.ndarray, dones: np.ndarray, infos: list[dict[str, Any]]) -> None:
        """Move the next group to the next layout: its running episodes end as truncations."""
        g = self._next_group
        self._next_group = (g + 1) % self.groups
        s = self._slice(g)
        c = self.copies_per_group
        for j in range(c):
            e = g * c + j
            if not dones[e]:
                infos[e]["terminal_observation"] = obs[e].copy()
                infos[e]["TimeLimit.truncated"] = True
                dones[e] = True
        part = self.parts[g] = self._build(g)
        self.opponents[g] = part.opponents
        seeds = self._rng.integers(2**31 - 1, size=c)
        for j in range(c):
            self.reset_infos[g * c + j] = part.reset_copy(j, int(seeds[j]))
            self.reset_infos[g * c + j]["map_seed"] = self.group_map_seeds[g]
        obs[s] = part.observe()
