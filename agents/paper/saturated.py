"""Scenario A's pursuers: eq. 37's unnormalised descent, saturated at the top speed.

Section VII.A (Figs. 11-13) comes before the speed normalisation of eq. 39: its trackers
follow ``x' = -grad V`` (eq. 37), so their speed falls with ``|grad V|`` and vanishes at a
saddle of the field, which is what leaves the Laplace tracker "undecided". A real
vehicle has a top speed, so here the descent is saturated there:

    x' = -k grad V * min(1, v_p / (k |grad V|)),   i.e.  speed = min(v_p, k |grad V|),

with one gain ``k`` (m^2/s for ``V = 1`` on the walls) for the three fields. Each class is
the package's field pursuer (its field, its ODE :meth:`~agents.pursuers.FieldPursuer.
direction`, its terminal guidance) with the last step, the heading, replaced; they play
one env at a time (no batched form).
"""

from __future__ import annotations

import numpy as np

from agents.pursuers import DiffusionPursuer, HarmonicPursuer, WavePursuer
from pursuit_env._validate import positive
from pursuit_env.sim import SimView

__all__ = [
    "GAIN",
    "SATURATED",
    "SaturatedDiffusion",
    "SaturatedHarmonic",
    "SaturatedWave",
    "saturated_velocity",
]

#: Scenario A's gain k in m^2/s (docs/paper/protocol.md): on ``ring_room`` with the target
#: at its mean position, ``k |grad V|`` reaches the top speed 1 m from the saddle.
GAIN = 5e8


def saturated_velocity(direction: np.ndarray, gain: float, top_speed: float) -> np.ndarray:
    """The action ``(2,)`` (a fraction of the top speed) for the velocity ``gain * direction``
    saturated at ``top_speed``: ``min(1, gain |direction| / top_speed)`` along ``direction``."""
    v = gain * np.asarray(direction, dtype=float).reshape(2) / top_speed
    n = float(np.hypot(v[0], v[1]))
    if not np.isfinite(n) or n == 0.0:
        return np.zeros(2)
    return v / n if n > 1.0 else v


class _Saturated:
    """Mixin: a :class:`~agents.pursuers.FieldPursuer` whose speed is ``min(v_p, k |g|)``.

    Only the heading changes (:meth:`headings`, eq. 39 in the package's pursuers): the
    field, the ODE, the reachability check and the terminal guidance next to the target
    are the field pursuer's own (:meth:`~agents.pursuers.FieldPursuer._decide`).
    """

    def __init__(self, *, gain: float = GAIN, **kwargs) -> None:
        super().__init__(**kwargs)  # type: ignore[call-arg]
        self.gain = positive("gain", gain)
        self.params["gain"] = self.gain  # type: ignore[attr-defined]
        self._top_speed = 1.0

    def batch_player(self, sim, agent_id, *, threads: int = 1):  # noqa: ANN001
        return None  # the batched form normalises (eq. 39); play one copy at a time

    def _setup(self, view: SimView) -> None:
        super()._setup(view)  # type: ignore[misc]
        self._top_speed = float(view.speeds[self.index])  # type: ignore[attr-defined]

    def headings(self, sample, chase: np.ndarray | None = None) -> np.ndarray:  # noqa: ANN001
        """The saturated descent at each probed point: ``(n, 2)`` actions (fractions of the
        top speed, norm <= 1); with ``chase``, zero for the copies not chasing."""
        g = np.asarray(self.direction(sample), dtype=float).reshape(-1, 2)  # type: ignore[attr-defined]
        out = np.array([saturated_velocity(v, self.gain, self._top_speed) for v in g])
        if chase is None:
            return out
        res = np.zeros((chase.size, 2))
        res[chase] = out.reshape(chase.size, 2)[chase]
        return res


class SaturatedHarmonic(_Saturated, HarmonicPursuer):
    """The Laplace tracker of Fig. 11: eq. 36 re-solved every step, eq. 37 saturated."""


class SaturatedDiffusion(_Saturated, DiffusionPursuer):
    """The diffusion tracker of Fig. 12: eq. 38, eq. 37 saturated."""


class SaturatedWave(_Saturated, WavePursuer):
    """The wave tracker of Fig. 13: the wave field, its ODE (default ``"gradient"``, the
    C -> infinity limit of eq. 12) with the gain, saturated."""


#: Scenario A's pursuers by the names :class:`agents.paper.episodes.Run` uses.
SATURATED = {
    "SaturatedHarmonic": SaturatedHarmonic,
    "SaturatedDiffusion": SaturatedDiffusion,
    "SaturatedWave": SaturatedWave,
}
