"""Compiled substeps of the diffusion (eq. 38) and wave (eq. 3) fields, and their reads.

One substep on the unknowns of the grid is

    U+ = a U + b U- + c (-A U),

forward Euler for diffusion (``a = 1, b = 0``) and the damped leapfrog for the wave
(``a = 2 / (1 + g)``, ``b = -(1 - g) / (1 + g)``, ``g = gamma tau / 2``), with ``A`` the
negative 5-point Laplacian of :mod:`~pursuit_env.fields.operators`. Disc cells sit the
substep out; after it each relaxes its own sink row of :mod:`~pursuit_env.fields.harmonic`
in one Jacobi sweep,

    U_i <- U_i + ((1 - w_i) (-A U)_i - w_i kappa (U_i - C)) / kappa.

The readable twin of both is :func:`pursuit_env.fields.reference.substeps`. What the
kernels share travels in bundles: :class:`Stencil` (the operator, fixed per map and
start), :class:`SubstepPlan` (``n`` and ``a, b, c``, fixed per ``dt``), :class:`DiscSink`
(one copy's target disc) and :class:`DiscSinks` (those of a batch). A kernel unpacks
each bundle by position, so it takes the NamedTuple or the plain tuple of its fields; the
fields pass plain tuples (``tuple(bundle)``), which numba types in C at every call, where
a NamedTuple costs it 1-2 us in Python.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
from numba import types
from numba.extending import overload

from .base import _probe_combine, _stencil
from .harmonic import KAPPA
from .operators import _disc_weights

__all__ = [
    "BEFORE_STEP",
    "NOW",
    "PREVIOUS",
    "DiscSink",
    "DiscSinks",
    "Stencil",
    "SubstepPlan",
    "TargetDiscs",
    "batch_substeps",
    "explicit_substeps",
    "gather_levels",
    "one_copy_substeps",
    "probe_copy_levels",
    "probe_levels",
    "stencil_of",
]

#: Columns of a batch's ``level_grid`` ``(B, 3)``: which of a copy's three grids holds
#: ``U`` now, ``U-`` (the level one substep before) and ``U`` before the last env step.
NOW, PREVIOUS, BEFORE_STEP = 0, 1, 2


class Stencil(NamedTuple):
    """The 5-point stencil of ``A`` on the flat grid, as the substeps read it.

    Built by :func:`stencil_of` once per operator (map, boundary, BVP-2 start).
    """

    #: Cells of rows 1 .. ny-2 off the unknowns with an unknown among their four
    #: neighbours: the only ones a pass can leave non-zero off the unknowns (reset to 0).
    off: np.ndarray
    #: Diagonal of ``A`` on the flat grid (0 off the unknowns).
    degree: np.ndarray
    #: ``degree`` again, or where it is the same on every unknown (Dirichlet walls: 4)
    #: that number, which saves a stream in the pass.
    pass_degree: float | np.ndarray
    #: Cells per grid row.
    nx: int


class SubstepPlan(NamedTuple):
    """``n`` substeps ``U+ = a U + b U- + c (-A U)`` of one env step."""

    n: int
    a: float
    b: float
    c: float


class DiscSink(NamedTuple):
    """One copy's target disc: its cells (flat grid indices), weights ``w`` in (0, 1], and
    ``C``, the value ``U`` takes on a cell of full weight (``V = 0``)."""

    cells: np.ndarray
    weights: np.ndarray
    C: float


class DiscSinks(NamedTuple):
    """The discs of a batch: copy ``e``'s cells and weights at ``ptr[e]:ptr[e + 1]``."""

    ptr: np.ndarray
    cells: np.ndarray
    weights: np.ndarray
    C: float


class TargetDiscs(NamedTuple):
    """One copy's targets, before their discs are laid on the grid
    (:func:`~pursuit_env.fields.operators.disc_weights`)."""

    #: ``(k, 2)`` disc centres in metres.
    centres: np.ndarray
    radius: float
    #: Cell size in metres.
    h: float
    #: ``(ny, nx)`` bool: the cells that may carry weight (the unknowns).
    eligible: np.ndarray
    C: float


def stencil_of(unknown: np.ndarray, degree: np.ndarray) -> Stencil:
    """The :class:`Stencil` of an operator from its unknown cells and degree ``(ny, nx)``."""
    nx = unknown.shape[1]
    near = np.zeros_like(unknown)
    near[1:] |= unknown[:-1]
    near[:-1] |= unknown[1:]
    near[:, 1:] |= unknown[:, :-1]
    near[:, :-1] |= unknown[:, 1:]
    edge = (near & ~unknown).ravel()
    off = (np.flatnonzero(edge[nx:-nx]) + nx).astype(np.int64)
    flat = np.ascontiguousarray(degree.ravel())
    on = degree[unknown]
    uniform = on.size and np.all(on == on[0])
    return Stencil(off, flat, float(on[0]) if uniform else flat, nx)


def _degree_rows(degree, nx, size):
    """The pass degree over rows 1 .. ny-2: a slice of the grid array, or the uniform value.

    Compiled code takes the overload below (one specialisation per type of ``degree``);
    this body runs with ``NUMBA_DISABLE_JIT=1``."""
    return degree[nx : size - nx] if isinstance(degree, np.ndarray) else degree


@overload(_degree_rows, jit_options={"cache": True})
def _degree_rows_overload(degree, nx, size):
    if isinstance(degree, types.Array):
        return lambda degree, nx, size: degree[nx : size - nx]
    return lambda degree, nx, size: degree


def _degree_at(degree, i):
    """``degree[i]``, or ``degree`` itself where it is uniform (compiled: the overload)."""
    return degree[i] if isinstance(degree, np.ndarray) else degree


@overload(_degree_at, inline="always", jit_options={"cache": True})
def _degree_at_overload(degree, i):
    if isinstance(degree, types.Array):
        return lambda degree, i: degree[i]
    return lambda degree, i: degree


@numba.njit(cache=True, nogil=True, boundscheck=False, inline="always")
def _updated_cell(u, around, u_minus, degree, abc):
    """``a U + b U- + c (-A U)`` at one cell: ``U`` there, ``around`` the sum of ``U`` at
    its four neighbours (east + west + north + south), ``U-`` there, the degree."""
    a, b, c = abc
    lap = around - degree * u
    return a * u + b * u_minus + c * lap


@numba.njit(cache=True, nogil=True, boundscheck=False)
def _stencil_pass(U, out, pass_degree, nx, abc):
    """``out = a U + b out + c (-A U)`` over rows 1 .. ny-2, all cells (off the unknowns the
    result is discarded), ``abc = (a, b, c)``. Shifted slices, so the loop vectorises."""
    size = U.size
    uc, ue, uw = U[nx : size - nx], U[nx + 1 : size - nx + 1], U[nx - 1 : size - nx - 1]
    un, us, oc = U[2 * nx :], U[: size - 2 * nx], out[nx : size - nx]
    dk = _degree_rows(pass_degree, nx, size)
    for i in range(uc.size):
        around = ue[i] + uw[i] + un[i] + us[i]
        oc[i] = _updated_cell(uc[i], around, oc[i], _degree_at(dk, i), abc)


@numba.njit(cache=True, nogil=True, boundscheck=False)
def _stencil_pass_into(U, prev, out, pass_degree, nx, abc):
    """:func:`_stencil_pass` with ``U-`` read from ``prev`` and the result written to a
    third array ``out``. (One function with ``prev is out`` would not vectorise: the
    compiler's overlap check sends aliased arrays down its scalar loop.)"""
    size = U.size
    uc, ue, uw = U[nx : size - nx], U[nx + 1 : size - nx + 1], U[nx - 1 : size - nx - 1]
    un, us = U[2 * nx :], U[: size - 2 * nx]
    pc, oc = prev[nx : size - nx], out[nx : size - nx]
    dk = _degree_rows(pass_degree, nx, size)
    for i in range(uc.size):
        around = ue[i] + uw[i] + un[i] + us[i]
        oc[i] = _updated_cell(uc[i], around, pc[i], _degree_at(dk, i), abc)


@numba.njit(cache=True, nogil=True, boundscheck=False)
def explicit_substeps(U, U_old, spare, stencil, plan, sink):
    """``plan.n`` substeps on the unknowns, each followed by the disc rows' relaxation;
    returns the new ``(U, U-)``. The only implementation of the stencil.

    Parameters
    ----------
    U, U_old : (ny * nx,) float arrays
        ``U`` and ``U-``, 0 off the unknowns (walls, a pinned start, cut-off components).
    spare : (ny * nx,) or (0,) float array
        Non-empty: the second substep writes into it instead of over ``U-``, so the input
        ``U`` survives the call untouched (the field's "before the step" level, kept
        without a copy) and the levels go on alternating between ``U-`` and ``spare``
        (whose first and last rows, never written, must be 0 like every level's).
    stencil : Stencil
    plan : SubstepPlan
    sink : DiscSink

    Notes
    -----
    A pass computes every cell of rows 1 .. ny-2; off the unknowns the result is exactly 0
    wherever the cell and its four neighbours are 0, so only ``stencil.off`` is set back
    to 0 after it (cheaper than masking every cell). The grid's first and last rows are
    blocked and never written; its first and last columns are blocked and reset with the
    rest of ``off``.
    """
    off, degree, pass_degree, nx = stencil
    n, a, b, c = plan
    abc = (a, b, c)
    disc, w, C = sink
    m = disc.size
    keep = np.empty(m)
    relaxed = np.empty(m)
    for s in range(n):
        for k in range(m):
            keep[k] = U[disc[k]]
        if s == 1 and spare.size:
            _stencil_pass_into(U, U_old, spare, pass_degree, nx, abc)
            U, U_old = spare, U
        else:
            _stencil_pass(U, U_old, pass_degree, nx, abc)
            U, U_old = U_old, U
        for k in range(off.size):
            U[off[k]] = 0.0
        for k in range(m):
            U[disc[k]] = keep[k]
        for k in range(m):
            i = disc[k]
            u = keep[k]
            minus_au = U[i + 1] + U[i - 1] + U[i + nx] + U[i - nx] - degree[i] * u
            relaxed[k] = u + ((1.0 - w[k]) * minus_au - w[k] * KAPPA * (u - C)) / KAPPA
        for k in range(m):
            U[disc[k]] = relaxed[k]
    return U, U_old


@numba.njit(cache=True, nogil=True)
def batch_substeps(grids, level_grid, run, stencil, plan, sinks):
    """:func:`explicit_substeps` for every copy ``e`` of a batch with ``run[e]`` (each
    computed alone, so the result does not depend on ``B``).

    ``grids`` ``(B, 3, ny * nx)`` holds three grids per copy; ``level_grid[e]`` names the
    one that holds ``U`` (column :data:`NOW`), ``U-`` (:data:`PREVIOUS`) and the level
    before the last step (:data:`BEFORE_STEP`). A step keeps ``U`` as the new level before
    the step and rotates the levels through the other two grids, so no grid is copied.
    Copy ``e``'s disc is ``sinks``' ``ptr[e]:ptr[e + 1]``.
    """
    n = plan[0]
    ptr, cells, weights, C = sinks
    for e in range(grids.shape[0]):
        if not run[e] or n == 0:
            continue
        u, um = level_grid[e, NOW], level_grid[e, PREVIOUS]
        spare = 3 - u - um
        sink = DiscSink(cells[ptr[e] : ptr[e + 1]], weights[ptr[e] : ptr[e + 1]], C)
        explicit_substeps(grids[e, u], grids[e, um], grids[e, spare], stencil, plan, sink)
        if n == 1:
            level_grid[e, NOW], level_grid[e, PREVIOUS] = um, u
        elif n % 2 == 0:
            level_grid[e, NOW], level_grid[e, PREVIOUS] = spare, um
        else:
            level_grid[e, NOW], level_grid[e, PREVIOUS] = um, spare
        level_grid[e, BEFORE_STEP] = u


@numba.njit(cache=True, nogil=True)
def one_copy_substeps(grids, level_grid, stencil, plan, targets):
    """:func:`batch_substeps` of a batch of one copy (``grids`` ``(1, 3, ny * nx)``), its
    disc laid from :class:`TargetDiscs` ``targets`` in the same call."""
    centres, radius, h, eligible, C = targets
    cells, weights = _disc_weights(centres, radius, h, eligible)
    ptr = np.array([0, cells.size], dtype=np.int64)
    batch_substeps(grids, level_grid, np.ones(1, dtype=np.bool_), stencil, plan,
                   (ptr, cells, weights, C))  # fmt: skip


@numba.njit(cache=True, nogil=True)
def gather_levels(grids, level_grid, flat, before_step):
    """``U`` of copy ``e`` at cells ``flat[e]`` (``(B, m)``), now or before the last step."""
    out = np.empty(flat.shape)
    r = BEFORE_STEP if before_step else NOW
    for e in range(flat.shape[0]):
        level = grids[e, level_grid[e, r]]
        for t in range(flat.shape[1]):
            out[e, t] = level[flat[e, t]]
    return out


@numba.njit(cache=True, nogil=True)
def probe_levels(grids, level_grid, points, sampling, last_dt, C):
    """:meth:`~pursuit_env.fields.base.PotentialField.probe` of copy 0 in one call: the
    stencil of ``points`` ``(m, 2)``, ``U`` there now and (with ``last_dt`` > 0) before
    the last step (:func:`gather_levels`), and :func:`~pursuit_env.fields.base._probe_combine`."""
    flat, wgt = _stencil(points, sampling)
    cells = flat.reshape(1, -1)
    now = gather_levels(grids, level_grid, cells, False).reshape(flat.shape)
    if last_dt == 0.0:
        before = now
    else:
        before = gather_levels(grids, level_grid, cells, True).reshape(flat.shape)
    return _probe_combine(now, before, flat, wgt, sampling, last_dt, C)


@numba.njit(cache=True, nogil=True)
def probe_copy_levels(grids, level_grid, points, sampling, last_dt, C):
    """:func:`probe_levels` of every copy ``e`` at its points ``points[e]`` ``(B, m, 2)``,
    each copy's time derivatives over its own last step ``last_dt[e]`` (zeros where it is
    0): ``V``, ``grad V``, ``dV/dt``, ``grad dV/dt`` and ``U``, of shapes ``(B, m)`` and
    ``(B, m, 2)``."""
    B, m = points.shape[0], points.shape[1]
    value = np.empty((B, m))
    u = np.empty((B, m))
    grad = np.empty((B, m, 2))
    dv = np.empty((B, m))
    dgrad = np.empty((B, m, 2))
    for e in range(B):
        flat, wgt = _stencil(points[e], sampling)
        now = np.empty(flat.shape)
        before = np.empty(flat.shape)
        level = grids[e, level_grid[e, NOW]]
        previous = grids[e, level_grid[e, BEFORE_STEP]]
        for r in range(flat.shape[0]):
            for t in range(flat.shape[1]):
                now[r, t] = level[flat[r, t]]
                before[r, t] = previous[flat[r, t]]
        v, g, d, dg, ue = _probe_combine(now, before, flat, wgt, sampling, last_dt[e], C)
        value[e], grad[e], dv[e], dgrad[e], u[e] = v, g, d, dg, ue
    return value, grad, dv, dgrad, u
