"""Dense gold references for the grid fields, written cell by cell from the definitions."""

from __future__ import annotations

import numpy as np


def unknown_cells(ws, boundary, start):
    """Unknown cells (row-major order) and the pinned start cell of BVP-2."""
    ny, nx = ws.shape
    free = ~ws.occupancy
    pin = None
    if boundary == "neumann":
        iy, ix = ws.cell_of(np.asarray(start, float))
        pin = (int(iy), int(ix))
        free = free & (ws.components == ws.components[pin])
    cells = [(i, j) for i in range(ny) for j in range(nx) if free[i, j] and (i, j) != pin]
    return cells, pin


def minus_laplacian(ws, boundary, cells, pin):
    """Dense -A (grid units): +1 per unknown neighbour, -1 per neighbour that counts."""
    num = {c: k for k, c in enumerate(cells)}
    M = np.zeros((len(cells), len(cells)))
    for (i, j), k in num.items():
        for nb in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
            if nb in num:
                M[k, k] -= 1.0
                M[k, num[nb]] += 1.0
            elif nb == pin or boundary == "dirichlet":
                M[k, k] -= 1.0  # a neighbour held at U = 0
    return M, num


def disc(ws, cells, target, radius):
    """Indices and weights of the soft target disc among ``cells``."""
    h = ws.cell_size
    idx, w = [], []
    for k, (i, j) in enumerate(cells):
        d = np.hypot((j + 0.5) * h - target[0], (i + 0.5) * h - target[1])
        wk = min(max((radius - d) / h + 0.5, 0.0), 1.0)
        if wk > 0:
            idx.append(k)
            w.append(wk)
    return np.array(idx, dtype=int), np.array(w)


def relax_disc(M, v, idx, w, C, kappa=4.0):
    """Disc cells relax their own sink rows once, from the other cells' new values."""
    mv = M @ v
    v[idx] = v[idx] + ((1 - w) * mv[idx] - w * kappa * (v[idx] - C)) / kappa
    return v
