"""Policies for pursuit_env: the paper's scripted planners, baselines and passive targets.

Every policy follows one interface: ``reset(env, agent_id, *, rng=None)`` then
``act(observation) -> action``. :func:`make_policy` builds one by name.
"""

from __future__ import annotations

from typing import Any

from .base import Policy, ScriptedPolicy
from .evaders import CounterEvader, HarmonicEvader, RandomEvader, StraightFlee
from .learned import LearnedPolicy
from .pursuers import (
    DiffusionPursuer,
    HarmonicPursuer,
    PurePursuit,
    ShortestPathPursuer,
    WavePursuer,
)
from .targets import LinearTarget, SinusoidalTarget, StationaryTarget

__all__ = [
    "POLICIES",
    "CounterEvader",
    "DiffusionPursuer",
    "HarmonicEvader",
    "HarmonicPursuer",
    "LearnedPolicy",
    "LinearTarget",
    "Policy",
    "PurePursuit",
    "RandomEvader",
    "ScriptedPolicy",
    "ShortestPathPursuer",
    "SinusoidalTarget",
    "StationaryTarget",
    "StraightFlee",
    "WavePursuer",
    "make_policy",
]

#: Policies by class name (scripted ones and ``LearnedPolicy``).
POLICIES: dict[str, type[Policy]] = {
    cls.__name__: cls
    for cls in (
        WavePursuer,
        HarmonicPursuer,
        DiffusionPursuer,
        PurePursuit,
        ShortestPathPursuer,
        HarmonicEvader,
        RandomEvader,
        StraightFlee,
        CounterEvader,
        StationaryTarget,
        LinearTarget,
        SinusoidalTarget,
        LearnedPolicy,
    )
}


def make_policy(spec: str | Policy, **kwargs: Any) -> Policy:
    """A policy from a class name in :data:`POLICIES` (with keyword parameters) or an instance."""
    if isinstance(spec, Policy):
        if kwargs:
            raise TypeError("parameters go with a policy name, not with an instance")
        return spec
    if spec not in POLICIES:
        raise ValueError(f"unknown policy {spec!r}; allowed: {sorted(POLICIES)}")
    return POLICIES[spec](**kwargs)
