"""Compiled kinematics of one env step: moves clipped to free space, capture by closest
approach, and actions and headings onto the unit disc (eq. 39).

Batch-native: an array with a leading env axis ``B`` holds the copies of a batch. The
single env runs these kernels with ``B = 1`` and the batch
(:class:`~pursuit_env.batch.BatchedCopies`) with ``B`` copies on one map, so a batch and
``B`` separate envs compute every number with the same code, in the same order: their
results are identical by construction (each copy is computed independently of the
others). numba is the only implementation.

:func:`move_and_capture` takes its arrays in three bundles, :class:`AgentStates`,
:class:`CaptureRules` and :class:`Walls`, unpacked by position: a NamedTuple or the plain
tuple of its fields, the form the simulator passes (numba types a plain tuple in C, a
NamedTuple in Python at 1-2 us a call).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

__all__ = [
    "NORM_GUARD",
    "AgentStates",
    "CaptureRules",
    "Walls",
    "clip_moves",
    "closest_approach",
    "finish_action",
    "finish_actions",
    "limit_actions",
    "min_hypot",
    "move_and_capture",
    "unit_vectors",
]

_JIT = {"cache": True, "nogil": True}


class AgentStates(NamedTuple):
    """The state of every agent of every copy, as the simulator holds it (``N`` agents,
    pursuers first, ``n_e`` evaders)."""

    #: ``(B, N, 2)`` metres.
    positions: np.ndarray
    #: ``(B, N, 2)`` m/s over the last step.
    velocities: np.ndarray
    #: ``(B, N)`` bool: still in the episode.
    active: np.ndarray
    #: ``(B, n_e)`` bool: caught at least once.
    captured: np.ndarray
    #: ``(B, n_e)`` seconds of the first capture, NaN before it.
    capture_times: np.ndarray
    #: ``(B,)`` int64 steps taken.
    step_count: np.ndarray


class CaptureRules(NamedTuple):
    """What a step of the kinematics and the capture test read of the configuration."""

    #: ``(N,)`` top speeds in m/s.
    speeds: np.ndarray
    n_pursuers: int
    dt: float
    capture_radius: float
    #: A caught evader leaves the episode (and the pursuers with the last one).
    terminate: bool


class Walls(NamedTuple):
    """The clutter a move is clipped to: the occupancy grid ``[iy, ix]``, the cell size,
    and the margin a clipped move stops short of a wall face (metres)."""

    occupancy: np.ndarray
    h: float
    margin: float


@numba.njit(**_JIT)
def _clip_point_move(p, step, n_sub, occ, h, margin):
    """Sub-moves of :meth:`~pursuit_env.workspace.Workspace.clip_motion` for one point."""
    ny, nx = occ.shape
    for _ in range(n_sub):
        for axis in range(2):
            ix = min(max(math.floor(p[0] / h), 0), nx - 1)
            iy = min(max(math.floor(p[1] / h), 0), ny - 1)
            cur = ix if axis == 0 else iy
            n_axis = nx if axis == 0 else ny
            q = p[axis] + step[axis]
            nxt = math.floor(q / h)
            nxt_c = min(max(nxt, 0), n_axis - 1)
            blocked = occ[iy, nxt_c] if axis == 0 else occ[nxt_c, ix]
            blocked = blocked or nxt < 0 or nxt >= n_axis
            if blocked and nxt > cur:  # stop short of the face, never behind the start
                q = max((cur + 1) * h - margin, p[axis])
            elif blocked and nxt < cur:
                q = min(cur * h + margin, p[axis])
            p[axis] = q


@numba.njit(**_JIT)
def clip_moves(points, disp, occ, h, margin):
    """Clip moves ``points -> points + disp`` (each ``(B, n, 2)``) to free space, in place.

    Each env's move is split into ``ceil(max |disp| / (h / 2))`` sub-moves (the largest
    over its agents), exactly as one call of ``Workspace.clip_motion`` per env.
    """
    step = np.empty(2)
    for b in range(points.shape[0]):
        big = 0.0
        for i in range(points.shape[1]):
            big = max(big, abs(disp[b, i, 0]), abs(disp[b, i, 1]))
        n_sub = max(1, math.ceil(big / (0.5 * h)))
        for i in range(points.shape[1]):
            step[0] = disp[b, i, 0] / n_sub
            step[1] = disp[b, i, 1] / n_sub
            _clip_point_move(points[b, i], step, n_sub, occ, h, margin)


@numba.njit(**_JIT)
def _closest_distance(p0, p1, e0, e1):
    """Smallest distance of a pursuer moving ``p0 -> p1`` and an evader ``e0 -> e1``."""
    r0x, r0y = e0[0] - p0[0], e0[1] - p0[1]
    drx = (e1[0] - p1[0]) - r0x
    dry = (e1[1] - p1[1]) - r0y
    dd = drx * drx + dry * dry
    s = -(r0x * drx + r0y * dry) / dd if dd > 0 else 0.0
    s = min(max(s, 0.0), 1.0)
    cx, cy = r0x + s * drx, r0y + s * dry
    return math.sqrt(cx * cx + cy * cy)


@numba.njit(**_JIT)
def closest_approach(p0, p1, e0, e1):
    """Smallest distance between every pursuer and evader while both move linearly.

    ``p0, p1``: pursuers' start and end ``(n_p, 2)``; ``e0, e1``: evaders' ``(n_e, 2)``.
    Returns ``(n_p, n_e)``.
    """
    out = np.empty((p0.shape[0], e0.shape[0]))
    for i in range(p0.shape[0]):
        for j in range(e0.shape[0]):
            out[i, j] = _closest_distance(p0[i], p1[i], e0[j], e1[j])
    return out


@numba.njit(**_JIT)
def move_and_capture(state, actions, run, rules, walls, newly):
    """One kinematic step of every copy ``b`` with ``run[b]``: move, clip, detect captures
    (closest approach); the other copies are left exactly as they are.

    Parameters
    ----------
    state : AgentStates
        Updated in place: positions moved and clipped, velocities written, ``active``,
        ``captured`` and ``capture_times`` updated, ``step_count`` incremented.
    actions : (B, N, 2) float array
        Desired velocities as fractions of the top speeds (norms <= 1).
    run : (B,) bool array
    rules : CaptureRules
    walls : Walls
    newly : (B, n_e) bool array
        Written: the evaders captured in this step for the first time.
    """
    pos, vel, active, captured, capture_times, step_count = state
    speeds, n_pursuers, dt, capture_radius, terminate = rules
    occ, h, margin = walls
    B, N = pos.shape[0], pos.shape[1]
    for b in range(B):
        if run[b]:
            step_count[b] += 1
    old = pos.copy()
    disp = np.zeros_like(pos)
    for b in range(B):
        for i in range(N):
            if run[b] and active[b, i]:
                disp[b, i, 0] = (dt * speeds[i]) * actions[b, i, 0]
                disp[b, i, 1] = (dt * speeds[i]) * actions[b, i, 1]
    clip_moves(pos, disp, occ, h, margin)
    for b in range(B):
        if not run[b]:
            for e in range(N - n_pursuers):
                newly[b, e] = False
            continue
        for i in range(N):
            vel[b, i, 0] = (pos[b, i, 0] - old[b, i, 0]) / dt
            vel[b, i, 1] = (pos[b, i, 1] - old[b, i, 1]) / dt
        for e in range(N - n_pursuers):
            j = n_pursuers + e
            newly[b, e] = False
            if not active[b, j] or captured[b, e]:
                continue
            for p in range(n_pursuers):
                if not active[b, p]:
                    continue
                if _closest_distance(old[b, p], pos[b, p], old[b, j], pos[b, j]) <= capture_radius:
                    newly[b, e] = True
            if newly[b, e]:
                captured[b, e] = True
                capture_times[b, e] = step_count[b] * dt
        if terminate:
            any_left = False
            for e in range(N - n_pursuers):
                if newly[b, e]:
                    active[b, n_pursuers + e] = False
                any_left = any_left or active[b, n_pursuers + e]
            if not any_left:
                for p in range(n_pursuers):
                    active[b, p] = False


@numba.njit(**_JIT)
def limit_actions(u):
    """Finite actions ``(B, N, 2)`` scaled onto the unit disc where their norm exceeds 1, in
    place: a row with a component beyond 1 is first divided by it (``hypot`` of huge finite
    values would overflow), then a row of norm above 1 by its norm.

    Returns whether every entry was finite (if not, the caller says which)."""
    finite = True
    for b in range(u.shape[0]):
        for i in range(u.shape[1]):
            finite = finite and math.isfinite(u[b, i, 0]) and math.isfinite(u[b, i, 1])
            big = max(abs(u[b, i, 0]), abs(u[b, i, 1]))
            if big > 1.0:
                u[b, i, 0] /= big
                u[b, i, 1] /= big
            norm = math.hypot(u[b, i, 0], u[b, i, 1])
            if norm > 1.0:
                u[b, i, 0] /= norm
                u[b, i, 1] /= norm
    return finite


#: ``|g|`` at or below this reads as no direction (a zero vector) for :func:`unit_vectors`
#: in the policies' speed normalisation (eq. 39-40) and the observations' field direction:
#: far-field gradients of 1e-190 still give a direction, denormals do not.
NORM_GUARD = 1e-300


@numba.njit(**_JIT)
def unit_vectors(g, guard, out):
    """``out = g / |g|`` row by row for ``g`` ``(m, 2)``, 0 where ``|g| <= guard`` (or NaN);
    ``|g|`` is ``hypot``, as ``np.hypot`` computes it (the C library's, no underflow)."""
    for r in range(g.shape[0]):
        n = math.hypot(g[r, 0], g[r, 1])
        if n > guard:
            out[r, 0] = g[r, 0] / n
            out[r, 1] = g[r, 1] / n
        else:
            out[r, 0] = 0.0
            out[r, 1] = 0.0


@numba.njit(**_JIT)
def min_hypot(points, p):
    """``np.hypot(*(points - p).T).min()`` for ``points`` ``(k >= 1, 2)``: the C library's
    ``hypot``, as numpy's (``math.hypot`` of CPython rounds differently)."""
    best = math.inf
    for r in range(points.shape[0]):
        best = min(best, math.hypot(points[r, 0] - p[0], points[r, 1] - p[1]))
    return best


@numba.njit(**_JIT)
def finish_action(a, out):
    """A policy's action ``a`` ``(2,)`` float64 onto the unit disc, as float32 into ``out``:
    ``a / |a|`` where ``|a| > 1``, else ``a`` (``|a|`` the C library's ``hypot``, as
    ``np.hypot``; the float64 result rounded to float32, as ``astype``). Returns False,
    leaving ``out`` unset, when ``|a|`` is not finite."""
    n = math.hypot(a[0], a[1])
    if not math.isfinite(n):
        return False
    if n > 1.0:
        out[0] = a[0] / n
        out[1] = a[1] / n
    else:
        out[0] = a[0]
        out[1] = a[1]
    return True


@numba.njit(**_JIT)
def finish_actions(a, out):
    """:func:`finish_action` for every row of ``a`` ``(B, 2)`` into ``out`` ``(B, 2)``
    float32; False (at the first row whose ``|a|`` is not finite) when one is not."""
    for e in range(a.shape[0]):
        if not finish_action(a[e], out[e]):
            return False
    return True
