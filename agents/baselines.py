"""Non-PDE pursuers, the baselines of the paper's planners: straight at the nearest evader
(:class:`PurePursuit`) and along the shortest grid path (:class:`ShortestPathPursuer`).

Both move at top speed (eq. 39's normalisation of their heading) and stand still with
nothing to chase.
"""

from __future__ import annotations

import weakref

import numpy as np
from scipy.sparse import csgraph, csr_matrix

from pursuit_env import regions
from pursuit_env.sim import SimView
from pursuit_env.workspace import Workspace

from .base import ScriptedPolicy
from .controllers import normalise

__all__ = ["PurePursuit", "ShortestPathPursuer", "grid_graph"]


class PurePursuit(ScriptedPolicy):
    """The classic baseline: head straight at the nearest live evader (sliding along clutter)."""

    team = "pursuer"

    def _decide(self, view: SimView) -> np.ndarray:
        targets = view.opponents(self.agent_id)
        if len(targets) == 0:
            return np.zeros(2)
        d = targets - view.positions[self.index]
        return normalise(d[np.argmin(np.hypot(d[:, 0], d[:, 1]))])


# 8-connected free-cell graph per workspace (diagonals only where both side cells are free).
_GRAPHS: weakref.WeakKeyDictionary[Workspace, tuple[csr_matrix, np.ndarray]] = (
    weakref.WeakKeyDictionary()
)
_STEPS = [(0, 1, 1.0), (0, -1, 1.0), (1, 0, 1.0), (-1, 0, 1.0)] + [
    (dy, dx, np.sqrt(2.0)) for dy in (1, -1) for dx in (1, -1)
]


def grid_graph(ws: Workspace) -> tuple[csr_matrix, np.ndarray]:
    """Sparse graph of free cells (edge weight = centre distance in metres) and the grid index."""
    if ws in _GRAPHS:
        return _GRAPHS[ws]
    free = ws.free
    ny, nx = free.shape
    index = np.full(free.shape, -1)
    index[free] = np.arange(int(free.sum()))
    rows, cols, w = [], [], []
    for dy, dx, cost in _STEPS:
        src = free.copy()
        src &= np.roll(free, (-dy, -dx), axis=(0, 1))
        if dy and dx:
            src &= np.roll(free, -dy, axis=0) & np.roll(free, -dx, axis=1)
        iy, ix = np.nonzero(src)
        rows.append(index[iy, ix])
        cols.append(index[iy + dy, ix + dx])
        w.append(np.full(iy.size, cost * ws.cell_size))
    n = int(free.sum())
    graph = csr_matrix(
        (np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    )
    _GRAPHS[ws] = (graph, index)
    return graph, index


class ShortestPathPursuer(ScriptedPolicy):
    """Geodesic baseline: follow the shortest grid path (8-connected, Dijkstra) to the nearest
    live evader, or head straight at it when the segment between them is free.

    Distances are recomputed only when the evaders' cells change.
    """

    team = "pursuer"

    def _setup(self, view: SimView) -> None:
        self._graph, self._index = grid_graph(view.workspace)
        self._key: tuple | None = None
        self._dist: np.ndarray | None = None

    def _decide(self, view: SimView) -> np.ndarray:
        ws = view.workspace
        targets = view.opponents(self.agent_id)
        if len(targets) == 0:
            return np.zeros(2)
        pos = view.positions[self.index]
        space = regions.free_space(ws)
        for t in targets[np.argsort(np.hypot(*(targets - pos).T))]:
            if regions.line_of_sight(pos, t, space):
                return normalise(t - pos)
        iy, ix = ws.cell_of(targets)
        key = tuple(self._index[iy, ix].tolist())
        if key != self._key:
            self._dist = csgraph.dijkstra(self._graph, indices=list(key), min_only=True)
            self._key = key
        cy, cx = (int(v) for v in ws.cell_of(pos))
        best, best_d = None, self._dist[self._index[cy, cx]]
        if not np.isfinite(best_d):
            return np.zeros(2)  # no path
        for dy, dx, _ in _STEPS:
            y, x = cy + dy, cx + dx
            j = self._index[y, x]
            if j < 0 or (
                dy and dx and (self._index[cy + dy, cx] < 0 or self._index[cy, cx + dx] < 0)
            ):
                continue
            if self._dist[j] < best_d:
                best, best_d = (y, x), self._dist[j]
        if best is None:
            return normalise(targets[0] - pos)
        xc, yc = ws.cell_centres
        return normalise(np.array([xc[best[1]], yc[best[0]]]) - pos)
