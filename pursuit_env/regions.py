"""Compiled queries of the free space's components: which points are free, which are
connected, and who can reach whom (the paper's "no path" report).

Batch-native as :mod:`~pursuit_env.motion`; numba is the only implementation, and its
readable twins are in :mod:`pursuit_env.reference`. A point is free when it lies inside
the rectangle ``[0, width) x [0, height)``, is finite and falls in a free cell;
``components`` labels the free cells' 4-connected components from 1. The kernels read the
map as one bundle, :class:`FreeSpace`, unpacked by position: the NamedTuple or its plain
tuple, which :func:`free_space` gives (numba types a plain tuple in C, a NamedTuple in
Python at 1-2 us a call).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numba
import numpy as np

if TYPE_CHECKING:
    from .workspace import Workspace

__all__ = [
    "FreeSpace",
    "agent_summaries",
    "all_free",
    "batch_reachable",
    "components_of",
    "free_space",
    "line_of_sight",
    "reachable",
]

_JIT = {"cache": True, "nogil": True}


class FreeSpace(NamedTuple):
    """What the kernels read of a :class:`~pursuit_env.workspace.Workspace`."""

    #: ``(ny, nx)`` bool, ``[iy, ix]``: blocked cells.
    occupancy: np.ndarray
    #: ``(ny, nx)`` labels of the free cells' components (from 1; 0 on blocked cells).
    components: np.ndarray
    #: Cell size in metres.
    h: float
    width: float
    height: float


def free_space(ws: Workspace) -> tuple:
    """The :class:`FreeSpace` of ``ws``, as the plain tuple the kernels take."""
    return (ws.occupancy, ws.components, ws.cell_size, ws.width, ws.height)


@numba.njit(**_JIT)
def _component_at(x, y, space):
    """Component label of the point ``(x, y)`` in the :class:`FreeSpace` ``space``: 0 where
    it is not free."""
    occ, comps, h, width, height = space
    ny, nx = occ.shape
    if not (x >= 0.0 and x < width and y >= 0.0 and y < height):  # also NaN
        return 0
    ix = min(max(math.floor(x / h), 0), nx - 1)
    iy = min(max(math.floor(y / h), 0), ny - 1)
    return 0 if occ[iy, ix] else comps[iy, ix]


@numba.njit(**_JIT)
def components_of(p, space, out):
    """Free-space component label of each point of ``p`` ``(m, 2)`` in the
    :class:`FreeSpace` ``space``: 0 where not free (outside the rectangle, in a blocked
    cell, or not finite)."""
    for r in range(p.shape[0]):
        out[r] = _component_at(p[r, 0], p[r, 1], space)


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
def line_of_sight(a, b, space):
    """Whether the segment from ``a`` to ``b`` (``(2,)`` points) lies in free space, sampled
    every quarter cell: the ``n = ceil(|b - a| / (h / 4)) + 1`` evenly spaced points from
    ``a`` to ``b`` (as ``np.linspace``) are all free in the :class:`FreeSpace` ``space``."""
    h = space[2]
    dx, dy = b[0] - a[0], b[1] - a[1]
    n = int(math.ceil(math.sqrt(dx * dx + dy * dy) / (0.25 * h))) + 1
    step = 1.0 / (n - 1) if n > 1 else 0.0
    for i in range(n):
        t = 1.0 if (i == n - 1 and n > 1) else i * step
        if _component_at(a[0] + t * dx, a[1] + t * dy, space) == 0:
            return False
    return True


@numba.njit(**_JIT)
def reachable(p, targets, start, space, out):
    """Per point of ``p`` ``(m, 2)``: free, in the component of some point of ``targets``
    ``(k, 2)`` and in that of every point of ``start`` ``(0 or 1, 2)``; written to ``out``."""
    for r in range(p.shape[0]):
        c = _component_at(p[r, 0], p[r, 1], space)
        ok = False
        if c > 0:
            for t in range(targets.shape[0]):
                if _component_at(targets[t, 0], targets[t, 1], space) == c:
                    ok = True
                    break
            for t in range(start.shape[0]):
                ok = ok and _component_at(start[t, 0], start[t, 1], space) == c
        out[r] = ok


@numba.njit(**_JIT)
def batch_reachable(p, targets, counts, space, out):
    """Per copy ``e``: point ``p[e]`` free and in the component of one of its targets, the
    next ``counts[e]`` rows of ``targets``; written to ``out[e]`` (as :func:`reachable`
    without a start, one copy at a time)."""
    lo = 0
    for e in range(p.shape[0]):
        c = _component_at(p[e, 0], p[e, 1], space)
        ok = False
        if c > 0:
            for t in range(lo, lo + counts[e]):
                if _component_at(targets[t, 0], targets[t, 1], space) == c:
                    ok = True
                    break
        lo += counts[e]
        out[e] = ok


@numba.njit(**_JIT)
def agent_summaries(pos, active, n_pursuers, space, nearest, no_path):
    """Per copy and agent: distance to the nearest active opponent (inf if none) and
    whether no active opponent shares the agent's free component; ``(B, N)`` outputs."""
    B, N = pos.shape[0], pos.shape[1]
    for b in range(B):
        for i in range(N):
            lo, hi = (n_pursuers, N) if i < n_pursuers else (0, n_pursuers)
            ci = _component_at(pos[b, i, 0], pos[b, i, 1], space)
            best = math.inf
            path = False
            for j in range(lo, hi):
                if not active[b, j]:
                    continue
                dx, dy = pos[b, j, 0] - pos[b, i, 0], pos[b, j, 1] - pos[b, i, 1]
                best = min(best, math.sqrt(dx * dx + dy * dy))
                cj = _component_at(pos[b, j, 0], pos[b, j, 1], space)
                path = path or cj == ci
            nearest[b, i] = best
            no_path[b, i] = not path
