"""explicit_substeps (the compiled wave/diffusion substep) against a numpy transcription."""

from __future__ import annotations

import numpy as np
import pytest

from pursuit_env.fields import reference as ref
from pursuit_env.fields.harmonic import build_operator
from pursuit_env.fields.substeps import (
    DiscSink,
    DiscSinks,
    SubstepPlan,
    batch_substeps,
    explicit_substeps,
    gather_levels,
    stencil_of,
)
from pursuit_env.workspace import Workspace

# Two components; with the Neumann pin on the left one, the right one carries no unknowns.
GRID = """
############
#.......#..#
#..##...#..#
#..##.#.#..#
#.......#..#
############
"""
H = 0.5
START = (0.75, 0.75)  # cell (1, 1), left component


def setup(boundary: str, seed: int = 0):
    """Grid state, the operator's stencil weights, a disc, and a dense -A on the unknowns."""
    ws = Workspace.from_ascii(GRID, cell_size=H)
    ny, nx = ws.shape
    pinned_flat = nx + 1 if boundary == "neumann" else None
    _, _, deg, unknown = build_operator(ws, boundary, pinned_flat, 0.0)
    cells, pin = ref.unknown_cells(ws, boundary, START if boundary == "neumann" else None)
    assert [i * nx + j for i, j in cells] == np.flatnonzero(unknown).tolist()
    M, _ = ref.minus_laplacian(ws, boundary, cells, pin)
    flat = np.flatnonzero(unknown)
    rng = np.random.default_rng(seed)
    U = np.zeros(ny * nx)
    U_old = np.zeros(ny * nx)
    U[flat] = rng.uniform(0.0, 1.0, flat.size)
    U_old[flat] = U[flat] + rng.normal(0.0, 0.05, flat.size)
    # a disc of 5 cells, neighbours of one another, one of full weight
    disc_cells = [(3, 1), (3, 2), (4, 1), (4, 2), (4, 3)]
    disc = np.array([i * nx + j for i, j in disc_cells], dtype=np.intp)
    assert unknown.ravel()[disc].all()
    w = np.array([0.3, 1.0, 0.6, 0.15, 0.9])
    pos = np.searchsorted(flat, disc)  # disc cells among the unknowns
    return ws, unknown, deg, M, flat, U, U_old, disc, w, pos


def coefficients(kind: str):
    if kind == "diffusion":
        return 1.0, 0.0, 0.2
    g, c2 = 0.3, 0.45
    return 2.0 / (1.0 + g), -(1.0 - g) / (1.0 + g), c2 / (1.0 + g)


def run(U, U_old, unknown, deg, nx, n, abc, disc, w, C, uniform=True, spare=None):
    stencil = stencil_of(unknown, deg)
    assert stencil.nx == nx
    if not uniform:
        stencil = stencil._replace(pass_degree=stencil.degree)
    spare = np.zeros(0) if spare is None else spare
    return explicit_substeps(U, U_old, spare, stencil, SubstepPlan(n, *abc), DiscSink(disc, w, C))


@pytest.mark.parametrize("boundary", ["dirichlet", "neumann"])
@pytest.mark.parametrize("kind", ["diffusion", "wave"])
@pytest.mark.parametrize("n", [1, 2, 3, 6])
def test_substeps_match_the_numpy_transcription(boundary, kind, n):
    ws, unknown, deg, M, flat, U, U_old, disc, w, pos = setup(boundary)
    abc = coefficients(kind)
    C = 1.3
    ref_u, ref_old = ref.substeps(M, U[flat], U_old[flat], n, abc, pos, w, C)
    U_in, U_old_in = U.copy(), U_old.copy()
    got_u, got_old = run(U_in, U_old_in, unknown, deg, ws.shape[1], n, abc, disc, w, C)
    np.testing.assert_allclose(got_u[flat], ref_u, rtol=0, atol=1e-13)
    np.testing.assert_allclose(got_old[flat], ref_old, rtol=0, atol=1e-13)
    assert np.abs(ref_u - U[flat]).max() > 1e-2  # the substeps really moved the state
    off = ~unknown.ravel()
    for got in (got_u, got_old):  # exactly +0.0 off the unknowns
        assert np.all(got[off] == 0.0) and not np.signbit(got[off]).any()
    if boundary == "neumann":  # the pinned start and the whole other component stay 0
        assert off.sum() == (~ws.free).sum() + 1 + 8  # pin, 4 x 2 right-hand cells
    # (U, U-) swap roles each substep: the new level is in U's buffer for even n
    first, second = (U_in, U_old_in) if n % 2 == 0 else (U_old_in, U_in)
    assert np.shares_memory(got_u, first) and np.shares_memory(got_old, second)
    if n == 1:  # the previous level is the input, untouched
        np.testing.assert_array_equal(got_old, U)


def test_zero_substeps_return_the_inputs():
    ws, unknown, deg, _, _, U, U_old, disc, w, _ = setup("dirichlet")
    U_in, U_old_in = U.copy(), U_old.copy()
    got_u, got_old = run(
        U_in, U_old_in, unknown, deg, ws.shape[1], 0, (1.0, 0.0, 0.2), disc, w, 1.0
    )
    np.testing.assert_array_equal(got_u, U)
    np.testing.assert_array_equal(got_old, U_old)
    assert np.shares_memory(got_u, U_in) and np.shares_memory(got_old, U_old_in)


@pytest.mark.parametrize("kind", ["diffusion", "wave"])
def test_one_call_equals_chained_single_substeps(kind):
    """n substeps in one call are n calls of one substep, exactly."""
    ws, unknown, deg, _, _, U, U_old, disc, w, _ = setup("neumann", seed=3)
    abc = coefficients(kind)
    nx = ws.shape[1]
    a_u, a_old = run(U.copy(), U_old.copy(), unknown, deg, nx, 5, abc, disc, w, 0.8)
    b_u, b_old = U.copy(), U_old.copy()
    for _ in range(5):
        b_u, b_old = run(b_u, b_old, unknown, deg, nx, 1, abc, disc, w, 0.8)
    np.testing.assert_array_equal(a_u, b_u)
    np.testing.assert_array_equal(a_old, b_old)


def test_no_disc_is_the_plain_stencil():
    """Without a disc the kernel is a U + b U- + c (-A U) on the unknowns, nothing else."""
    ws, unknown, deg, M, flat, U, U_old, _, _, _ = setup("dirichlet", seed=1)
    abc = coefficients("wave")
    none_i, none_w = np.zeros(0, dtype=np.intp), np.zeros(0)
    got, _ = run(U.copy(), U_old.copy(), unknown, deg, ws.shape[1], 1, abc, none_i, none_w, 1.0)
    a, b, c = abc
    ref = a * U[flat] + b * U_old[flat] + c * (M @ U[flat])
    np.testing.assert_allclose(got[flat], ref, rtol=0, atol=1e-14)


def test_full_weight_disc_cells_are_held_at_C():
    """w = 1 makes the relaxation Dirichlet: the cell takes C whatever its neighbours do."""
    ws, unknown, deg, _, _, U, U_old, disc, _, _ = setup("dirichlet", seed=2)
    w = np.ones(disc.size)
    for n in (1, 4):
        got, _ = run(
            U.copy(), U_old.copy(), unknown, deg, ws.shape[1], n, (1.0, 0.0, 0.2), disc, w, 1.7
        )
        np.testing.assert_allclose(got[disc], 1.7, rtol=0, atol=1e-15)


def test_stencil_terms_uniform_degree_only_with_dirichlet_walls():
    for boundary, uniform in (("dirichlet", True), ("neumann", False)):
        ws, unknown, deg, *_ = setup(boundary)
        stencil = stencil_of(unknown, deg)
        off, d = stencil.off, stencil.pass_degree
        assert isinstance(d, float) == uniform
        nx = ws.shape[1]
        u = np.pad(unknown, 1)  # off the unknowns, next to one: the cells a pass can touch
        near = u[:-2, 1:-1] | u[2:, 1:-1] | u[1:-1, :-2] | u[1:-1, 2:]
        expected = [k for k in range(nx, unknown.size - nx) if (near & ~unknown).ravel()[k]]
        assert off.tolist() == expected and len(expected) < (~unknown).sum()
    assert d.shape == (unknown.size,)


@pytest.mark.parametrize("kind", ["diffusion", "wave"])
def test_uniform_degree_equals_the_degree_array_bit_for_bit(kind):
    """With Dirichlet walls every unknown has degree 4: the scalar path is the array path."""
    ws, unknown, deg, _, _, U, U_old, disc, w, _ = setup("dirichlet", seed=4)
    nx, abc = ws.shape[1], coefficients(kind)
    a_u, a_old = run(U.copy(), U_old.copy(), unknown, deg, nx, 4, abc, disc, w, 1.1)
    b_u, b_old = run(U.copy(), U_old.copy(), unknown, deg, nx, 4, abc, disc, w, 1.1, uniform=False)
    assert a_u.tobytes() == b_u.tobytes() and a_old.tobytes() == b_old.tobytes()


@pytest.mark.parametrize("n", [1, 2, 3, 6])
def test_a_spare_grid_keeps_the_input_level_and_changes_nothing_else(n):
    ws, unknown, deg, _, _, U, U_old, disc, w, _ = setup("neumann", seed=5)
    nx, abc = ws.shape[1], coefficients("wave")
    ref_u, ref_old = run(U.copy(), U_old.copy(), unknown, deg, nx, n, abc, disc, w, 0.9)
    U_in, U_old_in, spare = U.copy(), U_old.copy(), np.full(U.size, np.nan)
    spare[:nx] = spare[-nx:] = 0.0  # the outer rows, never written; the rest is overwritten
    got_u, got_old = run(U_in, U_old_in, unknown, deg, nx, n, abc, disc, w, 0.9, spare=spare)
    assert got_u.tobytes() == ref_u.tobytes() and got_old.tobytes() == ref_old.tobytes()
    np.testing.assert_array_equal(U_in, U)  # the input level survives
    if n == 1:
        assert np.shares_memory(got_u, U_old_in) and np.shares_memory(got_old, U_in)
    else:  # the levels alternate between U- and the spare
        first, second = (spare, U_old_in) if n % 2 == 0 else (U_old_in, spare)
        assert np.shares_memory(got_u, first) and np.shares_memory(got_old, second)


@pytest.mark.parametrize("n", [1, 2, 3, 6])
def test_batch_rotates_three_grids_and_keeps_the_level_before_the_step(n):
    """Two env steps of a batch of three copies (one idle) against explicit_substeps."""
    ws, unknown, deg, _, flat, U, U_old, disc, w, _ = setup("dirichlet", seed=6)
    nx, (a, b, c) = ws.shape[1], coefficients("wave")
    stencil = stencil_of(unknown, deg)
    S = np.zeros((3, 3, U.size))
    S[:, 0], S[:, 1] = U, U_old
    roles = np.tile(np.arange(3), (3, 1))
    run_mask = np.array([True, False, True])
    ptr = np.array([0, disc.size, disc.size, 2 * disc.size])
    both, wb = np.concatenate([disc, disc]), np.concatenate([w, w])
    ref_u, ref_old = U.copy(), U_old.copy()
    for _ in range(2):
        before = ref_u.copy()
        ref_u, ref_old = run(ref_u, ref_old, unknown, deg, nx, n, (a, b, c), disc, w, 1.2)
        sinks = DiscSinks(ptr, both, wb, 1.2)
        batch_substeps(S, roles, run_mask, stencil, SubstepPlan(n, a, b, c), sinks)
        for e in (0, 2):
            assert len(set(roles[e].tolist()[:2])) == 2
            assert S[e, roles[e, 0]].tobytes() == ref_u.tobytes()
            assert S[e, roles[e, 1]].tobytes() == ref_old.tobytes()
            np.testing.assert_array_equal(S[e, roles[e, 2]], before)
        np.testing.assert_array_equal(roles[1], [0, 1, 2])  # the idle copy is untouched
        np.testing.assert_array_equal(S[1, 0], U)
    cells = np.tile(flat[:4], (3, 1))
    now, prev = gather_levels(S, roles, cells, False), gather_levels(S, roles, cells, True)
    np.testing.assert_array_equal(now[0], ref_u[flat[:4]])
    np.testing.assert_array_equal(prev[2], before[flat[:4]])


def test_cells_inside_obstacles_stay_exactly_zero():
    """Only the cells next to an unknown are reset; deeper inside walls a pass yields +0."""
    from pursuit_env.maps import make_map

    ws = make_map("cluttered", cell_size=0.5)
    _, _, deg, unknown = build_operator(ws, "dirichlet", None, 0.0)
    stencil = stencil_of(unknown, deg)
    nx = ws.shape[1]
    inner = ~unknown.ravel()
    inner[stencil.off] = False
    assert inner[nx:-nx].sum() > 50  # the map has cells a reset never touches
    rng = np.random.default_rng(7)
    U, U_old = np.zeros(unknown.size), np.zeros(unknown.size)
    U[unknown.ravel()] = rng.uniform(0, 1, unknown.sum())
    U_old[unknown.ravel()] = rng.uniform(0, 1, unknown.sum())
    a, b, c = coefficients("wave")
    none_i, none_w = np.zeros(0, dtype=np.intp), np.zeros(0)
    u, u_old = explicit_substeps(
        U, U_old, np.zeros(0), stencil, SubstepPlan(60, a, b, c), DiscSink(none_i, none_w, 1.0)
    )
    for level in (u, u_old):
        assert np.abs(level[unknown.ravel()]).max() > 0  # the state is alive
        assert np.all(level[~unknown.ravel()] == 0.0)
        assert not np.signbit(level[~unknown.ravel()]).any()
