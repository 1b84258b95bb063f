"""Policies for pursuit_env: the paper's scripted planners, baselines and passive targets.

Every policy follows one interface: ``reset(env, agent_id, *, rng=None)`` then
``act(observation) -> action``. :func:`make_policy` builds one by name. The envs that
embed these policies as opponents (single-agent, batched, scripted teams) are in
:mod:`agents.envs`; this package builds on :mod:`pursuit_env`, never the other way.
"""

from __future__ import annotations

from typing import Any

from .base import Policy, ScriptedPolicy
from .baselines import PurePursuit, ShortestPathPursuer
from .evaders import CounterEvader, HarmonicEvader, RandomEvader, StraightFlee
from .learned import LearnedPolicy
from .pursuers import DiffusionPursuer, HarmonicPursuer, WavePursuer
from .rllib import RLlibPolicy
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
    "RLlibPolicy",
    "RandomEvader",
    "ScriptedPolicy",
    "ShortestPathPursuer",
    "SinusoidalTarget",
    "StationaryTarget",
    "StraightFlee",
    "WavePursuer",
    "from_spec",
    "make_policy",
    "parse_spec",
]

#: Policies by class name (scripted ones, ``LearnedPolicy`` and ``RLlibPolicy``).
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
        RLlibPolicy,
    )
}


def parse_spec(spec: str) -> tuple[str, dict[str, Any]]:
    """``"Name:a=1,b=x"`` -> ``("Name", {"a": 1, "b": "x"})``: values parse as int, float,
    bool or None where they can, else stay strings; a ``path`` value is always a string."""
    name, _, rest = spec.partition(":")
    kwargs: dict[str, Any] = {}
    for item in filter(None, rest.split(",")):
        key, eq, val = item.partition("=")
        if not eq:
            raise ValueError(f"bad parameter {item!r} in policy spec {spec!r}; use key=value")
        if key == "path":
            kwargs[key] = val
            continue
        for conv in (int, float):
            try:
                kwargs[key] = conv(val)
                break
            except ValueError:
                continue
        else:
            kwargs[key] = {"true": True, "false": False, "none": None}.get(val.lower(), val)
    return name, kwargs


def from_spec(spec: str) -> Policy:
    """A policy from a spec string, e.g. ``"WavePursuer:ode=paper"`` or
    ``"LearnedPolicy:path=models/evader_ppo.zip"`` (see :func:`parse_spec`)."""
    name, kwargs = parse_spec(spec)
    return make_policy(name, **kwargs)


def make_policy(spec: str | Policy, **kwargs: Any) -> Policy:
    """A policy from a class name in :data:`POLICIES` (with keyword parameters) or an instance."""
    if isinstance(spec, Policy):
        if kwargs:
            raise TypeError("parameters go with a policy name, not with an instance")
        return spec
    if spec not in POLICIES:
        raise ValueError(f"unknown policy {spec!r}; allowed: {sorted(POLICIES)}")
    return POLICIES[spec](**kwargs)
