"""Pursuers: the paper's PDE-ODE planners, and the two non-PDE baselines of
:mod:`agents.baselines` (re-exported here).

Every pursuer treats all live evaders as targets (sinks of its field). Speed
normalisation (eq. 39) makes each one move at its top speed along its guidance
direction; it stands still where the direction vanishes or no evader is reachable.

Three numerical decisions make every field pursuer reach a target wherever a free path
exists (issue 17; ``tests/agents/test_pursuers_reach.py`` holds them to 1.3 times the
geodesic time on spirals, serpentines and dead ends of 1 m corridors):

* **Terminal guidance.** Within :meth:`FieldPursuer.terminal_radius` of a target in line
  of sight (its sink radius plus a cell diagonal) the pursuer heads straight at it; the
  field's sampled gradient is not the slope there (see
  :func:`agents.controllers.terminal_radius`).
* **The precision floor.** A stepped field (wave, diffusion) reads the harmonic field of
  the same targets where its ``U`` is below
  :data:`pursuit_env.fields.stepping.PRECISION_FLOOR` ``* C``: its round-off is absolute,
  and far down a narrow corridor it is all there is.
* **The underflow limit.** Along a 1 m corridor with Dirichlet walls the harmonic ``U``
  falls by about 1.1 decades per metre at 0.25 m cells (0.57 at 1 m cells) and reaches
  0 in float64 between 270 and 320 m of geodesic (about 540 m at 1 m cells). Beyond, the
  gradient is exactly zero and the pursuer stands still; ``no_path`` stays False, since a
  path exists, and the field simply cannot see the target. ``ShortestPathPursuer`` has
  no such limit.

A field pursuer decides for one env or for every copy of a batch with the same code:
:meth:`FieldPursuer.headings` (the ODE of :meth:`~FieldPursuer.direction` and eq. 39) on
the field's probe (eq. 15 read at the pursuer's position), and
:func:`agents.base.as_action`. Its batch hook (:meth:`FieldPursuer.batch_player`) gives
:class:`FieldPursuerCopies`, which holds one field of ``B`` copies and advances all of them
in one call of the substep kernel; the harmonic pursuer's hook gives
:class:`HarmonicPursuerCopies`, one quasi-stationary field re-solved per copy.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from pursuit_env import regions
from pursuit_env._validate import non_negative, positive
from pursuit_env.fields import DiffusionField, HarmonicField, PotentialField, WaveField
from pursuit_env.fields.base import FieldSample
from pursuit_env.sim import PursuitSim, SimView, sink_radius
from pursuit_env.workspace import Workspace

from .base import ScriptedPolicy, check_information
from .baselines import PurePursuit, ShortestPathPursuer
from .controllers import (
    check_eta_parameters,
    gradient_descent,
    lead_descent,
    normalise,
    terminal_heading,
    terminal_radius,
    wave_ode,
)
from .pursuer_copies import FieldPursuerCopies, HarmonicPursuerCopies

__all__ = [
    "DiffusionPursuer",
    "FieldPursuer",
    "FieldPursuerCopies",
    "HarmonicPursuer",
    "HarmonicPursuerCopies",
    "PurePursuit",
    "ShortestPathPursuer",
    "WavePursuer",
]


class FieldPursuer(ScriptedPolicy):
    """A pursuer that owns a potential field with the live evaders as sinks.

    Subclasses give the field (:meth:`make_field`) and the ODE (:meth:`direction`); they
    keep the batched form (:meth:`batch_player`) as long as they do not replace the
    scalar steps it restates (``_setup``, ``_advance``, ``_decide``, ``_targets``).

    Parameters
    ----------
    boundary : {"dirichlet", "neumann"}
        BVP-1 (default: ``V = C`` on Gamma) or BVP-2 (``dV/dn = 0`` on Gamma, ``V = C`` at
        the pursuer's start).
    target_radius : float, optional
        Radius of the sink discs in metres; default the env's capture radius.
    information : {"full", "observed"}
        The sinks: every live evader where it is (default, the paper's full
        information), or where this pursuer last saw each live evader it has seen
        (:meth:`~agents.base.Policy.known_opponents`; under the env's ``visibility`` and
        ``sensing_radius``). Until its first sighting the field is not started and the
        pursuer stands still; it starts at the first sighting, from rest, and a pursuer
        that reaches a last-seen position with nothing in sight stays there. Not batched
        (one object per copy in the batched envs, the same results).
    """

    team = "pursuer"

    def __init__(
        self,
        *,
        boundary: str = "dirichlet",
        target_radius: float | None = None,
        information: str = "full",
    ) -> None:
        if boundary not in ("dirichlet", "neumann"):
            raise ValueError(f"boundary must be 'dirichlet' or 'neumann', got {boundary!r}")
        self.boundary = boundary
        self.target_radius = target_radius
        self.information = check_information(information)
        self.field: PotentialField | None = None
        self.params = {"boundary": boundary}
        if self.information != "full":
            self.params["information"] = self.information

    def make_field(self, workspace: Workspace, radius: float) -> PotentialField:
        raise NotImplementedError

    def direction(self, sample: FieldSample) -> np.ndarray:
        raise NotImplementedError

    #: Whether :meth:`direction` reads the sample's time derivatives (if not, the probe
    #: samples the present only and leaves them zero).
    uses_time_derivative = True

    def _targets(self, view: SimView) -> np.ndarray:
        return self.known_opponents(view)

    def _sink_radius(self, capture_radius: float, cell_size: float) -> float:
        """``target_radius``, else :func:`pursuit_env.sim.sink_radius` of the env."""
        if self.target_radius is not None:
            return self.target_radius
        return sink_radius(capture_radius, cell_size)

    def _setup(self, view: SimView) -> None:
        ws = view.workspace
        self.field = self.make_field(ws, self._sink_radius(view.capture_radius, ws.cell_size))
        targets = self._targets(view)
        self._start = view.positions[self.index].copy() if self.boundary == "neumann" else None
        self._started = len(targets) > 0
        if self._started:
            self.field.reset(targets, start=self._start)

    def _advance(self, view: SimView, elapsed: float) -> None:
        targets = self._targets(view)
        if len(targets) and self._started:  # free points from the simulator
            self.field._step_trusted(elapsed, targets)
        elif len(targets):  # the first sighting (information="observed"): start the field
            self._started = True
            self.field.reset(targets, start=self._start)

    def headings(self, sample: FieldSample, chase: np.ndarray | None = None) -> np.ndarray:
        """Eq. 39 on :meth:`direction`: the unit heading at each probed point.

        ``sample`` is the field's probe (eq. 15) at one point per copy: shapes ``(B,)`` and
        ``(B, 2)`` (the result is ``(B, 2)``), or ``(B, 1)`` and ``(B, 1, 2)``. With
        ``chase`` ``(B,)``, the copies with something reachable to chase, the result is
        ``(B, 2)`` with zero (stand still) for the others. The scalar decision is the
        batch of one.
        """
        unit = normalise(self.direction(sample))  # eq. 39, per point
        if chase is None:
            return unit
        out = np.zeros((chase.size, 2))
        out[chase] = unit.reshape(chase.size, 2)[chase]
        return out

    def terminal_radius(self, capture_radius: float, cell_size: float) -> float:
        """Where terminal guidance takes over (:func:`agents.controllers.terminal_radius` of
        this pursuer's sink radius)."""
        return terminal_radius(self._sink_radius(capture_radius, cell_size), cell_size)

    def _decide(self, view: SimView) -> np.ndarray:
        pos = view.positions[self.index][None]
        targets = self._targets(view)
        if not self._started or len(targets) == 0 or not self.field.reachable(pos)[0]:
            return np.zeros(2)  # nothing to chase, or no path to it
        ws = view.workspace
        radius = self.terminal_radius(view.capture_radius, ws.cell_size)
        straight = terminal_heading(pos[0], targets, radius, regions.free_space(ws))
        if straight is not None:
            return straight
        return self.headings(self.field.probe(pos, time_derivative=self.uses_time_derivative))[0]

    def batch_player(
        self, sim: PursuitSim, agent_id: str, *, threads: int = 1
    ) -> FieldPursuerCopies | None:
        """The batch hook (see :meth:`agents.base.Policy.batch_player`): this pursuer in every
        copy of ``sim``, or None where the field cannot hold copies.

        Batched, with Dirichlet walls: a field that holds copies (``make_copies``: the
        time-stepped wave and diffusion fields; :class:`FieldPursuerCopies`), and the
        quasi-stationary harmonic field read without time derivatives (one field
        re-solved for each copy that needs it: :class:`HarmonicPursuerCopies`). Not
        batched: BVP-2 (it pins each copy's own start, a different stencil per copy), and
        a subclass that replaces a scalar step this batch restates, and
        ``information="observed"``.
        """
        self.check_team(agent_id, sim.agent_ids.index(agent_id) < sim.n_pursuers)
        if self.boundary != "dirichlet" or self.information != "full":
            return None
        if any(getattr(type(self), m) is not getattr(FieldPursuer, m) for m in _SCALAR_STEPS):
            return None
        ws = sim.workspace
        radius = self._sink_radius(sim.config.capture_radius, ws.cell_size)
        field = self.make_field(ws, radius)
        if type(field) is HarmonicField and not self.uses_time_derivative:
            return HarmonicPursuerCopies(self, field, sim, agent_id)
        if not callable(getattr(field, "make_copies", None)):
            return None
        return FieldPursuerCopies(self, field, sim, agent_id, threads)


#: The steps of :class:`FieldPursuer` that :class:`FieldPursuerCopies` does for all copies.
_SCALAR_STEPS = ("_setup", "_advance", "_decide", "_targets")


class HarmonicPursuer(FieldPursuer):
    """Quasi-stationary Laplace pursuer: ``lap V = 0`` re-solved every step (eq. 36) and
    gradient descent ``x' = -grad V`` (eq. 37), speed-normalised (eq. 39)."""

    def make_field(self, workspace: Workspace, radius: float) -> PotentialField:
        return HarmonicField(workspace, boundary=self.boundary, target_radius=radius)

    uses_time_derivative = False

    def direction(self, sample: FieldSample) -> np.ndarray:
        return gradient_descent(sample.gradient)


class DiffusionPursuer(FieldPursuer):
    """Diffusion pursuer: ``lap V = (1 / a^2) dV/dt`` (eq. 38) with eq. 37, normalised (eq. 39).

    Parameters
    ----------
    diffusivity : float
        ``a^2`` of eq. 38 in m^2/s (default 5).
    """

    def __init__(self, *, diffusivity: float = 5.0, **kwargs) -> None:
        super().__init__(**kwargs)
        self.diffusivity = positive("diffusivity", diffusivity)
        self.params["diffusivity"] = self.diffusivity

    def make_field(self, workspace: Workspace, radius: float) -> PotentialField:
        return DiffusionField(
            workspace, diffusivity=self.diffusivity, boundary=self.boundary, target_radius=radius
        )

    uses_time_derivative = False

    def direction(self, sample: FieldSample) -> np.ndarray:
        return gradient_descent(sample.gradient)


WaveODE = Literal["lead", "paper", "gradient"]


class WavePursuer(FieldPursuer):
    """The paper's wave-potential pursuer: a wave field (eq. 3, 8/9) and an ODE on it.

    ``ode`` selects how the field becomes a heading (all speed-normalised, eq. 39):

    * ``"gradient"`` (default): descent of the wave field, ``g = -grad V`` (eq. 37 on the
      field of eq. 3).
    * ``"paper"``: eq. 12 as written, ``g = -[grad V + grad V dV/dt / beta(|grad V|^2)]``
      with beta (eq. 12) and eta (eq. 14). Under eq. 39 only the direction of ``g``
      survives, ``-sign(1 + dV/dt / beta) grad V``: where the field falls fast
      (``dV/dt / beta < -1``, the target coming closer) the pursuer turns and runs uphill.
      The test depends on the potential's scale ``C`` (``V = C`` on Gamma): ``dV/dt``
      scales as ``C`` and ``beta(|grad V|^2)`` as ``C^2``, so the ratio goes as ``1 / C``.
      ``"gradient"`` is the limit ``C -> infinity`` of ``"paper"`` (the ratio vanishes and
      the pursuer never turns); with ``C = 1`` it turned in most samples where the target
      approached (issue 17's measurement).
    * ``"lead"``: descend the field extrapolated ``lead_time`` seconds ahead,
      ``g = -grad (V + T dV/dt)`` (:func:`~agents.controllers.lead_descent`).

    The defaults (``ode="gradient"``, ``wave_speed=10``, ``damping=12``) were chosen by
    measurement, not taken from the paper, which leaves them open: the protocol and the
    numbers are in ``docs/tuning.md`` (``pursuit-env sweep-wave``).

    Parameters
    ----------
    wave_speed, damping : float
        ``a`` (m/s) and ``gamma`` (1/s) of the wave field.
    ode : {"gradient", "paper", "lead"}
    lead_time : float
        ``T`` of the lead ODE, seconds.
    rho, epsilon : float
        eq. 12-14 for ``ode="paper"``; ``rho`` is in units of ``|grad V|^2`` (1/m^2 with
        ``C = 1``); ``epsilon <= 2 rho / 3`` is required for eta to be monotone.
    C : float
        The potential on Gamma (eq. 8), the scale of the field; positive and finite (a
        ``ValueError`` otherwise). Only ``ode="paper"`` depends on it (see above); the
        other ODEs' normalised headings do not.

    Notes
    -----
    Every field pursuer also has terminal guidance (:meth:`FieldPursuer.terminal_radius`)
    and, for the stepped fields, the harmonic read-out below their precision floor
    (:data:`pursuit_env.fields.stepping.PRECISION_FLOOR`).
    """

    def __init__(
        self,
        *,
        wave_speed: float = 10.0,
        damping: float = 12.0,
        ode: WaveODE = "gradient",
        lead_time: float = 1.0,
        rho: float = 1e-6,
        epsilon: float = 5e-7,
        C: float = 1.0,
        **kwargs,
    ) -> None:
        super().__init__(**kwargs)
        if ode not in ("lead", "paper", "gradient"):
            raise ValueError(f"ode must be 'lead', 'paper' or 'gradient', got {ode!r}")
        check_eta_parameters(rho, epsilon)
        self.C = positive("C", C)
        lead_time = non_negative("lead_time", lead_time)
        self.wave_speed, self.damping, self.ode = wave_speed, damping, ode
        self.lead_time, self.rho, self.epsilon = lead_time, rho, epsilon
        self.params.update(wave_speed=wave_speed, damping=damping, ode=ode)
        if ode == "lead":
            self.params["lead_time"] = lead_time
        if ode == "paper":
            self.params.update(rho=rho, epsilon=epsilon)
        if self.C != 1.0:
            self.params["C"] = self.C

    def make_field(self, workspace: Workspace, radius: float) -> PotentialField:
        return WaveField(
            workspace,
            wave_speed=self.wave_speed,
            damping=self.damping,
            boundary=self.boundary,
            C=self.C,
            target_radius=radius,
        )

    @property
    def uses_time_derivative(self) -> bool:  # type: ignore[override]
        return self.ode != "gradient"

    def direction(self, sample: FieldSample) -> np.ndarray:
        if self.ode == "paper":
            return wave_ode(sample.gradient, sample.time_derivative, self.rho, self.epsilon)
        if self.ode == "gradient":
            return gradient_descent(sample.gradient)
        return lead_descent(sample.gradient, sample.time_derivative_gradient, self.lead_time)
