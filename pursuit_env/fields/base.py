"""What every potential field shares: boundary conditions, targets, sampling at points.

A field holds ``V`` on the free cells of a workspace, with ``V = C`` on Gamma (BVP-1) or
``dV/dn = 0`` there and ``V = C`` at the pursuer's start (BVP-2), and ``V = 0`` on the
target discs. Internally it stores ``U = C - V`` in float64: far from the target ``U``
falls to 1e-10 and below, where ``V`` would round to ``C`` and lose its gradient, so all
gradients are taken from ``U``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from .. import regions
from .._validate import positive
from ..workspace import Workspace
from .operators import Boundary, check_boundary, disc_weights


@dataclass(frozen=True)
class FieldSample:
    """``V``, ``grad V``, the partial ``dV/dt`` and ``grad dV/dt`` at some points."""

    value: np.ndarray
    gradient: np.ndarray
    time_derivative: np.ndarray
    time_derivative_gradient: np.ndarray


class Sampling(NamedTuple):
    """What sampling a field at points reads of its map and boundary (fixed per field).

    The kernels unpack it by position: they take it as a NamedTuple or as the plain tuple
    of its fields, which is what a field holds (numba types a plain tuple in C, a
    NamedTuple in Python at 1-2 us a call)."""

    #: Cell size in metres.
    h: float
    ny: int
    nx: int
    #: ``occupancy`` of the workspace, flat (row-major).
    occupancy: np.ndarray
    #: Ghosts behind a wall mirror the cell (BVP-2); else they are 0 (BVP-1).
    neumann: bool


# The bilinear corners (dy, dx) and, per corner, the 5-point stencil: self, east, west,
# north, south.
_CORNERS = ((0, 0), (0, 1), (1, 0), (1, 1))
_STENCIL = ((0, 0), (0, 1), (0, -1), (1, 0), (-1, 0))


@numba.njit(cache=True, nogil=True)
def _stencil(p, sampling):
    """Cells read by :meth:`PotentialField._sample` ``(m, 20)`` and the bilinear weights."""
    h, ny, nx, _, _ = sampling
    m = p.shape[0]
    flat = np.empty((m, 20), dtype=np.intp)
    wgt = np.empty((m, 4))
    for r in range(m):
        fx = p[r, 0] / h - 0.5
        fy = p[r, 1] / h - 0.5
        ix0 = min(max(math.floor(fx), 0), nx - 2)
        iy0 = min(max(math.floor(fy), 0), ny - 2)
        tx = min(max(fx - ix0, 0.0), 1.0)
        ty = min(max(fy - iy0, 0.0), 1.0)
        wgt[r, 0] = (1 - ty) * (1 - tx)
        wgt[r, 1] = (1 - ty) * tx
        wgt[r, 2] = ty * (1 - tx)
        wgt[r, 3] = ty * tx
        for c in range(4):
            cy, cx = iy0 + _CORNERS[c][0], ix0 + _CORNERS[c][1]
            for s in range(5):
                sy = min(max(cy + _STENCIL[s][0], 0), ny - 1)
                sx = min(max(cx + _STENCIL[s][1], 0), nx - 1)
                flat[r, 5 * c + s] = sy * nx + sx
    return flat, wgt


_NO_POINT = np.zeros((0, 2))


@numba.njit(cache=True, nogil=True)
def _probe_combine(now, before, flat, wgt, sampling, last_dt, C):
    """:meth:`PotentialField.probe` from the stencil values now and before the last step:
    ``V``, ``grad V``, the differences over ``last_dt`` (zeros when it is 0), and ``U``
    itself (``C - V`` rounds to 0 where ``U`` is below ``1e-16 C``; ``U`` does not)."""
    u, gu = _combine(now, flat, wgt, sampling)
    if last_dt == 0.0:
        du, dgu = np.zeros_like(u), np.zeros_like(gu)
    else:
        u0, gu0 = _combine(before, flat, wgt, sampling)
        du, dgu = (u - u0) / last_dt, (gu - gu0) / last_dt
    return C - u, -gu, -du, -dgu, u


@numba.njit(cache=True, nogil=True)
def _combine(vals, flat, wgt, sampling):
    """``U`` and ``grad U`` from the stencil values (ghosts: 0 behind a Dirichlet wall, a
    mirror behind a Neumann wall); corners in blocked cells are left out."""
    h, _, _, occupancy, neumann = sampling
    m = vals.shape[0]
    u = np.zeros(m)
    grad = np.zeros((m, 2))
    v = np.empty(5)
    for r in range(m):
        total = 0.0
        for c in range(4):
            if not occupancy[flat[r, 5 * c]]:
                total += wgt[r, c]
        if not total > 0.0:
            continue
        for c in range(4):
            if occupancy[flat[r, 5 * c]]:
                continue
            for s in range(5):
                if occupancy[flat[r, 5 * c + s]]:
                    v[s] = vals[r, 5 * c] if neumann else 0.0
                else:
                    v[s] = vals[r, 5 * c + s]
            w = wgt[r, c] / total
            u[r] += w * v[0]
            grad[r, 0] += w * ((v[1] - v[2]) / (2 * h))
            grad[r, 1] += w * ((v[3] - v[4]) / (2 * h))
    return u, grad


class PotentialField(ABC):
    """Base class of :class:`HarmonicField`, :class:`DiffusionField`, :class:`WaveField`.

    Parameters
    ----------
    workspace : Workspace
        The map; the field lives on its free cells.
    boundary : {"dirichlet", "neumann"}
        ``"dirichlet"`` is the paper's BVP-1 (``V = C`` on Gamma, eq. 8); ``"neumann"``
        is BVP-2 (``dV/dn = 0`` on Gamma, ``V = C`` at the pursuer's start, eq. 9).
    C : float
        The potential on Gamma (BVP-1) or at the start (BVP-2); the paper's ``C > 0``.
    target_radius : float
        Radius in metres of the target disc on which ``V = 0`` (the capture radius is a
        natural choice). At least half a cell; below about 1.2 cells the disc has no cell
        of full weight and the minimum of ``V`` stays above 0.

    Notes
    -----
    Usage: ``reset(targets, start=...)`` once, then ``step(dt, targets)`` per env step.
    ``targets`` is a ``(k, 2)`` array (or one ``(2,)`` point) of disc centres in metres;
    several discs are sinks at once (every live evader, or every pursuer for an evader).
    """

    def __init__(
        self,
        workspace: Workspace,
        *,
        boundary: Boundary = "dirichlet",
        C: float = 1.0,
        target_radius: float = 0.5,
    ) -> None:
        if not isinstance(workspace, Workspace):
            raise TypeError(f"workspace must be a Workspace, got {type(workspace).__name__}")
        self.workspace = workspace
        self.boundary = check_boundary(boundary)
        self.C = positive("C", C)
        self.target_radius = positive("target_radius", target_radius)
        if self.target_radius < 0.5 * workspace.cell_size:
            raise ValueError(
                f"target_radius {target_radius} m is below half a cell "
                f"({0.5 * workspace.cell_size} m); allowed: >= cell_size / 2"
            )
        self.time = 0.0
        self._targets: np.ndarray | None = None
        self._start: np.ndarray | None = None
        self._last_dt = 0.0
        self._sampling = tuple(  # a Sampling, as its plain tuple
            Sampling(
                workspace.cell_size, *workspace.shape, workspace.occupancy.ravel(),
                self.boundary == "neumann",
            )
        )  # fmt: skip

    # ---------------------------------------------------------------- lifecycle

    def _check_targets(self, targets: np.ndarray) -> np.ndarray:
        t = np.asarray(targets, dtype=float)
        if t.ndim == 1:
            t = t.reshape(1, 2) if t.shape == (2,) else t
        if t.ndim != 2 or t.shape[1] != 2 or t.shape[0] == 0:
            raise ValueError(
                f"targets must be a (2,) point or a (k, 2) array with k >= 1, got {t.shape}"
            )
        return self.workspace.check_points("target", t)

    def _check_start(self, start: np.ndarray | None) -> np.ndarray | None:
        if self.boundary == "neumann":
            if start is None:
                raise ValueError(
                    "boundary='neumann' (BVP-2) needs the pursuer's start: reset(targets, start=(x, y))"
                )
            return self.workspace.check_points("start", np.asarray(start, dtype=float).reshape(2))
        if start is not None:
            raise ValueError("start is only used with boundary='neumann' (BVP-2); pass start=None")
        return None

    def reset(self, targets: np.ndarray, *, start: np.ndarray | None = None) -> PotentialField:
        """Start the field at the harmonic solution for ``targets`` (``dV/dt = 0``)."""
        self._targets = self._check_targets(targets)
        self._start = self._check_start(start)
        self.time = 0.0
        self._last_dt = 0.0
        self._reset()
        return self

    def step(self, dt: float, targets: np.ndarray) -> PotentialField:
        """Advance the field by ``dt`` seconds with the targets at their new positions."""
        if self._targets is None:
            raise RuntimeError("call reset(targets) before step()")
        dt = positive("dt", dt)
        targets = self._check_targets(targets)
        self._check_step(dt)  # a refused step leaves the field as it was
        self._targets = targets
        self._step(dt)
        self.time += dt
        self._last_dt = dt
        return self

    def _step_trusted(self, dt: float, targets: np.ndarray) -> None:
        """:meth:`step` for a ``dt > 0`` and ``targets`` known to be free points, a float
        ``(k >= 1, 2)`` array (positions from the simulator): the same step, without
        checking them again."""
        self._check_step(dt)
        self._targets = targets
        self._step(dt)
        self.time += dt
        self._last_dt = dt

    def _reset_trusted(self, targets: np.ndarray, start: np.ndarray | None = None) -> None:
        """:meth:`reset` for ``targets`` known to be free points, a float ``(k >= 1, 2)``
        array (positions from the simulator); ``start`` is checked as by :meth:`reset`."""
        self._targets = targets
        self._start = self._check_start(start)
        self.time = 0.0
        self._last_dt = 0.0
        self._reset()

    def _check_step(self, dt: float) -> None:  # noqa: B027 - an optional hook
        """Subclass hook: raise ValueError before anything changes if ``dt`` cannot be taken."""

    @abstractmethod
    def _reset(self) -> None: ...

    @abstractmethod
    def _step(self, dt: float) -> None: ...

    @abstractmethod
    def _u_at(self, flat: np.ndarray, previous: bool = False) -> np.ndarray:
        """``U`` at row-major grid cells ``flat`` (0 on blocked and pinned cells)."""

    @abstractmethod
    def _u_grid(self) -> np.ndarray:
        """``U`` on the whole grid, shape ``(ny, nx)``."""

    # ---------------------------------------------------------------- targets

    @property
    def targets(self) -> np.ndarray:
        """Current target disc centres ``(k, 2)``."""
        if self._targets is None:
            raise RuntimeError("call reset(targets) first")
        return self._targets

    def _sink(self, eligible: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return disc_weights(self.workspace, self.targets, self.target_radius, eligible)

    # ---------------------------------------------------------------- queries

    @property
    def u(self) -> np.ndarray:
        """``U = C - V`` on the grid (float64, 0 on Gamma): the precise form of the field."""
        out = self._u_grid()
        out.setflags(write=False)
        return out

    @property
    def potential(self) -> np.ndarray:
        """``V`` on the grid, float64, ``[iy, ix]``; ``C`` on blocked cells."""
        v = self.C - self._u_grid()
        v[self.workspace.occupancy] = self.C
        return v

    def _sample(self, points: np.ndarray, previous: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """``U`` and ``grad U`` at points: bilinear interpolation of cell-centred values and
        central-difference gradients (ghost cells: 0 behind a Dirichlet wall, a mirror
        behind a Neumann wall). Corners in blocked cells are left out of the interpolation.
        """
        p = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
        flat, wgt = _stencil(p, self._sampling)
        vals = self._u_at(flat.ravel(), previous).reshape(flat.shape)
        return _combine(vals, flat, wgt, self._sampling)

    def value(self, points: np.ndarray) -> np.ndarray:
        """``V`` at continuous points ``(..., 2)`` (bilinear over free cell centres)."""
        shape = np.shape(points)[:-1]
        u, _ = self._sample(points)
        return (self.C - u).reshape(shape)

    def gradient(self, points: np.ndarray) -> np.ndarray:
        """``grad V`` at continuous points, shape ``(..., 2)``, in potential units per metre."""
        shape = np.shape(points)
        _, g = self._sample(points)
        return (-g).reshape(shape)

    def time_derivative(self, points: np.ndarray) -> np.ndarray:
        """The partial ``dV/dt`` at fixed points over the last step (eq. 15 at fixed ``x``).

        ``(V(x, t) - V(x, t - dt)) / dt`` from the field's own time levels, evaluated at the
        *same* point ``x`` at both times: the partial derivative that eq. 12 needs, not the
        total derivative along a moving agent's path. Zero before the first step.
        """
        shape = np.shape(points)[:-1]
        if self._last_dt == 0.0:
            return np.zeros(shape)
        return self.probe(np.reshape(points, (-1, 2))).time_derivative.reshape(shape)

    def probe(self, points: np.ndarray, *, time_derivative: bool = True) -> FieldSample:
        """Everything a controller reads at points ``(n, 2)``, from two samplings.

        ``value`` ``(n,)``, ``gradient`` ``(n, 2)``, the partial ``time_derivative``
        ``(n,)`` and its gradient ``(n, 2)`` over the last step (zeros before the first).
        With ``time_derivative=False`` only the present is sampled and the last two are
        zeros (for controllers that read ``V`` and ``grad V`` alone).
        """
        p = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
        flat, wgt = _stencil(p, self._sampling)  # the same cells at both times
        cells = flat.ravel()
        now = self._u_at(cells).reshape(flat.shape)
        last_dt = self._last_dt if time_derivative else 0.0
        before = now if last_dt == 0.0 else self._u_at(cells, True).reshape(flat.shape)
        parts = _probe_combine(now, before, flat, wgt, self._sampling, last_dt, self.C)
        return FieldSample(*parts[:4])

    def reachable(self, points: np.ndarray) -> np.ndarray:
        """True where a point lies in the free component of a target (a path exists).

        The paper's harmonic planner reports an unsolvable problem; this is that report.
        For BVP-2 the pursuer's start must share the component too.
        """
        ws = self.workspace
        p = ws._as_points(points)
        out = np.empty(p.shape[:-1], dtype=bool)
        start = _NO_POINT if self._start is None else self._start.reshape(1, 2)
        regions.reachable(
            np.ascontiguousarray(p).reshape(-1, 2), self.targets, start,
            regions.free_space(ws), out.reshape(-1),
        )  # fmt: skip
        return out if out.ndim else out[()]  # one point: a numpy bool, as a reduction gives
