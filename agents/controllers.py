"""The ODE half of the paper's PDE-ODE planners: turning a field into a velocity.

Pure functions of field samples; no state. Equation numbers are the paper's.
"""

from __future__ import annotations

import numpy as np

from pursuit_env.motion import unit_vectors

__all__ = [
    "beta",
    "check_eta_parameters",
    "eta",
    "gradient_descent",
    "lead_descent",
    "normalise",
    "wave_ode",
]

#: ``|g|`` below this is treated as zero by :func:`normalise` (no direction to follow).
NORM_GUARD = 1e-300


def gradient_descent(grad_v: np.ndarray) -> np.ndarray:
    """Eq. 37: ``x' = -grad V``."""
    return -np.asarray(grad_v, dtype=float)


def check_eta_parameters(rho: float, epsilon: float) -> None:
    """Eq. 13-14 need ``rho > epsilon > 0``; eta is monotone only when ``epsilon <= 2 rho / 3``.

    Raises ValueError naming the offending value and the allowed range.
    """
    if not (np.isfinite(rho) and rho > 0):
        raise ValueError(f"rho must be finite and > 0, got {rho!r}")
    if not (np.isfinite(epsilon) and 0 < epsilon < rho):
        raise ValueError(f"epsilon must satisfy 0 < epsilon < rho = {rho}, got {epsilon!r}")
    if epsilon > 2 * rho / 3:
        raise ValueError(
            f"epsilon = {epsilon} > 2 rho / 3 = {2 * rho / 3}: eta (eq. 14) would not be "
            f"monotonically increasing; allowed: 0 < epsilon <= 2 rho / 3"
        )


def eta(x: np.ndarray, rho: float, epsilon: float) -> np.ndarray:
    """Eq. 14: ``eta(x) = eps + (2 rho - 3 eps) x^2 / rho^2 + (2 eps - rho) x^3 / rho^3``.

    Satisfies eq. 13: ``eta(0) = eps``, ``eta(rho) = rho``, ``eta'(0) = 0``, ``eta'(rho) = 1``.
    """
    x = np.asarray(x, dtype=float)
    return epsilon + (2 * rho - 3 * epsilon) / rho**2 * x**2 + (2 * epsilon - rho) / rho**3 * x**3


def beta(x: np.ndarray, rho: float, epsilon: float) -> np.ndarray:
    """Eq. 12: ``beta(x) = x`` for ``x >= rho``, ``eta(x)`` below (removes the singularity)."""
    x = np.asarray(x, dtype=float)
    return np.where(x >= rho, x, eta(np.minimum(x, rho), rho, epsilon))


def wave_ode(grad_v: np.ndarray, dv_dt: np.ndarray, rho: float, epsilon: float) -> np.ndarray:
    """Eq. 12 (eq. 10 made singularity-free): ``g = -[grad V + grad V dV/dt / beta(|grad V|^2)]``.

    ``dv_dt`` is the partial time derivative at the agent's position (eq. 15 read at
    fixed ``x``). With ``beta(s) = s`` this is eq. 10, along which ``dV/dt`` along the
    path equals ``-|grad V|^2`` (eq. 23).

    Parameters
    ----------
    grad_v : (..., 2) array
    dv_dt : (...,) array
    rho, epsilon : float
        eq. 12-14 (``rho`` in units of ``|grad V|^2``).
    """
    g = np.asarray(grad_v, dtype=float)
    s = np.einsum("...k,...k->...", g, g)
    return -g * (1.0 + np.asarray(dv_dt, dtype=float) / beta(s, rho, epsilon))[..., None]


def lead_descent(grad_v: np.ndarray, grad_dv_dt: np.ndarray, lead_time: float) -> np.ndarray:
    """Descend the field extrapolated ``lead_time`` seconds ahead: ``-grad (V + T dV/dt)``.

    The partial ``dV/dt`` of a wave field carries where the target is going (its wave
    fronts run ahead of the old potential); following ``V(x, t + T)`` steers towards the
    target's predicted position, which eq. 12 cannot do under the speed normalisation of
    eq. 39 (there it only flips the sign of ``grad V``).
    """
    return -(np.asarray(grad_v, dtype=float) + lead_time * np.asarray(grad_dv_dt, dtype=float))


def normalise(g: np.ndarray) -> np.ndarray:
    """Eq. 39-40: ``g / |g|``; zero where ``|g|`` vanishes (no direction to follow)."""
    g = np.asarray(g, dtype=float)
    if g.shape[-1:] == (2,):  # one compiled loop; the same hypot and division
        out = np.empty(g.shape)
        unit_vectors(np.ascontiguousarray(g).reshape(-1, 2), NORM_GUARD, out.reshape(-1, 2))
        return out
    n = np.hypot(g[..., 0], g[..., 1])[..., None]  # no underflow for far-field gradients
    return np.divide(g, n, out=np.zeros_like(g), where=n > NORM_GUARD)
