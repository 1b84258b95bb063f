"""The factor ``P A P^T = L D L^T`` of a grid Laplacian and the sparse root paths of its inverse.

For a cell ``j`` the forward solve

    z_j = D^{-1/2} L^{-1} P e_j

has its non-zeros on the path from ``j`` to the root of the elimination tree of ``L``
(about 300 of 13,769 entries on the 128 x 128 cluttered map, at most 481), and every entry
of ``G = A^{-1}`` is a sparse dot product ``G_ab = z_a . z_b`` over the common part of two
root paths (:mod:`~pursuit_env.fields.green` keeps the ``z_j`` a field needs). ``A`` is an
M-matrix, so ``L^{-1}`` has non-negative entries: the forward solve adds terms of one
sign, without cancellation. The whole grid, when a renderer wants it, is one dense back
substitution with ``L^T`` (:meth:`LDLFactor.expand`).

The factor is SciPy's SuperLU with symmetric pivoting (``diag_pivot_thresh=0``,
``SymmetricMode``) on the minimum-degree ordering of ``A + A^T``, which for a symmetric
positive definite ``A`` is ``L D L^T`` with ``U = D L^T``; this is checked on every
factorisation. An :class:`LDLFactor` is never written after construction (its forward
solves take a scratch vector of their own), so threads share it freely.

The kernels take their arrays in bundles, :class:`FactorTree` (what the forward solves
read of the factor) and :class:`PathBlocks` (the rows they write), unpacked by position:
a NamedTuple or the plain tuple of its fields, the form the Python code passes (numba
types a plain tuple in C, a NamedTuple in Python at 1-2 us a call).
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["CHAIN_GAP", "Chains", "FactorTree", "LDLFactor", "PathBlocks"]

_JIT = {"cache": True, "nogil": True, "boundscheck": False}
#: Depths a chain of :meth:`LDLFactor._chains` may skip (padded with zeros): fewer, longer
#: chains. 8 gave the fastest forward solves at 128^2 (13.0 -> 9.0 us per path; 0, 2, 4, 8
#: and 16 tried) for 31% more stored entries.
CHAIN_GAP = 8


class Chains(NamedTuple):
    """The entries of ``L`` cut into chains of consecutive ancestors (:meth:`LDLFactor._chains`).

    Column ``k``'s chains are ``ptr[k]:ptr[k + 1]``; chain ``c`` covers depths ``lo[c]``
    upwards, ``length[c]`` of them, with its entries (lowest depth first) at
    ``entries[start[c]:start[c] + length[c]]``.
    """

    #: Depth of every column in the elimination tree (its place on any root path).
    depth: np.ndarray
    ptr: np.ndarray
    lo: np.ndarray
    start: np.ndarray
    length: np.ndarray
    entries: np.ndarray


class FactorTree(NamedTuple):
    """What the forward solves read of an :class:`LDLFactor` (read-only)."""

    #: Position of each unknown in the factor's order.
    pos: np.ndarray
    #: Parent of each column in the elimination tree (-1 at a root).
    parent: np.ndarray
    #: ``D^{-1/2}``.
    rdiag: np.ndarray
    #: ``L``'s entries as :class:`Chains` (a plain tuple where the factor holds it).
    chains: tuple


class PathBlocks(NamedTuple):
    """Rows of root-path vectors: row ``m`` holds ``lens[m]`` entries, the factor positions
    ``idx[m, :lens[m]]`` (a root path, bottom up) and the values ``val[m, :lens[m]]``."""

    idx: np.ndarray
    val: np.ndarray
    lens: np.ndarray


@numba.njit(**_JIT)
def _forward_paths(tree, starts, dest, scratch, blocks):
    """Sparse forward solves ``z = D^{-1/2} L^{-1} e_p`` for each factor position ``p`` in
    ``starts``, written to rows ``dest`` of the :class:`PathBlocks` ``blocks``.

    Every non-zero of ``L[:, k]`` is an ancestor of ``k`` in the elimination tree, and an
    ancestor's place on any root path is its depth, so the solve runs on ``scratch``, a
    dense vector indexed by depth (all zeros on entry and exit). The columns' entries come
    in :class:`Chains`, each one contiguous update. Each entry receives the same terms in
    the same order as in a column-by-column scatter, so the result is that of the plain
    sparse solve, bit for bit.
    """
    _, parent, rdiag, chains = tree
    depth, chain_ptr, chain_lo, chain_start, chain_len, entries = chains
    out_idx, out_val, out_len = blocks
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
            for c in range(chain_ptr[k], chain_ptr[k + 1]):
                lo, q0, ln = chain_lo[c], chain_start[c], chain_len[c]
                z, d = scratch[lo : lo + ln], entries[q0 : q0 + ln]
                for i in range(ln):
                    z[i] -= d[i] * zk
            out_val[m, t] = zk * rdiag[k]
        for t in range(top + 1):
            scratch[t] = 0.0


@numba.njit(**_JIT)
def _back_substitute(indptr, indices, data, x):
    """Solve ``L^T w = x`` in place (``L`` strictly lower CSC, unit diagonal implied)."""
    for k in range(x.size - 1, -1, -1):
        s = x[k]
        for q in range(indptr[k], indptr[k + 1]):
            s -= data[q] * x[indices[q]]
        x[k] = s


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
    chains : Chains
        The entries of ``L`` cut into chains for the forward solves (see :meth:`_chains`).
    tree : tuple
        The :class:`FactorTree` of this factor, as the plain tuple the kernels take.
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
        self.chains = self._chains(depth)
        self.tree = (self.pos, self.parent, self.rdiag, tuple(self.chains))  # a FactorTree

    def _chains(self, depth: np.ndarray) -> Chains:
        """The entries of ``L`` cut into :class:`Chains` for :func:`_forward_paths`.

        Rows are sorted, so going down a column the depth falls. A chain runs on while the
        depth falls by at most ``CHAIN_GAP + 1`` from one entry to the next; the skipped
        depths are stored as zeros, whose update ``z -= 0 * z_k`` leaves ``z`` exactly as
        it was, so fewer, longer chains cost a few idle multiplies and change no bit.
        """
        indptr, nnz = self.indptr, self.data.size
        if nnz == 0:  # no off-diagonal entry (0 or 1 unknown, or only isolated cells)
            none = np.zeros(0, dtype=np.int64)
            return Chains(
                depth, np.zeros(self.n + 1, dtype=np.int64), none, none, none, np.zeros(0)
            )
        row_depth = depth[self.indices]
        cut = np.zeros(nnz, dtype=bool)
        cut[1:] = np.diff(row_depth) < -(CHAIN_GAP + 1)
        cut[indptr[:-1][np.diff(indptr) > 0]] = True  # a column's first entry
        first = np.flatnonzero(cut)  # each chain's first entry (its deepest)
        last = np.append(first[1:], nnz) - 1
        lo = row_depth[last]
        length = row_depth[first] - lo + 1
        start = np.concatenate([[0], np.cumsum(length)[:-1]]).astype(np.int64)
        chain = np.cumsum(cut) - 1  # the chain of every entry
        entries = np.zeros(int(length.sum()))
        entries[start[chain] + row_depth - lo[chain]] = self.data
        ptr = np.searchsorted(first, indptr)  # chains start at entries; columns too
        return Chains(depth, ptr.astype(np.int64), lo, start, length.astype(np.int64), entries)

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
            self.tree, starts, np.asarray(dest, dtype=np.int64), np.zeros(self.height),
            (idx, val, lens),
        )  # fmt: skip

    def expand(self, x: np.ndarray) -> np.ndarray:
        """``P^T L^{-T} D^{-1/2} x`` on every unknown: ``G[:, S] y`` from
        ``x = sum_j y_j z_j`` (one dense back substitution)."""
        w = x * self.rdiag
        _back_substitute(self.indptr, self.indices, self.data, w)
        return w[self.pos]
