"""Harmonic (Laplace) potential, re-solved each step for moving targets (eq. 36).

Solved on the grid as ``A' U = b`` where ``A`` is the negative 5-point Laplacian with the
walls (BVP-1) or the pinned start (BVP-2) built in, and the rows of the target-disc cells
``S`` are replaced by the soft sink condition

    (1 - w_i) (A U)_i + w_i kappa (U_i - C) = 0,        i in S, kappa = 4,

which is Dirichlet ``U_i = C`` (``V = 0``) where ``w_i = 1`` and the Laplace equation where
``w_i = 0``. ``A`` is factored once per map (BVP-2: per map and start). The rows that
change each step (the disc's rim; its core follows, see :func:`rim_of_disc`) form a
rank-``|S|`` update, solved with Green's-function columns
``G = A^{-1} P_S`` (Woodbury / capacitance matrix): with ``G_SS`` the ``S x S`` block of
``G``,

    (diag((1 - w) / w) + kappa G_SS) y = kappa C 1,     U = G y.

``G_SS`` is symmetric positive definite, so the small system is solved by Cholesky. A
policy reads ``U`` at a few cells only, so ``G`` is never formed: each entry is a sparse
dot product of cached root paths of the factor's elimination tree
(:mod:`~pursuit_env.fields.green`), ``U_a = z_a . x`` with ``x = sum_j y_j z_j``, and the
whole grid is one back substitution when it is asked for (:attr:`u`). The path vectors
come from a bounded LRU cache (:class:`~pursuit_env.fields.green.GreenCache`) shared by
every field on the same map and boundary, in any thread (the registry of operators and
each cache hold a lock), so a moving target costs a few sparse forward solves when it
enters new cells and most steps none. Entries of ``G`` are sums of
non-negative terms without cancellation, so ``U`` keeps full relative precision far from
the target.
"""

from __future__ import annotations

import threading
import weakref
from collections import OrderedDict
from dataclasses import dataclass

import numba
import numpy as np
import scipy.sparse as sp

from .._validate import positive
from ..workspace import Workspace
from .base import PotentialField
from .green import GreenCache
from .ldl import LDLFactor
from .operators import Boundary, FreeCells, _disc_weights, laplacian

__all__ = ["HarmonicField", "operator_cache_info"]

#: Stiffness of the soft sink rows; equal to the interior diagonal of ``A``.
KAPPA = 4.0


@dataclass
class _Operator:
    """A factored Laplacian on one map, with its cache of Green's path vectors."""

    A: sp.csc_matrix
    cells: FreeCells
    deg: np.ndarray
    unknown: np.ndarray
    cache: GreenCache


# Factorisations per workspace (weakly held, so they go with the map), then per
# (boundary, pinned cell, screening): at most _MAX_OPERATORS per map (LRU).
_OPERATORS: weakref.WeakKeyDictionary[Workspace, OrderedDict] = weakref.WeakKeyDictionary()
_MAX_OPERATORS = 4
# Threads share this registry (fields on one map in several threads): every look-up, LRU
# move, insertion and eviction holds this lock, so a key is never evicted between its
# look-up and its move (a KeyError) and two threads never insert one key twice. The
# factorisation itself runs outside it (see _operator). Each operator's Green's cache has
# its own lock (GreenCache).
_OPERATORS_LOCK = threading.Lock()
#: Reads of more cells than this expand the whole grid instead of dotting paths.
DENSE_READ_CELLS = 256
#: Memory bound of the Green's path-vector cache per factorised operator.
COLUMN_CACHE_BYTES = 32 * 2**20


def _unknown_mask(ws: Workspace, boundary: str, pinned_flat: int | None) -> np.ndarray:
    unknown = ws.free.copy()
    if pinned_flat is not None:
        unknown.ravel()[pinned_flat] = False
    if boundary == "neumann" and pinned_flat is not None:
        # A Neumann component with no Dirichlet cell makes A singular: only the component
        # holding the pinned start carries unknowns; elsewhere U = 0 (no path, see reachable()).
        # (Without a pin the field is screened, and screening makes every component regular.)
        comp = ws.components.ravel()[pinned_flat]
        unknown &= ws.components == comp
    return unknown


def build_operator(
    ws: Workspace, boundary: str, pinned_flat: int | None, screening: float
) -> tuple[sp.csc_matrix, FreeCells, np.ndarray, np.ndarray]:
    """``A`` (plus ``screening * I``) on the unknowns of ``ws``; see :func:`laplacian`."""
    unknown = _unknown_mask(ws, boundary, pinned_flat)
    pinned = ws.free & ~unknown  # pinned start and, for BVP-2, the other components
    A, cells, deg = laplacian(ws.free, boundary, pinned)  # type: ignore[arg-type]
    if screening:
        A = (A + screening * sp.identity(cells.n, format="csc")).tocsc()
    return A, cells, deg, unknown


def _cached_operator(ws: Workspace, key: tuple) -> _Operator | None:
    """The registered operator of ``key`` on ``ws``, made the most recent, or None; the
    caller holds ``_OPERATORS_LOCK``."""
    per_map = _OPERATORS.get(ws)
    op = None if per_map is None else per_map.get(key)
    if op is not None:
        per_map.move_to_end(key)
    return op


def _operator(ws: Workspace, boundary: str, pinned_flat: int | None, screening: float) -> _Operator:
    """The factored operator of ``(boundary, pinned_flat, screening)`` on ``ws``, shared by
    every field that asks (built on the first request; thread-safe).

    A missing operator is factored outside the registry's lock, so a thread factoring one
    (tens of ms at 128^2, e.g. a BVP-2 start) does not hold up threads looking up others.
    Two threads that miss the same key at once both factor it; the first to register wins
    and the other uses the winner's, so the fields still share one Green's cache. The
    factorisation is deterministic, so either gives the same values bit for bit.
    """
    key = (boundary, pinned_flat, screening)
    with _OPERATORS_LOCK:
        op = _cached_operator(ws, key)
    if op is not None:
        return op
    A, cells, deg, unknown = build_operator(ws, boundary, pinned_flat, screening)
    built = _Operator(A, cells, deg, unknown, GreenCache(LDLFactor(A), COLUMN_CACHE_BYTES))
    with _OPERATORS_LOCK:
        op = _cached_operator(ws, key)
        if op is not None:  # another thread registered it meanwhile
            return op
        per_map = _OPERATORS.get(ws)
        if per_map is None:
            per_map = _OPERATORS[ws] = OrderedDict()
        per_map[key] = built
        while len(per_map) > _MAX_OPERATORS:
            per_map.popitem(last=False)
    return built


def operator_cache_info() -> dict[str, int]:
    """Factorised operators held, and the bytes and use of their Green's caches."""
    with _OPERATORS_LOCK:
        ops = [op for per_map in list(_OPERATORS.values()) for op in per_map.values()]
    return {
        "operators": len(ops),
        "column_cache_bytes": sum(op.cache.nbytes for op in ops),
        "columns_solved": sum(op.cache.misses for op in ops),
        "columns_reused": sum(op.cache.hits for op in ops),
    }


def _screening(ws: Workspace, screening_length: float | None) -> float:
    if screening_length is None:
        return 0.0
    ell = positive("screening_length", screening_length)
    return (ws.cell_size / ell) ** 2


def rim_of_disc(flat: np.ndarray, w: np.ndarray, nx: int) -> tuple[np.ndarray, np.ndarray]:
    """Drop the disc's core: full-weight cells whose four neighbours are full-weight too.

    A core cell's row is harmonic with every neighbour at ``U = C``, so it solves to ``C``
    without a Dirichlet row of its own; only the rim enters the capacitance system.
    """
    keep = _rim_positions(flat, w, nx)
    return flat[keep], w[keep]


@numba.njit(cache=True, nogil=True)
def _rim_positions(flat, w, nx):
    """Positions in ``flat`` (sorted cells, weights ``w``) of the rim of :func:`rim_of_disc`."""
    full = flat[w >= 1.0]
    keep = np.empty(flat.size, dtype=np.intp)
    m = 0
    for k in range(flat.size):
        core = w[k] >= 1.0
        if core:
            c = flat[k]
            for nb in (c + 1, c - 1, c + nx, c - nx):
                pos = np.searchsorted(full, nb)
                core = core and pos < full.size and full[pos] == nb
        if not core:
            keep[m] = k
            m += 1
    return keep[:m]


@numba.njit(cache=True, nogil=True)
def _rim_unknowns(flat, w, nx, index):
    """The rim of :func:`rim_of_disc` as unknowns ``index[cell]``, with its weights."""
    keep = _rim_positions(flat, w, nx)
    ids = np.empty(keep.size, dtype=index.dtype)
    weights = np.empty(keep.size)
    for m in range(keep.size):
        ids[m] = index[flat[keep[m]]]
        weights[m] = w[keep[m]]
    return ids, weights


@numba.njit(cache=True, nogil=True)
def _rim_of_targets(centres, radius, h, unknown, index):
    """:func:`~pursuit_env.fields.operators.disc_weights` of the discs at ``centres``
    ``(k, 2)`` over the cells ``unknown``, then :func:`_rim_unknowns`, in one call."""
    flat, w = _disc_weights(centres, radius, h, unknown)
    return _rim_unknowns(flat, w, unknown.shape[1], index)


class HarmonicField(PotentialField):
    """Quasi-stationary harmonic potential: ``lap V = 0`` re-solved at every step (eq. 36).

    Parameters
    ----------
    workspace, boundary, C, target_radius
        See :class:`~pursuit_env.fields.base.PotentialField`.
    screening_length : float, optional
        If given (metres), solve the screened equation ``lap V = (V - C) / l**2`` instead
        (in ``U``: ``lap U = U / l**2``): the influence of a target decays over about ``l``
        instead of spreading over the whole free component. With ``boundary="neumann"``
        the start may then be omitted: reflecting walls everywhere, regular because of the
        screening. Used by evaders.

    Examples
    --------
    >>> from pursuit_env.maps import make_map
    >>> ws = make_map("corridor")
    >>> f = HarmonicField(ws).reset([40.0, 8.0])
    >>> bool(f.value([[40.0, 8.0]])[0] < 1e-9)
    True
    >>> f.gradient([[6.0, 8.0]])[0, 0] < 0   # V falls towards the target on the right
    np.True_
    """

    def __init__(
        self,
        workspace: Workspace,
        *,
        boundary: Boundary = "dirichlet",
        C: float = 1.0,
        target_radius: float = 0.5,
        screening_length: float | None = None,
    ) -> None:
        super().__init__(workspace, boundary=boundary, C=C, target_radius=target_radius)
        self.screening = _screening(workspace, screening_length)
        self._op: _Operator | None = None
        # (rim unknowns S, capacitance solution y, x = sum_j y_j z_j)
        self._state: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._prev: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        if boundary == "dirichlet":
            self._op = _operator(workspace, "dirichlet", None, self.screening)

    @property
    def operator(self) -> _Operator:
        if self._op is None:
            raise RuntimeError("call reset() first")
        return self._op

    def _check_start(self, start: np.ndarray | None) -> np.ndarray | None:
        if self.boundary == "neumann" and self.screening and start is None:
            return None  # reflecting walls; the screening term makes the problem regular
        return super()._check_start(start)

    def _reset(self) -> None:
        if self.boundary == "neumann" and self._start is not None:
            iy, ix = self.workspace.cell_of(self._start)
            self._op = _operator(
                self.workspace, "neumann", int(iy * self.workspace.shape[1] + ix), self.screening
            )
        elif self.boundary == "neumann":
            self._op = _operator(self.workspace, "neumann", None, self.screening)
        self._state = self._solve()
        self._prev = self._state

    def _step(self, dt: float) -> None:
        self._prev = self._state
        self._state = self._solve()

    def _solve(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        op = self.operator
        ids, w = _rim_of_targets(
            np.ascontiguousarray(self.targets, dtype=float).reshape(-1, 2),
            float(self.target_radius), self.workspace.cell_size, op.unknown,
            op.cells.index.ravel(),
        )  # fmt: skip
        if ids.size == 0:  # every target outside the unknowns (BVP-2, other component)
            return ids, np.zeros(0), np.zeros(op.cells.n)
        y, x = op.cache.capacitance(ids, w, KAPPA, self.C)
        return ids, y, x

    def _u_at(self, flat: np.ndarray, previous: bool = False) -> np.ndarray:
        op = self.operator
        ids, _, x = self._prev if previous else self._state
        if ids.size and np.size(flat) <= DENSE_READ_CELLS:  # a sampling stencil: one call
            return op.cache.read_cells(flat, op.cells.index.ravel(), x)
        out = np.zeros(np.size(flat))
        idx = op.cells.index.ravel()[flat]
        ok = idx >= 0
        if ids.size and ok.any():
            cells = idx[ok]
            if cells.size <= DENSE_READ_CELLS:  # a sampling stencil: one dot per cell
                out[ok] = op.cache.read(cells, x)
            else:  # most of the grid: one back substitution (equal to rounding, ~1e-16)
                out[ok] = op.cache.factor.expand(x)[cells]
        return out

    def _u_grid(self) -> np.ndarray:
        op = self.operator
        ids, _, x = self._state
        out = np.zeros(self.workspace.occupancy.size)
        if ids.size:
            out[op.cells.flat] = op.cache.factor.expand(x)
        return out.reshape(self.workspace.shape)
