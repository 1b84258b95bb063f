"""The policy interface every agent in this package follows, scripted or learned.

``policy.reset(env, agent_id, *, rng=None)`` once per episode (after ``env.reset``), then
``policy.act(observation) -> action`` every step. ``act`` is idempotent within one env
step: called twice before the env steps, it returns the same action and advances no
internal state. Scripted policies have full information by design (the paper's
assumption 4): they read the true state through ``env.unwrapped.view()`` and own their
potential fields, which they advance by the env's ``dt``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from pursuit_env.kernels import finish_action
from pursuit_env.sim import SimView

__all__ = ["Policy", "ScriptedPolicy", "core_env"]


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

    def reset(self, env: Any, agent_id: str, *, rng: np.random.Generator | None = None) -> None:
        """Bind to ``agent_id`` of ``env`` for a new episode (call after ``env.reset``)."""
        self.env = core_env(env)
        self.agent_id = agent_id
        self.rng = rng if rng is not None else np.random.default_rng()
        view = self.env.view()
        self.index = view.index(agent_id)
        is_p = view.is_pursuer(agent_id)
        if self.team == "pursuer" and not is_p or self.team == "evader" and is_p:
            raise ValueError(
                f"{type(self).__name__} plays the {self.team} team; {agent_id} does not"
            )
        self._cached_step = -1
        self._cached: np.ndarray | None = None
        self._reset(view)

    def _reset(self, view: SimView) -> None:  # noqa: B027 - an optional hook
        """Subclass hook at the start of an episode."""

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
            out = np.empty(2, dtype=np.float32)
            # a / |a| where |a| > 1 (np.hypot's |a|, not math.hypot's: they round differently)
            if not finish_action(a, out):
                raise FloatingPointError(f"{type(self).__name__} produced a non-finite action {a}")
            self._cached = out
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
