"""Explicit time stepping shared by the diffusion (eq. 38) and wave (eq. 3) fields.

The state is ``U = C - V`` on the whole grid (float64, 0 on blocked and pinned cells),
advanced with the 5-point stencil by the kernels of :mod:`~pursuit_env.fields.substeps`. Boundary conditions are those of the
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
from collections.abc import Callable

import numpy as np

from .._validate import positive, positive_int
from ..workspace import Workspace
from .base import FieldSample, PotentialField, _combine, _stencil
from .harmonic import HarmonicField
from .operators import Boundary, batch_disc_weights
from .substeps import (
    NOW,
    DiscSinks,
    SubstepPlan,
    batch_substeps,
    gather_levels,
    one_copy_substeps,
    probe_copy_levels,
    probe_levels,
    stencil_of,
)

#: Most substeps one env step may take; beyond, the parameters are refused, not run.
MAX_SUBSTEPS = 100_000

#: ``U`` (as a fraction of ``C``) below which a probe of a stepped field reads the harmonic
#: field of the same targets instead, value and gradient, with zero time derivatives.
#:
#: Why: the stepped ``U`` carries an absolute round-off of a few ``1e-16 C``, made near the
#: targets (where ``U`` is of order ``C``) and carried everywhere by the waves; it does not
#: shrink with ``U``. Along a corridor with Dirichlet walls ``U`` falls geometrically (1 m
#: wide: about ``1e-114`` after 200 m at 1 m cells), so far enough away the stepped field
#: is round-off alone and its gradient points anywhere (a wave pursuer 200 m down a spiral
#: shuttled back and forth). Measured after 60 s at rest on a 200 m spiral, the largest
#: ``U`` with a relative error above 1e-2 was 3e-15 (damping 1), 8e-17 (3), 7.5e-24 (12)
#: and 6e-64 (30), while the error itself stayed below 7e-16 (tested in
#: ``tests/fields/test_stepping.py``). The
#: harmonic field (Green's functions, sums of one sign) keeps full relative precision
#: there and is the stepped field's own static limit: with targets at rest the two agree
#: to round-off. ``1e-12`` leaves a margin of over 1000 above the round-off.
PRECISION_FLOOR = 1e-12


class TimeSteppedField(PotentialField):
    """Base of the explicit fields: substep control, the state arrays, projection.

    Subclasses define :attr:`stability_limit` (the largest stable substep in seconds at
    ``cfl = 1``), :meth:`_coefficients` (the substep's ``a, b, c``) and, to have the plan
    kept between steps, :meth:`_plan_key`.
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
        self._plan_memo: tuple = (None,) * 4  # (dt, _plan_key(), plan, MAX_SUBSTEPS): _plan
        # the Stencil of the last reset's operator, as the plain tuple the kernels take
        self._stencil: tuple | None = None
        self._harmonic = HarmonicField(
            workspace, boundary=boundary, C=C, target_radius=target_radius
        )
        self._alloc(1)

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

    def _plan_key(self) -> tuple | None:
        """Every attribute :attr:`stability_limit` and :meth:`_coefficients` read: the key,
        with ``dt``, of the substep plan :meth:`_plan` keeps. None (here): no plan is kept,
        it is computed on every step; subclasses that know their parameters return them."""
        return None

    def _plan(self, dt: float) -> SubstepPlan:
        """``(n, a, b, c)`` of an env step of ``dt``: :meth:`substeps_for` and
        :meth:`_coefficients` of ``dt / n`` (raising as they do), kept while ``dt`` and
        :meth:`_plan_key` stay the same."""
        key = self._plan_key()
        memo = self._plan_memo
        if key is not None and memo[0] == dt and memo[1] == key and memo[3] == MAX_SUBSTEPS:
            return memo[2]
        n = self.substeps_for(dt)
        plan = SubstepPlan(n, *self._coefficients(dt / n))
        if key is not None:
            self._plan_memo = (dt, key, plan, MAX_SUBSTEPS)
        return plan

    def _check_step(self, dt: float) -> None:
        self._plan(dt)

    # ---------------------------------------------------------------- lifecycle

    # ---------------------------------------------------------------- copies

    def make_copies(self, batch: int, threads: int = 1) -> None:
        """Hold ``batch`` independent copies of the state, for the batched env
        (:mod:`pursuit_env.vector`); the single-field methods act on copy 0.

        ``threads`` > 1 steps the copies in that many threads (the kernel releases the
        GIL); each copy is computed alone, so the result does not depend on it.
        """
        batch, threads = positive_int("batch", batch), positive_int("threads", threads)
        self._alloc(batch)
        self._threads = min(threads, batch)
        self._pool = None

    def start_copy(self, e: int, targets: np.ndarray, start: np.ndarray | None = None) -> None:
        """Start copy ``e`` at the harmonic solution of ``targets`` ``(k, 2)``, at rest."""
        self._start_copy(e, self._check_targets(targets), self._check_start(start))

    def step_copies(self, dt: float, targets: list[np.ndarray | None]) -> None:
        """Advance copy ``e`` by ``dt`` with its targets ``targets[e]`` ``(k, 2)`` or ``(2,)``
        (free points, not checked again), or leave it as it is where ``targets[e]`` is None."""
        run = np.array([t is not None for t in targets], dtype=bool)
        points = [np.zeros((0, 2)) if t is None else np.reshape(t, (-1, 2)) for t in targets]
        counts = np.array([len(p) for p in points], dtype=np.int64)
        centres = np.concatenate(points) if points else np.zeros((0, 2))
        self._step_packed(dt, centres, counts, run)

    def _step_packed(
        self, dt: float, centres: np.ndarray, counts: np.ndarray, run: np.ndarray
    ) -> None:
        """:meth:`step_copies` with the targets packed: copy ``e`` (where ``run[e]``) has
        the next ``counts[e]`` rows of ``centres`` ``(M, 2)``, the others none."""
        ptr, cells, weights = batch_disc_weights(
            np.ascontiguousarray(centres, dtype=float), counts, float(self.target_radius),
            self.workspace.cell_size, self._unknown,
        )  # fmt: skip
        self._advance(dt, DiscSinks(ptr, cells, weights, float(self.C)), run)

    def sample_copies(
        self, points: np.ndarray, previous: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """``U`` ``(B, m)`` and ``grad U`` ``(B, m, 2)`` of copy ``e`` at ``points[e]``
        ``(B, m, 2)``: the sampling of :meth:`value` / :meth:`gradient`, per copy."""
        B, m = points.shape[:2]
        p = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
        flat, wgt = _stencil(p, self._sampling)
        vals = self._u_at_copies(flat.reshape(B, -1), previous).reshape(flat.shape)
        u, g = _combine(vals, flat, wgt, self._sampling)
        return u.reshape(B, m), g.reshape(B, m, 2)

    def _alloc(self, batch: int) -> None:
        n = self.workspace.occupancy.size
        self._grids = np.zeros((batch, 3, n))  # three grids per copy (see batch_substeps)
        # per copy, the grid of each level: U now, U-, U before the step (see batch_substeps)
        self._level_grid = np.tile(np.arange(3, dtype=np.int64), (batch, 1))

    @property
    def _U(self) -> np.ndarray:
        return self._grids[0, self._level_grid[0, NOW]].reshape(self.workspace.shape)

    def _reset(self) -> None:
        self._start_copy(0, self.targets, self._start)

    def _start_copy(self, e: int, targets: np.ndarray, start: np.ndarray | None) -> None:
        """Copy ``e`` at the harmonic solution of ``targets``, at rest."""
        self._harmonic.reset(targets, start=start)
        op = self._harmonic.operator  # BVP-2: the operator of this start
        if getattr(self, "_unknown", None) is not op.unknown:
            self._unknown = op.unknown
            self._stencil = tuple(stencil_of(op.unknown, op.deg))  # a Stencil, plain
        u = self._harmonic.u.ravel()
        self._grids[e, :] = u
        self._level_grid[e] = (0, 1, 2)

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
        self._grids[0, :] = u.ravel()
        self._last_dt = 0.0

    def _step(self, dt: float) -> None:
        if self._grids.shape[0] == 1:  # one copy: no batch bookkeeping, the plan kept per dt
            targets = (
                np.ascontiguousarray(self.targets, dtype=float).reshape(-1, 2),
                float(self.target_radius), self.workspace.cell_size, self._unknown,
                float(self.C),
            )  # a TargetDiscs, plain  # fmt: skip
            plan = tuple(self._plan(dt))
            one_copy_substeps(self._grids, self._level_grid, self._stencil, plan, targets)
            return
        cells, weights = self._sink(self._unknown)  # several copies: step copy 0 alone
        B = self._grids.shape[0]
        ptr = np.full(B + 1, cells.size, dtype=np.int64)
        ptr[0] = 0
        run = np.zeros(B, dtype=bool)
        run[0] = True
        self._advance(dt, DiscSinks(ptr, cells, weights, float(self.C)), run)

    def _advance(self, dt: float, sinks: DiscSinks, run: np.ndarray) -> None:
        """The substeps of every copy with ``run``; copy ``e``'s disc is ``sinks``'
        ``ptr[e]:ptr[e + 1]``."""
        plan = self._plan(dt)
        threads = getattr(self, "_threads", 1)
        if threads == 1:
            batch_substeps(
                self._grids, self._level_grid, run, self._stencil, tuple(plan), tuple(sinks)
            )
            return
        if self._pool is None:
            from concurrent.futures import ThreadPoolExecutor

            self._pool = ThreadPoolExecutor(threads, thread_name_prefix="pursuit-field")
        ptr = sinks.ptr
        edges = np.linspace(0, ptr.size - 1, threads + 1).astype(int)
        jobs = [
            self._pool.submit(
                batch_substeps,
                self._grids[lo:hi],
                self._level_grid[lo:hi],
                run[lo:hi],
                self._stencil,
                tuple(plan),
                (  # this thread's copies' DiscSinks, plain
                    ptr[lo : hi + 1] - ptr[lo],
                    sinks.cells[ptr[lo] : ptr[hi]],
                    sinks.weights[ptr[lo] : ptr[hi]],
                    sinks.C,
                ),
            )  # fmt: skip
            for lo, hi in zip(edges[:-1], edges[1:], strict=True)
            if hi > lo
        ]
        for j in jobs:
            j.result()

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_pool"] = None  # threads do not pickle; a new pool starts on demand
        return state

    @abstractmethod
    def _coefficients(self, tau: float) -> tuple[float, float, float]:
        """``(a, b, c)`` of the substep ``U+ = a U + b U- + c (-A U)`` for a substep ``tau``."""

    # ---------------------------------------------------------------- queries

    def probe(self, points: np.ndarray, *, time_derivative: bool = True) -> FieldSample:
        """See :meth:`PotentialField.probe`; here one compiled call (:func:`probe_levels`).

        Where ``U`` at a point is below :data:`PRECISION_FLOOR` ``* C`` the stepped field
        has no relative precision left, and the point reads the harmonic field of the same
        targets instead (see :data:`PRECISION_FLOOR`).
        """
        p = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
        last_dt = self._last_dt if time_derivative else 0.0
        *parts, u = probe_levels(self._grids, self._level_grid, p, self._sampling, last_dt, self.C)
        sample = FieldSample(*parts)
        low = u < PRECISION_FLOOR * self.C
        if low.any():
            self._harmonic._reset_trusted(self.targets, self._start)
            _read_harmonic(sample, low, self._harmonic.probe(p[low], time_derivative=False))
        return sample

    def probe_copies(
        self,
        points: np.ndarray,
        last_dt: np.ndarray,
        targets_of: Callable[[int], np.ndarray],
        *,
        time_derivative: bool = True,
    ) -> FieldSample:
        """:meth:`probe` of every copy ``e`` at its points ``points[e]`` ``(B, m, 2)``, its
        time derivatives over its own last step of ``last_dt[e]`` seconds (zeros where that
        is 0, or everywhere with ``time_derivative=False``): shapes ``(B, m)`` and
        ``(B, m, 2)``, in one compiled call (:func:`probe_copy_levels`).

        ``targets_of(e)`` gives copy ``e``'s targets ``(k, 2)``, read only for a copy with a
        point below :data:`PRECISION_FLOOR` (the harmonic field of its targets is solved
        there, as :meth:`probe` does).
        """
        p = np.ascontiguousarray(points, dtype=float)
        dts = np.ascontiguousarray(last_dt, dtype=float)
        if not time_derivative:
            dts = np.zeros_like(dts)
        *parts, u = probe_copy_levels(self._grids, self._level_grid, p, self._sampling, dts, self.C)
        sample = FieldSample(*parts)
        low = u < PRECISION_FLOOR * self.C
        for e in np.flatnonzero(low.any(axis=1)):
            self._harmonic._reset_trusted(targets_of(e))
            at = sample_rows(sample, e)
            _read_harmonic(at, low[e], self._harmonic.probe(p[e][low[e]], time_derivative=False))
        return sample

    def _u_at(self, flat: np.ndarray, previous: bool = False) -> np.ndarray:
        return self._u_at_copies(np.asarray(flat).reshape(1, -1), previous)[0]

    def _u_at_copies(self, flat: np.ndarray, previous: bool = False) -> np.ndarray:
        return gather_levels(self._grids, self._level_grid, flat, previous)

    def _u_grid(self) -> np.ndarray:
        return self._U.copy()


def sample_rows(sample: FieldSample, e: int) -> FieldSample:
    """Copy ``e`` of a :meth:`TimeSteppedField.probe_copies` sample, as views."""
    return FieldSample(*(part[e] for part in vars(sample).values()))


def _read_harmonic(sample: FieldSample, low: np.ndarray, harmonic: FieldSample) -> None:
    """Write the harmonic probe ``harmonic`` into ``sample`` (in place) at the points
    ``low``: its value and gradient, and zero time derivatives (a static field)."""
    sample.value[low] = harmonic.value
    sample.gradient[low] = harmonic.gradient
    sample.time_derivative[low] = 0.0
    sample.time_derivative_gradient[low] = 0.0
