"""ODE controllers: eq. 23 as an identity, beta/eta (eq. 12-14), normalisation (eq. 39-40)."""

from __future__ import annotations

import numpy as np
import pytest

from agents.controllers import (
    beta,
    check_eta_parameters,
    eta,
    gradient_descent,
    lead_descent,
    normalise,
    wave_ode,
)
from pursuit_env.fields import HarmonicField
from pursuit_env.maps import make_map


def analytic(x, t):
    """V = |x - c(t)|^2 / 2 + 1 with c(t) on a circle; returns V, grad V, partial dV/dt."""
    c = np.array([np.cos(t), np.sin(0.7 * t)])
    dc = np.array([-np.sin(t), 0.7 * np.cos(0.7 * t)])
    r = x - c
    return 0.5 * r @ r + 1.0, r, -(r @ dc)


def test_eq23_identity_with_beta_equal_to_s():
    """Along eq. 10 (beta(s) = s above a tiny rho, no normalisation) dV/dt = grad V . x' + V_t = -|grad V|^2."""
    rng = np.random.default_rng(0)
    for _ in range(50):
        x, t = rng.normal(size=2) * 3, rng.uniform(0, 10)
        _, g, vt = analytic(x, t)
        xdot = wave_ode(g, vt, rho=1e-12, epsilon=1e-13)
        assert g @ xdot + vt == pytest.approx(-(g @ g), rel=1e-12, abs=1e-12)


def test_eq23_along_an_integrated_path():
    """Integrating eq. 10 with RK4, V(x(t), t) falls at the rate |grad V|^2 (to O(h^4))."""
    x, t, h = np.array([3.0, -2.0]), 0.0, 1e-3

    def f(x, t):
        _, g, vt = analytic(x, t)
        return wave_ode(g, vt, rho=1e-12, epsilon=1e-13)

    for _ in range(200):
        v0, g0, _ = analytic(x, t)
        k1 = f(x, t)
        k2 = f(x + h / 2 * k1, t + h / 2)
        k3 = f(x + h / 2 * k2, t + h / 2)
        k4 = f(x + h * k3, t + h)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += h
        v1, g1, _ = analytic(x, t)
        rate = -0.5 * (g0 @ g0 + g1 @ g1)  # trapezoid of -|grad V|^2
        assert (v1 - v0) / h == pytest.approx(rate, rel=1e-5)


def test_eq23_on_a_harmonic_field():
    """On a discrete harmonic field, V falls along -grad V at |grad V|^2, to discretisation error."""
    ws = make_map("open")
    f = HarmonicField(ws).reset([15.0, 15.0])
    x = np.array([4.0, 6.0])
    h = 0.5
    errs = []
    for _ in range(30):
        g = f.gradient(x[None])[0]
        x_new = x + h * gradient_descent(g) / np.linalg.norm(g) * 0.05  # 2.5 cm steps
        dv = f.value(x_new[None])[0] - f.value(x[None])[0]
        g_new = f.gradient(x_new[None])[0]
        expected = -0.5 * (np.linalg.norm(g) + np.linalg.norm(g_new)) * np.linalg.norm(x_new - x)
        errs.append(abs(dv - expected) / abs(expected))
        x = x_new
    assert np.median(errs) < 0.05


def test_eta_satisfies_eq13():
    rho, eps = 2.0, 0.5
    d = 1e-6
    assert eta(0.0, rho, eps) == pytest.approx(eps)
    assert eta(rho, rho, eps) == pytest.approx(rho)
    assert (eta(d, rho, eps) - eta(0.0, rho, eps)) / d == pytest.approx(0.0, abs=1e-5)
    assert (eta(rho, rho, eps) - eta(rho - d, rho, eps)) / d == pytest.approx(1.0, rel=1e-4)


@pytest.mark.parametrize("eps_fraction", [0.1, 0.5, 2 / 3])
def test_eta_is_monotone_when_epsilon_at_most_two_thirds_rho(eps_fraction):
    rho = 1.0
    x = np.linspace(0, rho, 2001)
    assert np.all(np.diff(eta(x, rho, eps_fraction * rho)) >= -1e-15)


def test_eta_not_monotone_beyond_the_bound_and_rejected():
    rho, eps = 1.0, 0.9
    x = np.linspace(0, rho, 2001)
    assert np.any(np.diff(eta(x, rho, eps)) < 0)
    with pytest.raises(ValueError, match="2 rho / 3"):
        check_eta_parameters(rho, eps)
    for bad in [(0.0, 0.0), (1.0, 0.0), (1.0, 1.5), (np.nan, 0.1)]:
        with pytest.raises(ValueError):
            check_eta_parameters(*bad)


def test_beta_is_continuous_at_rho():
    rho, eps = 1e-3, 2e-4
    assert beta(rho * (1 - 1e-9), rho, eps) == pytest.approx(rho, rel=1e-6)
    assert beta(0.0, rho, eps) == pytest.approx(eps)
    assert beta(5.0, rho, eps) == 5.0


def test_paper_ode_reverses_under_normalisation():
    """With eq. 39, eq. 12 keeps only -sign(1 + V_t / beta) grad V: it runs uphill when V_t / beta < -1."""
    g = np.array([0.3, -0.4])
    s = g @ g
    down = normalise(wave_ode(g, 0.5 * s, 1e-6, 5e-7))
    up = normalise(wave_ode(g, -2.0 * s, 1e-6, 5e-7))
    np.testing.assert_allclose(down, -g / np.linalg.norm(g))
    np.testing.assert_allclose(up, g / np.linalg.norm(g))


def test_normalise_guard_and_lead():
    np.testing.assert_array_equal(normalise(np.zeros(2)), np.zeros(2))
    np.testing.assert_allclose(np.linalg.norm(normalise(np.array([1e-200, 1e-200]))), 1.0)
    np.testing.assert_allclose(normalise(np.array([[3.0, 4.0]])), [[0.6, 0.8]])
    np.testing.assert_allclose(lead_descent([1.0, 0.0], [0.0, 2.0], 0.5), [-1.0, -1.0])
