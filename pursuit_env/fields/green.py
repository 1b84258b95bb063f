"""Green's-function entries of a factored grid Laplacian, read only where they are needed.

A harmonic field with moving targets is ``U = G_{:,S} y`` with ``G = A^{-1}`` and ``S`` the
target's rim cells (see :mod:`~pursuit_env.fields.harmonic`). A policy reads ``U`` at a
handful of cells only, so instead of dense columns ``G[:, j]`` (one full triangular solve
pair each) this module keeps, per cell ``j``, the *sparse* forward solve

    z_j = D^{-1/2} L^{-1} P e_j,        P A P^T = L D L^T,

whose non-zeros lie on the path from ``j`` to the root of the elimination tree of ``L``
(about 300 of 13,769 entries on the 128 x 128 cluttered map, at most 481). Every entry of
``G`` is then a sparse dot product, ``G_ab = z_a . z_b``, over the common part of two
root paths. ``A`` is an M-matrix, so ``L^{-1}`` has non-negative entries: the forward solve
and the dot products add terms of one sign, without cancellation, and tiny entries of
``G`` keep their relative precision. The whole grid, when a renderer wants it, is one
dense back substitution with ``L^T``.

The factor is SciPy's SuperLU with symmetric pivoting (``diag_pivot_thresh=0``,
``SymmetricMode``) on the minimum-degree ordering of ``A + A^T``, which for a symmetric
positive definite ``A`` is ``L D L^T`` with ``U = D L^T``; this is checked on every
factorisation. The kernels are compiled with numba, the only implementation of each.

Threads. One cache serves every field on its map and boundary, in whichever threads they
run, and its kernels write its tables without the GIL and without bounds checks. An
:class:`LDLFactor` is never written after construction (its forward solves take a scratch
vector of their own), so it is shared freely; all mutable state (slot tables, LRU stamps,
the path blocks, the depth and mark scratch vectors, the counters) belongs to the
:class:`GreenCache`, and each of its methods holds the cache's lock from the lookup until
the last read of the slots it returned (see :class:`GreenCache`).
"""

from __future__ import annotations

import threading

import numba
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["GreenCache", "LDLFactor"]

_JIT = {"cache": True, "nogil": True, "boundscheck": False}
#: Depths a chain of :meth:`LDLFactor._runs` may skip (padded with zeros): fewer, longer
#: chains. 8 gave the fastest forward solves at 128^2 (13.0 -> 9.0 us per path; 0, 2, 4, 8
#: and 16 tried) for 31% more stored entries.
CHAIN_GAP = 8


@numba.njit(**_JIT)
def _forward_paths(runs, parent, rdiag, starts, dest, scratch, out_idx, out_val, out_len):
    """Sparse forward solves ``z = D^{-1/2} L^{-1} e_p`` for each ``p`` in ``starts``,
    written to rows ``dest`` of the output blocks.

    Every non-zero of ``L[:, k]`` is an ancestor of ``k`` in the elimination tree, and an
    ancestor's place on any root path is its depth, so the solve runs on ``scratch``, a
    dense vector indexed by depth (all zeros on entry and exit). ``runs`` are the columns'
    entries cut into chains of consecutive ancestors (:meth:`LDLFactor._runs`), each chain
    one contiguous update. Each entry receives the same terms in the same order as in a
    column-by-column scatter, so the result is that of the plain sparse solve, bit for bit.
    """
    depth, runptr, run_lo, run_q, run_len, rev = runs
    for r in range(starts.size):
        p = starts[r]
        m = dest[r]
        k = p
        length = 0
        while k >= 0:
            out_idx[m, length] = k
            length += 1
            k = parent[k]
        out_len[m] = length
        top = depth[p]
        scratch[top] = 1.0
        for t in range(length):
            k = out_idx[m, t]
            zk = scratch[top - t]
            for c in range(runptr[k], runptr[k + 1]):
                lo, q0, ln = run_lo[c], run_q[c], run_len[c]
                z, d = scratch[lo : lo + ln], rev[q0 : q0 + ln]
                for i in range(ln):
                    z[i] -= d[i] * zk
            out_val[m, t] = zk * rdiag[k]
        for t in range(top + 1):
            scratch[t] = 0.0


@numba.njit(**_JIT)
def _lookup(unknowns, slot_of, owner, stamp, clock, filled, pos, runs, parent, rdiag,
            scratch, idx, val, lens):  # fmt: skip
    """Slots of ``unknowns`` in the LRU cache, solving the missing vectors in place.

    Hits are stamped first, so no slot requested in this call is evicted; a missing
    vector takes a free slot while there is one, else the least recently used slot.
    Returns ``(slots, filled, hits, misses)``; ``hits = -1`` (and nothing changed) when an
    unknown lies outside ``[0, n)``.
    """
    out = np.empty(unknowns.size, dtype=np.intp)
    for t in range(unknowns.size):
        if not 0 <= unknowns[t] < slot_of.size:
            return out, filled, -1, 0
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
            _forward_paths(runs, parent, rdiag, one, dest, scratch, idx, val, lens)
            misses += 1
        stamp[s] = clock
        out[t] = s
    return out, filled, hits, misses


@numba.njit(**_JIT)
def gram(idx, val, lens, slots, mark):
    """``G[S, S] = Z Z^T`` from the cached slots of ``S`` (exactly symmetric).

    ``Z`` holds the vectors densely over the union of their root paths (which overlap:
    paths of nearby cells merge low in the tree). ``mark`` is an all ``-1`` scratch of
    length ``n``, restored on exit.
    """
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
def capacitance_solve(idx, val, lens, slots, mark, w, kappa, C, n):
    """The rim system of :mod:`~pursuit_env.fields.harmonic` and its field, fused:
    ``(diag((1 - w) / w) + kappa G_SS) y = kappa C 1``, then ``x = sum_j y_j z_j``."""
    y, x, ok = _capacitance(idx, val, lens, slots, mark, w, kappa, C, n)
    if not ok:
        raise ValueError(_NOT_SPD)
    return y, x


@numba.njit(**_JIT)
def _capacitance(idx, val, lens, slots, mark, w, kappa, C, n):
    """:func:`capacitance_solve` returning ``(y, x, ok)`` instead of raising (``ok``
    False: the system is not positive definite; ``y`` and ``x`` are then empty)."""
    lhs = kappa * gram(idx, val, lens, slots, mark)
    rhs = np.empty(slots.size)
    for i in range(slots.size):
        lhs[i, i] += (1.0 - w[i]) / w[i]
        rhs[i] = kappa * C
    y, ok = _cholesky_solve(lhs, rhs)
    if not ok:
        return y, np.zeros(0), False
    return y, combine_paths(idx, val, lens, slots, y, n), True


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
def _back_substitute(indptr, indices, data, x):
    """Solve ``L^T w = x`` in place (``L`` strictly lower CSC, unit diagonal implied)."""
    for k in range(x.size - 1, -1, -1):
        s = x[k]
        for q in range(indptr[k], indptr[k + 1]):
            s -= data[q] * x[indices[q]]
        x[k] = s


@numba.njit(**_JIT)
def combine_paths(idx, val, lens, slots, y, n):
    """``x = sum_m y_m z_{slots[m]}``, dense in the factor's order."""
    x = np.zeros(n)
    for m in range(slots.size):
        s = slots[m]
        for t in range(lens[s]):
            x[idx[s, t]] += y[m] * val[s, t]
    return x


@numba.njit(**_JIT)
def dot_paths(idx, val, lens, slots, x):
    """``z_{slots[m]} . x`` for each ``m``: entries of ``G[:, S] y`` at single cells."""
    out = np.empty(slots.size)
    for m in range(slots.size):
        s = slots[m]
        acc = 0.0
        for t in range(lens[s]):
            acc += val[s, t] * x[idx[s, t]]
        out[m] = acc
    return out


@numba.njit(**_JIT)
def _lookup_capacitance(unknowns, slot_of, owner, stamp, clock, filled, pos, runs, parent,
                        rdiag, scratch, idx, val, lens, mark, w, kappa, C):  # fmt: skip
    """:func:`_lookup` then :func:`capacitance_solve`, in one call.

    Returns ``(y, x, ok, filled, hits, misses)`` (``hits = -1``: an unknown out of range;
    ``ok`` False: not positive definite). It never raises, so the caller books the
    lookup's changes to the cache before it reports a failed solve."""
    slots, filled, hits, misses = _lookup(
        unknowns, slot_of, owner, stamp, clock, filled, pos, runs, parent, rdiag, scratch,
        idx, val, lens,
    )  # fmt: skip
    if hits < 0:
        return np.zeros(0), np.zeros(0), True, filled, hits, misses
    y, x, ok = _capacitance(idx, val, lens, slots, mark, w, kappa, C, rdiag.size)
    return y, x, ok, filled, hits, misses


@numba.njit(**_JIT)
def _read_cells(cells, index, x, slot_of, owner, stamp, clock, filled, pos, runs, parent,
                rdiag, scratch, idx, val, lens):  # fmt: skip
    """``U`` at grid cells ``cells``: 0 where ``index[cell] < 0`` (not an unknown), else
    :func:`dot_paths` of the unknown's vector with ``x`` (looked up as :func:`_lookup`
    does, over the unknowns in the order of ``cells``). Returns ``(U, filled, hits, misses)``
    (``hits = -2``, nothing changed: a cell outside ``[0, index.size)``)."""
    out = np.zeros(cells.size)
    m = 0
    for t in range(cells.size):
        if not 0 <= cells[t] < index.size:
            return out, filled, -2, 0
        if index[cells[t]] >= 0:
            m += 1
    unknowns = np.empty(m, dtype=np.intp)
    m = 0
    for t in range(cells.size):
        j = index[cells[t]]
        if j >= 0:
            unknowns[m] = j
            m += 1
    slots, filled, hits, misses = _lookup(
        unknowns, slot_of, owner, stamp, clock, filled, pos, runs, parent, rdiag, scratch,
        idx, val, lens,
    )  # fmt: skip
    if hits < 0:
        return out, filled, hits, misses
    vals = dot_paths(idx, val, lens, slots, x)
    m = 0
    for t in range(cells.size):
        if index[cells[t]] >= 0:
            out[t] = vals[m]
            m += 1
    return out, filled, hits, misses


class LDLFactor:
    """``P A P^T = L D L^T`` of a symmetric positive definite sparse ``A``, with its
    elimination tree.

    Parameters
    ----------
    A : (n, n) sparse matrix
        Symmetric positive definite (here: a grid Laplacian with at least one Dirichlet
        cell per component, or a screened one).

    Attributes
    ----------
    pos : (n,) intp array
        Position of each unknown in the factor's order.
    height : int
        Longest root path of the elimination tree (the most non-zeros of one ``z_j``).
    runs : tuple of arrays
        The entries of ``L`` cut into chains for the forward solves (see :meth:`_runs`).
    """

    def __init__(self, A: sp.spmatrix) -> None:
        A = sp.csc_matrix(A)
        self.n = A.shape[0]
        self._A = A
        lu = spla.splu(
            A,
            permc_spec="MMD_AT_PLUS_A",
            diag_pivot_thresh=0.0,
            options={"SymmetricMode": True},
        )
        if not np.array_equal(lu.perm_r, lu.perm_c):
            raise RuntimeError("SuperLU pivoted off the diagonal: A is not positive definite")
        d = lu.U.diagonal()
        if not np.all(d > 0.0):
            raise RuntimeError("A is not positive definite (non-positive pivot)")
        L = sp.tril(lu.L, k=-1, format="csc")
        L.eliminate_zeros()  # M-matrix: the numeric structure is the symbolic one
        L.sort_indices()
        self.indptr = L.indptr.astype(np.int64)
        self.indices = L.indices.astype(np.int64)
        self.data = L.data.astype(float)
        self.rdiag = 1.0 / np.sqrt(d)  # D^{-1/2}
        self.pos = np.asarray(lu.perm_c, dtype=np.intp)
        # parent in the elimination tree: the first row below the diagonal
        nnz_col = np.diff(self.indptr)
        self.parent = np.full(self.n, -1, dtype=np.int64)
        has = nnz_col > 0
        self.parent[has] = self.indices[self.indptr[:-1][has]]
        depth = np.zeros(self.n, dtype=np.int64)
        for k in range(self.n - 1, -1, -1):  # parents come after their children
            if self.parent[k] >= 0:
                depth[k] = depth[self.parent[k]] + 1
        self.height = int(depth.max()) + 1 if self.n else 0
        self.runs = self._runs(depth)

    def _runs(self, depth: np.ndarray) -> tuple[np.ndarray, ...]:
        """The entries of ``L`` cut into chains for :func:`_forward_paths`.

        Rows are sorted, so going down a column the depth falls. A chain runs on while the
        depth falls by at most ``CHAIN_GAP + 1`` from one entry to the next; the skipped
        depths are stored as zeros, whose update ``z -= 0 * z_k`` leaves ``z`` exactly as
        it was, so fewer, longer chains cost a few idle multiplies and change no bit.
        Returns ``(depth, runptr, run_lo, run_q, run_len, rev)``: column ``k``'s chains are
        ``runptr[k]:runptr[k + 1]``; chain ``c`` covers depths ``run_lo[c]`` upwards,
        ``run_len[c]`` of them, with their entries (lowest depth first) at
        ``rev[run_q[c]:run_q[c] + run_len[c]]``.
        """
        indptr, nnz = self.indptr, self.data.size
        if nnz == 0:  # no off-diagonal entry (0 or 1 unknown, or only isolated cells)
            none = np.zeros(0, dtype=np.int64)
            return (depth, np.zeros(self.n + 1, dtype=np.int64), none, none, none, np.zeros(0))
        row_depth = depth[self.indices]
        cut = np.zeros(nnz, dtype=bool)
        cut[1:] = np.diff(row_depth) < -(CHAIN_GAP + 1)
        cut[indptr[:-1][np.diff(indptr) > 0]] = True  # a column's first entry
        first = np.flatnonzero(cut)  # each chain's first entry (its deepest)
        last = np.append(first[1:], nnz) - 1
        run_lo = row_depth[last]
        run_len = row_depth[first] - run_lo + 1
        run_q = np.concatenate([[0], np.cumsum(run_len)[:-1]]).astype(np.int64)
        chain = np.cumsum(cut) - 1  # the chain of every entry
        rev = np.zeros(int(run_len.sum()))
        rev[run_q[chain] + row_depth - run_lo[chain]] = self.data
        runptr = np.searchsorted(first, indptr)  # chains start at entries; columns too
        return (depth, runptr.astype(np.int64), run_lo, run_q, run_len.astype(np.int64), rev)

    def __getstate__(self) -> dict:
        # Keep the matrix and factor again on load: the pickle stays small.
        return {"A": self._A}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["A"])

    @property
    def nnz(self) -> int:
        """Non-zeros of ``L`` below the diagonal."""
        return int(self.data.size)

    def forward_paths(
        self,
        unknowns: np.ndarray,
        dest: np.ndarray,
        idx: np.ndarray,
        val: np.ndarray,
        lens: np.ndarray,
    ) -> None:
        """Write ``z_j`` for each unknown ``j`` into rows ``dest`` of ``idx, val, lens``.

        The solve runs on a scratch vector of this call (the factor is read-only, so
        threads may call this at once; the output blocks are the caller's)."""
        starts = self.pos[np.asarray(unknowns, dtype=np.intp)].astype(np.int64)
        _forward_paths(
            self.runs, self.parent, self.rdiag, starts, np.asarray(dest, dtype=np.int64),
            np.zeros(self.height), idx, val, lens,
        )  # fmt: skip

    def expand(self, x: np.ndarray) -> np.ndarray:
        """``P^T L^{-T} D^{-1/2} x`` on every unknown: ``G[:, S] y`` from
        ``x = sum_j y_j z_j`` (one dense back substitution)."""
        w = x * self.rdiag
        _back_substitute(self.indptr, self.indices, self.data, w)
        return w[self.pos]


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
        self._clock = 0
        self._filled = 0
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
        f = self.factor
        out, filled, hits, misses = _lookup(
            unknowns, self._slot_of, self._owner, self._stamp, self._clock + 1, self._filled,
            f.pos, f.runs, f.parent, f.rdiag, self._scratch,
            self.idx, self.val, self.lens,
        )  # fmt: skip
        self._count(unknowns, filled, hits, misses)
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

    def _count(self, unknowns: np.ndarray, filled: int, hits: int, misses: int) -> None:
        """Book a lookup kernel's outcome; ``hits < 0``: it refused ``unknowns`` unchanged.
        The caller holds the lock."""
        if hits < 0:
            self._raise_range(unknowns)
        self._clock += 1
        self._filled = filled
        self.hits += hits
        self.misses += misses

    def gram(self, unknowns: np.ndarray) -> np.ndarray:
        """``G[S, S]`` for unknowns ``S`` (exactly symmetric)."""
        with self._lock:
            return gram(self.idx, self.val, self.lens, self._slots(unknowns), self._mark)

    def capacitance(
        self, unknowns: np.ndarray, w: np.ndarray, kappa: float, C: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """``y`` of the capacitance system over ``unknowns`` (weights ``w``) and ``x``."""
        unknowns = self._check(unknowns)
        f = self.factor
        w = np.asarray(w, float)
        with self._lock:
            y, x, ok, filled, hits, misses = _lookup_capacitance(
                unknowns, self._slot_of, self._owner, self._stamp, self._clock + 1,
                self._filled, f.pos, f.runs, f.parent, f.rdiag, self._scratch,
                self.idx, self.val, self.lens, self._mark, w, float(kappa), float(C),
            )  # fmt: skip
            self._count(unknowns, filled, hits, misses)  # the lookup's changes, even if it fails
        if not ok:
            raise ValueError(_NOT_SPD)
        return y, x

    def combine(self, unknowns: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``x = sum_j y_j z_j`` over unknowns ``j``: ``G[:, S] y`` in the factor's space."""
        y = np.asarray(y, float)
        with self._lock:
            slots = self._slots(unknowns)
            return combine_paths(self.idx, self.val, self.lens, slots, y, self.factor.n)

    def read(self, unknowns: np.ndarray, x: np.ndarray) -> np.ndarray:
        """``(G[:, S] y)[unknowns]`` from :meth:`combine`'s ``x``: one sparse dot per cell."""
        with self._lock:
            return dot_paths(self.idx, self.val, self.lens, self._slots(unknowns), x)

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
        cells_ = np.asarray(cells, dtype=np.intp)
        with self._lock:
            out, filled, hits, misses = _read_cells(
                cells_, index, x, self._slot_of, self._owner, self._stamp, self._clock + 1,
                self._filled, f.pos, f.runs, f.parent, f.rdiag, self._scratch,
                self.idx, self.val, self.lens,
            )  # fmt: skip
            if hits == -2:
                raise ValueError(f"cells must lie in [0, {np.size(index)}), got {cells}")
            if hits < 0:
                raise ValueError(f"index maps cells to unknowns outside [0, {f.n})")
            self._count(cells, filled, hits, misses)
        return out
