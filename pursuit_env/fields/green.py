"""Green's-function entries of a factored grid Laplacian, read only where they are needed.

A harmonic field with moving targets is ``U = G_{:,S} y`` with ``G = A^{-1}`` and ``S`` the
target's rim cells (see :mod:`~pursuit_env.fields.harmonic`). A policy reads ``U`` at a
handful of cells only, so instead of dense columns ``G[:, j]`` (one full triangular solve
pair each) this module keeps, per cell ``j``, the sparse root-path vector ``z_j`` of
:mod:`~pursuit_env.fields.ldl`, and every entry of ``G`` is a sparse dot product
``G_ab = z_a . z_b``. ``A`` is an M-matrix, so the dot products add terms of one sign,
without cancellation, and tiny entries of ``G`` keep their relative precision.

Threads. One cache serves every field on its map and boundary, in whichever threads they
run, and its kernels write its tables without the GIL and without bounds checks. All
mutable state (slot tables, LRU stamps and counters, the path blocks, the depth and mark
scratch vectors) belongs to the :class:`GreenCache`, and each of its methods holds the
cache's lock from the lookup until the last read of the slots it returned (see
:class:`GreenCache`); the :class:`~pursuit_env.fields.ldl.LDLFactor` is read-only.

The kernels take the cache's arrays as one bundle, :class:`CacheArrays`, and the factor's
as a :class:`~pursuit_env.fields.ldl.FactorTree`, unpacked by position (the cache passes
plain tuples: numba types them in C, a NamedTuple in Python at 1-2 us a call).
"""

from __future__ import annotations

import threading
from typing import NamedTuple

import numba
import numpy as np

from .ldl import LDLFactor, _forward_paths

__all__ = ["CacheArrays", "GreenCache"]

_JIT = {"cache": True, "nogil": True, "boundscheck": False}

#: Entries of :attr:`CacheArrays.counters`: the clock of the last lookup (its stamp) and
#: the slots filled so far.
CLOCK, FILLED = 0, 1


class CacheArrays(NamedTuple):
    """The mutable state of a :class:`GreenCache` that its kernels read and write."""

    #: Slot of each unknown's vector, -1 where it is not held.
    slot_of: np.ndarray
    #: Unknown held by each slot, -1 where it is free.
    owner: np.ndarray
    #: Clock of each slot's last use (least recently used: the smallest).
    stamp: np.ndarray
    #: ``[clock, filled]`` (indices :data:`CLOCK`, :data:`FILLED`), advanced by a lookup.
    counters: np.ndarray
    #: The path blocks (a :class:`~pursuit_env.fields.ldl.PathBlocks`): one vector a slot.
    idx: np.ndarray
    val: np.ndarray
    lens: np.ndarray
    #: A root path indexed by depth, all zeros between forward solves.
    scratch: np.ndarray
    #: All -1 between calls of :func:`gram`.
    mark: np.ndarray


@numba.njit(**_JIT)
def _lookup(unknowns, arrays, tree):
    """Slots of ``unknowns`` in the LRU cache, solving the missing vectors in place.

    Hits are stamped first, so no slot requested in this call is evicted; a missing
    vector takes a free slot while there is one, else the least recently used slot.
    Returns ``(slots, hits, misses)`` and advances the counters; ``hits = -1`` (and
    nothing changed) when an unknown lies outside ``[0, n)``.
    """
    slot_of, owner, stamp, counters, idx, val, lens, scratch, _ = arrays
    pos = tree[0]
    out = np.empty(unknowns.size, dtype=np.intp)
    for t in range(unknowns.size):
        if not 0 <= unknowns[t] < slot_of.size:
            return out, -1, 0
    clock = counters[CLOCK] + 1
    filled = counters[FILLED]
    hits = 0
    for t in range(unknowns.size):
        s = slot_of[unknowns[t]]
        if s >= 0:
            stamp[s] = clock
            hits += 1
    misses = 0
    one = np.empty(1, dtype=np.int64)
    dest = np.empty(1, dtype=np.int64)
    for t in range(unknowns.size):
        j = unknowns[t]
        s = slot_of[j]
        if s < 0:
            if filled < owner.size:
                s = filled
                filled += 1
            else:
                s = np.argmin(stamp)  # stamps of this call's slots are the clock: the largest
                slot_of[owner[s]] = -1
            owner[s] = j
            slot_of[j] = s
            one[0], dest[0] = pos[j], s
            _forward_paths(tree, one, dest, scratch, (idx, val, lens))
            misses += 1
        stamp[s] = clock
        out[t] = s
    counters[CLOCK] = clock
    counters[FILLED] = filled
    return out, hits, misses


@numba.njit(**_JIT)
def gram(arrays, slots):
    """``G[S, S] = Z Z^T`` from the cached slots of ``S`` (exactly symmetric).

    ``Z`` holds the vectors densely over the union of their root paths (which overlap:
    paths of nearby cells merge low in the tree). The cache's ``mark`` is restored on exit.
    """
    _, _, _, _, idx, val, lens, _, mark = arrays
    m = slots.size
    union = np.empty(m * idx.shape[1], dtype=np.int64)
    nu = 0
    for i in range(m):
        s = slots[i]
        for t in range(lens[s]):
            k = idx[s, t]
            if mark[k] >= 0:  # an earlier path went on from here to the root: all marked
                break
            mark[k] = nu
            union[nu] = k
            nu += 1
    Z = np.zeros((m, nu))
    for i in range(m):
        s = slots[i]
        for t in range(lens[s]):
            Z[i, mark[idx[s, t]]] = val[s, t]
    for j in range(nu):
        mark[union[j]] = -1
    out = Z @ Z.T
    for i in range(m):  # exactly symmetric (BLAS may sum the two triangles differently)
        for j in range(i + 1, m):
            out[j, i] = out[i, j]
    return out


@numba.njit(**_JIT)
def capacitance_solve(arrays, slots, w, kappa, C):
    """The rim system of :mod:`~pursuit_env.fields.harmonic` and its field, fused:
    ``(diag((1 - w) / w) + kappa G_SS) y = kappa C 1``, then ``x = sum_j y_j z_j``."""
    y, x, ok = _capacitance(arrays, slots, w, kappa, C)
    if not ok:
        raise ValueError(_NOT_SPD)
    return y, x


@numba.njit(**_JIT)
def _capacitance(arrays, slots, w, kappa, C):
    """:func:`capacitance_solve` returning ``(y, x, ok)`` instead of raising (``ok``
    False: the system is not positive definite; ``y`` and ``x`` are then empty)."""
    lhs = kappa * gram(arrays, slots)
    rhs = np.empty(slots.size)
    for i in range(slots.size):
        lhs[i, i] += (1.0 - w[i]) / w[i]
        rhs[i] = kappa * C
    y, ok = _cholesky_solve(lhs, rhs)
    if not ok:
        return y, np.zeros(0), False
    return y, combine_paths(arrays, slots, y), True


_NOT_SPD = "capacitance matrix is not positive definite"


@numba.njit(**_JIT)
def spd_solve(M, b):
    """Solve the small symmetric positive definite system ``M x = b`` by Cholesky."""
    x, ok = _cholesky_solve(M, b)
    if not ok:
        raise ValueError(_NOT_SPD)
    return x


@numba.njit(**_JIT)
def _cholesky_solve(M, b):
    """:func:`spd_solve` returning ``(x, ok)``; ``ok`` False (``x`` empty) when ``M`` is
    not positive definite."""
    n = b.size
    L = np.zeros((n, n))
    for j in range(n):
        s = M[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return np.zeros(0), False
        L[j, j] = np.sqrt(s)
        for i in range(j + 1, n):
            s = M[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    x = b.copy()
    for i in range(n):
        s = x[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]
    return x, True


@numba.njit(**_JIT)
def combine_paths(arrays, slots, y):
    """``x = sum_m y_m z_{slots[m]}``, dense in the factor's order."""
    slot_of, _, _, _, idx, val, lens, _, _ = arrays
    x = np.zeros(slot_of.size)
    for m in range(slots.size):
        s = slots[m]
        for t in range(lens[s]):
            x[idx[s, t]] += y[m] * val[s, t]
    return x


@numba.njit(**_JIT)
def dot_paths(arrays, slots, x):
    """``z_{slots[m]} . x`` for each ``m``: entries of ``G[:, S] y`` at single cells."""
    _, _, _, _, idx, val, lens, _, _ = arrays
    out = np.empty(slots.size)
    for m in range(slots.size):
        s = slots[m]
        acc = 0.0
        for t in range(lens[s]):
            acc += val[s, t] * x[idx[s, t]]
        out[m] = acc
    return out


@numba.njit(**_JIT)
def _lookup_capacitance(unknowns, w, kappa, C, arrays, tree):
    """:func:`_lookup` then :func:`capacitance_solve`, in one call.

    Returns ``(y, x, ok, hits, misses)`` (``hits = -1``: an unknown out of range; ``ok``
    False: not positive definite). It never raises, so the caller books the lookup's
    counts before it reports a failed solve."""
    slots, hits, misses = _lookup(unknowns, arrays, tree)
    if hits < 0:
        return np.zeros(0), np.zeros(0), True, hits, misses
    y, x, ok = _capacitance(arrays, slots, w, kappa, C)
    return y, x, ok, hits, misses


@numba.njit(**_JIT)
def _read_cells(cells, index, x, arrays, tree):
    """``U`` at grid cells ``cells``: 0 where ``index[cell] < 0`` (not an unknown), else
    :func:`dot_paths` of the unknown's vector with ``x`` (looked up as :func:`_lookup`
    does, over the unknowns in the order of ``cells``). Returns ``(U, hits, misses)``
    (``hits = -2``, nothing changed: a cell outside ``[0, index.size)``)."""
    out = np.zeros(cells.size)
    m = 0
    for t in range(cells.size):
        if not 0 <= cells[t] < index.size:
            return out, -2, 0
        if index[cells[t]] >= 0:
            m += 1
    unknowns = np.empty(m, dtype=np.intp)
    m = 0
    for t in range(cells.size):
        j = index[cells[t]]
        if j >= 0:
            unknowns[m] = j
            m += 1
    slots, hits, misses = _lookup(unknowns, arrays, tree)
    if hits < 0:
        return out, hits, misses
    vals = dot_paths(arrays, slots, x)
    m = 0
    for t in range(cells.size):
        if index[cells[t]] >= 0:
            out[t] = vals[m]
            m += 1
    return out, hits, misses


class GreenCache:
    """Bounded LRU store of the sparse ``z_j`` of :class:`LDLFactor`, keyed by unknown.

    Vectors live in rows of preallocated ``(capacity, height)`` blocks (indices int32,
    values float64), so the memory is fixed at construction (:attr:`nbytes`). Lookups are
    vectorised through a slot table; missing vectors are computed in one kernel call.

    Thread-safe: one cache is shared by every field on a map (threads included), so each
    method holds the cache's lock from its lookup, which may evict and overwrite any slot,
    to the last read of the slots it returned, with the solve or read fused into the same
    kernel call. The choice of a lock over per-thread scratch or a copy per thread: the
    tables themselves are shared state (a lookup in one thread evicts the slots another is
    reading), so scratch alone cannot make it safe, and a copy per thread would multiply
    the memory bound (32 MB per operator) and the forward solves by the number of threads.
    An uncontended lock costs well under a microsecond a call, a few per env step. The
    values never depend on what the cache held before (a vector is the same forward solve
    whenever it is computed, and sums run over the requested unknowns in their order), so
    threads sharing a cache get, bit for bit, what each would get alone; their cache calls
    take turns, everything else in their steps runs in parallel.

    Parameters
    ----------
    factor : LDLFactor
    max_bytes : int
        Memory bound; the capacity is ``max_bytes // (12 * height + 8)`` vectors, at least
        ``min_columns``.
    min_columns : int
        Smallest capacity, so one step's request always fits.
    """

    def __init__(self, factor: LDLFactor, max_bytes: int = 32 * 2**20, min_columns: int = 64):
        self.factor = factor
        self.max_bytes = int(max_bytes)
        self.min_columns = int(min_columns)
        width = max(factor.height, 1)
        self.capacity = max(min_columns, int(max_bytes // (12 * width + 8)))
        self.idx = np.zeros((self.capacity, width), dtype=np.int32)
        self.val = np.zeros((self.capacity, width))
        self.lens = np.zeros(self.capacity, dtype=np.int64)
        self._slot_of = np.full(factor.n, -1, dtype=np.intp)
        self._scratch = np.zeros(factor.height)  # a root path, indexed by depth; all 0
        self._mark = np.full(factor.n, -1, dtype=np.int64)
        self._owner = np.full(self.capacity, -1, dtype=np.intp)
        self._stamp = np.zeros(self.capacity, dtype=np.int64)
        self._counters = np.zeros(2, dtype=np.int64)  # clock, filled (CLOCK, FILLED)
        self._arrays = tuple(  # the kernels' view of all of them, a plain tuple
            CacheArrays(
                self._slot_of, self._owner, self._stamp, self._counters, self.idx, self.val,
                self.lens, self._scratch, self._mark,
            )
        )  # fmt: skip
        self.hits = 0
        self.misses = 0
        # Guards every array above and the counters (see the class notes).
        self._lock = threading.Lock()

    def __getstate__(self) -> dict:
        # Vectors are recomputed on demand (exactly, by the same kernel); a new lock on load.
        with self._lock:
            return {
                "factor": self.factor,
                "max_bytes": self.max_bytes,
                "min_columns": self.min_columns,
                "hits": self.hits,
                "misses": self.misses,
            }

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["factor"], state["max_bytes"], state["min_columns"])
        self.hits, self.misses = state["hits"], state["misses"]

    @property
    def _clock(self) -> int:
        """Stamp of the last lookup: lookups so far."""
        return int(self._counters[CLOCK])

    @property
    def _filled(self) -> int:
        """Slots filled so far (free slots are taken before any is evicted)."""
        return int(self._counters[FILLED])

    @property
    def nbytes(self) -> int:
        """Bytes held by the blocks."""
        return int(self.idx.nbytes + self.val.nbytes + self.lens.nbytes)

    def slots(self, unknowns: np.ndarray) -> np.ndarray:
        """Slots holding ``z_j`` for ``unknowns`` (computing the missing ones).

        Another thread's lookup may reuse the slots as soon as this returns: with threads,
        read them under the cache's lock, as :meth:`gram`, :meth:`combine` and
        :meth:`read` do."""
        with self._lock:
            return self._slots(unknowns)

    def _slots(self, unknowns: np.ndarray) -> np.ndarray:
        """:meth:`slots`, the caller holding the lock."""
        unknowns = self._check(unknowns)
        out, hits, misses = _lookup(unknowns, self._arrays, self.factor.tree)
        self._count(unknowns, hits, misses)
        return out

    def _check(self, unknowns: np.ndarray) -> np.ndarray:
        """``unknowns`` as intp; ValueError if more than the cache holds (the range is
        checked by the lookup kernel, see :meth:`_count`)."""
        unknowns = np.asarray(unknowns, dtype=np.intp)
        if unknowns.size > self.capacity:
            self._raise_range(unknowns)  # the range error first, whatever the size
            raise ValueError(
                f"{unknowns.size} vectors requested at once but the cache holds "
                f"{self.capacity}; raise max_bytes"
            )
        return unknowns

    def _raise_range(self, unknowns: np.ndarray) -> None:
        if unknowns.size and not 0 <= unknowns.min() <= unknowns.max() < self.factor.n:
            raise ValueError(f"unknowns must lie in [0, {self.factor.n}), got {unknowns}")

    def _count(self, unknowns: np.ndarray, hits: int, misses: int) -> None:
        """Book a lookup kernel's outcome (the kernel advanced the clock and the slots
        filled); ``hits < 0``: it refused ``unknowns`` unchanged. The caller holds the lock."""
        if hits < 0:
            self._raise_range(unknowns)
        self.hits += hits
        self.misses += misses

    def gram(self, unknowns: np.ndarray) -> np.ndarray:
        """``G[S, S]`` for unknowns ``S`` (exactly symmetric)."""
        with self._lock:
            return gram(self._arrays, self._slots(unknowns))

    def capacitance(
        self, unknowns: np.ndarray, w: np.ndarray, kappa: float, C: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """``y`` of the capacitance system over ``unknowns`` (weights ``w``) and ``x``."""
        unknowns = self._check(unknowns)
        w = np.asarray(w, float)
        with self._lock:
            y, x, ok, hits, misses = _lookup_capacitance(
                unknowns, w, float(kappa), float(C), self._arrays, self.factor.tree
            )
            self._count(unknowns, hits, misses)  # the lookup's changes, even if it fails
        if not ok:
            raise ValueError(_NOT_SPD)
        return y, x

    def combine(self, unknowns: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``x = sum_j y_j z_j`` over unknowns ``j``: ``G[:, S] y`` in the factor's space."""
        y = np.asarray(y, float)
        with self._lock:
            return combine_paths(self._arrays, self._slots(unknowns), y)

    def read(self, unknowns: np.ndarray, x: np.ndarray) -> np.ndarray:
        """``(G[:, S] y)[unknowns]`` from :meth:`combine`'s ``x``: one sparse dot per cell."""
        with self._lock:
            return dot_paths(self._arrays, self._slots(unknowns), x)

    def read_cells(self, cells: np.ndarray, index: np.ndarray, x: np.ndarray) -> np.ndarray:
        """:meth:`read` at grid cells: ``index[cells]`` are their unknowns (-1: none, read
        as 0), looked up in the order of ``cells``; one compiled call."""
        if np.size(cells) > self.capacity:  # may not fit in one lookup: the checked path
            j = index[cells]
            out = np.zeros(j.size)
            out[j >= 0] = self.read(j[j >= 0], x)
            return out
        f = self.factor
        if np.shape(x) != (f.n,):
            raise ValueError(
                f"x must have shape ({f.n},) (one value per unknown), got {np.shape(x)}"
            )
        cell_array = np.asarray(cells, dtype=np.intp)
        with self._lock:
            out, hits, misses = _read_cells(cell_array, index, x, self._arrays, f.tree)
            if hits == -2:
                raise ValueError(f"cells must lie in [0, {np.size(index)}), got {cells}")
            if hits < 0:
                raise ValueError(f"index maps cells to unknowns outside [0, {f.n})")
            self._count(cells, hits, misses)
        return out
