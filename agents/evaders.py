"""Evaders: the harmonic evader, the random (protean) evader of Fig. 19, straight flight.

Both potential evaders use the same *pursuer field* ``P``: the screened harmonic
potential ``lap P = P / l^2`` with ``P = 1`` on discs around the pursuers, ``l`` =
``screening_length`` (default: the safe distance), and one of two wall conditions on
Gamma (clutter and the outer boundary), chosen by ``walls``:

- ``walls="reflecting"`` (the default): ``dP/dn = 0``. ``P(x)`` is the chance that a
  random walk from ``x``, reflected at the walls and killed at rate ``1 / l^2``, meets a
  pursuer before it dies: a probabilistic collision measure with respect to the pursuers.
- ``walls="absorbing"``: ``P = 0`` on Gamma. ``P(x)`` is the chance that the killed
  random walk meets a pursuer before it meets an obstacle or dies.

Why reflecting walls are the default (the paper's ref. [19] does not specify the
condition): with walls as sinks (absorbing) the descent runs into the nearest wall and
stays pinned there, even against a slower pursuer, which makes every pursuer look good.
Reflecting walls do not attract the evader, so it escapes along walls and out of
corners; the screening gives the low set that a collision measure needs (with ``P = 1``
on the pursuers and nothing at 0, ``P`` would be 1 everywhere) and it factors once per
map, only the pursuer discs move. The absorbing variant exists for the paper's
reproduction: the evader's wall condition decides the verdicts of claims B1 and B3, so
both are available to compare. ``tests/agents/test_evaders.py`` checks what each does.
"""

from __future__ import annotations

import numpy as np

from pursuit_env._validate import finite, non_negative, positive
from pursuit_env.fields import HarmonicField
from pursuit_env.motion import min_hypot
from pursuit_env.sim import SimView, sink_radius

from .base import ScriptedPolicy
from .controllers import normalise

__all__ = ["CounterEvader", "HarmonicEvader", "RandomEvader", "StraightFlee"]

#: The ``walls`` of the pursuer field, and the field boundary condition of each.
WALLS = {"reflecting": "neumann", "absorbing": "dirichlet"}


def _check_walls(walls: str) -> str:
    if not isinstance(walls, str) or walls not in WALLS:
        raise ValueError(f"walls must be one of {tuple(WALLS)}, got {walls!r}")
    return walls


class _PursuerFieldEvader(ScriptedPolicy):
    team = "evader"

    def __init__(
        self, *, screening_length: float | None, default_length: float, walls: str
    ) -> None:
        self.screening_length = positive(
            "screening_length", default_length if screening_length is None else screening_length
        )
        self.walls = _check_walls(walls)

    def _setup(self, view: SimView) -> None:
        self._solved_at: int | None = None
        radius = sink_radius(view.capture_radius, view.workspace.cell_size)
        self.field = HarmonicField(
            view.workspace,
            boundary=WALLS[self.walls],  # type: ignore[arg-type]
            target_radius=radius,
            screening_length=self.screening_length,
        )

    def pursuer_field(self, view: SimView) -> HarmonicField | None:
        """``P`` for the current pursuer positions (quasi-stationary), or None if none is active.

        Solved at most once per env step, however often the policy asks within it.
        """
        pursuers = view.opponents(self.agent_id)
        if len(pursuers) == 0:
            return None
        if self._solved_at != view.step_count:
            self.field._reset_trusted(pursuers)  # free points from the simulator
            self._solved_at = view.step_count
        return self.field


class HarmonicEvader(_PursuerFieldEvader):
    """Harmonic evader: when a pursuer is nearer than ``safe_distance``, descend ``P``
    (eq. 40, speed-normalised); otherwise stay put.

    Parameters
    ----------
    safe_distance : float
        Metres (the paper: 4 m). The evader starts escaping below this distance.
    screening_length : float, optional
        ``l`` of the pursuer field, metres; default ``safe_distance``.
    walls : {"reflecting", "absorbing"}
        The pursuer field's condition on clutter and the outer boundary (see the module
        docstring). ``"reflecting"`` (default): ``dP/dn = 0``, the evader slides along
        walls and out of corners. ``"absorbing"``: ``P = 0`` there (Dirichlet), so the
        descent of eq. 40 also runs towards the nearest wall and can pin the evader to it;
        for the paper's reproduction, whose claims B1 and B3 turn on this choice.
    """

    def __init__(
        self,
        *,
        safe_distance: float = 4.0,
        screening_length: float | None = None,
        walls: str = "reflecting",
    ) -> None:
        self.safe_distance = positive("safe_distance", safe_distance)
        super().__init__(
            screening_length=screening_length, default_length=self.safe_distance, walls=walls
        )
        self.params = {
            "safe_distance": self.safe_distance,
            "screening_length": self.screening_length,
            "walls": self.walls,
        }

    def _decide(self, view: SimView) -> np.ndarray:
        pos = view.positions[self.index]
        pursuers = view.opponents(self.agent_id)
        if len(pursuers) == 0 or min_hypot(pursuers, pos) >= self.safe_distance:
            return np.zeros(2)
        field = self.pursuer_field(view)
        # eq. 40: descend the evader's potential, which here is P = U = C - V of the field:
        # field.gradient is grad V = -grad P, with either wall condition
        return normalise(field.gradient(pos[None])[0])


class RandomEvader(_PursuerFieldEvader):
    """Protean evader (Fig. 19): random headings whose look-ahead risk is within ``risk_level``.

    Every ``hold_time`` seconds (or sooner, when the held heading's risk rises above
    ``risk_level``) the evader draws ``n_candidates`` random headings and takes the first
    whose risk is at most ``risk_level``, else the least risky one. The risk of a heading
    is ``P`` at the point ``look_ahead`` metres along it, and 1 when clutter blocks the
    straight segment to that point (the forbidden regions are certain collisions).

    Parameters
    ----------
    risk_level : float
        In (0, 1]; the paper runs 0.6.
    hold_time : float
        Seconds a heading is kept.
    look_ahead : float
        Metres.
    n_candidates : int
        Headings drawn per decision.
    screening_length : float
        ``l`` of the pursuer field, metres (default 4, the harmonic evader's safe distance).
    walls : {"reflecting", "absorbing"}
        The pursuer field's wall condition, as for :class:`HarmonicEvader` (the field of
        eq. 40): ``"reflecting"`` (default, ``dP/dn = 0``) or ``"absorbing"`` (``P = 0``
        on clutter and the outer boundary, so headings towards a wall read as less risky).
    """

    def __init__(
        self,
        *,
        risk_level: float = 0.6,
        hold_time: float = 1.0,
        look_ahead: float = 1.5,
        n_candidates: int = 16,
        screening_length: float | None = None,
        walls: str = "reflecting",
    ) -> None:
        if not (np.isfinite(risk_level) and 0 < risk_level <= 1):
            raise ValueError(f"risk_level must be in (0, 1], got {risk_level!r}")
        if not isinstance(n_candidates, int) or n_candidates < 1:
            raise ValueError(f"n_candidates must be a positive integer, got {n_candidates!r}")
        self.risk_level = float(risk_level)
        self.hold_time = positive("hold_time", hold_time)
        self.look_ahead = positive("look_ahead", look_ahead)
        self.n_candidates = n_candidates
        super().__init__(screening_length=screening_length, default_length=4.0, walls=walls)
        self.params = {
            "risk_level": self.risk_level,
            "hold_time": self.hold_time,
            "look_ahead": self.look_ahead,
            "walls": self.walls,
        }

    def _setup(self, view: SimView) -> None:
        super()._setup(view)
        self._heading: np.ndarray | None = None
        self._since = 0.0
        self._last_time = view.time

    def risk(self, view: SimView, headings: np.ndarray) -> np.ndarray:
        """Risk in [0, 1] of each unit heading ``(k, 2)``."""
        ws = view.workspace
        pos = view.positions[self.index]
        ends = pos + self.look_ahead * headings
        n = int(np.ceil(self.look_ahead / (0.5 * ws.cell_size))) + 1
        seg = pos + np.linspace(0.0, 1.0, n)[None, :, None] * (ends - pos)[:, None, :]
        blocked = ~ws.is_free(seg).all(axis=1)
        field = self.pursuer_field(view)
        p = (
            np.zeros(len(headings))
            if field is None
            else 1.0 - field.value(np.where(blocked[:, None], pos, ends))
        )
        return np.where(blocked, 1.0, np.clip(p, 0.0, 1.0))

    def _decide(self, view: SimView) -> np.ndarray:
        self._since += view.time - self._last_time
        self._last_time = view.time
        stale = self._heading is None or self._since >= self.hold_time - 1e-9
        if not stale and self.risk(view, self._heading[None])[0] > self.risk_level:
            stale = True
        if stale:
            ang = self.rng.uniform(0.0, 2 * np.pi, self.n_candidates)
            cand = np.column_stack([np.cos(ang), np.sin(ang)])
            r = self.risk(view, cand)
            ok = np.flatnonzero(r <= self.risk_level)
            self._heading = cand[ok[0] if ok.size else int(np.argmin(r))]
            self._since = 0.0
        return self._heading


class StraightFlee(ScriptedPolicy):
    """Runs directly away from the nearest pursuer at top speed (sliding along clutter)."""

    team = "evader"

    def _decide(self, view: SimView) -> np.ndarray:
        pursuers = view.opponents(self.agent_id)
        if len(pursuers) == 0:
            return np.zeros(2)
        d = view.positions[self.index] - pursuers
        return normalise(d[np.argmin(np.hypot(d[:, 0], d[:, 1]))])


class CounterEvader(ScriptedPolicy):
    """Moves against the nearest pursuer's motion along one axis (the target of Fig. 11).

    The paper explains the Laplace pursuer's paralysis by a target that, "once [it]
    observes a move of the tracker, quickly repositions itself" so that the opposite
    direction becomes the shorter way. This evader does that: its velocity along the unit
    ``axis`` (angle ``axis_heading``) is ``-gain`` times the pursuer's velocity along it
    (relative to the pursuer's top speed, scaled to its own), plus a constant ``drift``.

    Parameters
    ----------
    axis_heading : float
        Radians from +x of the axis along which it counters.
    gain : float
        Fraction of its top speed at which it counters a full-speed pursuer move.
    drift_heading, drift_speed : float
        A constant extra velocity (radians; m/s).
    """

    team = "evader"

    def __init__(
        self,
        *,
        axis_heading: float = 0.0,
        gain: float = 1.0,
        drift_heading: float = 0.0,
        drift_speed: float = 0.0,
    ) -> None:
        axis_heading = finite("axis_heading", axis_heading)
        drift_heading = finite("drift_heading", drift_heading)
        gain = non_negative("gain", gain)
        drift_speed = non_negative("drift_speed", drift_speed)
        self.axis = np.array([np.cos(axis_heading), np.sin(axis_heading)])
        self.drift = drift_speed * np.array([np.cos(drift_heading), np.sin(drift_heading)])
        self.gain = float(gain)
        self.params = {"axis_heading": axis_heading, "gain": gain, "drift_speed": drift_speed}

    def _decide(self, view: SimView) -> np.ndarray:
        rows = view.pursuer_rows
        pos = view.positions[rows][view.active[rows]]
        if len(pos) == 0:
            return self.drift / view.speeds[self.index]
        i = int(np.argmin(np.hypot(*(pos - view.positions[self.index]).T)))
        vel = view.velocities[rows][view.active[rows]][i]
        vmax = view.speeds[rows][view.active[rows]][i]
        counter = -self.gain * (vel @ self.axis) / vmax * self.axis
        return counter + self.drift / view.speeds[self.index]
