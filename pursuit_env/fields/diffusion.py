"""Diffusion potential (eq. 38): ``lap V = (1 / a^2) dV/dt``, stepped explicitly."""

from __future__ import annotations

from .._validate import positive
from ..workspace import Workspace
from .operators import Boundary
from .stepping import TimeSteppedField

__all__ = ["DiffusionField"]


class DiffusionField(TimeSteppedField):
    """Diffusion potential of eq. 38, ``dV/dt = D lap V``, with the harmonic field's BCs.

    Forward Euler on the 5-point stencil, ``U <- U + (D tau / h^2) (-A U)``, stable for
    ``D tau / h^2 <= 1/4``; each env step is split into equal substeps at ``cfl`` times that
    bound. Starts from the harmonic solution, so it is at rest until the target moves; it
    is the wave field's overdamped limit and lags a moving target by about ``l^2 / D`` at a
    distance ``l``.

    Parameters
    ----------
    workspace, boundary, C, target_radius
        See :class:`~pursuit_env.fields.base.PotentialField`.
    diffusivity : float
        ``D = a^2`` of eq. 38, in m^2/s (the paper's ``a^2`` is a diffusivity).
    cfl : float
        Substep as a fraction of the stability bound, in (0, 1].
    substeps : int, optional
        Fix the number of substeps per env step; a step that would break the bound raises.
    """

    def __init__(
        self,
        workspace: Workspace,
        *,
        diffusivity: float = 5.0,
        boundary: Boundary = "dirichlet",
        C: float = 1.0,
        target_radius: float = 0.5,
        cfl: float = 0.9,
        substeps: int | None = None,
    ) -> None:
        self.diffusivity = positive("diffusivity", diffusivity)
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
        return 0.25 * self.workspace.cell_size**2 / self.diffusivity

    def _plan_key(self) -> tuple:
        return (self.cfl, self.substeps, self.workspace.cell_size, self.diffusivity)

    def _coefficients(self, tau: float) -> tuple[float, float, float]:
        # forward Euler, U+ = U + (D tau / h^2) (-A U)
        return 1.0, 0.0, self.diffusivity * tau / self.workspace.cell_size**2
