"""Readable numpy twins of the field kernels, written cell by cell from the definitions.

The kernels of :mod:`~pursuit_env.fields.substeps`, :mod:`~pursuit_env.fields.harmonic`
and :mod:`~pursuit_env.fields.ldl` are tested against these (``tests/fields``): a dense
``-A`` built neighbour by neighbour, the soft disc of eq. 36's sink rows, the wave
(eq. 3) and diffusion (eq. 38) substeps as matrix products, the harmonic solve as one
dense (or, :func:`harmonic_direct`, sparse) linear solve, and the Green's root paths by a
plain column scatter. They repeat the kernels' maths on purpose and share no code with
them; they are slow (dense ``n x n`` matrices) and meant for small grids.

Cells are ``(iy, ix)`` tuples in row-major order; "unknowns" are the free cells of the
field (minus the pinned start of BVP-2, and for BVP-2 only the start's component).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..workspace import Workspace
from .harmonic import KAPPA, _screening, build_operator
from .ldl import LDLFactor
from .operators import Boundary, check_boundary, disc_weights

__all__ = [
    "disc",
    "forward_path",
    "harmonic_dense",
    "harmonic_direct",
    "minus_laplacian",
    "relax_disc",
    "root_path",
    "substeps",
    "unknown_cells",
]

Cell = tuple[int, int]


def unknown_cells(
    ws: Workspace, boundary: Boundary, start: np.ndarray | None = None
) -> tuple[list[Cell], Cell | None]:
    """The unknown cells in row-major order, and the pinned start cell of BVP-2 (or None)."""
    ny, nx = ws.shape
    free = ~ws.occupancy
    pin = None
    if boundary == "neumann":
        iy, ix = ws.cell_of(np.asarray(start, float))
        pin = (int(iy), int(ix))
        free = free & (ws.components == ws.components[pin])
    cells = [(i, j) for i in range(ny) for j in range(nx) if free[i, j] and (i, j) != pin]
    return cells, pin


def minus_laplacian(
    ws: Workspace, boundary: Boundary, cells: list[Cell], pin: Cell | None
) -> tuple[np.ndarray, dict[Cell, int]]:
    """Dense ``-A`` on ``cells`` (grid units): per unknown neighbour +1 off the diagonal
    and -1 on it; a wall (BVP-1) or the pinned start counts -1 on the diagonal (``U = 0``
    there), a BVP-2 wall nothing (a mirror ghost). Returns it and the cell numbering."""
    num = {c: k for k, c in enumerate(cells)}
    M = np.zeros((len(cells), len(cells)))
    for (i, j), k in num.items():
        for nb in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
            if nb in num:
                M[k, k] -= 1.0
                M[k, num[nb]] += 1.0
            elif nb == pin or boundary == "dirichlet":
                M[k, k] -= 1.0
    return M, num


def disc(
    ws: Workspace, cells: list[Cell], targets: np.ndarray, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """Positions among ``cells`` and weights of the soft target discs: a cell at distance
    ``d`` from a centre weighs ``clip((radius - d) / h + 1/2, 0, 1)``, the largest over
    the discs ``targets`` ``(2,)`` or ``(k, 2)``; cells of weight 0 are left out."""
    h = ws.cell_size
    centres = np.asarray(targets, float).reshape(-1, 2)
    idx, w = [], []
    for k, (i, j) in enumerate(cells):
        d = np.hypot((j + 0.5) * h - centres[:, 0], (i + 0.5) * h - centres[:, 1])
        wk = float(np.clip((radius - d) / h + 0.5, 0.0, 1.0).max())
        if wk > 0:
            idx.append(k)
            w.append(wk)
    return np.array(idx, dtype=int), np.array(w)


def relax_disc(
    M: np.ndarray, v: np.ndarray, idx: np.ndarray, w: np.ndarray, C: float
) -> np.ndarray:
    """Disc cells relax their own sink rows once, from the other cells' new values:
    ``v_i += ((1 - w_i) (-A v)_i - w_i kappa (v_i - C)) / kappa`` (in place)."""
    mv = M @ v
    v[idx] = v[idx] + ((1 - w) * mv[idx] - w * KAPPA * (v[idx] - C)) / KAPPA
    return v


def substeps(
    M: np.ndarray,
    u: np.ndarray,
    u_old: np.ndarray,
    n: int,
    abc: tuple[float, float, float],
    idx: np.ndarray,
    w: np.ndarray,
    C: float,
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` substeps ``U+ = a U + b U- + c (-A U)`` on the unknowns (``M = -A``), the disc
    cells ``idx`` sitting each out and then relaxing (:func:`relax_disc`); returns the new
    ``(U, U-)``. Diffusion (eq. 38, forward Euler): ``a = 1, b = 0, c = D tau / h^2``;
    wave (eq. 3, damped leapfrog): ``a = 2 / (1 + g), b = -(1 - g) / (1 + g),
    c = (a_w tau / h)^2 / (1 + g)`` with ``g = gamma tau / 2``."""
    a, b, c = abc
    u, u_old = u.copy(), u_old.copy()
    for _ in range(n):
        v = a * u + b * u_old + c * (M @ u)
        v[idx] = u[idx]
        u_old, u = u, relax_disc(M, v, idx, w, C)
    return u, u_old


def harmonic_dense(
    ws: Workspace,
    targets: np.ndarray,
    *,
    boundary: Boundary = "dirichlet",
    C: float = 1.0,
    target_radius: float = 0.5,
    start: np.ndarray | None = None,
) -> np.ndarray:
    """``U = C - V`` of :class:`~pursuit_env.fields.HarmonicField` (eq. 36) on the grid by
    one dense solve: rows ``(1 - w_i) (A U)_i + w_i kappa (U_i - C) = 0`` (Laplace where
    ``w_i = 0``, ``U_i = C`` where ``w_i = 1``)."""
    cells, pin = unknown_cells(ws, boundary, start)
    M, _ = minus_laplacian(ws, boundary, cells, pin)
    w = np.zeros(len(cells))
    idx, wd = disc(ws, cells, targets, target_radius)
    w[idx] = wd
    lhs = -(1.0 - w)[:, None] * M + np.diag(KAPPA * w)
    u = np.linalg.solve(lhs, KAPPA * w * C)
    out = np.zeros(ws.shape)
    for (i, j), uk in zip(cells, u, strict=True):
        out[i, j] = uk
    return out


def harmonic_direct(
    workspace: Workspace,
    targets: np.ndarray,
    *,
    boundary: Boundary = "dirichlet",
    C: float = 1.0,
    target_radius: float = 0.5,
    start: np.ndarray | None = None,
    screening_length: float | None = None,
) -> np.ndarray:
    """``U = C - V`` of :class:`~pursuit_env.fields.HarmonicField`, the naive way: assemble
    ``A'`` with the sink rows and solve.

    Rebuilds the whole sparse matrix and calls ``scipy.sparse.linalg.spsolve``: a
    reference for grids too large for :func:`harmonic_dense` and the baseline of
    ``scripts/bench_speed.py``.
    """
    boundary = check_boundary(boundary)
    pinned_flat = None
    if boundary == "neumann" and (start is not None or not screening_length):
        if start is None:
            raise ValueError("boundary='neumann' needs start (or a screening_length)")
        iy, ix = workspace.cell_of(np.asarray(start, dtype=float))
        pinned_flat = int(iy * workspace.shape[1] + ix)
    A, cells, _, unknown = build_operator(
        workspace, boundary, pinned_flat, _screening(workspace, screening_length)
    )
    flat, w = disc_weights(
        workspace, np.asarray(targets, float).reshape(-1, 2), target_radius, unknown
    )
    ids = cells.index.ravel()[flat]
    scale = np.ones(cells.n)
    scale[ids] = 1.0 - w
    A2 = sp.diags(scale) @ A + sp.csc_matrix((w * KAPPA, (ids, ids)), shape=A.shape)
    b = np.zeros(cells.n)
    b[ids] = w * KAPPA * C
    out = np.zeros(workspace.occupancy.size)
    out[cells.flat] = spla.spsolve(sp.csc_matrix(A2), b)
    return out.reshape(workspace.shape)


def root_path(parent: np.ndarray, k: int) -> list[int]:
    """Column ``k`` and its ancestors in the elimination tree, up to the root."""
    path = []
    while k >= 0:
        path.append(int(k))
        k = int(parent[k])
    return path


def forward_path(factor: LDLFactor, p: int) -> np.ndarray:
    """``z = D^{-1/2} L^{-1} e_p`` on ``p``'s root path by the plain column-by-column
    scatter (what :meth:`LDLFactor.forward_paths` computes chain by chain)."""
    z = np.zeros(factor.n)
    z[p] = 1.0
    path = root_path(factor.parent, p)
    for k in path:
        for q in range(factor.indptr[k], factor.indptr[k + 1]):
            z[factor.indices[q]] -= factor.data[q] * z[k]
    return z[path] * factor.rdiag[path]
