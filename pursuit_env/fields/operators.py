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

import math
from typing import Literal

import numba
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
    c = np.ascontiguousarray(centres, dtype=float).reshape(-1, 2)
    return _disc_weights(c, float(radius), workspace.cell_size, eligible)


@numba.njit(cache=True, nogil=True)
def _disc_weights(centres, radius, h, eligible):
    ny, nx = eligible.shape
    reach = math.ceil(radius / h + 1.0)
    side = 2 * reach + 1
    flat = np.empty(centres.shape[0] * side * side, dtype=np.intp)
    wts = np.empty(flat.size)
    m = 0
    for k in range(centres.shape[0]):
        cx, cy = centres[k, 0], centres[k, 1]
        by, bx = math.floor(cy / h), math.floor(cx / h)
        for iy in range(by - reach, by + reach + 1):
            if iy < 0 or iy >= ny:
                continue
            dy = (iy + 0.5) * h - cy
            for ix in range(bx - reach, bx + reach + 1):
                if ix < 0 or ix >= nx or not eligible[iy, ix]:
                    continue
                dx = (ix + 0.5) * h - cx
                w = min(max((radius - math.sqrt(dy * dy + dx * dx)) / h + 0.5, 0.0), 1.0)
                if w > 0.0:
                    flat[m] = iy * nx + ix
                    wts[m] = w
                    m += 1
    order = np.argsort(flat[:m])
    out_f = np.empty(m, dtype=np.intp)
    out_w = np.empty(m)
    n = 0
    for t in range(m):  # sorted; a cell under several discs takes the largest weight
        f, w = flat[order[t]], wts[order[t]]
        if n > 0 and out_f[n - 1] == f:
            out_w[n - 1] = max(out_w[n - 1], w)
        else:
            out_f[n] = f
            out_w[n] = w
            n += 1
    return out_f[:n], out_w[:n]


@numba.njit(cache=True, nogil=True)
def batch_disc_weights(centres, counts, radius, h, eligible):
    """:func:`disc_weights` for many copies in one call: copy ``e``'s discs are the next
    ``counts[e]`` rows of ``centres``. Returns ``(ptr, flat, weight)``, copy ``e``'s cells
    and weights at ``ptr[e]:ptr[e + 1]``, each copy's computed alone (as one call would)."""
    B = counts.size
    parts = []
    ptr = np.zeros(B + 1, dtype=np.int64)
    lo = 0
    for e in range(B):
        f, w = _disc_weights(centres[lo : lo + counts[e]], radius, h, eligible)
        lo += counts[e]
        parts.append((f, w))
        ptr[e + 1] = ptr[e] + f.size
    flat = np.empty(ptr[B], dtype=np.intp)
    wts = np.empty(ptr[B])
    for e in range(B):
        flat[ptr[e] : ptr[e + 1]] = parts[e][0]
        wts[ptr[e] : ptr[e + 1]] = parts[e][1]
    return ptr, flat, wts
