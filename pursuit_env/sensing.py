"""Who sees whom: line of sight through clutter, a sensing radius, and the memory of sightings.

Agent ``i`` sees agent ``j`` (``j != i``, ``j`` active) when

* ``|p_j - p_i| <= sensing_radius`` (always, with ``sensing_radius=None``), and
* with ``visibility="line_of_sight"``, the segment from ``p_i`` to ``p_j`` lies in free
  space on the grid the agents move on: :func:`pursuit_env.regions.line_of_sight`, which
  samples it every quarter cell (so a corner clipped over less than a quarter cell may
  be looked past).

Each pair is tested once (``i < j``), from the lower of its two points (by ``x``, then
``y``), and both entries are written, so visibility is symmetric by construction: it
depends on the two points, not on which agent is where. Teammates are agents like any other: they too are seen only
when visible.

The memory of a sighting is where ``j`` was the last time ``i`` saw it, and the step of
that sighting (-1: never seen). It is updated after every reset and every step, whoever
reads it: the observation's ``observe_last_seen`` entries and the scripted policies with
``information="observed"``. With full visibility and no radius (the defaults) nothing is
computed unless ``observe_last_seen`` asks for the memory, and then it is the current
position of every active agent.

The kernel is batch-native like :mod:`~pursuit_env.motion`: copy ``e`` of a batch is
sensed exactly as a single sim of that copy would be.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .regions import line_of_sight

__all__ = ["sense"]


@numba.njit(cache=True, nogil=True)
def sense(pos, active, step_count, run, space, radius, los, visible, last_seen, seen_step):
    """Visibility and memory of the copies with ``run``.

    Parameters
    ----------
    pos : (B, N, 2) array
        Positions, metres.
    active : (B, N) bool array
    step_count : (B,) int array
        The step of each copy (what a sighting records).
    run : (B,) bool array
        The copies to sense; the others are left as they are.
    space : tuple
        The :class:`~pursuit_env.regions.FreeSpace` of the map, plain.
    radius : float
        The sensing radius in metres (``inf``: unlimited).
    los : bool
        Test line of sight (``visibility="line_of_sight"``).
    visible : (B, N, N) bool array
        Written: ``visible[e, i, j]``, ``j`` is within ``i``'s sight (False on the
        diagonal); ``i`` sees ``j`` when ``j`` is also active.
    last_seen : (B, N, N, 2) array
        Updated where ``j`` is active and visible: its position.
    seen_step : (B, N, N) int array
        Updated where seen: ``step_count[e]``.
    """
    B, N = pos.shape[0], pos.shape[1]
    for e in range(B):
        if not run[e]:
            continue
        for i in range(N):
            visible[e, i, i] = False
            for j in range(i + 1, N):
                dx, dy = pos[e, j, 0] - pos[e, i, 0], pos[e, j, 1] - pos[e, i, 1]
                ok = math.sqrt(dx * dx + dy * dy) <= radius
                if ok and los:  # from the lower point: the same samples either way round
                    xi, yi, xj, yj = pos[e, i, 0], pos[e, i, 1], pos[e, j, 0], pos[e, j, 1]
                    if xi < xj or (xi == xj and yi <= yj):
                        ok = line_of_sight(pos[e, i], pos[e, j], space)
                    else:
                        ok = line_of_sight(pos[e, j], pos[e, i], space)
                visible[e, i, j] = ok
                visible[e, j, i] = ok
                if ok and active[e, j]:
                    last_seen[e, i, j, 0], last_seen[e, i, j, 1] = pos[e, j, 0], pos[e, j, 1]
                    seen_step[e, i, j] = step_count[e]
                if ok and active[e, i]:
                    last_seen[e, j, i, 0], last_seen[e, j, i, 1] = pos[e, i, 0], pos[e, i, 1]
                    seen_step[e, j, i] = step_count[e]


def no_sightings(n: int, batch: int) -> tuple[np.ndarray, np.ndarray]:
    """An empty memory of ``batch`` copies of ``n`` agents: ``last_seen`` NaN ``(B, N, N, 2)``
    and ``seen_step`` -1 ``(B, N, N)``."""
    return np.full((batch, n, n, 2), np.nan), np.full((batch, n, n), -1, dtype=np.int64)
