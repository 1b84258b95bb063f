"""The scripted agents of an env, resolved and seeded in one place.

Every env of :mod:`agents.envs` plays some agents itself: :class:`~agents.envs.SingleAgentEnv`
and the batched envs all but the learner, :class:`~agents.envs.ScriptedTeamEnv` the ones it
is given. :class:`Opponents` turns what the user wrote into policies and seeds them:

* resolution: a name or spec (``"WavePursuer"``, ``"WavePursuer:ode=paper"``, with
  ``opponent_kwargs`` for the parameters of plain names), one :class:`~agents.base.Policy`
  instance (one scripted agent), or a mapping agent id -> name, spec or instance;
* seeding: episode ``s`` of the env is episode ``s`` of
  :func:`pursuit_env.rollout.run_episode`: the same env seed, and the policy of the
  ``k``-th agent of ``possible_agents`` draws from
  :func:`pursuit_env.rollout.policy_rng` ``(s, k)`` (:meth:`Opponents.reset`,
  :meth:`Opponents.reset_copy`). An unseeded reset plays the next seed of a generator
  seeded by the last seeded reset (:class:`EpisodeSeeds`), as a Gymnasium env's
  ``np_random`` does;
* batching: in an env of copies each policy is asked for its batch hook
  (:meth:`agents.base.Policy.batch_player`); a policy without one plays as one object
  per copy (:class:`PerCopy`: new ones from a name or spec, deep copies of an instance),
  with the same results. An instance given to an env of copies is a template: it is
  never bound to an env itself.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium
import numpy as np

from pursuit_env.rollout import policy_rng
from pursuit_env.sim import PursuitSim, SimView

from ..base import CopyPlayer, Policy

__all__ = ["EpisodeSeeds", "Opponents", "PerCopy", "episode_seed"]


def episode_seed(seed: int | None, rng: np.random.Generator) -> int:
    """The env seed of an episode: ``seed``, or the next draw of ``rng`` when it is None."""
    return int(seed) if seed is not None else int(rng.integers(2**31 - 1))


class EpisodeSeeds:
    """The episode seeds of one env: ``next(s)`` is ``s`` (and reseeds the generator with
    it); ``next(None)`` the generator's next draw (an unseeded generator at first)."""

    def __init__(self) -> None:
        self.rng: np.random.Generator | None = None

    def next(self, seed: int | None) -> int:
        if seed is not None:
            self.rng, _ = gymnasium.utils.seeding.np_random(seed)
        elif self.rng is None:
            self.rng, _ = gymnasium.utils.seeding.np_random()
        return episode_seed(seed, self.rng)


class Opponents:
    """Who plays each scripted agent of an env, and their seeds.

    Parameters
    ----------
    agent_ids : sequence of str
        Every agent of the env, in ``possible_agents`` order (it sets the policy streams).
    scripted : sequence of str
        The agents the env plays itself, in the order their policies are built.
    opponents : str, Policy or mapping
        A name or spec of :data:`agents.POLICIES` for every scripted agent, one policy
        instance (when one agent is scripted), or a mapping agent id -> name, spec or
        instance covering every scripted agent and naming no other.
    kwargs : mapping, optional
        Parameters of the policies given by name (with a spec, its own parameters join
        them; a key given both ways is refused).
    what : str
        The argument's name in error messages.
    """

    def __init__(
        self,
        agent_ids: Sequence[str],
        scripted: Sequence[str],
        opponents: Any,
        kwargs: Mapping[str, Any] | None = None,
        *,
        what: str = "opponents",
    ) -> None:
        self.agent_ids = tuple(agent_ids)
        self.kwargs = dict(kwargs or {})
        self.what = what
        scripted = list(scripted)
        if isinstance(opponents, Mapping):
            unknown = [a for a in opponents if a not in scripted]
            if unknown:
                raise ValueError(
                    f"{what} names agent(s) {unknown} the env does not play; it plays {scripted}"
                )
            missing = [a for a in scripted if a not in opponents]
            if missing:
                raise ValueError(f"{what} has no policy for {missing}")
            specs = {a: opponents[a] for a in scripted}
        elif isinstance(opponents, str):
            specs = dict.fromkeys(scripted, opponents)
        elif isinstance(opponents, Policy):
            if len(scripted) != 1:
                raise ValueError(
                    "a single policy instance can drive one other agent; give a name or a mapping"
                )
            specs = {scripted[0]: opponents}
        else:
            raise TypeError(
                f"{what} must be a policy name or spec, a Policy, or a mapping agent id -> "
                f"policy; got {type(opponents).__name__}"
            )
        for a, spec in specs.items():
            if not isinstance(spec, str | Policy):
                raise TypeError(
                    f"{what}[{a!r}] must be a policy name, spec or instance, "
                    f"got {type(spec).__name__}"
                )
        self.specs: dict[str, str | Policy] = specs

    def make(self, agent_id: str, *, fresh: bool = False) -> Policy:
        """A new policy for ``agent_id`` from its name or spec; the instance given (with
        ``fresh``, a deep copy of it)."""
        import agents  # at call time: agents/__init__ imports agents.rllib, which imports us

        spec = self.specs[agent_id]
        if isinstance(spec, Policy):
            return copy.deepcopy(spec) if fresh else spec
        name, params = agents.parse_spec(spec)
        twice = sorted(set(params) & set(self.kwargs))
        if twice:
            raise ValueError(
                f"{self.what}[{agent_id!r}] = {spec!r} and opponent_kwargs both set {twice}"
            )
        return agents.make_policy(name, **self.kwargs, **params)

    def policies(self) -> dict[str, Policy]:
        """One policy per scripted agent (for an env of one copy)."""
        return {a: self.make(a) for a in self.specs}

    def players(
        self, sim: PursuitSim, threads: int = 1, batched: bool = True
    ) -> dict[str, CopyPlayer]:
        """One player per scripted agent for every copy of ``sim``: the policy's batch hook
        where it has one (and ``batched``), else :class:`PerCopy`."""
        out: dict[str, CopyPlayer] = {}
        for a in self.specs:
            player = self.make(a).batch_player(sim, a, threads=threads) if batched else None
            if player is None:
                player = PerCopy(lambda a=a: self.make(a, fresh=True), sim, a)
            out[a] = player
        return out

    def reset(self, env: Any, policies: Mapping[str, Policy], seed: int) -> None:
        """Reset each policy on ``env`` for the episode of env seed ``seed``."""
        for k, aid in enumerate(self.agent_ids):
            if aid in policies:
                policies[aid].reset(env, aid, rng=policy_rng(seed, k))

    def reset_copy(self, players: Mapping[str, CopyPlayer], e: int, seed: int) -> None:
        """Reset each player's copy ``e`` for the episode of env seed ``seed``."""
        for k, aid in enumerate(self.agent_ids):
            if aid in players:
                players[aid].reset_copy(e, policy_rng(seed, k))


class _Copy:
    """What a policy bound to copy ``e`` of a batch sees: that copy's ``view()``."""

    def __init__(self, sim: PursuitSim, e: int) -> None:
        self.sim, self.e = sim, e

    def view(self) -> SimView:
        return self.sim.view(self.e)


class PerCopy:
    """Any policy in a batch: one instance per copy, each bound to its copy (no batch speed-up).

    Parameters
    ----------
    make : callable
        A new policy per call.
    sim : PursuitSim
    agent_id : str
    """

    def __init__(self, make: Callable[[], Policy], sim: PursuitSim, agent_id: str) -> None:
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
