"""Policies for pursuit_env: the paper's scripted planners, baselines and passive targets.

Every policy follows one interface: ``reset(env, agent_id, *, rng=None)`` then
``act(observation) -> action``. :func:`make_policy` builds one by name. The envs that
embed these policies as opponents (single-agent, batched, scripted teams) are in
:mod:`agents.envs`; this package builds on :mod:`pursuit_env`, never the other way.
"""

from __future__ import annotations

import difflib
import importlib
import inspect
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
    "policy_class",
    "policy_parameters",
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
    """Split a policy spec into its name and parameters.

    ``"Name:a=1,b=x"`` -> ``("Name", {"a": 1, "b": "x"})``. The name is a class of
    :data:`POLICIES` or a dotted path ``package.module.Class`` (see :func:`make_policy`).
    Values parse as int, float, bool (``true``/``false``) or None (``none``) where they
    can, else stay strings; a ``path`` value is always a string.

    Parameters
    ----------
    spec : str
        ``Name`` or ``Name:key=value,key=value``.

    Returns
    -------
    name : str
    params : dict

    Raises
    ------
    ValueError
        An empty name, or a parameter that is not ``key=value``, or one given twice.
    """
    name, _, rest = spec.partition(":")
    if not name:
        raise ValueError(f"policy spec {spec!r} has no name; use Name or Name:key=value,...")
    kwargs: dict[str, Any] = {}
    for item in filter(None, rest.split(",")):
        key, eq, val = item.partition("=")
        if not eq or not key:
            raise ValueError(f"bad parameter {item!r} in policy spec {spec!r}; use key=value")
        if key in kwargs:
            raise ValueError(f"parameter {key!r} is given twice in policy spec {spec!r}")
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
    """A policy from a spec string, e.g. ``"WavePursuer:ode=paper"``,
    ``"LearnedPolicy:path=models/evader_ppo.zip"`` or ``"mypackage.policies.MyEvader:gain=2"``
    (see :func:`parse_spec` and :func:`make_policy`)."""
    name, kwargs = parse_spec(spec)
    return make_policy(name, **kwargs)


def policy_class(name: str) -> type:
    """The class a policy name stands for: a key of :data:`POLICIES`, or a dotted path
    ``package.module.Class`` to a class of one's own, imported here.

    A class of one's own needs the policy interface (``reset(env, agent_id, *, rng=None)``
    and ``act(observation)``; subclassing :class:`Policy` or :class:`ScriptedPolicy` gives
    it) and may set ``team`` (``"pursuer"``, ``"evader"`` or ``"any"``).

    Raises
    ------
    ValueError
        An unknown name, a module that does not import (with the reason), a module
        without that class, or an object that is not a policy class.
    """
    if name in POLICIES:
        return POLICIES[name]
    module_name, dot, attr = name.rpartition(".")
    if not dot or not module_name or not attr:
        raise ValueError(
            f"unknown policy {name!r}; allowed: {sorted(POLICIES)}, or a class of your own "
            "as package.module.Class"
        )
    try:
        module = importlib.import_module(module_name)
    except Exception as e:  # the user's module: any error while importing it is the reason
        reason = " ".join(f"{type(e).__name__}: {e}".split())
        raise ValueError(
            f"policy {name!r}: cannot import module {module_name!r} ({reason}); a dotted "
            "path must name an importable module (installed, on PYTHONPATH, or in the "
            "folder the benchmark runs in)"
        ) from e
    if not hasattr(module, attr):
        found = sorted(
            k
            for k, v in vars(module).items()
            if isinstance(v, type)
            and not k.startswith("_")
            and all(callable(getattr(v, m, None)) for m in ("reset", "act"))
        )
        raise ValueError(
            f"policy {name!r}: module {module_name!r} has no attribute {attr!r}; its policy "
            f"classes: {found or 'none'}"
        )
    cls = getattr(module, attr)
    if not isinstance(cls, type) or not all(
        callable(getattr(cls, m, None)) for m in ("reset", "act")
    ):
        raise ValueError(
            f"policy {name!r} is not a policy class: it needs the methods reset(env, "
            "agent_id, *, rng=None) and act(observation) (subclass agents.Policy)"
        )
    return cls


def _parameters(cls: type) -> tuple[list[str], bool]:
    """The keyword parameters of ``cls(...)`` found along its ``__init__`` chain, and
    whether the chain ends open: in an ``__init__`` taking ``**kwargs`` with no parent
    ``__init__`` but ``object``'s (it may then use them itself), or one without a
    signature."""
    names: list[str] = []
    for klass in cls.__mro__:
        init = vars(klass).get("__init__")
        if init is None:
            continue
        if klass is object:
            return names, bool(names) or cls.__init__ is not object.__init__
        try:
            params = inspect.signature(init).parameters.values()
        except (TypeError, ValueError):  # a builtin or extension type: no signature
            return names, True
        open_ = False
        for p in list(params)[1:]:  # not self
            if p.kind is p.VAR_KEYWORD:
                open_ = True
            elif p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and p.name not in names:
                names.append(p.name)
        if not open_:
            return names, False
    return names, True


def policy_parameters(cls: type) -> list[str] | None:
    """The keyword parameters ``cls(...)`` takes, following ``**kwargs`` up the class's
    parents (``WavePursuer`` passes them on to its base); None when the chain ends in an
    ``__init__`` that takes ``**kwargs`` and may use them itself (anything may then be
    accepted)."""
    names, open_ = _parameters(cls)
    return None if open_ else names


def _unknown_parameters(name: str, allowed: list[str], unknown: list[str]) -> TypeError:
    close = difflib.get_close_matches(unknown[0], allowed, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    what = "parameter" if len(unknown) == 1 else "parameters"
    return TypeError(
        f"{name} has no {what} {', '.join(map(repr, unknown))}{hint}; allowed: "
        f"{', '.join(allowed) or 'none'}"
    )


def check_parameters(name: str, cls: type, kwargs: dict[str, Any]) -> None:
    """Raise a TypeError naming the policy, the parameter and the allowed ones when
    ``kwargs`` holds a parameter ``cls`` does not take (see :func:`policy_parameters`;
    nothing is checked where that is None)."""
    allowed = policy_parameters(cls)
    unknown = [] if allowed is None else [k for k in kwargs if k not in allowed]
    if unknown:
        raise _unknown_parameters(name, allowed, unknown)


def make_policy(spec: str | Policy, **kwargs: Any) -> Policy:
    """A policy from a class name in :data:`POLICIES` or a dotted path
    ``package.module.Class`` (see :func:`policy_class`), with keyword parameters; or an
    instance, returned as it is.

    Raises
    ------
    ValueError
        An unknown name or a dotted path that does not import (one line, saying why), or
        a bad parameter value (the policy's own check).
    TypeError
        A parameter the policy does not take (naming it and the allowed ones), or
        parameters given with an instance.
    """
    if isinstance(spec, Policy):
        if kwargs:
            raise TypeError("parameters go with a policy name, not with an instance")
        return spec
    cls = policy_class(spec)
    check_parameters(spec, cls, kwargs)
    try:
        return cls(**kwargs)
    except TypeError as e:
        # An open chain of **kwargs (not checked above) that ended in object.__init__, or
        # refused a parameter by name: say which ones the signatures show.
        names, _ = _parameters(cls)
        unknown = [k for k in kwargs if k not in names]
        if unknown and ("object.__init__" in str(e) or any(repr(k) in str(e) for k in unknown)):
            raise _unknown_parameters(spec, names, unknown) from e
        raise
