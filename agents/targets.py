"""Passive targets (Section VII.A): they move without regard to the pursuer.

Speeds are in m/s; a motion faster than the agent's top speed is scaled back to it by
the env (the action norm is clipped to 1). Motion slides along clutter like any agent's.
"""

from __future__ import annotations

import numpy as np

from pursuit_env._validate import finite, non_negative
from pursuit_env.sim import SimView

from .base import ScriptedPolicy

__all__ = ["LinearTarget", "SinusoidalTarget", "StationaryTarget"]


def _unit(heading: float) -> np.ndarray:
    return np.array([np.cos(heading), np.sin(heading)])


def _speed(name: str, value: float | None) -> float | None:
    return None if value is None else non_negative(name, value)


class StationaryTarget(ScriptedPolicy):
    """Stays where it starts (the paper's stationary target)."""

    def _decide(self, view: SimView) -> np.ndarray:
        return np.zeros(2)


class LinearTarget(ScriptedPolicy):
    """Constant velocity along ``heading`` (radians from +x) at ``speed`` m/s (default top speed).

    The paper's "linearly moving" and "slowly moving" targets are this at full and at a
    low speed.
    """

    def __init__(self, *, heading: float = 0.0, speed: float | None = None) -> None:
        self.heading = finite("heading", heading)
        self.speed = _speed("speed", speed)
        self.params = {"heading": self.heading, "speed": self.speed}

    def _decide(self, view: SimView) -> np.ndarray:
        vmax = view.speeds[self.index]
        frac = 1.0 if self.speed is None else self.speed / vmax
        return frac * _unit(self.heading)


class SinusoidalTarget(ScriptedPolicy):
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

    def _decide(self, view: SimView) -> np.ndarray:
        d = _unit(self.heading)
        n = np.array([-d[1], d[0]])
        w = 2 * np.pi * self.frequency
        v = self.speed * d + w * self.amplitude * np.cos(w * view.time) * n
        return v / view.speeds[self.index]
