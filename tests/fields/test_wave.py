"""WaveField (eq. 3): a standing mode's frequency, damping, no maximum principle."""

from __future__ import annotations

import numpy as np
import pytest
from jit_marks import jit_only
from modes import H, continuum_eigenvalue, mode_eigenvalue, mode_setup

from pursuit_env.fields import HarmonicField, WaveField
from pursuit_env.maps import make_map


def leapfrog_amplitudes(mu: float, g: float, n: int) -> np.ndarray:
    """Scalar leapfrog recurrence for one mode, starting at rest with amplitude 1."""
    t_old, t = 1.0, 1.0
    out = [t]
    for _ in range(n):
        t_old, t = t, (2 * t - (1 - g) * t_old - mu * t) / (1 + g)
        out.append(t)
    return np.array(out)


@pytest.mark.parametrize("damping", [0.0, 1.5])
def test_standing_mode_follows_the_leapfrog_recurrence(damping):
    """The field's (1, 1) mode equals the scalar leapfrog recurrence to round-off."""
    a, dt, steps = 6.0, 0.05, 30
    f, mode, region = mode_setup(WaveField, wave_speed=a, damping=damping)
    n = f.substeps_for(dt)
    tau = dt / n
    mu = (a * tau / H) ** 2 * mode_eigenvalue()
    amps = leapfrog_amplitudes(mu, 0.5 * damping * tau, n * steps)
    for k in range(steps):
        f.step(dt, f.targets)
        np.testing.assert_allclose(f.u[region], amps[n * (k + 1)] * mode[region], atol=1e-10)


def test_standing_mode_frequency_matches_the_continuum():
    """Discrete angular frequency of the undamped mode -> a sqrt(lambda) to O(h^2)."""
    a = 6.0
    f, _, _ = mode_setup(WaveField, wave_speed=a, damping=0.0)
    tau = f.max_substep
    mu = (a * tau / H) ** 2 * mode_eigenvalue()
    omega = np.arccos(1 - mu / 2) / tau
    assert omega == pytest.approx(a * np.sqrt(continuum_eigenvalue()), rel=0.01)
    # and the field really oscillates at it: amplitude after half a period is about -1
    f2, mode, region = mode_setup(WaveField, wave_speed=a, damping=0.0, substeps=1)
    n_half = round(np.pi / omega / tau)
    for _ in range(n_half):
        f2.step(tau, f2.targets)
    amp = (f2.u[region] @ mode[region]) / (mode[region] @ mode[region])
    assert amp == pytest.approx(-1.0, abs=0.05)


def test_no_maximum_principle():
    """A moving target drives V outside [0, C] (the wave equation is hyperbolic)."""
    ws = make_map("open")
    f = WaveField(ws, wave_speed=5.0, damping=0.0).reset([5.0, 10.0])
    lo = 0.0
    for k in range(1, 80):
        f.step(0.05, [5.0 + 0.1 * k, 10.0 + 2.0 * np.sin(0.5 * k)])
        lo = min(lo, f.u[ws.free].min())
    assert lo < -1e-3  # V = C - U > C somewhere


@jit_only
def test_damped_field_settles_to_harmonic_and_stays_bounded():
    ws = make_map("cluttered")
    rng = np.random.default_rng(0)
    p = ws.random_free_points(rng, 1)[0]
    f = WaveField(ws).reset(p)
    peak = 0.0
    for _ in range(600):
        p = ws.clip_motion(p, rng.normal(0, 0.1, 2))
        f.step(0.05, p)
        peak = max(peak, np.abs(f.u).max())
    assert np.isfinite(peak) and peak < 2.0 * f.C
    for _ in range(300):
        f.step(0.05, p)
    assert np.abs(f.u - HarmonicField(ws).reset(p).u).max() < 1e-3
