"""The policy interface every agent in this package follows, scripted or learned.

``policy.reset(env, agent_id, *, rng=None)`` once per episode (after ``env.reset``), then
``policy.act(observation) -> action`` every step. ``act`` is idempotent within one env
step: called twice before the env steps, it returns the same action and advances no
internal state. Scripted policies have full information by design (the paper's
assumption 4): they read the true state through ``env.unwrapped.view()`` and own their
potential fields, which they advance by the env's ``dt``.

In an env of ``B`` copies (:mod:`agents.envs`) a policy is asked for its batch hook,
:meth:`Policy.batch_player`: a :class:`CopyPlayer` that plays every copy at once, or None,
and then one policy object plays each copy. Either way :func:`as_action` is the output
check, for one action or a batch of them.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, Protocol

import numpy as np

from pursuit_env.motion import finish_action, finish_actions
from pursuit_env.sim import PursuitSim, SimView

__all__ = [
    "INFORMATION",
    "CopyPlayer",
    "Policy",
    "ScriptedPolicy",
    "as_action",
    "check_information",
    "core_env",
]

#: What a scripted policy knows of its opponents (``information=``): ``"full"``, the true
#: state (the paper's assumption 4, the default), or ``"observed"``, only what its agent
#: has seen (:meth:`pursuit_env.sim.SimView.known_opponents`: the last-seen positions).
INFORMATION = ("full", "observed")


def check_information(value: Any) -> str:
    """``value`` if it is one of :data:`INFORMATION`, else a ValueError naming the key."""
    if not isinstance(value, str) or value not in INFORMATION:
        raise ValueError(f"information must be one of {list(INFORMATION)}, got {value!r}")
    return value


def as_action(policy: object, a: np.ndarray) -> np.ndarray:
    """A policy's output ``a`` ``(2,)`` or ``(B, 2)`` float64 as the action it plays: float32,
    scaled onto the unit disc where ``|a| > 1`` (:func:`pursuit_env.motion.finish_action`).

    The one output check of every policy, one copy or a batch of them. Raises
    ``FloatingPointError`` naming the policy when a norm is not finite.
    """
    out = np.empty(a.shape, dtype=np.float32)
    if not (finish_action(a, out) if a.ndim == 1 else finish_actions(a, out)):
        raise FloatingPointError(f"{type(policy).__name__} produced a non-finite action {a}")
    return out


class CopyPlayer(Protocol):
    """One policy playing one agent in every copy of a batch (see :meth:`Policy.batch_player`).

    ``reset_copy(e, rng)`` starts copy ``e``'s episode (after the sim's reset of that
    copy), with the policy's generator for it; ``act(observations, live)`` gives the
    actions of every copy ``(B, 2)`` float32 from that agent's observations ``(B, obs)``,
    zeros where ``live`` is False.
    """

    def reset_copy(self, e: int, rng: np.random.Generator) -> None: ...

    def act(self, observations: np.ndarray, live: np.ndarray) -> np.ndarray: ...


def core_env(env: Any) -> Any:
    """The object with ``view()`` behind any wrapper (parallel, AEC, Gymnasium)."""
    seen = 0
    obj = env
    while not hasattr(obj, "view") and seen < 16:
        for attr in ("unwrapped", "env", "par_env", "aec_env"):
            nxt = getattr(obj, attr, None)
            if nxt is not None and nxt is not obj:
                obj = nxt
                break
        else:
            break
        seen += 1
    if not hasattr(obj, "view"):
        raise TypeError(f"{type(env).__name__} is not a pursuit_env environment (no view())")
    return obj


class Policy(ABC):
    """Base of every policy: ``reset(env, agent_id, rng=...)`` then ``act(observation)``."""

    #: Which team the policy plays: "pursuer", "evader" or "any".
    team = "any"
    #: What the policy knows of its opponents (:data:`INFORMATION`); the policies that
    #: take ``information=`` set it per object.
    information = "full"

    def known_opponents(self, view: SimView) -> np.ndarray:
        """The opponents' positions ``(k, 2)`` this policy may use: the true ones of the
        active opponents (``information="full"``), or where its agent last saw each active
        opponent it has seen (``"observed"``; none before the first sighting)."""
        if self.information == "observed":
            return view.known_opponents(self.agent_id)
        return view.opponents(self.agent_id)

    def reset(self, env: Any, agent_id: str, *, rng: np.random.Generator | None = None) -> None:
        """Bind to ``agent_id`` of ``env`` for a new episode (call after ``env.reset``)."""
        self.env = core_env(env)
        self.agent_id = agent_id
        self.rng = rng if rng is not None else np.random.default_rng()
        view = self.env.view()
        self.index = view.index(agent_id)
        self.check_team(agent_id, view.is_pursuer(agent_id))
        self._cached_step = -1
        self._cached: np.ndarray | None = None
        self._reset(view)

    def check_team(self, agent_id: str, is_pursuer: bool) -> None:
        """Raise ValueError when ``agent_id`` is not on the team this policy plays."""
        if self.team == "pursuer" and not is_pursuer or self.team == "evader" and is_pursuer:
            raise ValueError(
                f"{type(self).__name__} plays the {self.team} team; {agent_id} does not"
            )

    def _reset(self, view: SimView) -> None:  # noqa: B027 - an optional hook
        """Subclass hook at the start of an episode."""

    def batch_player(
        self, sim: PursuitSim, agent_id: str, *, threads: int = 1
    ) -> CopyPlayer | None:
        """The batch hook: this policy playing ``agent_id`` in every copy of ``sim`` at once.

        ``None`` (here) means the policy has no batched form; an env of copies then runs
        one policy object per copy, each bound to its copy's ``view()``, with the same
        results (and says so in one log line). A policy that can decide for all copies in
        one go returns a :class:`CopyPlayer` built from its parameters: the field pursuers
        (:meth:`agents.pursuers.FieldPursuer.batch_player`: the wave and diffusion fields
        of all copies in one kernel call, the harmonic one re-solved per copy), the
        potential evaders (:meth:`agents.evaders.HarmonicEvader.batch_player`,
        :meth:`agents.evaders.RandomEvader.batch_player`) and the passive targets
        (:meth:`agents.targets.PassiveTarget.batch_player`). A player must give copy
        ``e`` exactly the actions a policy bound to copy ``e`` alone would, drawing from
        the generator ``reset_copy`` hands it; ``threads`` may speed it up and never
        changes its results.
        """
        return None

    def act(self, observation: np.ndarray | None = None) -> np.ndarray:
        """The action for the current env step: float32 ``(2,)`` with norm <= 1."""
        try:
            view = self.env.view()
        except AttributeError:
            if hasattr(self, "env"):
                raise
            raise RuntimeError(
                f"{type(self).__name__}.reset(env, agent_id) must come before act()"
            ) from None
        if self._cached is None or view.step_count != self._cached_step:
            a = np.asarray(self._act(view, observation), dtype=float).reshape(2)
            self._cached = as_action(self, a)
            self._cached_step = view.step_count
        return self._cached.copy()

    @abstractmethod
    def _act(self, view: SimView, observation: np.ndarray | None) -> np.ndarray:
        """Compute the action (called once per env step)."""

    def __repr__(self) -> str:
        params = getattr(self, "params", None)
        return f"{type(self).__name__}({params or ''})"


class ScriptedPolicy(Policy):
    """A policy that reads the true state and may own fields it advances with time.

    Subclasses implement ``_advance(view, elapsed)`` (update fields for the time since
    the last call, at most once per env step) and ``_decide(view)``.
    """

    def _reset(self, view: SimView) -> None:
        self._last_step = view.step_count
        self._setup(view)

    def _setup(self, view: SimView) -> None:  # noqa: B027 - an optional hook
        """Subclass hook: build fields for a new episode."""

    def _advance(self, view: SimView, elapsed: float) -> None:  # noqa: B027 - an optional hook
        """Subclass hook: advance owned fields by ``elapsed`` seconds."""

    def _act(self, view: SimView, observation: np.ndarray | None) -> np.ndarray:
        steps = view.step_count - self._last_step
        if steps > 0:
            self._advance(view, steps * view.dt)
            self._last_step = view.step_count
        return self._decide(view)

    @abstractmethod
    def _decide(self, view: SimView) -> np.ndarray: ...

    @property
    def position(self) -> np.ndarray:
        return self.env.view().positions[self.index]
