"""``pursuit_evasion_v0``: the PettingZoo module (``parallel_env``, ``env``, ``raw_env``).

>>> from pursuit_env import pursuit_evasion_v0
>>> penv = pursuit_evasion_v0.parallel_env(map="open", max_cycles=20)
>>> obs, infos = penv.reset(seed=0)
>>> sorted(obs)
['evader_0', 'pursuer_0']
"""

from __future__ import annotations

from typing import Any

from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec

from .env import PursuitEvasionEnv

__all__ = ["env", "parallel_env", "raw_env"]

ParallelEnv = PursuitEvasionEnv


def parallel_env(**cfg: Any) -> PursuitEvasionEnv:
    """The parallel env; keywords are :class:`~pursuit_env.config.EnvConfig` fields."""
    return PursuitEvasionEnv(**cfg)


def raw_env(**cfg: Any):
    """The AEC form without wrappers (agents act in turn; the step resolves after the last)."""
    return parallel_to_aec(PursuitEvasionEnv(**cfg))


def env(**cfg: Any):
    """The AEC form with PettingZoo's standard wrappers (order enforcing, out-of-bounds check)."""
    e = raw_env(**cfg)
    e = wrappers.AssertOutOfBoundsWrapper(e)
    return wrappers.OrderEnforcingWrapper(e)
