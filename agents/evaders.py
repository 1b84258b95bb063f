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

In an env of copies (:mod:`agents.envs`) both potential evaders play batched, with either
``walls`` (:meth:`HarmonicEvader.batch_player`, :meth:`RandomEvader.batch_player`): one
player object for all copies, one pursuer field re-solved for each copy that needs it
(the field is quasi-stationary, so a solve depends on that copy's pursuers alone), and
the distance test of every copy in one array operation. Copy ``e`` plays exactly what a
policy bound to copy ``e`` alone plays, random draws included (its generator is the one
the env hands that copy).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from pursuit_env._validate import finite, non_negative, positive
from pursuit_env.batch import harmonic_copies
from pursuit_env.fields import HarmonicField
from pursuit_env.motion import min_hypot
from pursuit_env.sim import PursuitSim, SimView, sink_radius
from pursuit_env.workspace import Workspace

from .base import ScriptedPolicy, as_action, check_information
from .controllers import normalise

__all__ = [
    "CounterEvader",
    "HarmonicEvader",
    "HarmonicEvaderCopies",
    "RandomEvader",
    "RandomEvaderCopies",
    "StraightFlee",
]

#: The ``walls`` of the pursuer field, and the field boundary condition of each.
WALLS = {"reflecting": "neumann", "absorbing": "dirichlet"}


def _check_walls(walls: str) -> str:
    if not isinstance(walls, str) or walls not in WALLS:
        raise ValueError(f"walls must be one of {tuple(WALLS)}, got {walls!r}")
    return walls


class _PursuerFieldEvader(ScriptedPolicy):
    team = "evader"

    #: The scalar steps the batch hook restates: a subclass replacing one plays per copy.
    _BATCH_RESTATES: tuple[str, ...] = ("_setup", "_decide", "_act", "_advance", "pursuer_field")

    def __init__(
        self, *, screening_length: float | None, default_length: float, walls: str
    ) -> None:
        self.screening_length = positive(
            "screening_length", default_length if screening_length is None else screening_length
        )
        self.walls = _check_walls(walls)

    def _setup(self, view: SimView) -> None:
        self._solved_at: int | None = None
        self.field = self.make_field(view.workspace, view.capture_radius)

    def make_field(self, workspace: Workspace, capture_radius: float) -> HarmonicField:
        """A new pursuer field ``P`` on ``workspace`` (sinks: discs of the env's sink radius)."""
        radius = sink_radius(capture_radius, workspace.cell_size)
        return HarmonicField(
            workspace,
            boundary=WALLS[self.walls],  # type: ignore[arg-type]
            target_radius=radius,
            screening_length=self.screening_length,
        )

    def _batchable(self, sim: PursuitSim, agent_id: str, base: type) -> bool:
        """Check the team; True unless a subclass replaces a step the batch restates."""
        self.check_team(agent_id, sim.agent_ids.index(agent_id) < sim.n_pursuers)
        return all(getattr(type(self), m) is getattr(base, m) for m in self._BATCH_RESTATES)

    def pursuer_field(self, view: SimView) -> HarmonicField | None:
        """``P`` for the current pursuer positions (quasi-stationary), or None if none is active.

        Solved at most once per env step, however often the policy asks within it.
        """
        pursuers = self.known_opponents(view)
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
    information : {"full", "observed"}
        The pursuers it flees: every one where it is (default, the paper's full
        information), or where it last saw each pursuer it has seen
        (:meth:`~agents.base.Policy.known_opponents`; under the env's ``visibility`` and
        ``sensing_radius``): a pursuer never seen does not count, one out of sight counts
        where it was last seen. Before its first sighting it stays put. Not batched (one
        object per copy in the batched envs, the same results).
    """

    def __init__(
        self,
        *,
        safe_distance: float = 4.0,
        screening_length: float | None = None,
        walls: str = "reflecting",
        information: str = "full",
    ) -> None:
        self.safe_distance = positive("safe_distance", safe_distance)
        super().__init__(
            screening_length=screening_length, default_length=self.safe_distance, walls=walls
        )
        self.information = check_information(information)
        self.params = {
            "safe_distance": self.safe_distance,
            "screening_length": self.screening_length,
            "walls": self.walls,
        }
        if self.information != "full":
            self.params["information"] = self.information

    def _decide(self, view: SimView) -> np.ndarray:
        pos = view.positions[self.index]
        pursuers = self.known_opponents(view)
        if len(pursuers) == 0 or min_hypot(pursuers, pos) >= self.safe_distance:
            return np.zeros(2)
        field = self.pursuer_field(view)
        # eq. 40: descend the evader's potential, which here is P = U = C - V of the field:
        # field.gradient is grad V = -grad P, with either wall condition
        return normalise(field.gradient(pos[None])[0])

    def batch_player(
        self, sim: PursuitSim, agent_id: str, *, threads: int = 1
    ) -> HarmonicEvaderCopies | None:
        """The batch hook (:meth:`agents.base.Policy.batch_player`): this evader in every copy
        of ``sim`` (either ``walls``), or None for a subclass that replaces a step it
        restates and for ``information="observed"``. ``threads`` is unused (the solves share the map's Green's cache)."""
        if not self._batchable(sim, agent_id, HarmonicEvader) or self.information != "full":
            return None
        return HarmonicEvaderCopies(self, sim, agent_id)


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

    _BATCH_RESTATES = (*_PursuerFieldEvader._BATCH_RESTATES, "risk")

    def risk(self, view: SimView, headings: np.ndarray) -> np.ndarray:
        """Risk in [0, 1] of each unit heading ``(k, 2)``."""
        return heading_risk(
            view.workspace,
            view.positions[self.index],
            headings,
            self.look_ahead,
            self.pursuer_field(view),
        )

    def _decide(self, view: SimView) -> np.ndarray:
        self._since += view.time - self._last_time
        self._last_time = view.time
        self._heading, self._since = self.next_heading(
            self._heading, self._since, lambda h: self.risk(view, h), self.rng
        )
        return self._heading

    def next_heading(
        self,
        heading: np.ndarray | None,
        since: float,
        risk: Callable[[np.ndarray], np.ndarray],
        rng: np.random.Generator,
    ) -> tuple[np.ndarray, float]:
        """One decision: keep ``heading`` (held ``since`` seconds) unless it is stale or
        its ``risk`` exceeds ``risk_level``, else draw ``n_candidates`` from ``rng`` and
        take the first within ``risk_level`` (the least risky if none is). Returns the
        heading and the time it has been held."""
        stale = heading is None or since >= self.hold_time - 1e-9
        if not stale and risk(heading[None])[0] > self.risk_level:
            stale = True
        if stale:
            ang = rng.uniform(0.0, 2 * np.pi, self.n_candidates)
            cand = np.column_stack([np.cos(ang), np.sin(ang)])
            r = risk(cand)
            ok = np.flatnonzero(r <= self.risk_level)
            heading = cand[ok[0] if ok.size else int(np.argmin(r))]
            since = 0.0
        return heading, since

    def batch_player(
        self, sim: PursuitSim, agent_id: str, *, threads: int = 1
    ) -> RandomEvaderCopies | None:
        """The batch hook (:meth:`agents.base.Policy.batch_player`): this evader in every copy
        of ``sim`` (either ``walls``), each copy drawing from the generator the env gives
        it, or None for a subclass that replaces a step it restates (``threads``: unused)."""
        if not self._batchable(sim, agent_id, RandomEvader):
            return None
        return RandomEvaderCopies(self, sim, agent_id)


def heading_risk(
    ws: Workspace,
    pos: np.ndarray,
    headings: np.ndarray,
    look_ahead: float,
    field: HarmonicField | None,
) -> np.ndarray:
    """:meth:`RandomEvader.risk` of unit ``headings`` ``(k, 2)`` from ``pos`` ``(2,)``: 1
    where clutter blocks the segment of ``look_ahead`` metres, else ``P`` (``1 - V`` of
    ``field``, solved for the pursuers; 0 when there is none) at its end, in [0, 1]."""
    ends = pos + look_ahead * headings
    n = int(np.ceil(look_ahead / (0.5 * ws.cell_size))) + 1
    seg = pos + np.linspace(0.0, 1.0, n)[None, :, None] * (ends - pos)[:, None, :]
    blocked = ~ws.is_free(seg).all(axis=1)
    p = (
        np.zeros(len(headings))
        if field is None
        else 1.0 - field.value(np.where(blocked[:, None], pos, ends))
    )
    return np.where(blocked, 1.0, np.clip(p, 0.0, 1.0))


class _EvaderCopies:
    """What both batched potential evaders share: the sim, the agent's row, one pursuer
    field (re-solved per copy: quasi-stationary) and each copy's active pursuers."""

    def __init__(self, policy: _PursuerFieldEvader, sim: PursuitSim, agent_id: str) -> None:
        self.policy = policy
        self.sim, self.agent_id = sim, agent_id
        self.index = sim.agent_ids.index(agent_id)
        self.field = policy.make_field(sim.workspace, sim.config.capture_radius)
        self._rows = slice(0, sim.n_pursuers)

    def _pursuers(self, e: int) -> np.ndarray:
        """Copy ``e``'s active pursuers ``(k, 2)``."""
        sim = self.sim
        return sim.batch_positions[e, self._rows][sim.batch_active[e, self._rows]]

    def _solve(self, e: int) -> HarmonicField | None:
        """The field ``P`` of copy ``e``'s pursuers, or None if none is active."""
        pursuers = self._pursuers(e)
        if len(pursuers) == 0:
            return None
        self.field._reset_trusted(pursuers)  # free points from the simulator
        return self.field


class HarmonicEvaderCopies(_EvaderCopies):
    """A :class:`HarmonicEvader` playing one agent in every copy of a batch.

    The distance test of every copy in one array operation (``np.hypot``, as the scalar
    test's ``min_hypot``); the field solved and descended (eq. 40) only in copies where
    a pursuer is nearer than ``safe_distance``, all of them in one compiled call
    (:func:`pursuit_env.batch.harmonic_copies`), the others standing still. Copy ``e``
    plays exactly the actions of a :class:`HarmonicEvader` bound to copy ``e`` alone.
    """

    policy: HarmonicEvader

    def reset_copy(self, e: int, rng: np.random.Generator) -> None:
        """Nothing to start (the evader draws nothing and keeps no state between steps)."""

    def act(self, obs: np.ndarray, live: np.ndarray) -> np.ndarray:
        """The actions of every copy ``(B, 2)`` float32 (zeros where ``live`` is False)."""
        sim = self.sim
        rows = self._rows
        pos = sim.batch_positions[:, self.index]
        d = sim.batch_positions[:, rows] - pos[:, None, :]
        dist = np.where(sim.batch_active[:, rows], np.hypot(d[..., 0], d[..., 1]), np.inf)
        near = live & (dist.min(axis=1) < self.policy.safe_distance)
        g = np.zeros((sim.batch, 2))
        if near.any():  # the fields of the copies in danger: one compiled call
            on = sim.batch_active[near][:, rows]
            centres = sim.batch_positions[near][:, rows][on]
            ones = np.ones(int(near.sum()), dtype=np.int64)
            _, g[near] = harmonic_copies(self.field, centres, on.sum(axis=1), pos[near], ones)
        return as_action(self.policy, normalise(g))


class RandomEvaderCopies(_EvaderCopies):
    """A :class:`RandomEvader` playing one agent in every copy of a batch.

    Per copy: the time since its last decision, its held heading, and the generator the
    env gave it for the episode; every live copy solves the field of its pursuers once
    per step and decides with :meth:`RandomEvader.next_heading` (the scalar decision),
    so copy ``e`` draws and plays exactly what a :class:`RandomEvader` bound to copy
    ``e`` alone would.
    """

    policy: RandomEvader

    def __init__(self, policy: RandomEvader, sim: PursuitSim, agent_id: str) -> None:
        super().__init__(policy, sim, agent_id)
        B = sim.batch
        self.rngs: list[np.random.Generator | None] = [None] * B
        self.headings: list[np.ndarray | None] = [None] * B
        self.since = [0.0] * B
        self.last_time = [0.0] * B

    def reset_copy(self, e: int, rng: np.random.Generator) -> None:
        """Start copy ``e``'s episode: no heading yet; ``rng`` is its generator."""
        self.rngs[e] = rng
        self.headings[e] = None
        self.since[e] = 0.0
        self.last_time[e] = int(self.sim.batch_step_count[e]) * self.sim.config.dt

    def act(self, obs: np.ndarray, live: np.ndarray) -> np.ndarray:
        """The actions of every copy ``(B, 2)`` float32 (zeros where ``live`` is False)."""
        sim, policy = self.sim, self.policy
        ws, dt, look = sim.workspace, sim.config.dt, policy.look_ahead
        out = np.zeros((sim.batch, 2))
        for e in np.flatnonzero(live):
            time = int(sim.batch_step_count[e]) * dt
            self.since[e] += time - self.last_time[e]
            self.last_time[e] = time
            field = self._solve(e)
            pos = sim.batch_positions[e, self.index].copy()

            def risk(h: np.ndarray, pos=pos, field=field) -> np.ndarray:
                return heading_risk(ws, pos, h, look, field)

            self.headings[e], self.since[e] = policy.next_heading(
                self.headings[e], self.since[e], risk, self.rngs[e]
            )
            out[e] = self.headings[e]
        return as_action(policy, out)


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
