"""Wave potential (eq. 3): ``lap V = (1 / a^2) d2V/dt2``, leapfrog with optional damping."""

from __future__ import annotations

import math

from .._validate import non_negative, positive
from ..workspace import Workspace
from .operators import Boundary
from .stepping import TimeSteppedField

__all__ = ["WaveField"]


class WaveField(TimeSteppedField):
    """Wave potential of eqs. 3, 8 (BVP-1) and 9 (BVP-2), with optional damping.

    Solves the telegraph form ``d2U/dt2 + gamma dU/dt = a^2 lap U`` for ``U = C - V``
    (``gamma = 0`` is the paper's eq. 3) by the centred leapfrog scheme

        (1 + gamma tau / 2) U+ = 2 U - (1 - gamma tau / 2) U- + (a tau / h)^2 (-A U),

    stable for ``a tau / h <= 1 / sqrt(2)`` (the CFL bound; at the bound itself round-off
    grows, hence the default ``cfl = 0.95``). The paper states no initial state: the field
    starts at the harmonic solution with ``dV/dt = 0``.

    The wave equation is hyperbolic and has no maximum principle: ``V`` leaves ``[0, C]``
    and has interior extrema (the paper's Section VI.A does not carry over). Damping makes
    the field settle towards the harmonic solution of a target at rest and keeps it bounded
    over long runs; ``gamma -> inf`` approaches diffusion with ``D = a^2 / gamma``.

    Parameters
    ----------
    workspace, boundary, C, target_radius
        See :class:`~pursuit_env.fields.base.PotentialField`.
    wave_speed : float
        ``a`` of eq. 3, in m/s.
    damping : float
        ``gamma`` in 1/s, >= 0. The default 12 is the wave pursuer's (chosen by
        ``scripts/sweep_wave.py``; see :class:`agents.WavePursuer`).
    cfl : float
        Substep as a fraction of the CFL bound, in (0, 1].
    substeps : int, optional
        Fix the number of substeps per env step; a step that would break the bound raises.
    """

    def __init__(
        self,
        workspace: Workspace,
        *,
        wave_speed: float = 10.0,
        damping: float = 12.0,
        boundary: Boundary = "dirichlet",
        C: float = 1.0,
        target_radius: float = 0.5,
        cfl: float = 0.95,
        substeps: int | None = None,
    ) -> None:
        self.wave_speed = positive("wave_speed", wave_speed)
        self.damping = non_negative("damping", damping)
        super().__init__(
            workspace,
            boundary=boundary,
            C=C,
            target_radius=target_radius,
            cfl=cfl,
            substeps=substeps,
        )

    @property
    def stability_limit(self) -> float:
        return self.workspace.cell_size / (self.wave_speed * math.sqrt(2.0))

    def _plan_key(self) -> tuple:
        return (self.cfl, self.substeps, self.workspace.cell_size, self.wave_speed, self.damping)

    def _coefficients(self, tau: float) -> tuple[float, float, float]:
        # (1 + g) U+ = 2 U - (1 - g) U- + c2 (-A U),  g = gamma tau / 2
        c2 = (self.wave_speed * tau / self.workspace.cell_size) ** 2
        g = 0.5 * self.damping * tau
        return 2.0 / (1.0 + g), -(1.0 - g) / (1.0 + g), c2 / (1.0 + g)
