"""Grid operators shared by the PDE fields: the 5-point Laplacian, its factorisation,
and the soft target disc.

Conventions. Unknowns are the free cells of a :class:`~pursuit_env.workspace.Workspace`,
numbered in row-major grid order. ``A`` is the *negative* 5-point Laplacian in grid units,
``(A u)_i = deg_i u_i - sum_{j ~ i} u_j`` with the sum over free neighbours (so
``lap u ~ -A u / h**2``). A Dirichlet wall (``u = 0`` there) counts in ``deg_i``; a
Neumann wall (``du/dn = 0``, mirror ghost) does not. ``A`` is symmetric, and positive
definite on every component that touches a Dirichlet cell.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import scipy.sparse as sp

from ..workspace import Workspace

Boundary = Literal["dirichlet", "neumann"]
BOUNDARIES = ("dirichlet", "neumann")

__all__ = [
    "BOUNDARIES",
    "FreeCells",
    "disc_weights",
    "laplacian",
]


def check_boundary(boundary: str) -> Boundary:
    if boundary not in BOUNDARIES:
        raise ValueError(f"boundary must be one of {BOUNDARIES} (BVP-1, BVP-2), got {boundary!r}")
    return boundary  # type: ignore[return-value]


class FreeCells:
    """Numbering of the unknown cells of a grid.

    Parameters
    ----------
    unknown : (ny, nx) bool array
        Cells that carry an unknown (free cells, minus pinned ones).

    Attributes
    ----------
    index : (ny, nx) intp array
        Unknown number of each cell, -1 where the cell is not an unknown.
    flat : (n,) intp array
        Row-major grid index of each unknown.
    """

    def __init__(self, unknown: np.ndarray) -> None:
        self.shape = unknown.shape
        self.flat = np.flatnonzero(unknown)
        self.index = np.full(unknown.size, -1, dtype=np.intp)
        self.index[self.flat] = np.arange(self.flat.size)
        self.index = self.index.reshape(self.shape)
        self.n = int(self.flat.size)


def laplacian(
    free: np.ndarray, boundary: Boundary, pinned: np.ndarray | None = None
) -> tuple[sp.csc_matrix, FreeCells, np.ndarray]:
    """Negative 5-point Laplacian ``A`` on the unknown cells, in grid units.

    Parameters
    ----------
    free : (ny, nx) bool array
        Free cells; the outer ring must be blocked.
    boundary : {"dirichlet", "neumann"}
        What blocked cells are: ``u = 0`` (BVP-1 walls) or mirrors (``du/dn = 0``, BVP-2).
    pinned : (ny, nx) bool array, optional
        Free cells held at ``u = 0`` (BVP-2's ``V = C`` at the pursuer's start). They are
        not unknowns and count as Dirichlet neighbours.

    Returns
    -------
    A : (n, n) sparse matrix (CSC)
    cells : FreeCells
        The numbering of the unknowns.
    deg : (ny, nx) float array
        Diagonal of ``A`` on the grid (0 outside the unknowns); the stencil weight used by
        the time-stepped fields.
    """
    pinned = np.zeros_like(free) if pinned is None else pinned
    unknown = free & ~pinned
    cells = FreeCells(unknown)
    deg = np.zeros(free.shape, dtype=float)
    rows, cols = [], []
    dirichlet_nbr = ~free if boundary == "dirichlet" else np.zeros_like(free)
    dirichlet_nbr = dirichlet_nbr | pinned
    for dy, dx in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        nb_unknown = np.roll(unknown, (-dy, -dx), axis=(0, 1))
        nb_dirichlet = np.roll(dirichlet_nbr, (-dy, -dx), axis=(0, 1))
        deg += unknown & (nb_unknown | nb_dirichlet)
        src = unknown & nb_unknown
        iy, ix = np.nonzero(src)
        rows.append(cells.index[iy, ix])
        cols.append(cells.index[iy + dy, ix + dx])
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    diag = deg[unknown]
    A = sp.coo_matrix(
        (
            np.concatenate([diag, -np.ones(r.size)]),
            (np.concatenate([np.arange(cells.n), r]), np.concatenate([np.arange(cells.n), c])),
        ),
        shape=(cells.n, cells.n),
    ).tocsc()
    return A, cells, deg


def disc_weights(
    workspace: Workspace, centres: np.ndarray, radius: float, eligible: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Soft weights of target discs on the grid: which cells the sink covers, and how much.

    Cell ``i`` with centre at distance ``d_i`` from a disc centre gets
    ``w_i = clip((radius - d_i) / h + 1/2, 0, 1)``: 1 well inside the disc, 0 outside, and a
    linear ramp one cell wide across the rim. The weights vary continuously with the disc
    centre, so a moving target changes the fields smoothly instead of jumping from cell to
    cell, and the rim converges to the circle as ``h -> 0``. With several discs a cell takes
    the largest weight.

    Parameters
    ----------
    centres : (k, 2) array
        Disc centres in metres.
    radius : float
        Disc radius in metres.
    eligible : (ny, nx) bool array
        Cells that may carry weight (the unknowns of the field).

    Returns
    -------
    flat : (m,) intp array
        Row-major grid indices of the cells with positive weight, sorted.
    weight : (m,) float array
        Their weights in (0, 1].
    """
    h = workspace.cell_size
    ny, nx = workspace.shape
    reach = int(np.ceil(radius / h + 1.0))
    span = np.arange(-reach, reach + 1)
    acc: dict[int, float] = {}
    for cx, cy in np.asarray(centres, dtype=float).reshape(-1, 2):
        iy = int(np.floor(cy / h)) + span
        ix = int(np.floor(cx / h)) + span
        iy = iy[(iy >= 0) & (iy < ny)]
        ix = ix[(ix >= 0) & (ix < nx)]
        dy = (iy + 0.5) * h - cy
        dx = (ix + 0.5) * h - cx
        d = np.sqrt(dy[:, None] ** 2 + dx[None, :] ** 2)
        w = np.clip((radius - d) / h + 0.5, 0.0, 1.0)
        w = np.where(eligible[np.ix_(iy, ix)], w, 0.0)
        for a, b in zip(*np.nonzero(w > 0.0), strict=True):
            f = int(iy[a] * nx + ix[b])
            acc[f] = max(acc.get(f, 0.0), float(w[a, b]))
    flat = np.fromiter(sorted(acc), dtype=np.intp, count=len(acc))
    weight = np.array([acc[f] for f in flat.tolist()], dtype=float)
    return flat, weight
