"""HarmonicField: analytic cases, a dense reference, the Green's-function update, precision."""

from __future__ import annotations

import numpy as np
import pytest

from pursuit_env.fields import HarmonicField, harmonic_direct, operator_cache_info
from pursuit_env.fields import harmonic as harmonic_mod
from pursuit_env.fields.operators import laplacian
from pursuit_env.fields.reference import harmonic_dense
from pursuit_env.maps import PRESETS, make_map
from pursuit_env.workspace import Workspace

TINY = """
#########
#.......#
#..##...#
#..##...#
#.......#
#.....#.#
#########
"""


@pytest.mark.parametrize("boundary", ["dirichlet", "neumann"])
def test_matches_dense_reference_on_tiny_grid(boundary):
    """Green's-function update equals a dense numpy solve of the same discrete problem."""
    ws = Workspace.from_ascii(TINY, cell_size=0.5)
    rng = np.random.default_rng(3)
    for target in ws.random_free_points(rng, 5):
        start = None
        if boundary == "neumann":
            start = ws.random_free_points(rng, 1)[0]
        f = HarmonicField(ws, boundary=boundary, target_radius=0.4).reset(target, start=start)
        ref = harmonic_dense(ws, target, target_radius=0.4, boundary=boundary, start=start)
        np.testing.assert_allclose(f.u, ref, rtol=0, atol=1e-10)


@pytest.mark.parametrize("name", ["cluttered", "corridor", "maze"])
@pytest.mark.parametrize("boundary", ["dirichlet", "neumann"])
def test_green_update_matches_direct_solve_while_moving(name, boundary):
    """Over a moving, multi-disc target the cached-column update equals a fresh direct solve."""
    ws = make_map(name)
    rng = np.random.default_rng(11)
    pts = ws.random_free_points(rng, 3)
    start = pts[2] if boundary == "neumann" else None
    f = HarmonicField(ws, boundary=boundary).reset(pts[:2], start=start)
    for _ in range(25):
        pts[:2] = ws.clip_motion(pts[:2], rng.normal(0.0, 0.3, size=(2, 2)))
        f.step(0.05, pts[:2])
    ref = harmonic_direct(ws, pts[:2], boundary=boundary, start=start)
    assert np.abs(f.u - ref).max() <= 1e-10


def test_column_cache_eviction_keeps_results_exact(monkeypatch):
    """A cache far too small for the walk evicts columns and still gives exact fields."""
    monkeypatch.setattr(harmonic_mod, "COLUMN_CACHE_BYTES", 0)
    ws = make_map("open", width=10.0, height=6.0, cell_size=0.25)
    harmonic_mod._OPERATORS.pop(ws, None)
    f = HarmonicField(ws, target_radius=0.5)
    cache = f.operator.cache
    assert cache.capacity == 64
    p = np.array([[1.0, 3.0]])
    for _ in range(120):
        p = ws.clip_motion(p, np.array([[0.07, 0.0]]))
        f.step(0.05, p) if f._state is not None else f.reset(p)
    assert cache.misses > cache.capacity  # evictions happened
    assert np.abs(f.u - harmonic_direct(ws, p)).max() <= 1e-10
    prev = harmonic_direct(ws, p - [0.07, 0.0])
    probe = np.array([[5.0, 2.0], [8.0, 4.5]])
    # the previous level is still evaluated exactly after evictions
    u_prev, _ = f._sample(probe, previous=True)
    ws_f = HarmonicField(ws).reset(p - [0.07, 0.0])
    np.testing.assert_allclose(u_prev, ws_f._sample(probe)[0], atol=1e-12)
    del prev


def test_two_plates_linear_profile_is_exact():
    """Neumann side walls, U = 0 on one plate and C on the other: U is linear in x (exact)."""
    ny, nx = 8, 20
    free = np.zeros((ny, nx), bool)
    free[1:-1, 1:-1] = True
    left = np.zeros_like(free)
    left[1:-1, 1] = True
    right = np.zeros_like(free)
    right[1:-1, -2] = True
    # Pin both plates; the right plate's value C enters through the right-hand side.
    A, cells, _ = laplacian(free, "neumann", pinned=left | right)
    b = np.zeros(cells.n)
    iy, ix = np.nonzero(right)
    b[cells.index[iy, ix - 1]] = 1.0  # C = 1 at the right plate
    u = np.linalg.solve(A.toarray(), b)
    grid = np.zeros((ny, nx))
    grid.ravel()[cells.flat] = u
    grid[right] = 1.0
    expected = (np.arange(nx) - 1) / (nx - 3)
    np.testing.assert_allclose(
        grid[1:-1, 1:-1], np.broadcast_to(expected[1:-1], (ny - 2, nx - 2)), atol=1e-12
    )


def annulus_error(h: float) -> float:
    """Max error against C ln(R / r) / ln(R / r0) between a disc target and a circular wall."""
    L, R, r0 = 8.0, 3.6, 0.6
    n = round(L / h)
    c = np.arange(n) * h + 0.5 * h
    gx, gy = np.meshgrid(c, c)
    blocked = np.hypot(gx - L / 2, gy - L / 2) > R - 0.5 * h
    ws = Workspace.from_array(blocked, cell_size=h)
    f = HarmonicField(ws, target_radius=r0).reset([L / 2, L / 2])
    rho = np.hypot(gx - L / 2, gy - L / 2)
    ring = (rho > r0 + 2 * h) & (rho < R - 2 * h)
    exact = np.log(R / rho[ring]) / np.log(R / r0)
    return float(np.abs(f.u[ring] - exact).max())


def test_annulus_converges_to_log_profile():
    """Disc target inside a circular Dirichlet wall: the error falls as h shrinks (first order)."""
    errs = [annulus_error(h) for h in (0.2, 0.1, 0.05)]
    assert errs[2] < 0.03
    assert errs[1] < 0.75 * errs[0] and errs[2] < 0.75 * errs[1]


def test_corridor_decay_rate_matches_discrete_mode():
    """Along a Dirichlet channel U decays like exp(-lambda x), lambda -> pi / w as h -> 0."""
    h, w, length = 0.25, 2.0, 30.0
    ws = Workspace(length + 2 * h, w + 2 * h, h)
    f = HarmonicField(ws, target_radius=0.6).reset([1.0, 0.5 * (w + 2 * h)])
    mid = ws.shape[0] // 2
    x = (np.arange(ws.shape[1]) + 0.5) * h
    sel = (x > 8.0) & (x < length - 4.0)
    rate = -np.polyfit(x[sel], np.log(f.u[mid, sel]), 1)[0]
    m = ws.shape[0] - 2  # free cells across
    discrete = np.arccosh(2.0 - np.cos(np.pi / (m + 1))) / h
    assert rate == pytest.approx(discrete, rel=1e-3)
    assert rate == pytest.approx(np.pi / (w + h), rel=0.02)  # walls at the wall-cell centres
    assert f.u[mid, sel].min() > 0.0  # 1e-20 and below, not rounded away


@pytest.mark.parametrize("boundary", ["dirichlet", "neumann"])
def test_discrete_maximum_principle(boundary):
    """0 < V < C on every free cell of the target's component (harmonic fields only)."""
    ws = make_map("cluttered", seed=5)
    rng = np.random.default_rng(0)
    for _ in range(3):
        t, s = ws.random_free_points(rng, 2)
        f = HarmonicField(ws, boundary=boundary).reset(
            t, start=s if boundary == "neumann" else None
        )
        u = f.u[f.operator.unknown]
        assert u.max() <= f.C * (1 + 1e-12)
        assert u.min() > 0.0


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_gradient_usable_from_every_free_cell(name):
    """From every free cell of every preset the descent direction is non-zero in float64."""
    ws = make_map(name)
    rng = np.random.default_rng(1)
    for t in ws.random_free_points(rng, 2):
        f = HarmonicField(ws).reset(t)
        iy, ix = np.nonzero(ws.free)
        cx, cy = ws.cell_centres
        pts = np.column_stack([cx[ix], cy[iy]])
        outside_disc = np.hypot(*(pts - t).T) > f.target_radius + ws.cell_size
        g = f.gradient(pts[outside_disc])
        norm = np.hypot(g[:, 0], g[:, 1])
        assert np.all(np.isfinite(norm))
        assert norm.min() > 0.0
        # The potential itself rounds to C far away: that is why U is the stored form.
        assert np.all(f.u[ws.free] > 0.0)


def test_descent_reaches_target_in_cluttered_map():
    """Following -grad V from random starts reaches the target disc (no local minima)."""
    ws = make_map("cluttered", seed=2)
    rng = np.random.default_rng(4)
    target, *starts = ws.random_free_points(rng, 6)
    f = HarmonicField(ws).reset(target)
    for p in starts:
        p = p[None]
        for _ in range(4000):
            g = -f.gradient(p)
            p = ws.clip_motion(p, 0.1 * g / np.linalg.norm(g))
            if np.linalg.norm(p - target) < 0.5:
                break
        assert np.linalg.norm(p - target) < 0.5


def test_gradient_matches_finite_differences_of_value():
    """gradient() is the derivative of value() away from walls and the disc."""
    ws = make_map("open")
    f = HarmonicField(ws).reset([[5.0, 5.0], [14.0, 12.0]])
    pts = np.array([[10.1, 8.3], [3.3, 15.2], [16.7, 4.1]])
    eps = 1e-4
    num = np.stack(
        [
            (f.value(pts + [eps, 0]) - f.value(pts - [eps, 0])) / (2 * eps),
            (f.value(pts + [0, eps]) - f.value(pts - [0, eps])) / (2 * eps),
        ],
        axis=1,
    )
    g = f.gradient(pts)
    err = np.linalg.norm(g - num, axis=1) / np.linalg.norm(num, axis=1)
    assert err.max() < 0.05


def test_disc_moves_smoothly_across_cell_faces():
    """Small target moves change U by small amounts: no jump when the disc crosses a face."""
    ws = make_map("open")
    f = HarmonicField(ws).reset([8.0, 8.0])
    prev = f.u.copy()
    jumps = []
    for k in range(1, 41):  # 40 moves of 0.0125 m: two cell faces crossed
        f.step(0.05, [8.0 + 0.0125 * k, 8.0])
        jumps.append(np.abs(f.u - prev).max())
        prev = f.u.copy()
    jumps = np.array(jumps)
    assert jumps.max() < 3.0 * np.median(jumps)
    assert jumps.max() < 0.1


def test_disc_converges_as_grid_refines():
    """The potential at fixed probes converges as h halves (the disc has a grid limit)."""
    probes = np.array([[3.0, 5.0], [8.0, 2.0]])
    vals = []
    for h in (0.25, 0.125, 0.0625):
        ws = make_map("open", width=10.0, height=8.0, cell_size=h)
        vals.append(HarmonicField(ws, target_radius=0.75).reset([6.0, 4.0]).value(probes))
    d1 = np.abs(vals[1] - vals[0]).max()
    d2 = np.abs(vals[2] - vals[1]).max()
    assert d2 < 0.7 * d1


def test_time_derivative_is_the_partial_at_fixed_points():
    """dV/dt at x equals (V(x, t) - V(x, t - dt)) / dt from two direct solves."""
    ws = make_map("cluttered")
    f = HarmonicField(ws).reset([10.0, 10.0])
    pts = ws.random_free_points(np.random.default_rng(0), 4)
    f.step(0.1, [10.1, 10.05])
    exact = -(harmonic_direct(ws, [10.1, 10.05]) - harmonic_direct(ws, [10.0, 10.0])) / 0.1
    ref = HarmonicField(ws).reset([10.0, 10.0])
    got = f.time_derivative(pts)
    ref_prev, _ = ref._sample(pts)
    now, _ = HarmonicField(ws).reset([10.1, 10.05])._sample(pts)
    np.testing.assert_allclose(got, -(now - ref_prev) / 0.1, atol=1e-10)
    assert np.abs(exact).max() > 0
    # a target at rest has dV/dt = 0 everywhere
    f.step(0.1, [10.1, 10.05])
    assert np.abs(f.time_derivative(pts)).max() < 1e-12


def test_unreachable_target_is_reported():
    """Target and query in different free components: reachable() is False, U = 0 there."""
    ws = Workspace.from_ascii(
        """
        ##########
        #...#....#
        #...#....#
        #...#....#
        ##########
        """,
        cell_size=1.0,
    )
    f = HarmonicField(ws, target_radius=0.5).reset([2.0, 2.0])
    assert f.reachable([[2.5, 1.5]]).all()
    assert not f.reachable([[7.5, 2.5]]).any()
    assert np.all(f.u[:, 5:] == 0.0)
    g = HarmonicField(ws, boundary="neumann", target_radius=0.5).reset([2.0, 2.0], start=[7.5, 2.5])
    assert not g.reachable([[7.5, 2.5], [2.5, 2.5]]).any()
    assert np.isfinite(g.u).all()


def test_screened_field_decays_over_its_length():
    """With screening_length l, U falls off like K0(r / l) (2-D screened Poisson)."""
    from scipy.special import k0

    ws = make_map("open", width=40.0, height=30.0, cell_size=0.25)
    f = HarmonicField(ws, screening_length=2.0).reset([15.0, 15.0])
    r = np.array([3.0, 6.0])
    u = 1.0 - f.value(np.column_stack([15.0 + r, [15.0, 15.0]]))
    # free-space screened Green's function: K0(r / l)
    assert u[1] / u[0] == pytest.approx(k0(r[1] / 2.0) / k0(r[0] / 2.0), rel=0.05)


def test_cache_info_reports_memory():
    ws = make_map("open")
    HarmonicField(ws).reset([5.0, 5.0])
    info = operator_cache_info()
    assert info["operators"] >= 1
    assert info["column_cache_bytes"] > 0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"C": 0.0}, "C must be"),
        ({"C": float("nan")}, "C must be"),
        ({"target_radius": -1.0}, "target_radius"),
        ({"target_radius": 0.01}, "half a cell"),
        ({"boundary": "robin"}, "boundary must be"),
        ({"screening_length": float("inf")}, "screening_length"),
    ],
)
def test_bad_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        HarmonicField(make_map("open"), **kwargs)


def test_bad_targets_and_steps():
    ws = make_map("rooms")
    f = HarmonicField(ws)
    with pytest.raises(RuntimeError, match="reset"):
        f.step(0.1, [3.0, 3.0])
    with pytest.raises(ValueError, match="inside clutter"):
        f.reset([16.0, 3.0])  # inside the central wall
    with pytest.raises(ValueError, match="outside the workspace"):
        f.reset([-1.0, 3.0])
    with pytest.raises(ValueError, match="targets must be"):
        f.reset(np.zeros((2, 3)))
    f.reset([3.0, 3.0])
    for dt in (0.0, -0.1, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="dt must be"):
            f.step(dt, [3.0, 3.0])
    with pytest.raises(ValueError, match="start"):
        HarmonicField(ws, boundary="neumann").reset([3.0, 3.0])
    with pytest.raises(ValueError, match="start"):
        HarmonicField(ws).reset([3.0, 3.0], start=[4.0, 4.0])
    with pytest.raises(TypeError, match="Workspace"):
        HarmonicField("open")


def test_neumann_walls_carry_no_flux():
    """BVP-2: everything the target disc emits enters the pinned start; nothing leaks
    through the walls. With Dirichlet walls the walls absorb part of it."""
    ws = make_map("cluttered", seed=4)
    t, s = ws.random_free_points(np.random.default_rng(2), 2)

    def fluxes(boundary):
        f = HarmonicField(ws, boundary=boundary).reset(
            t, start=s if boundary == "neumann" else None
        )
        u = f.u
        op = f.operator
        # net outflow of every unknown cell: (A U)_i, from the stencil with the field's own degree
        au = op.deg * u
        au[1:-1, 1:-1] -= u[2:, 1:-1] + u[:-2, 1:-1] + u[1:-1, 2:] + u[1:-1, :-2]
        au[~op.unknown] = 0.0
        flat, _ = f._sink(op.unknown)
        disc = np.zeros(ws.shape, bool)
        disc.ravel()[flat] = True
        emitted = au[disc].sum()
        elsewhere = au[op.unknown & ~disc]
        return emitted, elsewhere, u

    emitted, elsewhere, u = fluxes("neumann")
    iy, ix = ws.cell_of(s)
    into_pin = u[iy - 1 : iy + 2, ix - 1 : ix + 2][
        [0, 1, 1, 2], [1, 0, 2, 1]
    ].sum()  # neighbours of the pin
    assert np.abs(elsewhere).max() < 1e-12 * emitted  # harmonic away from the disc
    assert into_pin == pytest.approx(emitted, rel=1e-9)  # all of it reaches the start
    emitted_d, _, u_d = fluxes("dirichlet")
    wall_in = (
        u_d
        * (
            4
            - np.roll(~ws.occupancy, 1, 0)
            - np.roll(~ws.occupancy, -1, 0)
            - np.roll(~ws.occupancy, 1, 1)
            - np.roll(~ws.occupancy, -1, 1)
        )
    )[ws.free].sum()
    assert wall_in == pytest.approx(emitted_d, rel=1e-9)  # Dirichlet: the walls take it all
