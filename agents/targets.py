"""Passive targets (Section VII.A): they move without regard to the pursuer.

Speeds are in m/s; a motion faster than the agent's top speed is scaled back to it by
the env (the action norm is clipped to 1). Motion slides along clutter like any agent's.

Each target's motion is a function of time alone (:meth:`PassiveTarget.velocity`), so in
an env of copies (:mod:`agents.envs`) one player moves it in every copy
(:class:`PassiveTargetCopies`): the constant ones with one array for all copies, the
sinusoidal one with the same scalar formula at each copy's time, bit for bit what a
target bound to that copy alone plays.
"""

from __future__ import annotations

import numpy as np

from pursuit_env._validate import finite, non_negative
from pursuit_env.sim import PursuitSim, SimView

from .base import ScriptedPolicy, as_action

__all__ = [
    "LinearTarget",
    "PassiveTarget",
    "PassiveTargetCopies",
    "SinusoidalTarget",
    "StationaryTarget",
]


def _unit(heading: float) -> np.ndarray:
    return np.array([np.cos(heading), np.sin(heading)])


def _speed(name: str, value: float | None) -> float | None:
    return None if value is None else non_negative(name, value)


class PassiveTarget(ScriptedPolicy):
    """A target whose action is a function of time and its top speed alone
    (:meth:`velocity`); the base of the passive targets, and their batch hook."""

    #: Whether :meth:`velocity` depends on the time (else one action serves every copy).
    time_varying = False

    def velocity(self, time: float, top_speed: float) -> np.ndarray:
        """The action ``(2,)`` at ``time`` seconds for an agent of top speed ``top_speed``."""
        return np.zeros(2)

    def _decide(self, view: SimView) -> np.ndarray:
        return self.velocity(view.time, view.speeds[self.index])

    def batch_player(
        self, sim: PursuitSim, agent_id: str, *, threads: int = 1
    ) -> PassiveTargetCopies | None:
        """The batch hook (:meth:`agents.base.Policy.batch_player`): this target in every
        copy of ``sim``, or None for a subclass that replaces ``_decide`` or ``_act``
        (``threads``: unused)."""
        self.check_team(agent_id, sim.agent_ids.index(agent_id) < sim.n_pursuers)
        if any(
            getattr(type(self), m) is not getattr(PassiveTarget, m) for m in ("_decide", "_act")
        ):
            return None
        return PassiveTargetCopies(self, sim, agent_id)


class PassiveTargetCopies:
    """A :class:`PassiveTarget` playing one agent in every copy of a batch.

    Parameters
    ----------
    policy : PassiveTarget
    sim : PursuitSim
    agent_id : str
    """

    def __init__(self, policy: PassiveTarget, sim: PursuitSim, agent_id: str) -> None:
        self.policy, self.sim, self.agent_id = policy, sim, agent_id
        self.index = sim.agent_ids.index(agent_id)
        self._top = sim.speeds[self.index]

    def reset_copy(self, e: int, rng: np.random.Generator) -> None:
        """Nothing to start (the motion is a function of time)."""

    def act(self, obs: np.ndarray, live: np.ndarray) -> np.ndarray:
        """The actions of every copy ``(B, 2)`` float32 (zeros where ``live`` is False)."""
        sim, policy = self.sim, self.policy
        out = np.zeros((sim.batch, 2))
        if not policy.time_varying:
            out[live] = policy.velocity(0.0, self._top)
        else:
            dt = sim.config.dt
            for e in np.flatnonzero(live):
                out[e] = policy.velocity(int(sim.batch_step_count[e]) * dt, self._top)
        return as_action(policy, out)


class StationaryTarget(PassiveTarget):
    """Stays where it starts (the paper's stationary target)."""


class LinearTarget(PassiveTarget):
    """Constant velocity along ``heading`` (radians from +x) at ``speed`` m/s (default top speed).

    The paper's "linearly moving" and "slowly moving" targets are this at full and at a
    low speed.
    """

    def __init__(self, *, heading: float = 0.0, speed: float | None = None) -> None:
        self.heading = finite("heading", heading)
        self.speed = _speed("speed", speed)
        self.params = {"heading": self.heading, "speed": self.speed}

    def velocity(self, time: float, top_speed: float) -> np.ndarray:
        frac = 1.0 if self.speed is None else self.speed / top_speed
        return frac * _unit(self.heading)


class SinusoidalTarget(PassiveTarget):
    """Linear motion plus a rapid perpendicular oscillation (the target of Figs. 11-13).

    The position is ``x0 + s t d + A sin(2 pi f t) n`` (``d`` the heading, ``n`` its
    normal), so the velocity is ``s d + 2 pi f A cos(2 pi f t) n``.

    Parameters
    ----------
    heading : float
        Radians from +x.
    speed : float
        ``s``, m/s along the heading.
    amplitude : float
        ``A``, metres.
    frequency : float
        ``f``, Hz.
    """

    def __init__(
        self,
        *,
        heading: float = 0.0,
        speed: float = 0.3,
        amplitude: float = 1.0,
        frequency: float = 0.25,
    ) -> None:
        self.heading = finite("heading", heading)
        self.speed = _speed("speed", speed)
        self.amplitude = _speed("amplitude", amplitude)
        self.frequency = _speed("frequency", frequency)
        self.params = {"speed": speed, "amplitude": amplitude, "frequency": frequency}

    def peak_speed(self) -> float:
        """Largest speed the motion asks for, m/s."""
        return float(np.hypot(self.speed, 2 * np.pi * self.frequency * self.amplitude))

    time_varying = True

    def velocity(self, time: float, top_speed: float) -> np.ndarray:
        d = _unit(self.heading)
        n = np.array([-d[1], d[0]])
        w = 2 * np.pi * self.frequency
        v = self.speed * d + w * self.amplitude * np.cos(w * time) * n
        return v / top_speed
