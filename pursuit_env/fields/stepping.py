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
from numba import types
from numba.extending import overload

from .._validate import positive, positive_int
from ..workspace import Workspace
from .base import FieldSample, PotentialField, _combine, _probe_combine, _stencil
from .harmonic import KAPPA, HarmonicField
from .operators import Boundary, _disc_weights, batch_disc_weights


def _rows(d, nx, size):
    """The degree over rows 1 .. ny-2: a slice of the grid array, or the uniform value.

    The compiled code takes the overload below (one specialisation per type of ``d``); this
    body is what runs with ``NUMBA_DISABLE_JIT=1``."""
    return d[nx : size - nx] if isinstance(d, np.ndarray) else d


@overload(_rows, jit_options={"cache": True})
def _rows_impl(d, nx, size):
    if isinstance(d, types.Array):
        return lambda d, nx, size: d[nx : size - nx]
    return lambda d, nx, size: d


def _at(d, i):
    """``d[i]``, or ``d`` itself for a uniform degree (compiled: the overload below)."""
    return d[i] if isinstance(d, np.ndarray) else d


@overload(_at, inline="always", jit_options={"cache": True})
def _at_impl(d, i):
    if isinstance(d, types.Array):
        return lambda d, i: d[i]
    return lambda d, i: d


@numba.njit(cache=True, nogil=True, boundscheck=False, inline="always")
def _point(uc, ue, uw, un, us, up, d, a, b, c):
    """``a U + b U- + c (-A U)`` at one cell, from ``U`` there and at its four neighbours."""
    lap = ue + uw + un + us - d * uc
    return a * uc + b * up + c * lap


@numba.njit(cache=True, nogil=True, boundscheck=False)
def _stencil_pass(U, out, d, nx, a, b, c):
    """``out = a U + b out + c (-A U)`` over rows 1 .. ny-2, all cells (off the unknowns the
    result is discarded). ``d``: the diagonal of ``A``, a grid array or, where it is the same
    on every unknown (Dirichlet walls: 4), that number, which saves a stream. Shifted
    slices, so the loop vectorises."""
    size = U.size
    uc, ue, uw = U[nx : size - nx], U[nx + 1 : size - nx + 1], U[nx - 1 : size - nx - 1]
    un, us, oc = U[2 * nx :], U[: size - 2 * nx], out[nx : size - nx]
    dk = _rows(d, nx, size)
    for i in range(uc.size):
        oc[i] = _point(uc[i], ue[i], uw[i], un[i], us[i], oc[i], _at(dk, i), a, b, c)


@numba.njit(cache=True, nogil=True, boundscheck=False)
def _stencil_pass_into(U, prev, out, d, nx, a, b, c):
    """:func:`_stencil_pass` with ``U-`` read from ``prev`` and the result written to a
    third array ``out``. (One function with ``prev is out`` would not vectorise: the
    compiler's overlap check sends aliased arrays down its scalar loop.)"""
    size = U.size
    uc, ue, uw = U[nx : size - nx], U[nx + 1 : size - nx + 1], U[nx - 1 : size - nx - 1]
    un, us = U[2 * nx :], U[: size - 2 * nx]
    pc, oc = prev[nx : size - nx], out[nx : size - nx]
    dk = _rows(d, nx, size)
    for i in range(uc.size):
        oc[i] = _point(uc[i], ue[i], uw[i], un[i], us[i], pc[i], _at(dk, i), a, b, c)


@numba.njit(cache=True, nogil=True, boundscheck=False)
def explicit_substeps(U, U_old, spare, off, deg, d, nx, n, a, b, c, disc, w, C):
    """``n`` substeps ``U+ = a U + b U- + c (-A U)`` on the unknowns, each followed by the
    disc rows' relaxation; returns the new ``(U, U-)``.

    ``U`` and ``U-`` are flat grid arrays, 0 off the unknowns (walls, a pinned start,
    cut-off components). A pass computes every cell of rows 1 .. ny-2; off the unknowns
    the result is exactly 0 wherever the cell and its four neighbours are 0, so only the
    cells listed in ``off``, those with an unknown neighbour, are set back to 0 after it
    (cheaper than masking every cell). The grid's first and last rows are blocked and
    never written; its first and last columns are blocked and reset with the rest of
    ``off``. ``deg`` is the diagonal of ``A`` on the grid and ``d`` the same or its
    uniform value (see :func:`_stencil_pass`).
    Diffusion is ``a = 1, b = 0``; the damped leapfrog ``a = 2 / (1 + g)``,
    ``b = -(1 - g) / (1 + g)``. The only implementation of the stencil.

    Each substep writes the new level over ``U-``; with a non-empty ``spare`` the second
    one writes into ``spare`` instead, so the input ``U`` survives the call untouched
    (the field's "before the step" level, kept without a copy) and the levels go on
    alternating between ``U-`` and ``spare`` (whose first and last rows, never written,
    must be 0 like every level's).
    """
    m = disc.size
    keep = np.empty(m)
    relaxed = np.empty(m)
    for s in range(n):
        for k in range(m):
            keep[k] = U[disc[k]]
        if s == 1 and spare.size:
            _stencil_pass_into(U, U_old, spare, d, nx, a, b, c)
            U, U_old = spare, U
        else:
            _stencil_pass(U, U_old, d, nx, a, b, c)
            U, U_old = U_old, U
        for k in range(off.size):
            U[off[k]] = 0.0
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


@numba.njit(cache=True, nogil=True)
def batch_substeps(S, roles, run, off, deg, d, nx, n, a, b, c, ptr, disc, w, C):
    """:func:`explicit_substeps` for every copy ``e`` of a batch with ``run[e]`` (each
    computed alone, so the result does not depend on ``B``).

    ``S`` ``(B, 3, n_cells)`` holds three grids per copy; ``roles[e]`` names which one holds
    ``U``, which ``U-`` and which the level before the last step (``P``). A step keeps
    ``U`` as the new ``P`` and rotates the levels through the other two grids, so no grid
    is copied. Copy ``e``'s disc cells are ``disc[ptr[e]:ptr[e + 1]]``.
    """
    for e in range(S.shape[0]):
        if not run[e] or n == 0:
            continue
        u, um = roles[e, 0], roles[e, 1]
        spare = 3 - u - um
        explicit_substeps(
            S[e, u], S[e, um], S[e, spare], off, deg, d, nx, n, a, b, c,
            disc[ptr[e] : ptr[e + 1]], w[ptr[e] : ptr[e + 1]], C,
        )  # fmt: skip
        if n == 1:
            roles[e, 0], roles[e, 1] = um, u
        elif n % 2 == 0:
            roles[e, 0], roles[e, 1] = spare, um
        else:
            roles[e, 0], roles[e, 1] = um, spare
        roles[e, 2] = u


@numba.njit(cache=True, nogil=True)
def gather_levels(S, roles, flat, previous):
    """``U`` of copy ``e`` at cells ``flat[e]`` (``(B, m)``), now or before the last step."""
    out = np.empty(flat.shape)
    r = 2 if previous else 0
    for e in range(flat.shape[0]):
        level = S[e, roles[e, r]]
        for t in range(flat.shape[1]):
            out[e, t] = level[flat[e, t]]
    return out


@numba.njit(cache=True, nogil=True)
def probe_levels(S, roles, p, h, ny, nx, occupancy, neumann, last_dt, C):
    """:meth:`~pursuit_env.fields.base.PotentialField.probe` of copy 0 in one call: the
    stencil of points ``p`` ``(m, 2)``, ``U`` there now and (with ``last_dt`` > 0) before
    the last step (:func:`gather_levels`), and :func:`~pursuit_env.fields.base._probe_combine`."""
    flat, wgt = _stencil(p, h, ny, nx)
    cells = flat.reshape(1, -1)
    now = gather_levels(S, roles, cells, False).reshape(flat.shape)
    before = now if last_dt == 0.0 else gather_levels(S, roles, cells, True).reshape(flat.shape)
    return _probe_combine(now, before, flat, occupancy, wgt, h, neumann, last_dt, C)


def _stencil_terms(unknown: np.ndarray, deg: np.ndarray) -> tuple[np.ndarray, float | np.ndarray]:
    """``off`` and ``d`` of :func:`explicit_substeps` for an operator's unknowns and degree:
    the cells of rows 1 .. ny-2 off the unknowns with an unknown among their four
    neighbours, and the degree (a number where it is the same on every unknown)."""
    nx = unknown.shape[1]
    near = np.zeros_like(unknown)
    near[1:] |= unknown[:-1]
    near[:-1] |= unknown[1:]
    near[:, 1:] |= unknown[:, :-1]
    near[:, :-1] |= unknown[:, 1:]
    edge = (near & ~unknown).ravel()
    off = np.flatnonzero(edge[nx:-nx]) + nx
    on = deg[unknown]
    uniform = on.size and np.all(on == on[0])
    return off.astype(np.int64), float(on[0]) if uniform else np.ascontiguousarray(deg.ravel())


#: Most substeps one env step may take; beyond, the parameters are refused, not run.
MAX_SUBSTEPS = 100_000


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

    def _plan(self, dt: float) -> tuple[int, float, float, float]:
        """``(n, a, b, c)`` of an env step of ``dt``: :meth:`substeps_for` and
        :meth:`_coefficients` of ``dt / n`` (raising as they do), kept while ``dt`` and
        :meth:`_plan_key` stay the same."""
        key = self._plan_key()
        memo = self._plan_memo
        if key is not None and memo[0] == dt and memo[1] == key and memo[3] == MAX_SUBSTEPS:
            return memo[2]
        n = self.substeps_for(dt)
        plan = (n, *self._coefficients(dt / n))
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
        ptr, disc, w = batch_disc_weights(
            np.ascontiguousarray(centres, dtype=float), counts, float(self.target_radius),
            self.workspace.cell_size, self._unknown,
        )  # fmt: skip
        self._advance(dt, ptr, disc, w, run)

    def sample_copies(
        self, points: np.ndarray, previous: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """``U`` ``(B, m)`` and ``grad U`` ``(B, m, 2)`` of copy ``e`` at ``points[e]``
        ``(B, m, 2)``: the sampling of :meth:`value` / :meth:`gradient`, per copy."""
        ws = self.workspace
        B, m = points.shape[:2]
        p = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
        flat, wgt = _stencil(p, ws.cell_size, *ws.shape)
        vals = self._u_at_copies(flat.reshape(B, -1), previous).reshape(flat.shape)
        u, g = _combine(
            vals, flat, ws.occupancy.ravel(), wgt, ws.cell_size, self.boundary == "neumann"
        )
        return u.reshape(B, m), g.reshape(B, m, 2)

    def _alloc(self, batch: int) -> None:
        n = self.workspace.occupancy.size
        self._S = np.zeros((batch, 3, n))  # three grids per copy (see batch_substeps)
        self._roles = np.tile(np.arange(3, dtype=np.int64), (batch, 1))  # U, U-, before
        self._ptr1 = np.zeros(2, dtype=np.int64)  # one copy's disc pointers, [0, m]
        self._run1 = np.ones(1, dtype=bool)  # one copy runs

    @property
    def _U(self) -> np.ndarray:
        return self._S[0, self._roles[0, 0]].reshape(self.workspace.shape)

    def _reset(self) -> None:
        self._start_copy(0, self.targets, self._start)

    def _start_copy(self, e: int, targets: np.ndarray, start: np.ndarray | None) -> None:
        """Copy ``e`` at the harmonic solution of ``targets``, at rest."""
        self._harmonic.reset(targets, start=start)
        op = self._harmonic.operator  # BVP-2: the operator of this start
        if getattr(self, "_unknown", None) is not op.unknown:
            self._unknown, self._deg = op.unknown, op.deg
            self._off, self._d = _stencil_terms(op.unknown, op.deg)
            self._deg_flat = op.deg.ravel()
        u = self._harmonic.u.ravel()
        self._S[e, :] = u
        self._roles[e] = (0, 1, 2)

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
        self._S[0, :] = u.ravel()
        self._last_dt = 0.0

    def _step(self, dt: float) -> None:
        if self._S.shape[0] == 1:  # one copy: no batch bookkeeping, the plan kept per dt
            n, a, b, c = self._plan(dt)
            disc, w = _disc_weights(
                np.ascontiguousarray(self.targets, dtype=float).reshape(-1, 2),
                float(self.target_radius), self.workspace.cell_size, self._unknown,
            )  # fmt: skip
            ptr = self._ptr1
            ptr[1] = disc.size
            batch_substeps(
                self._S, self._roles, self._run1, self._off, self._deg_flat, self._d,
                self.workspace.shape[1], n, a, b, c, ptr, disc, w, float(self.C),
            )  # fmt: skip
            return
        disc, w = self._sink(self._unknown)  # several copies: step copy 0 alone
        B = self._S.shape[0]
        ptr = np.full(B + 1, disc.size, dtype=np.int64)
        ptr[0] = 0
        run = np.zeros(B, dtype=bool)
        run[0] = True
        self._advance(dt, ptr, disc, w, run)

    def _advance(
        self, dt: float, ptr: np.ndarray, disc: np.ndarray, w: np.ndarray, run: np.ndarray
    ) -> None:
        """The substeps of every copy with ``run``; copy ``e``'s disc is
        ``disc[ptr[e]:ptr[e + 1]]`` with weights ``w[ptr[e]:ptr[e + 1]]``."""
        n, a, b, c = self._plan(dt)
        args = (self._off, self._deg_flat, self._d, self.workspace.shape[1], n, a, b, c)
        threads = getattr(self, "_threads", 1)
        if threads == 1:
            batch_substeps(self._S, self._roles, run, *args, ptr, disc, w, float(self.C))
            return
        if self._pool is None:
            from concurrent.futures import ThreadPoolExecutor

            self._pool = ThreadPoolExecutor(threads, thread_name_prefix="pursuit-field")
        edges = np.linspace(0, ptr.size - 1, threads + 1).astype(int)
        jobs = [
            self._pool.submit(
                batch_substeps,
                self._S[lo:hi],
                self._roles[lo:hi],
                run[lo:hi],
                *args,
                ptr[lo : hi + 1] - ptr[lo],
                disc[ptr[lo] : ptr[hi]],
                w[ptr[lo] : ptr[hi]],
                float(self.C),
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
        """See :meth:`PotentialField.probe`; here one compiled call (:func:`probe_levels`)."""
        ws = self.workspace
        p = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
        parts = probe_levels(
            self._S, self._roles, p, ws.cell_size, *ws.shape, ws.occupancy.ravel(),
            self.boundary == "neumann", self._last_dt if time_derivative else 0.0, self.C,
        )  # fmt: skip
        return FieldSample(*parts)

    def _u_at(self, flat: np.ndarray, previous: bool = False) -> np.ndarray:
        return self._u_at_copies(np.asarray(flat).reshape(1, -1), previous)[0]

    def _u_at_copies(self, flat: np.ndarray, previous: bool = False) -> np.ndarray:
        return gather_levels(self._S, self._roles, flat, previous)

    def _u_grid(self) -> np.ndarray:
        return self._U.copy()
