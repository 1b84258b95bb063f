"""Envs that embed scripted opponents: one learner (or one team) acts, policies of
:mod:`agents` play the other agents inside the env.

=======================================  ===================================================
:class:`SingleAgentEnv`                  Gymnasium ``Env``: one learner, the others scripted
                                         (the ids ``PursuitEnv/Evade-v0``, ...)
:class:`BatchedPursuitVectorEnv`         Gymnasium ``VectorEnv``: ``B`` copies of it on one
                                         map, stepped together
:class:`BatchedPursuitEnv`               the same copies as a stable-baselines3 ``VecEnv``
                                         (needs the ``train`` extra)
:class:`GroupedPursuitEnv`               groups of such copies, each on its own layout
                                         and opponents, as one SB3 ``VecEnv`` (``train``)
:class:`ScriptedTeamEnv`                 PettingZoo ``ParallelEnv``: some agents scripted
                                         (RLlib's env, :func:`agents.rllib.make_rllib_env`)
=======================================  ===================================================

Why they live in :mod:`agents`, not in :mod:`pursuit_env`: their Gymnasium ids and their
documented API take opponents by name (``opponents="WavePursuer"``,
``"LinearTarget:speed=0.4"``), and names are resolved by :mod:`agents`; an env in
``pursuit_env`` could not resolve them without importing ``agents``, and dependencies point
one way, ``agents -> pursuit_env``. What is policy-free stays there: the simulator
(:mod:`pursuit_env.sim`), one env step's checks, rewards and infos (:mod:`pursuit_env.step`),
and the batch of copies these envs step (:class:`pursuit_env.batch.BatchedCopies`).

Modules, by concern:

* :mod:`~agents.envs.opponents`: the one place where scripted opponents are resolved
  (names, specs, instances, mappings) and seeded (:func:`pursuit_env.rollout.policy_rng`),
  and where an env of copies asks each policy for its batch hook;
* :mod:`~agents.envs.single`: :class:`SingleAgentEnv`;
* :mod:`~agents.envs.batched`: the learner and its opponents in ``B`` copies
  (:class:`~agents.envs.batched.LearnerCopies`) and :class:`BatchedPursuitVectorEnv`;
* :mod:`~agents.envs.sb3`: :class:`BatchedPursuitEnv`;
* :mod:`~agents.envs.grouped`: :class:`GroupedPursuitEnv` (training across maps and
  opponent mixtures at the batched env's speed);
* :mod:`~agents.envs.scripted_team`: :class:`ScriptedTeamEnv`.

Names are imported on first use, so ``import agents.envs`` needs no stable-baselines3.
Before 0.4.0, ``SingleAgentEnv`` was ``pursuit_env.single_agent.SingleAgentEnv`` and the
batched envs ``pursuit_env.vector.*``.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "BatchedPursuitEnv",
    "BatchedPursuitVectorEnv",
    "GroupedPursuitEnv",
    "ScriptedTeamEnv",
    "SingleAgentEnv",
]

_HOMES = {
    "SingleAgentEnv": "single",
    "BatchedPursuitVectorEnv": "batched",
    "BatchedPursuitEnv": "sb3",
    "GroupedPursuitEnv": "grouped",
    "ScriptedTeamEnv": "scripted_team",
}


def __getattr__(name: str) -> Any:
    if name in _HOMES:
        return getattr(importlib.import_module(f".{_HOMES[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
