"""DiffusionField (eq. 38): a decaying eigenmode, the maximum principle, settling."""

from __future__ import annotations

import numpy as np
import pytest
from jit_marks import jit_only
from modes import H, continuum_eigenvalue, mode_eigenvalue, mode_setup

from pursuit_env.fields import DiffusionField, HarmonicField
from pursuit_env.maps import make_map


def test_sine_mode_decays_at_the_discrete_and_continuum_rate():
    """A (1, 1) mode decays by (1 - r lambda_h) per substep exactly; rate -> D pi^2 (...)."""
    D, dt, steps = 2.0, 0.05, 40
    f, mode, region = mode_setup(DiffusionField, diffusivity=D)
    n = f.substeps_for(dt)
    r = D * (dt / n) / H**2
    for _ in range(steps):
        f.step(dt, f.targets)
    amp = (1 - r * mode_eigenvalue()) ** (n * steps)
    np.testing.assert_allclose(f.u[region], amp * mode[region], rtol=0, atol=1e-12)
    rate = -np.log(amp) / (dt * steps)
    assert rate == pytest.approx(D * continuum_eigenvalue(), rel=0.01)


@jit_only
@pytest.mark.parametrize("boundary", ["dirichlet", "neumann"])
def test_maximum_principle_under_a_moving_target(boundary):
    """0 <= V <= C on free cells at every step while the target moves (forward Euler is monotone)."""
    ws = make_map("cluttered", seed=3)
    rng = np.random.default_rng(2)
    p, s = ws.random_free_points(rng, 2)
    kw = {"start": s} if boundary == "neumann" else {}
    f = DiffusionField(ws, boundary=boundary, diffusivity=3.0).reset(p, **kw)
    for _ in range(150):
        p = ws.clip_motion(p, rng.normal(0, 0.2, 2))
        f.step(0.05, p)
        u = f.u[ws.free]
        assert u.min() >= 0.0 and u.max() <= f.C * (1 + 1e-12)


@jit_only
def test_settles_to_the_harmonic_field_after_the_target_stops():
    ws = make_map("rooms")
    f = DiffusionField(ws, diffusivity=20.0).reset([5.0, 5.0])
    for k in range(20):
        f.step(0.05, [5.0 + 0.05 * k, 5.0])
    end = [5.0 + 0.05 * 19, 5.0]
    for _ in range(200):
        f.step(0.05, end)
    ref = HarmonicField(ws).reset(end).u
    assert np.abs(f.u - ref).max() < 1e-3


def test_lags_a_moving_target():
    """Unlike the harmonic field, diffusion still points at where the target was."""
    ws = make_map("open", width=30.0, height=10.0)
    f = DiffusionField(ws, diffusivity=2.0).reset([5.0, 5.0])
    h = HarmonicField(ws).reset([5.0, 5.0])
    for k in range(1, 61):
        t = [5.0 + 0.25 * k, 5.0]
        f.step(0.05, t)
        h.step(0.05, t)
    probe = [[25.0, 5.0]]
    assert (1 - f.value(probe)) < 0.5 * (1 - h.value(probe))


def test_bad_diffusivity():
    ws = make_map("open")
    for D in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="diffusivity"):
            DiffusionField(ws, diffusivity=D)
