"""Explicit time stepping shared by the diffusion (eq. 38) and wave (eq. 3) fields.

The state is ``U = C - V`` on the whole grid (float64, 0 on blocked and pinned cells),
advanced with the 5-point stencil by array slicing. Boundary conditions are those of the
harmonic field on the same map (its operator supplies the stencil weights), and the field
starts from the harmonic solution. Disc cells take no part in the substep itself; after it, each
target-disc cell relaxes its own sink row
(the row of :mod:`~pursuit_env.fields.harmonic`) in one Jacobi sweep,

    U_i <- U_i + R_i / kappa,   R_i = -(1 - w_i) (A U)_i - w_i kappa (U_i - C),

which with Dirichlet walls reads ``U_i <- (1 - w_i) mean(neighbours) + w_i C``: exactly
``C`` where ``w_i = 1``, a smooth blend on the rim. The fixed point of the stepping is
therefore exactly the harmonic solution (a target at rest leaves the field at rest), and
the update is non-expansive, so it adds no stability constraint. The targets take their
new positions at the start of an env step and hold them over its substeps.
"""

from __future__ import annotations

import math
from abc import abstractmethod

import numba
import numpy as np

from .._validate import positive
from ..workspace import Workspace
from .base import PotentialField
from .harmonic import KAPPA, HarmonicField
from .operators import Boundary


@numba.njit(cache=True, nogil=True, boundscheck=False)
def _stencil_pass(U, out, mk, dk, nx, a, b, c):
    """``out = mask (a U + b out + c (-A U))`` over rows 1 .. ny-2 (``mk``, ``dk``: the mask
    and the diagonal of ``A`` on those rows). Shifted slices, so the loop vectorises."""
    size = U.size
    uc, ue, uw = U[nx : size - nx], U[nx + 1 : size - nx + 1], U[nx - 1 : size - nx - 1]
    un, us, oc = U[2 * nx :], U[: size - 2 * nx], out[nx : size - nx]
    for i in range(uc.size):
        lap = ue[i] + uw[i] + un[i] + us[i] - dk[i] * uc[i]
        oc[i] = mk[i] * (a * uc[i] + b * oc[i] + c * lap)


@numba.njit(cache=True, nogil=True, boundscheck=False)
def explicit_substeps(U, U_old, mask, deg, nx, n, a, b, c, disc, w, C):
    """``n`` substeps ``U+ = a U + b U- + c (-A U)`` on the unknowns (``mask`` 1.0, else
    0.0), each followed by the disc rows' relaxation; returns the new ``(U, U-)``.

    ``U`` and ``U-`` are flat grid arrays, 0 off the unknowns (kept 0 by ``mask``); the
    outer ring of the grid is blocked and never written.
    Diffusion is ``a = 1, b = 0``; the damped leapfrog ``a = 2 / (1 + g)``,
    ``b = -(1 - g) / (1 + g)``. The only implementation of the stencil.
    """
    m = disc.size
    keep = np.empty(m)
    relaxed = np.empty(m)
    size = U.size
    mk, dk = mask[nx : size - nx], deg[nx : size - nx]
    for _ in range(n):
        for k in range(m):
            keep[k] = U[disc[k]]
        _stencil_pass(U, U_old, mk, dk, nx, a, b, c)
        U, U_old = U_old, U
        for k in range(m):
            U[disc[k]] = keep[k]
        for k in range(m):
            i = disc[k]
            u = keep[k]
            minus_au = U[i + 1] + U[i - 1] + U[i + nx] + U[i - nx] - deg[i] * u
            relaxed[k] = u + ((1.0 - w[k]) * minus_au - w[k] * KAPPA * (u - C)) / KAPPA
        for k in range(m):
            U[disc[k]] = relaxed[k]
    return U, U_old


#: Most substeps one env step may take; beyond, the parameters are refused, not run.
MAX_SUBSTEPS = 100_000


class TimeSteppedField(PotentialField):
    """Base of the explicit fields: substep control, the state arrays, projection.

    Subclasses define :attr:`stability_limit` (the largest stable substep in seconds at
    ``cfl = 1``) and :meth:`_substep`.
    """

    def __init__(
        self,
        workspace: Workspace,
        *,
        boundary: Boundary = "dirichlet",
        C: float = 1.0,
        target_radius: float = 0.5,
        cfl: float = 0.9,
        substeps: int | None = None,
    ) -> None:
        super().__init__(workspace, boundary=boundary, C=C, target_radius=target_radius)
        cfl = positive("cfl", cfl)
        if cfl > 1.0:
            raise ValueError(
                f"cfl {cfl} is above the stability bound; allowed: 0 < cfl <= 1 "
                f"(a fraction of the largest stable substep)"
            )
        self.cfl = cfl
        if substeps is not None and (not isinstance(substeps, int | np.integer) or substeps < 1):
            raise ValueError(f"substeps must be a positive integer or None, got {substeps!r}")
        self.substeps = substeps
        self._harmonic = HarmonicField(
            workspace, boundary=boundary, C=C, target_radius=target_radius
        )
        self._U = np.zeros(workspace.shape)
        self._U_old = np.zeros(workspace.shape)  # the previous substep (wave) or unused
        self._U_prev_step = np.zeros(workspace.shape)

    # ---------------------------------------------------------------- substeps

    @property
    @abstractmethod
    def stability_limit(self) -> float:
        """Largest stable substep in seconds (the bound itself, ``cfl = 1``)."""

    @property
    def max_substep(self) -> float:
        """Largest substep used: ``cfl * stability_limit`` seconds."""
        return self.cfl * self.stability_limit

    def substeps_for(self, dt: float) -> int:
        """Number of substeps an env step of ``dt`` seconds takes.

        Raises
        ------
        ValueError
            With ``substeps`` fixed by the user, when ``dt / substeps`` breaks the bound.
        """
        if self.substeps is not None:
            tau = dt / self.substeps
            if tau > self.stability_limit * (1 + 1e-12):
                raise ValueError(
                    f"{type(self).__name__}: substep dt/substeps = {tau:.4g} s exceeds the "
                    f"stability bound {self.stability_limit:.4g} s; allowed: substeps >= "
                    f"{math.ceil(dt / self.stability_limit)} for dt = {dt}, or substeps=None"
                )
            return self.substeps
        n = dt / self.max_substep
        if not n <= MAX_SUBSTEPS:
            raise ValueError(
                f"{type(self).__name__}: a step of dt = {dt} s would take {n:.3g} substeps of "
                f"{self.max_substep:.3g} s (allowed: up to {MAX_SUBSTEPS:,}); lower the wave "
                f"speed or diffusivity, or dt, or use a coarser grid"
            )
        return max(1, math.ceil(n - 1e-9))

    def _check_step(self, dt: float) -> None:
        self.substeps_for(dt)

    # ---------------------------------------------------------------- lifecycle

    def _reset(self) -> None:
        self._harmonic.reset(self.targets, start=self._start)
        op = self._harmonic.operator
        self._unknown = op.unknown
        self._deg = op.deg
        self._mask = op.unknown.astype(float).ravel()
        self._U[...] = self._harmonic.u
        self._U_prev_step[...] = self._U
        self._reset_state()

    def _reset_state(self) -> None:
        """After ``U`` is set: the field is at rest (``U- = U``)."""
        self._U_old[...] = self._U

    def set_state(self, u: np.ndarray) -> None:
        """Replace ``U = C - V`` on the grid by ``u``, at rest (``dU/dt = 0``).

        For experiments from custom initial conditions (e.g. a single eigenmode). Call after
        :meth:`reset`; ``u`` must be finite, of the grid's shape, and 0 off the unknowns.
        """
        if self._targets is None:
            raise RuntimeError("call reset(targets) before set_state()")
        u = np.asarray(u, dtype=float)
        if u.shape != self.workspace.shape:
            raise ValueError(
                f"u has shape {u.shape}, expected the grid shape {self.workspace.shape}"
            )
        if not np.isfinite(u).all():
            raise ValueError("u must be finite")
        if np.any(u[~self._unknown] != 0.0):
            raise ValueError("u must be 0 on blocked and pinned cells")
        self._U[...] = u
        self._U_prev_step[...] = u
        self._last_dt = 0.0
        self._reset_state()

    def _step(self, dt: float) -> None:
        n = self.substeps_for(dt)
        flat, w = self._sink(self._unknown)
        a, b, c = self._coefficients(dt / n)
        self._U_prev_step[...] = self._U
        U, U_old = explicit_substeps(
            self._U.ravel(), self._U_old.ravel(), self._mask, self._deg.ravel(),
            self.workspace.shape[1], n, a, b, c, flat, w, float(self.C),
        )  # fmt: skip
        self._U, self._U_old = U.reshape(self.workspace.shape), U_old.reshape(self.workspace.shape)

    @abstractmethod
    def _coefficients(self, tau: float) -> tuple[float, float, float]:
        """``(a, b, c)`` of the substep ``U+ = a U + b U- + c (-A U)`` for a substep ``tau``."""

    # ---------------------------------------------------------------- queries

    def _u_at(self, flat: np.ndarray, previous: bool = False) -> np.ndarray:
        src = self._U_prev_step if previous else self._U
        return src.ravel()[flat]

    def _u_grid(self) -> np.ndarray:
        return self._U.copy()
