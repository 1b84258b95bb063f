"""LDL^T factor, elimination-tree paths and the Green's path-vector cache, against dense numpy."""

from __future__ import annotations

import pickle
from functools import cache

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

from pursuit_env.fields import HarmonicField, WaveField, harmonic_direct
from pursuit_env.fields import harmonic as harmonic_mod
from pursuit_env.fields.green import GreenCache
from pursuit_env.fields.harmonic import build_operator
from pursuit_env.fields.ldl import CHAIN_GAP, LDLFactor
from pursuit_env.fields.reference import forward_path, root_path
from pursuit_env.maps import make_map
from pursuit_env.workspace import Workspace

# Two free components (a wall column splits the room): the elimination tree is a forest.
SPLIT = """
############
#....#.....#
#.##.#..#..#
#....#..#..#
#.#..#.....#
############
"""

# (map, boundary, pinned cell (iy, ix) or None, screening)
CASES = {
    "cluttered-dirichlet": ("cluttered", "dirichlet", None, 0.0),
    "maze-dirichlet": ("maze", "dirichlet", None, 0.0),
    "rooms-screened-neumann": ("rooms", "neumann", None, 0.05),
    "corridor-pinned-neumann": ("corridor", "neumann", (8, 3), 0.0),
    "split-dirichlet": ("split", "dirichlet", None, 0.0),
    "split-pinned-neumann": ("split", "neumann", (1, 7), 0.0),
    "split-screened-neumann": ("split", "neumann", None, 0.3),
}


@cache
def workspace(name: str) -> Workspace:
    if name == "split":
        return Workspace.from_ascii(SPLIT, cell_size=0.5)
    return make_map(name, cell_size=1.0)


@cache
def problem(case: str):
    """The operator of a case, its factor, and dense references built with numpy."""
    name, boundary, pin, screening = CASES[case]
    ws = workspace(name)
    pinned_flat = None if pin is None else pin[0] * ws.shape[1] + pin[1]
    A, _, _, _ = build_operator(ws, boundary, pinned_flat, screening)
    F = LDLFactor(A)
    n = F.n
    L = sp.csc_matrix((F.data, F.indices, F.indptr), shape=(n, n)).toarray()
    Lunit = L + np.eye(n)
    Linv = sla.solve_triangular(Lunit, np.eye(n), lower=True, unit_diagonal=True)
    Ainv = np.linalg.inv(A.toarray())
    return A, F, L, Linv, Ainv


def all_paths(F: LDLFactor):
    """``z_j`` for every unknown ``j`` from one kernel call (rows indexed by unknown)."""
    idx = np.zeros((F.n, F.height), dtype=np.int32)
    val = np.zeros((F.n, F.height))
    lens = np.zeros(F.n, dtype=np.int64)
    F.forward_paths(np.arange(F.n), np.arange(F.n), idx, val, lens)
    return idx, val, lens


@pytest.fixture(params=sorted(CASES))
def case(request):
    return problem(request.param)


# ---------------------------------------------------------------- the factor


def test_factor_reconstructs_the_permuted_matrix(case):
    """P A P^T == L D L^T with L unit lower, D = 1 / rdiag^2 and P from pos."""
    A, F, L, _, _ = case
    n = F.n
    assert np.array_equal(np.sort(F.pos), np.arange(n))  # a permutation
    assert np.all(np.triu(L) == 0.0)  # strictly lower
    for k in range(n):
        rows = F.indices[F.indptr[k] : F.indptr[k + 1]]
        assert np.all(np.diff(rows) > 0)  # sorted, no duplicates
    assert np.all(F.data < 0.0)  # M-matrix: no explicit zeros, non-positive entries
    assert np.all(F.rdiag > 0.0) and np.all(np.isfinite(F.rdiag))
    P = np.zeros((n, n))
    P[F.pos, np.arange(n)] = 1.0
    D = 1.0 / F.rdiag**2
    Lunit = L + np.eye(n)
    lhs = P @ A.toarray() @ P.T
    np.testing.assert_allclose(Lunit @ np.diag(D) @ Lunit.T, lhs, rtol=0, atol=1e-12)
    assert F.nnz == np.count_nonzero(L)


def test_elimination_tree_parent_and_height(case):
    """parent(k) is the first row below the diagonal of column k; height the longest path."""
    _, F, L, _, _ = case
    n = F.n
    for k in range(n):
        below = np.flatnonzero(L[k + 1 :, k])
        expect = k + 1 + below[0] if below.size else -1
        assert F.parent[k] == expect
    paths = [root_path(F.parent, k) for k in range(n)]
    assert F.height == max(len(p) for p in paths)
    # column k's rows all lie on k's root path (the property that makes the paths closed)
    for k in range(n):
        assert set(np.flatnonzero(L[:, k])) <= set(paths[k][1:])


def test_forest_has_one_root_per_component():
    """On the split room the tree is a forest: one root per free component."""
    A, F, _, _, _ = problem("split-dirichlet")
    assert workspace("split").n_components == 2
    assert int(np.sum(F.parent < 0)) == 2
    # and the pinned Neumann case keeps only the pinned cell's component
    A2, F2, _, _, _ = problem("split-pinned-neumann")
    assert int(np.sum(F2.parent < 0)) == 1
    assert F2.n < F.n


def test_inverse_columns_lie_on_root_paths(case):
    """Every non-zero of L^{-1} e_p is on p's root path, and the path entries are > 0."""
    _, F, _, Linv, _ = case
    for p in range(F.n):
        path = root_path(F.parent, p)
        nz = np.flatnonzero(Linv[:, p])
        assert set(nz.tolist()) <= set(path)
        assert np.all(Linv[path, p] > 0.0)  # M-matrix: L^{-1} >= 0, strictly on the path


def test_forward_paths_equal_dense_solves(case):
    """forward_paths gives D^{-1/2} L^{-1} P e_j on j's root path, to 1e-13 relative."""
    _, F, _, Linv, _ = case
    idx, val, lens = all_paths(F)
    for j in range(F.n):
        p = int(F.pos[j])
        path = root_path(F.parent, p)
        assert lens[j] == len(path)
        np.testing.assert_array_equal(idx[j, : lens[j]], path)
        ref = F.rdiag[path] * Linv[path, p]
        np.testing.assert_allclose(val[j, : lens[j]], ref, rtol=1e-13, atol=0)


@pytest.mark.parametrize("name", ["cluttered-dirichlet", "split-pinned-neumann"])
def test_forward_paths_are_the_plain_scatter_bit_for_bit(name):
    """The chain-by-chain solve adds the same terms in the same order as the scatter."""
    _, F, _, _, _ = problem(name)
    idx, val, lens = all_paths(F)
    for j in range(0, F.n, max(1, F.n // 40)):
        assert val[j, : lens[j]].tobytes() == forward_path(F, int(F.pos[j])).tobytes()


def test_chains_cover_every_entry_once():
    """Each chain lies in one column, holds its entries by depth and zeros in between."""
    _, F, _, _, _ = problem("maze-dirichlet")
    depth, ptr, lo, start, length, entries = F.chains
    assert ptr[0] == 0 and ptr[-1] == start.size
    seen = np.zeros(F.data.size, dtype=int)
    for k in range(F.n):
        q = np.arange(F.indptr[k], F.indptr[k + 1])
        d = depth[F.indices[q]]
        for c in range(ptr[k], ptr[k + 1]):
            inside = (lo[c] <= d) & (d < lo[c] + length[c])
            assert inside.any() and d[inside].min() == lo[c]
            seg = entries[start[c] : start[c] + length[c]]
            expected = np.zeros(length[c])
            expected[d[inside] - lo[c]] = F.data[q[inside]]
            np.testing.assert_array_equal(seg, expected)
            assert np.all(np.diff(np.flatnonzero(seg)) <= CHAIN_GAP + 1)
            seen[q[inside]] += 1
    assert np.all(seen == 1)


def test_forward_paths_into_scattered_rows():
    """Rows ``dest`` may be any order; only those rows are written."""
    _, F, _, _, _ = problem("maze-dirichlet")
    full_idx, full_val, full_lens = all_paths(F)
    unknowns = np.array([5, 17, 3, 40])
    dest = np.array([6, 0, 2, 4])
    idx = np.full((8, F.height), -7, dtype=np.int32)
    val = np.full((8, F.height), -7.0)
    lens = np.full(8, -7, dtype=np.int64)
    F.forward_paths(unknowns, dest, idx, val, lens)
    for u, d in zip(unknowns, dest, strict=True):
        m = full_lens[u]
        assert lens[d] == m
        np.testing.assert_array_equal(idx[d, :m], full_idx[u, :m])
        np.testing.assert_array_equal(val[d, :m], full_val[u, :m])
    untouched = np.setdiff1d(np.arange(8), dest)
    assert np.all(lens[untouched] == -7) and np.all(val[untouched] == -7.0)


# ---------------------------------------------------------------- Green's entries


def random_subset(rng, n, k):
    return rng.choice(n, size=min(k, n), replace=False)


def test_gram_equals_dense_inverse_block(case):
    """gram(S) == inv(A)[S][:, S] to 1e-12 relative, and is exactly symmetric."""
    _, F, _, _, Ainv = case
    rng = np.random.default_rng(0)
    cache_ = GreenCache(F)
    for k in (1, 7, 40):
        S = random_subset(rng, F.n, k)
        G = cache_.gram(S)
        np.testing.assert_allclose(G, Ainv[np.ix_(S, S)], rtol=1e-12, atol=0)
        assert np.array_equal(G, G.T)
    S = np.array([3, 3, 0, F.n - 1, 0])  # duplicates
    np.testing.assert_allclose(cache_.gram(S), Ainv[np.ix_(S, S)], rtol=1e-12, atol=0)


def test_combine_read_expand_equal_dense(case):
    """read(cells, combine(S, y)) == inv(A)[cells][:, S] y; expand gives the whole column sum."""
    _, F, _, _, Ainv = case
    rng = np.random.default_rng(1)
    cache_ = GreenCache(F)
    S = random_subset(rng, F.n, 12)
    cells = random_subset(rng, F.n, 30)
    y = rng.uniform(0.1, 2.0, S.size)  # one sign: no cancellation, full relative precision
    x = cache_.combine(S, y)
    ref = Ainv[:, S] @ y
    np.testing.assert_allclose(cache_.read(cells, x), ref[cells], rtol=1e-12, atol=0)
    np.testing.assert_allclose(F.expand(x), ref, rtol=1e-12, atol=0)
    y = rng.normal(size=S.size)  # mixed signs: absolute to the scale of the terms
    x = cache_.combine(S, y)
    ref = Ainv[:, S] @ y
    scale = np.abs(Ainv[:, S]) @ np.abs(y)
    assert np.all(np.abs(cache_.read(cells, x) - ref[cells]) <= 1e-13 * scale[cells] + 1e-300)
    assert np.all(np.abs(F.expand(x) - ref) <= 1e-13 * scale + 1e-300)
    # duplicates in S add their columns
    S2 = np.concatenate([S[:3], S[:1]])
    y2 = np.array([1.0, 2.0, 3.0, 4.0])
    ref2 = Ainv[:, S[:3]] @ np.array([5.0, 2.0, 3.0])
    np.testing.assert_allclose(F.expand(cache_.combine(S2, y2)), ref2, rtol=1e-12, atol=0)


def test_expand_is_a_solve_with_A():
    """A expand(combine(S, y)) == P_S y: the expanded field solves A u = sum_j y_j e_j."""
    A, F, _, _, _ = problem("rooms-screened-neumann")
    cache_ = GreenCache(F)
    S = np.array([10, 200, 555])
    y = np.array([1.0, -0.5, 2.0])
    u = F.expand(cache_.combine(S, y))
    rhs = np.zeros(F.n)
    rhs[S] = y
    np.testing.assert_allclose(A @ u, rhs, rtol=0, atol=1e-12)


# ---------------------------------------------------------------- cache behaviour


def test_capacity_from_max_bytes_and_min_columns():
    _, F, _, _, _ = problem("maze-dirichlet")
    per_column = 12 * F.height + 8  # int32 index + float64 value per entry, int64 length
    c = GreenCache(F, max_bytes=per_column * 100 + per_column - 1, min_columns=8)
    assert c.capacity == 100
    assert c.idx.shape == (100, F.height) and c.val.shape == (100, F.height)
    assert c.nbytes == c.idx.nbytes + c.val.nbytes + c.lens.nbytes <= per_column * 101
    assert GreenCache(F, max_bytes=per_column * 100, min_columns=300).capacity == 300
    assert GreenCache(F, max_bytes=0, min_columns=8).capacity == 8
    assert GreenCache(F, max_bytes=10**9, min_columns=8).capacity == 10**9 // per_column


def test_hits_misses_and_duplicates():
    _, F, _, _, Ainv = problem("cluttered-dirichlet")
    c = GreenCache(F, max_bytes=0, min_columns=16)
    s = c.slots(np.array([1, 2, 3]))
    assert (c.hits, c.misses) == (0, 3)
    assert len(set(s.tolist())) == 3
    s2 = c.slots(np.array([3, 2, 4]))
    assert (c.hits, c.misses) == (2, 4)
    assert s2[0] == s[2] and s2[1] == s[1]  # a hit keeps its slot
    s3 = c.slots(np.array([7, 7, 8, 7]))  # duplicates of a missing vector: solved once
    assert c.misses == 6
    assert s3[0] == s3[1] == s3[3] != s3[2]
    hits = c.hits
    assert c.slots(np.array([7, 7, 8])).tolist() == s3[:3].tolist()
    assert (c.hits, c.misses) == (hits + 3, 6)  # every copy of a cached vector is a hit
    S = np.array([7, 1, 7, 4])
    np.testing.assert_allclose(c.gram(S), Ainv[np.ix_(S, S)], rtol=1e-12, atol=0)


def test_least_recently_used_is_evicted():
    _, F, _, _, _ = problem("cluttered-dirichlet")
    c = GreenCache(F, max_bytes=0, min_columns=8)
    for j in range(8):  # fill, one request each: 0 is the oldest
        c.slots(np.array([j]))
    c.slots(np.array([0]))  # refresh 0: now 1 is the least recently used
    assert (c.hits, c.misses) == (1, 8)
    c.slots(np.array([100]))  # evicts 1
    assert c.misses == 9
    c.slots(np.array([0, 2, 3, 4, 5, 6, 7]))  # all still there
    assert (c.hits, c.misses) == (8, 9)
    c.slots(np.array([1]))  # gone: solved again (evicting 100, now the oldest)
    assert c.misses == 10
    c.slots(np.array([100]))
    assert c.misses == 11


def test_eviction_under_tiny_capacity_stays_exact():
    """Many random requests through 8 slots: nothing requested is evicted in its own call,
    the slot table stays consistent, and every gram equals the dense one."""
    _, F, _, _, Ainv = problem("maze-dirichlet")
    full_idx, full_val, full_lens = all_paths(F)
    c = GreenCache(F, max_bytes=0, min_columns=8)
    rng = np.random.default_rng(5)
    pool = rng.choice(F.n, size=24, replace=False)
    for _ in range(300):
        req = rng.choice(pool, size=rng.integers(1, 9), replace=True)
        s = c.slots(req)
        assert np.all((s >= 0) & (s < c.capacity))
        assert np.array_equal(c._owner[s], req)  # each slot holds the vector asked for
        for j, slot in zip(req, s, strict=True):
            m = full_lens[j]
            assert c.lens[slot] == m
            assert np.array_equal(c.idx[slot, :m], full_idx[j, :m])
            assert np.array_equal(c.val[slot, :m], full_val[j, :m])
        held = np.flatnonzero(c._owner >= 0)
        assert np.array_equal(c._slot_of[c._owner[held]], held)
        assert np.count_nonzero(c._slot_of >= 0) == held.size
        if rng.random() < 0.3:
            S = np.unique(req)
            np.testing.assert_allclose(c.gram(S), Ainv[np.ix_(S, S)], rtol=1e-12, atol=0)
    assert c.misses > 10 * c.capacity  # evictions really happened
    assert np.all(c._scratch == 0.0)  # the forward solves leave their scratch all zero
    assert np.all(c._mark == -1)  # and gram its marks
    S = rng.choice(pool, size=8, replace=False)
    y = rng.uniform(0.5, 1.5, 8)
    x = c.combine(S, y)
    cells = rng.choice(pool, size=8, replace=False)
    np.testing.assert_allclose(c.read(cells, x), Ainv[np.ix_(cells, S)] @ y, rtol=1e-12)


def test_request_larger_than_capacity_raises_and_changes_nothing():
    _, F, _, _, _ = problem("cluttered-dirichlet")
    c = GreenCache(F, max_bytes=0, min_columns=8)
    c.slots(np.arange(8))
    before = (c.hits, c.misses, c._clock, c._owner.copy())
    with pytest.raises(ValueError, match="holds 8"):
        c.slots(np.arange(9))
    with pytest.raises(ValueError, match="holds 8"):
        c.gram(np.arange(20, 29))
    assert (c.hits, c.misses, c._clock) == before[:3]
    assert np.array_equal(c._owner, before[3])
    c.slots(np.arange(8))  # a request of exactly the capacity is fine
    assert c.hits == 8


def test_unknowns_out_of_range_raise_and_change_nothing():
    _, F, _, _, _ = problem("cluttered-dirichlet")
    c = GreenCache(F, max_bytes=0, min_columns=8)
    c.slots(np.arange(4))
    before = (c.hits, c.misses, c._clock, c._filled, c._owner.copy())
    for bad in (np.array([1, F.n]), np.array([-1, 2]), np.arange(F.n - 20, F.n + 1)):
        with pytest.raises(ValueError, match="unknowns must lie in"):
            c.slots(bad)
        with pytest.raises(ValueError, match="unknowns must lie in"):
            c.capacitance(bad, np.ones(bad.size), 4.0, 1.0)
    index = np.array([0, -1, F.n])
    with pytest.raises(ValueError, match="outside"):
        c.read_cells(np.array([0, 1, 2]), index, np.zeros(F.n))
    for cells in (np.array([0, 3]), np.array([-1, 0])):  # outside the index itself
        with pytest.raises(ValueError, match=r"cells must lie in \[0, 3\)"):
            c.read_cells(cells, index, np.zeros(F.n))
    with pytest.raises(ValueError, match="x must have shape"):
        c.read_cells(np.array([0]), index, np.zeros(F.n - 1))
    assert (c.hits, c.misses, c._clock, c._filled) == before[:4]
    assert np.array_equal(c._owner, before[4])
    assert not c._lock.locked()  # every refusal released the lock
    got = c.read_cells(np.array([1, 0]), index, np.ones(F.n))
    assert got[0] == 0.0 and got[1] == c.read(np.array([0]), np.ones(F.n))[0]


def test_pickled_cache_gives_the_same_gram():
    _, F, _, _, Ainv = problem("rooms-screened-neumann")
    c = GreenCache(F, min_columns=8)
    S = np.array([0, 77, 300, 512, 799])
    G = c.gram(S)
    blob = pickle.dumps(c)
    assert len(blob) < c.nbytes // 10  # vectors are not stored, only the matrix
    c2 = pickle.loads(blob)
    assert c2._lock is not c._lock and not c2._lock.locked()  # a lock of its own
    assert (c2.capacity, c2.hits, c2.misses) == (c.capacity, c.hits, c.misses)
    assert c2.factor.height == F.height and np.array_equal(c2.factor.pos, F.pos)
    np.testing.assert_array_equal(c2.gram(S), G)
    np.testing.assert_allclose(c2.gram(S[::-1]), Ainv[np.ix_(S[::-1], S[::-1])], rtol=1e-12)
    assert c2.misses == c.misses + S.size  # recomputed on demand


# ---------------------------------------------------------------- HarmonicField reads


def counting(monkeypatch, obj, name: str, calls: dict) -> None:
    """Count the calls of ``obj.name`` (to tell which read path ran)."""
    inner = getattr(obj, name)

    def wrapper(*args):
        calls[name] += 1
        return inner(*args)

    monkeypatch.setattr(obj, name, wrapper)


@pytest.mark.parametrize("boundary", ["dirichlet", "neumann"])
def test_sparse_and_dense_point_reads_agree(boundary, monkeypatch):
    """Reads of few cells (sparse dots) and many cells (one expand) agree to 1e-13 relative,
    on the current and the previous level, and match a direct solve."""
    ws = workspace("cluttered")
    rng = np.random.default_rng(2)
    t0, t1, s = ws.random_free_points(rng, 3)
    start = s if boundary == "neumann" else None
    f = HarmonicField(ws, boundary=boundary, target_radius=1.5).reset(t0, start=start)
    f.step(0.1, t1)
    calls = {"read_cells": 0, "expand": 0}
    counting(monkeypatch, f.operator.cache, "read_cells", calls)
    counting(monkeypatch, f.operator.cache.factor, "expand", calls)
    free = np.flatnonzero(ws.free)
    assert free.size > harmonic_mod.DENSE_READ_CELLS
    blocked = np.flatnonzero(ws.occupancy)[:5]
    for previous, target in ((False, t1), (True, t0)):
        calls.update(read_cells=0, expand=0)
        dense = f._u_at(free, previous=previous)  # more than DENSE_READ_CELLS: expand
        assert calls == {"read_cells": 0, "expand": 1}
        sparse = np.concatenate(
            [f._u_at(chunk, previous=previous) for chunk in np.array_split(free, 8)]
        )
        assert calls == {"read_cells": 8, "expand": 1}
        nz = dense != 0.0
        assert nz.sum() > harmonic_mod.DENSE_READ_CELLS
        np.testing.assert_allclose(sparse, dense, rtol=1e-13, atol=0)
        ref = harmonic_direct(ws, target, boundary=boundary, start=start, target_radius=1.5)
        np.testing.assert_allclose(dense, ref.ravel()[free], rtol=1e-9, atol=1e-12)
        # duplicates and blocked cells mixed into a sparse read
        mixed = np.concatenate([free[[4, 4, 90]], blocked, free[[90]]])
        got = f._u_at(mixed, previous=previous)
        np.testing.assert_allclose(got, ref.ravel()[mixed], rtol=1e-9, atol=1e-12)
        assert np.all(got[3:8] == 0.0)
        assert calls == {"read_cells": 9, "expand": 1}
    np.testing.assert_allclose(f.u.ravel()[free], f._u_at(free), rtol=1e-13, atol=0)


@pytest.mark.parametrize("grid", ["###\n#.#\n###", "####\n#..#\n####", "#####\n#.#.#\n#####"])
def test_factors_without_off_diagonal_entries(grid):
    """One or two unknowns, or isolated cells: no chains, and the paths still solve."""
    ws = Workspace.from_ascii(grid, cell_size=1.0)
    A, _, _, _ = build_operator(ws, "dirichlet", None, 0.0)
    F = LDLFactor(A)
    idx, val, lens = all_paths(F)
    dense = np.linalg.inv(A.toarray())
    for j in range(F.n):  # z_j . z_j = G_jj
        np.testing.assert_allclose(val[j, : lens[j]] @ val[j, : lens[j]], dense[j, j], rtol=1e-14)
    f = HarmonicField(ws).reset([1.5, 1.5])
    assert np.isfinite(f.u).all() and f.reachable([[1.5, 1.5]])[0]


def test_bvp2_start_in_a_one_cell_pocket():
    """Only the start's component carries unknowns: here none, and the field says so."""
    ws = Workspace.from_ascii("#######\n#.#...#\n#######", cell_size=1.0)
    for cls in (HarmonicField, WaveField):
        f = cls(ws, boundary="neumann").reset([4.5, 1.5], start=[1.5, 1.5])
        assert not f.reachable([[1.5, 1.5]])[0]
        assert np.isfinite(f.value([[1.5, 1.5], [4.5, 1.5]])).all()


def test_a_failed_capacitance_solve_leaves_the_cache_consistent():
    """The lookup's slots are booked before the solve reports failure."""
    _, F, _, _, Ainv = problem("maze-dirichlet")
    cache = GreenCache(F, max_bytes=0, min_columns=8)
    with pytest.raises(ValueError, match="not positive definite"):
        cache.capacitance(np.array([1, 2, 3]), np.full(3, -1e-3), harmonic_mod.KAPPA, 1.0)
    assert not cache._lock.locked()
    full_idx, full_val, full_lens = all_paths(F)
    for u in (10, 20, 1, 30, 40, 2):
        s = cache.slots(np.array([u]))[0]
        m = full_lens[u]
        np.testing.assert_array_equal(cache.idx[s, :m], full_idx[u, :m])
        np.testing.assert_array_equal(cache.val[s, :m], full_val[u, :m])
