"""The ODE half of the paper's PDE-ODE planners: turning a field into a velocity.

Pure functions of field samples; no state. Equation numbers are the paper's.
"""

from __future__ import annotations

import numpy as np

from pursuit_env import regions
from pursuit_env.motion import NORM_GUARD, unit_vectors

__all__ = [
    "beta",
    "check_eta_parameters",
    "eta",
    "gradient_descent",
    "lead_descent",
    "normalise",
    "terminal_heading",
    "terminal_radius",
    "wave_ode",
]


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


def terminal_radius(sink_radius: float, cell_size: float) -> float:
    """Distance from a target within which :func:`terminal_heading` steers a field pursuer:
    the sink disc's radius plus one cell diagonal, ``r + sqrt(2) h``.

    Why: a probe samples the four cells around a point and their 5-point stencils (eq. 15),
    so within a cell diagonal of the disc it reads disc cells, where ``U = C`` is a
    maximum and the centred differences across it do not give the slope on either side.
    With cells as wide as a corridor (1 m cells, a 0.5 m capture radius) the interpolated
    gradient vanishes between the disc's cell and the next one, outside the capture disc,
    and every field pursuer stopped there, 0.53 m from a target in a dead end.
    """
    return sink_radius + np.sqrt(2.0) * cell_size


def terminal_heading(
    position: np.ndarray, targets: np.ndarray, radius: float, space: tuple
) -> np.ndarray | None:
    """Terminal guidance of the field pursuers: the unit vector straight at the nearest
    target, if it is within ``radius`` (:func:`terminal_radius`) and the segment to it is
    free (:func:`pursuit_env.regions.line_of_sight` in the map's ``space``); else None,
    and the field decides.
    """
    if len(targets) == 0:
        return None
    d = targets - position
    dist = np.hypot(d[:, 0], d[:, 1])
    k = int(np.argmin(dist))
    if not dist[k] <= radius or not regions.line_of_sight(position, targets[k], space):
        return None
    return normalise(d[k])
