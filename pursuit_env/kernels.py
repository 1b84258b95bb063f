"""Compiled kernels of one env step, batch-native: every array has a leading env axis ``B``.

The single env runs them with ``B = 1`` and :class:`~pursuit_env.vector.BatchedPursuitEnv`
with ``B`` copies on one map, so a batch and ``B`` separate envs compute every number with
the same code, in the same order: their results are identical by construction (each env
of the batch is computed independently of the others). numba is the only implementation.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = [
    "agent_summaries",
    "all_free",
    "cast_rays",
    "clip_moves",
    "closest_approach",
    "components_of",
    "finish_action",
    "limit_actions",
    "min_hypot",
    "move_and_capture",
    "observe",
    "reachable",
    "step_rewards",
    "unit_vectors",
]

_JIT = {"cache": True, "nogil": True}


@numba.njit(**_JIT)
def _clip_agent(p, step, n_sub, occ, h, margin):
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
            _clip_agent(points[b, i], step, n_sub, occ, h, margin)


@numba.njit(**_JIT)
def _closest(p0, p1, e0, e1):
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
            out[i, j] = _closest(p0[i], p1[i], e0[j], e1[j])
    return out


@numba.njit(**_JIT)
def move_and_capture(
    pos, actions, speeds, active, captured, capture_times, step_count, n_pursuers, dt,
    capture_radius, terminate, occ, h, margin, vel, newly, run,
):  # fmt: skip
    """One kinematic step of every env with ``run[b]``: move, clip, detect captures
    (closest approach); the other envs are left exactly as they are.

    ``pos`` ``(B, N, 2)`` is updated in place, ``vel`` and ``newly`` ``(B, n_evaders)`` are
    written; ``active``, ``captured``, ``capture_times`` are updated; ``step_count`` ``(B,)``
    is incremented where ``run``.
    """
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
                if _closest(old[b, p], pos[b, p], old[b, j], pos[b, j]) <= capture_radius:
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
def cast_rays(pos, offsets, dist, ray_range, occ, h, width, height, out):
    """Range to clutter along rays ``offsets`` ``(K, S, 2)`` from ``pos`` ``(B, N, 2)``,
    scaled to [0, 1], written to ``out`` ``(B, N, K)``.

    A ray reports the start of the segment before its first blocked sample (half a cell
    short of it), or ``ray_range`` when every sample is free.
    """
    ny, nx = occ.shape
    for b in range(pos.shape[0]):
        for i in range(pos.shape[1]):
            for k in range(offsets.shape[0]):
                r = ray_range
                for s in range(offsets.shape[1]):
                    x = pos[b, i, 0] + offsets[k, s, 0]
                    y = pos[b, i, 1] + offsets[k, s, 1]
                    free = x >= 0.0 and x < width and y >= 0.0 and y < height
                    if free:
                        ix = min(max(math.floor(x / h), 0), nx - 1)
                        iy = min(max(math.floor(y / h), 0), ny - 1)
                        free = not occ[iy, ix]
                    if not free:
                        r = dist[s] - 0.5 * h
                        break
                out[b, i, k] = min(max(r / ray_range, 0.0), 1.0)


@numba.njit(**_JIT)
def observe(pos, vel, active, step_count, dt, horizon, n_pursuers, width, height, v_ref,
            offsets, dist, ray_range, occ, h, out):  # fmt: skip
    """Observations ``(B, N, 6 + 5 N + K)`` (see :mod:`~pursuit_env.observations`) from the
    state, with the :func:`cast_rays` ranges along ``offsets`` ``(K, S, 2)``; clipped to
    [-1, 1] in float64, then stored in ``out`` (float64, or float32: rounding after the
    clip, as ``astype`` would, since -1 and 1 are exact in both)."""
    B, N, K = pos.shape[0], pos.shape[1], offsets.shape[0]
    rays = np.empty((B, N, K))
    cast_rays(pos, offsets, dist, ray_range, occ, h, width, height, rays)
    diag = math.hypot(width, height)
    o = np.empty(out.shape[2])
    for b in range(B):
        time_left = max(0.0, 1.0 - (step_count[b] * dt) / horizon)
        for i in range(N):
            o[:] = 0.0
            o[0] = 2 * pos[b, i, 0] / width - 1
            o[1] = 2 * pos[b, i, 1] / height - 1
            o[2] = vel[b, i, 0] / v_ref
            o[3] = vel[b, i, 1] / v_ref
            o[4] = 1.0 if i < n_pursuers else -1.0
            o[5] = time_left
            for j in range(N):
                if j == i or not active[b, j]:
                    continue
                o[6 + 5 * j] = (pos[b, j, 0] - pos[b, i, 0]) / diag
                o[7 + 5 * j] = (pos[b, j, 1] - pos[b, i, 1]) / diag
                o[8 + 5 * j] = (vel[b, j, 0] - vel[b, i, 0]) / (2 * v_ref)
                o[9 + 5 * j] = (vel[b, j, 1] - vel[b, i, 1]) / (2 * v_ref)
                o[10 + 5 * j] = 1.0
            for k in range(K):
                o[6 + 5 * N + k] = rays[b, i, k]
            for q in range(6 + 5 * N + K):
                o[q] = min(max(o[q], -1.0), 1.0)
            for q in range(o.size):
                out[b, i, q] = o[q]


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


@numba.njit(**_JIT)
def _component(x, y, occ, comps, h, width, height):
    ny, nx = occ.shape
    if not (x >= 0.0 and x < width and y >= 0.0 and y < height):  # also NaN
        return 0
    ix = min(max(math.floor(x / h), 0), nx - 1)
    iy = min(max(math.floor(y / h), 0), ny - 1)
    return 0 if occ[iy, ix] else comps[iy, ix]


@numba.njit(**_JIT)
def components_of(p, occ, comps, h, width, height, out):
    """Free-space component label of each point of ``p`` ``(m, 2)``: 0 where not free
    (outside the rectangle, in a blocked cell, or not finite)."""
    for r in range(p.shape[0]):
        out[r] = _component(p[r, 0], p[r, 1], occ, comps, h, width, height)


@numba.njit(**_JIT)
def all_free(p, occ, h, width, height):
    """Whether every point of ``p`` ``(m, 2)`` lies in free space (inside the rectangle,
    finite, in a free cell): ``components_of(...) > 0`` everywhere, without the labels."""
    ny, nx = occ.shape
    for r in range(p.shape[0]):
        x, y = p[r, 0], p[r, 1]
        if not (x >= 0.0 and x < width and y >= 0.0 and y < height):  # also NaN
            return False
        if occ[min(max(math.floor(y / h), 0), ny - 1), min(max(math.floor(x / h), 0), nx - 1)]:
            return False
    return True


@numba.njit(**_JIT)
def reachable(p, targets, start, occ, comps, h, width, height, out):
    """Per point of ``p`` ``(m, 2)``: free, in the component of some point of ``targets``
    ``(k, 2)`` and in that of every point of ``start`` ``(0 or 1, 2)``; written to ``out``."""
    for r in range(p.shape[0]):
        c = _component(p[r, 0], p[r, 1], occ, comps, h, width, height)
        ok = False
        if c > 0:
            for t in range(targets.shape[0]):
                if _component(targets[t, 0], targets[t, 1], occ, comps, h, width, height) == c:
                    ok = True
                    break
            for t in range(start.shape[0]):
                ok = ok and _component(start[t, 0], start[t, 1], occ, comps, h, width, height) == c
        out[r] = ok


@numba.njit(**_JIT)
def agent_summaries(pos, active, n_pursuers, occ, comps, h, width, height, nearest, no_path):
    """Per copy and agent: distance to the nearest active opponent (inf if none) and
    whether no active opponent shares the agent's free component; ``(B, N)`` outputs."""
    B, N = pos.shape[0], pos.shape[1]
    for b in range(B):
        for i in range(N):
            lo, hi = (n_pursuers, N) if i < n_pursuers else (0, n_pursuers)
            ci = _component(pos[b, i, 0], pos[b, i, 1], occ, comps, h, width, height)
            best = math.inf
            path = False
            for j in range(lo, hi):
                if not active[b, j]:
                    continue
                dx, dy = pos[b, j, 0] - pos[b, i, 0], pos[b, j, 1] - pos[b, i, 1]
                best = min(best, math.sqrt(dx * dx + dy * dy))
                cj = _component(pos[b, j, 0], pos[b, j, 1], occ, comps, h, width, height)
                path = path or cj == ci
            nearest[b, i] = best
            no_path[b, i] = not path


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


#: Up to this many evaders numpy sums a row in order from 0.0, as :func:`step_rewards` does.
SEQUENTIAL_SUM = 7


@numba.njit(**_JIT)
def step_rewards(unc, newly, d_before, d_after, alive_dt, penalty, shaping, n_pursuers, out):
    """The rewards of :func:`pursuit_env.rewards.step_rewards`, operation for operation,
    for ``(B, n_evaders)`` inputs with ``n_evaders <= SEQUENTIAL_SUM``; ``out`` ``(B, N)``.

    The pursuers' share sums the evaders' rewards in order starting from 0.0, which is what
    numpy's pairwise summation does for fewer than 8 terms (bit for bit).
    """
    B, n_e = unc.shape
    for b in range(B):
        total = 0.0
        for e in range(n_e):
            r = (alive_dt if unc[b, e] else 0.0) - penalty * (1.0 if newly[b, e] else 0.0)
            if shaping != 0.0:
                change = 0.0
                if math.isfinite(d_before[b, e]) and math.isfinite(d_after[b, e]):
                    change = d_after[b, e] - d_before[b, e]
                r = r + shaping * change * (1.0 if unc[b, e] else 0.0)
            out[b, n_pursuers + e] = r
            total += r
        share = -total / n_pursuers
        for p in range(n_pursuers):
            out[b, p] = share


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


@numba.njit(**_JIT)
def batch_reachable(p, targets, counts, occ, comps, h, width, height, out):
    """Per copy ``e``: point ``p[e]`` free and in the component of one of its targets, the
    next ``counts[e]`` rows of ``targets``; written to ``out[e]`` (as :func:`reachable`
    without a start, one copy at a time)."""
    lo = 0
    for e in range(p.shape[0]):
        c = _component(p[e, 0], p[e, 1], occ, comps, h, width, height)
        ok = False
        if c > 0:
            for t in range(lo, lo + counts[e]):
                if _component(targets[t, 0], targets[t, 1], occ, comps, h, width, height) == c:
                    ok = True
                    break
        lo += counts[e]
        out[e] = ok
