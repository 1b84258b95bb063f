"""What the diffusion and wave fields share: rest, CFL enforcement, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pursuit_env.fields import DiffusionField, HarmonicField, WaveField
from pursuit_env.fields.substeps import DiscSinks
from pursuit_env.maps import make_map

FIELDS = [DiffusionField, WaveField]


@pytest.mark.parametrize("cls", FIELDS)
@pytest.mark.parametrize("boundary", ["dirichlet", "neumann"])
def test_target_at_rest_leaves_the_harmonic_start_at_rest(cls, boundary):
    """The harmonic solution is an exact fixed point of the stepping (soft rim included)."""
    ws = make_map("cluttered")
    t, s = ws.random_free_points(np.random.default_rng(7), 2)
    kw = {"start": s} if boundary == "neumann" else {}
    f = cls(ws, boundary=boundary).reset(t, **kw)
    ref = HarmonicField(ws, boundary=boundary).reset(t, **kw).u
    for _ in range(20):
        f.step(0.05, t)
    assert np.abs(f.u - ref).max() < 1e-12
    assert (
        np.abs(f.time_derivative(ws.random_free_points(np.random.default_rng(1), 5))).max() < 1e-10
    )


@pytest.mark.parametrize("cls", FIELDS)
def test_substeps_respect_the_bound_with_margin(cls):
    ws = make_map("open")
    f = cls(ws)
    for dt in (0.01, 0.05, 0.2, 1.0):
        n = f.substeps_for(dt)
        assert dt / n <= f.max_substep * (1 + 1e-12)
        assert dt / n < f.stability_limit
        assert n == 1 or dt / (n - 1) > f.max_substep


def test_wave_cfl_bound_value():
    ws = make_map("open", cell_size=0.25)
    f = WaveField(ws, wave_speed=10.0)
    assert f.stability_limit == pytest.approx(0.25 / (10.0 * math.sqrt(2)))
    assert f.max_substep == pytest.approx(0.95 * f.stability_limit)
    d = DiffusionField(ws, diffusivity=5.0)
    assert d.stability_limit == pytest.approx(0.25 * 0.25**2 / 5.0)


@pytest.mark.parametrize("cls", FIELDS)
def test_forcing_an_unstable_step_raises(cls):
    ws = make_map("open")
    f = cls(ws, substeps=1).reset([5.0, 5.0])
    dt = 2.0 * f.stability_limit
    with pytest.raises(ValueError, match="exceeds the stability bound"):
        f.step(dt, [5.0, 5.0])
    f.step(0.99 * f.stability_limit, [5.0, 5.0])  # within the bound: fine


@pytest.mark.parametrize("cls", FIELDS)
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"cfl": 1.01}, "cfl"),
        ({"cfl": 0.0}, "cfl"),
        ({"cfl": float("nan")}, "cfl"),
        ({"substeps": 0}, "substeps"),
        ({"substeps": 2.5}, "substeps"),
    ],
)
def test_bad_stepping_parameters(cls, kwargs, match):
    with pytest.raises(ValueError, match=match):
        cls(make_map("open"), **kwargs)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"wave_speed": 0.0},
        {"wave_speed": float("inf")},
        {"damping": -0.1},
        {"damping": float("nan")},
    ],
)
def test_bad_wave_parameters(kwargs):
    with pytest.raises(ValueError, match="wave_speed|damping"):
        WaveField(make_map("open"), **kwargs)


@pytest.mark.parametrize("cls", FIELDS)
def test_set_state_validates(cls):
    ws = make_map("open")
    f = cls(ws)
    with pytest.raises(RuntimeError):
        f.set_state(np.zeros(ws.shape))
    f.reset([5.0, 5.0])
    with pytest.raises(ValueError, match="shape"):
        f.set_state(np.zeros((3, 3)))
    bad = np.zeros(ws.shape)
    bad[0, 0] = 1.0
    with pytest.raises(ValueError, match="blocked"):
        f.set_state(bad)
    bad[0, 0] = 0.0
    bad[5, 5] = np.nan
    with pytest.raises(ValueError, match="finite"):
        f.set_state(bad)


@pytest.mark.parametrize("boundary", ["dirichlet", "neumann"])
@pytest.mark.parametrize("cls", FIELDS)
def test_stepping_matches_a_dense_reference_with_a_moving_target(cls, boundary):
    """Several env steps with a moving target equal the dense-matrix algorithm (<= 1e-12)."""
    from pursuit_env.fields import reference as ref
    from pursuit_env.workspace import Workspace

    ws = Workspace.from_ascii(
        """
        ###########
        #.........#
        #..##.....#
        #..##..#..#
        #.........#
        ###########
        """,
        cell_size=0.5,
    )
    start = (4.6, 0.8) if boundary == "neumann" else None
    path = [(1.0, 0.8), (1.4, 0.9), (1.9, 0.8), (2.5, 1.0)]
    kw = {"diffusivity": 0.5} if cls is DiffusionField else {"wave_speed": 3.0, "damping": 1.0}
    f = cls(ws, boundary=boundary, target_radius=0.4, **kw).reset(path[0], start=start)
    cells, pin = ref.unknown_cells(ws, boundary, start)
    M, _ = ref.minus_laplacian(ws, boundary, cells, pin)
    u = np.array([f.u[c] for c in cells])
    u0, u_old = u.copy(), u.copy()
    h, dt = ws.cell_size, 0.1
    for target in path[1:]:
        f.step(dt, target)
        n = f.substeps_for(dt)
        tau = dt / n
        idx, w = ref.disc(ws, cells, target, 0.4)
        if cls is DiffusionField:  # forward Euler, D = 0.5
            abc = (1.0, 0.0, 0.5 * tau / h**2)
        else:  # damped leapfrog, a = 3, gamma = 1
            c2, g = (3.0 * tau / h) ** 2, 0.5 * 1.0 * tau
            abc = (2 / (1 + g), -(1 - g) / (1 + g), c2 / (1 + g))
        u, u_old = ref.substeps(M, u, u_old, n, abc, idx, w, 1.0)
        got = np.array([f.u[c] for c in cells])
        np.testing.assert_allclose(got, u, rtol=0, atol=1e-12)
    assert np.abs(u - u0).max() > 1e-2  # the moving target really changed the field


@pytest.mark.parametrize(
    "cls, changes",
    [
        (WaveField, {"wave_speed": 4.0, "damping": 0.5, "cfl": 0.5, "substeps": 7}),
        (DiffusionField, {"diffusivity": 2.0, "cfl": 0.4, "substeps": 23}),
    ],
)
def test_the_kept_substep_plan_follows_every_parameter(cls, changes):
    """A parameter changed between steps takes effect at once (the plan kept per ``dt`` is
    keyed on all of them), and a change that breaks the bound raises as before."""
    ws = make_map("cluttered")
    t0, t1 = ws.random_free_points(np.random.default_rng(3), 2)
    for name, value in changes.items():
        f = cls(ws).reset(t0)
        f.step(0.05, t0)
        setattr(f, name, value)
        f.step(0.05, t1)
        g = cls(ws).reset(t0)
        g.step(0.05, t0)
        g.__dict__.update({name: value, "_plan_memo": (None,) * 4})
        g.step(0.05, t1)
        assert np.array_equal(f.u, g.u), name
        assert f._plan(0.05) == (
            f.substeps_for(0.05),
            *f._coefficients(0.05 / f.substeps_for(0.05)),
        )
    f = cls(ws, substeps=1).reset(t0)
    f.step(0.5 * f.stability_limit, t0)
    f.substeps = None
    f.step(0.5 * f.stability_limit, t0)
    f.substeps = 1
    f.cfl = 1.0
    with pytest.raises(ValueError, match="exceeds the stability bound"):
        f.step(2.0 * f.stability_limit, t0)


def test_a_step_of_one_copy_equals_the_batched_step():
    """The single field's one-call step and the batch path compute the same levels."""
    ws = make_map("cluttered")
    t = ws.random_free_points(np.random.default_rng(5), 3)
    f = WaveField(ws).reset(t[0])
    g = WaveField(ws).reset(t[0])
    for k in range(1, 3):
        f.step(0.05, t[k])
        g._targets = np.asarray(t[k], float).reshape(1, 2)
        cells, weights = g._sink(g._unknown)  # the batch path of the same step
        sinks = DiscSinks(np.array([0, cells.size]), cells, weights, g.C)
        g._advance(0.05, sinks, np.ones(1, dtype=bool))
        g._last_dt = 0.05
        assert np.array_equal(f.u, g.u)
        assert np.array_equal(f._grids, g._grids)
        assert np.array_equal(f._level_grid, g._level_grid)


def test_single_field_methods_act_on_copy_0_of_many():
    """After make_copies(B), step() advances copy 0 alone, as a field of one copy would."""
    ws = make_map("cluttered")
    t = ws.random_free_points(np.random.default_rng(6), 4)
    many, one = WaveField(ws).reset(t[0]), WaveField(ws).reset(t[0])
    many.make_copies(3)
    for e in range(3):
        many.start_copy(e, t[e][None])
    others = many._grids[1:].copy()
    for k in (1, 2, 3):
        many.step(0.1, t[k])
        one.step(0.1, t[k])
        np.testing.assert_array_equal(many.u, one.u)
        np.testing.assert_array_equal(many._grids[1:], others)  # the other copies did not move


def test_step_copies_takes_points_or_point_arrays():
    ws = make_map("cluttered")
    t = ws.random_free_points(np.random.default_rng(7), 3)
    a, b = WaveField(ws).reset(t[0]), WaveField(ws).reset(t[0])
    for f in (a, b):
        f.make_copies(2)
        f.start_copy(0, t[0][None])
        f.start_copy(1, t[1][None])
    a.step_copies(0.1, [t[2], t[1]])  # (2,) points
    b.step_copies(0.1, [t[2][None], t[1][None]])  # (1, 2) arrays
    np.testing.assert_array_equal(a._grids, b._grids)
    c = WaveField(ws).reset(t[0])
    c.step(0.1, t[2])
    np.testing.assert_array_equal(a._grids[0], c._grids[0])  # copy 0 took its one target
    assert not np.array_equal(a._grids[0], b._grids[1])


# --- the precision floor (PRECISION_FLOOR) --------------------------------------------------


@pytest.mark.parametrize("damping", [1.0, 12.0])
def test_the_stepped_fields_round_off_is_absolute_and_below_the_floor(damping):
    """On a 200 m spiral of 1 m corridors with the target at rest, the wave field is the
    harmonic one up to an absolute round-off far below ``PRECISION_FLOOR * C``; where ``U``
    is above the floor the relative error is small, where it is far below it is not."""
    from pursuit_env.fields.stepping import PRECISION_FLOOR
    from pursuit_env.maps import lattice_point, lattice_spiral

    ws = make_map("spiral", size=21, cell_size=0.5)
    target = np.array(lattice_point(ws, lattice_spiral(21)[2]))
    exact = HarmonicField(ws).reset(target).u
    wave = WaveField(ws, wave_speed=10.0, damping=damping).reset(target)
    for _ in range(300):
        wave.step(0.1, target)
    free = exact > 0
    error = np.abs(wave.u - exact)[free]
    assert error.max() < 1e-3 * PRECISION_FLOOR  # absolute, whatever U is
    above = exact[free] >= PRECISION_FLOOR
    assert (error[above] / exact[free][above]).max() < 1e-3
    assert (error / exact[free]).max() > 1.0  # the far field is round-off alone


def test_a_probe_below_the_floor_reads_the_harmonic_field():
    from pursuit_env.fields.stepping import PRECISION_FLOOR
    from pursuit_env.maps import lattice_point, lattice_spiral

    ws = make_map("spiral", size=21, cell_size=0.5)
    _, start, end = lattice_spiral(21)
    target, far = np.array(lattice_point(ws, end)), np.array([lattice_point(ws, start)])
    near = target[None] + [[0.0, 0.0]]
    exact = HarmonicField(ws).reset(target)
    for cls in (WaveField, DiffusionField):
        f = cls(ws).reset(target)
        for _ in range(50):
            f.step(0.1, target)
        assert exact.u[ws.cell_of(far[0])] < 1e-100 * PRECISION_FLOOR
        got, want = f.probe(far), exact.probe(far, time_derivative=False)
        np.testing.assert_array_equal(got.gradient, want.gradient)
        np.testing.assert_array_equal(got.time_derivative, [0.0])
        assert f.probe(near).value[0] < 0.5  # near the target: the stepped field itself
        # the copies read the same
        f.make_copies(2)
        f.start_copy(0, target)
        f.start_copy(1, target)
        f.step_copies(0.1, [target, target])
        both = f.probe_copies(np.stack([far, far]), np.array([0.1, 0.0]), lambda e: target[None])
        np.testing.assert_array_equal(both.gradient[0], want.gradient)
        np.testing.assert_array_equal(both.gradient[1], want.gradient)
