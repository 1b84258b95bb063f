"""The cluttered workspace: a W x H rectangle in metres, static obstacles, and its grid.

The paper's admissible set Omega is the rectangle minus the obstacles O; Gamma is the
boundary of O together with the outer wall. This module rasterises the obstacle shapes
*conservatively* onto an occupancy grid: a cell is blocked when any part of its interior
touches an obstacle, and the outer ring of cells is the wall. The free cells of that grid
are the workspace every other module works in: agents move inside them, the PDE fields
live on them, and :meth:`Workspace.is_free` is the point-wise test of membership. Because
the rasterisation is conservative, a point of a free cell is also geometrically clear of
every obstacle shape.

Axes: ``occupancy[iy, ix]``, row = y and column = x, origin at the bottom-left. Cell
``(iy, ix)`` covers ``[ix h, (ix + 1) h) x [iy h, (iy + 1) h)`` with ``h = cell_size``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from scipy import ndimage

from ._validate import MAX_CELLS, finite, positive
from .loaders import ascii_rows, check_grid_shape, grey_levels
from .motion import clip_moves
from .regions import all_free, components_of, free_space
from .shapes import Circle, Polygon, Rectangle, Shape

__all__ = [
    "Circle",
    "MAX_CELLS",
    "Polygon",
    "Rectangle",
    "Shape",
    "Workspace",
]

# Clipped motion stops this fraction of a cell short of a blocked face, so that a
# clipped point is never on the face itself (where floor() would put it inside).
WALL_MARGIN = 1e-6


def _convex_hull(points: np.ndarray) -> np.ndarray:
    """Vertices of the convex hull of integer points ``(n, 2)``, counter-clockwise.

    Andrew's monotone chain on Python integers, so the orientation tests are exact;
    collinear points are dropped.
    """
    pts = sorted(set(map(tuple, np.asarray(points, dtype=np.int64).tolist())))
    if len(pts) < 3:
        return np.array(pts, dtype=np.int64).reshape(-1, 2)

    def chain(seq: list[tuple[int, int]]) -> list[tuple[int, int]]:
        out: list[tuple[int, int]] = []
        for q in seq:
            while len(out) >= 2:
                (ax, ay), (bx, by) = out[-2], out[-1]
                if (bx - ax) * (q[1] - ay) - (by - ay) * (q[0] - ax) > 0:
                    break
                out.pop()
            out.append(q)
        return out

    lower, upper = chain(pts), chain(pts[::-1])
    return np.array(lower[:-1] + upper[:-1], dtype=np.int64)


# ------------------------------------------------------------------------ workspace


@dataclass(frozen=True, eq=False)
class Workspace:
    """A rectangle ``width x height`` (metres) with static obstacles, on a grid.

    Parameters
    ----------
    width, height : float
        Size of the rectangle in metres; each must be a whole number of cells.
    cell_size : float
        Grid spacing ``h`` in metres.
    obstacles : sequence of Rectangle, Circle or Polygon
        Static clutter, rasterised conservatively (a cell touched by a shape is blocked).
    blocked : (ny, nx) bool array, optional
        Extra blocked cells (for maps given as pictures); OR-ed with the shapes.
    name : str
        A label for plots and error messages.

    Attributes
    ----------
    occupancy : (ny, nx) bool ndarray, read-only
        True = blocked. Indexed ``[iy, ix]``; the outer ring of cells is the wall.
    """

    width: float
    height: float
    cell_size: float
    obstacles: tuple[Shape, ...] = ()
    blocked: np.ndarray | None = field(default=None, repr=False)
    name: str = "workspace"
    occupancy: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        h = positive("cell_size", self.cell_size)
        w = positive("width", self.width)
        ht = positive("height", self.height)
        nx, ny = round(w / h), round(ht / h)
        for label, length, n in (("width", w, nx), ("height", ht, ny)):
            if abs(n * h - length) > 1e-9 * max(length, 1.0):
                raise ValueError(
                    f"{label} {length} m is not a whole number of cells of size {h} m "
                    f"({length / h:.6g} cells); choose sizes that divide evenly"
                )
        if nx < 3 or ny < 3:
            raise ValueError(
                f"grid of {ny} x {nx} cells is too small: need at least 3 x 3 (the outer "
                f"ring is wall); use a smaller cell_size than {h}"
            )
        if nx * ny > MAX_CELLS:
            raise ValueError(
                f"grid of {ny} x {nx} = {nx * ny:,} cells exceeds the limit of {MAX_CELLS:,} "
                f"cells; use a larger cell_size than {h}"
            )
        obstacles = tuple(self.obstacles)
        for s in obstacles:
            if not isinstance(s, Rectangle | Circle | Polygon):
                raise TypeError(f"obstacles must be Rectangle, Circle or Polygon, got {s!r}")
        occ = np.zeros((ny, nx), dtype=bool)
        occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
        xe, ye = np.arange(nx + 1) * h, np.arange(ny + 1) * h
        for s in obstacles:
            occ |= s.cell_mask(xe, ye)
        if self.blocked is not None:
            extra = np.asarray(self.blocked)
            if extra.shape != (ny, nx):
                raise ValueError(f"blocked has shape {extra.shape}, expected {(ny, nx)}")
            occ |= extra.astype(bool)
        if occ.all():
            raise ValueError(f"workspace {self.name!r} has no free cell")
        occ.setflags(write=False)
        object.__setattr__(self, "obstacles", obstacles)
        object.__setattr__(self, "occupancy", occ)

    # ---------------------------------------------------------------- constructors

    @classmethod
    def from_array(
        cls, blocked: np.ndarray, cell_size: float = 1.0, name: str = "array"
    ) -> Workspace:
        """A workspace from a bool/0-1 array ``[iy, ix]`` (row 0 is y = 0, the bottom).

        One element is one cell of ``cell_size`` metres; the outer ring of cells is always
        wall, whatever the array says there.

        Raises
        ------
        ValueError
            If the array is not 2-D, is empty, is smaller than 3 x 3 or larger than
            :data:`MAX_CELLS` elements (``cell_size`` does not change its grid: the message
            says to resize the array), or holds values other than 0/1.
        """
        arr = np.asarray(blocked)
        if arr.ndim != 2:
            raise ValueError(f"blocked array must be 2-D, got shape {arr.shape}")
        check_grid_shape(arr.shape, "blocked array", "each element")
        if arr.dtype != bool and not np.isin(arr, (0, 1)).all():
            raise ValueError("blocked array must be bool or hold only 0 and 1")
        ny, nx = arr.shape
        return cls(nx * cell_size, ny * cell_size, cell_size, blocked=arr.astype(bool), name=name)

    @classmethod
    def from_ascii(cls, text: str, cell_size: float = 1.0, name: str = "ascii") -> Workspace:
        """A workspace from ASCII art: ``#`` blocked, ``.`` free, the top line at the top.

        One character is one cell of ``cell_size`` metres. Each line is stripped of the
        white space around it (so the map may be indented). Blank lines before the first
        row and after the last are ignored; a blank line between rows is an error (it
        would drop a row of the map). A byte-order mark (U+FEFF) at the very start, as
        some editors write at the head of UTF-8 files, is ignored; anywhere else it is a
        bad character.

        Raises
        ------
        ValueError
            If the text is empty, a blank line splits the rows, a character is not ``#``
            or ``.``, rows differ in length (each naming the line), or the map is smaller
            than 3 x 3 or larger than :data:`MAX_CELLS` characters.
        """
        return cls.from_array(ascii_rows(text)[::-1], cell_size, name)

    @classmethod
    def from_image(
        cls, path: str, cell_size: float = 1.0, threshold: float = 0.5, name: str | None = None
    ) -> Workspace:
        """A workspace from a picture: dark pixels (< ``threshold`` of white) are blocked.

        One pixel is one cell of ``cell_size`` metres; the top row of the picture is the
        top of the map. Needs Pillow (``pip install pursuit-env[viz]``).

        Grey levels are fractions of the picture's own white, whatever its bit depth:
        1-, 2-, 4-, 8- and 16-bit greyscale, palette, RGB and RGBA pictures with the same
        grey fractions give the same map (16-bit colour PNGs are read by Pillow at 8 bits
        per channel). Colour is turned into grey by Pillow's ``convert("L")`` (ITU-R 601-2
        luma). Transparency is ignored: a pixel counts by its colour, whatever its alpha.

        Parameters
        ----------
        path : str
            The picture file (any format Pillow opens; :func:`pursuit_env.maps.load`
            takes ``.png``).
        cell_size : float
            Metres per pixel.
        threshold : float
            Pixels darker than this fraction of white are blocked, in ``(0, 1]``.
        name : str, optional
            Label of the map (default: the path).

        Raises
        ------
        ValueError
            For a threshold outside ``(0, 1]``, a picture of a mode without a defined
            white level (32-bit integer or float pixels), or a picture smaller than 3 x 3
            or larger than :data:`MAX_CELLS` pixels.
        """
        t = finite("threshold", threshold)
        if not 0.0 < t <= 1.0:
            raise ValueError(f"threshold must be in (0, 1], a fraction of white, got {threshold!r}")
        try:
            from PIL import Image
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError(
                "reading PNG maps needs Pillow: pip install 'pursuit-env[viz]'"
            ) from exc
        with Image.open(path) as im:
            width, height = im.size
            check_grid_shape((height, width), "picture", "each pixel")
            grey = grey_levels(im)
        return cls.from_array(grey[::-1] < t, cell_size, name or str(path))

    # ---------------------------------------------------------------- geometry

    @property
    def shape(self) -> tuple[int, int]:
        """Grid shape ``(ny, nx)``."""
        return self.occupancy.shape

    @cached_property
    def free(self) -> np.ndarray:
        """``~occupancy``, read-only."""
        out = ~self.occupancy
        out.setflags(write=False)
        return out

    @cached_property
    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """1-D arrays of the x and y coordinates of the cell centres."""
        ny, nx = self.shape
        h = self.cell_size
        return (np.arange(nx) + 0.5) * h, (np.arange(ny) + 0.5) * h

    def _as_points(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, dtype=float)
        if p.shape[-1:] != (2,):
            raise ValueError(
                f"points must have a last axis of length 2 (x, y), got shape {p.shape}"
            )
        return p

    def cell_of(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Grid cell of each point: the tuple ``(iy, ix)``, usable as ``occupancy[idx]``.

        Points outside the rectangle map to the nearest border (wall) cell, non-finite
        coordinates to the first (wall) row or column.
        """
        p = self._as_points(points)
        ny, nx = self.shape
        # Non-finite coordinates go to the border (wall) cell, as points outside do; a NaN
        # cast to an integer would be an arbitrary, platform-dependent index.
        x = np.where(np.isfinite(p[..., 0]), p[..., 0], -1.0)
        y = np.where(np.isfinite(p[..., 1]), p[..., 1], -1.0)
        ix = np.clip(np.floor(x / self.cell_size), 0, nx - 1).astype(np.intp)
        iy = np.clip(np.floor(y / self.cell_size), 0, ny - 1).astype(np.intp)
        return iy, ix

    def is_free(self, points: np.ndarray) -> np.ndarray:
        """True where a point lies in free space (inside the rectangle, in a free cell).

        Vectorised over any leading shape; non-finite points are not free.
        """
        return self.component_of(points) > 0

    def clip_motion(self, start: np.ndarray, displacement: np.ndarray) -> np.ndarray:
        """End points of moves ``start -> start + displacement`` that never enter clutter.

        A move is split into sub-moves shorter than half a cell per axis; each sub-move
        goes along x, then along y, and an axis step that would enter a blocked cell stops
        just short of the blocked face. The blocked component is dropped and the other kept,
        so agents slide along walls. Diagonal gaps between corner-touching blocked cells are
        closed (free space is 4-connected, as in the fields' 5-point stencil).

        Parameters
        ----------
        start : (..., 2) array
            Free start points.
        displacement : (..., 2) array
            Desired displacement in metres, finite.
        """
        p = self._as_points(start).copy().reshape(-1, 2)
        d = self._as_points(displacement).reshape(-1, 2)
        if d.shape != p.shape:
            raise ValueError(f"start {p.shape} and displacement {d.shape} differ in shape")
        if not np.isfinite(d).all():
            raise ValueError("displacement must be finite")
        if not self.is_free(p).all():
            raise ValueError("clip_motion needs start points in free space")
        h = self.cell_size
        clip_moves(p[None], np.ascontiguousarray(d)[None], self.occupancy, h, WALL_MARGIN * h)
        return p.reshape(np.shape(start))

    # ---------------------------------------------------------------- topology

    @cached_property
    def components(self) -> np.ndarray:
        """Labels of the 4-connected components of free space (0 = blocked), read-only."""
        labels, _ = ndimage.label(self.free)
        labels.setflags(write=False)
        return labels

    @cached_property
    def n_components(self) -> int:
        """Number of connected components of free space."""
        return int(self.components.max())

    def component_of(self, points: np.ndarray) -> np.ndarray:
        """Free-space component label of each point (0 where the point is not free)."""
        p = self._as_points(points)
        flat = np.ascontiguousarray(p, dtype=float).reshape(-1, 2)
        out = np.empty(flat.shape[0], dtype=self.components.dtype)
        components_of(flat, free_space(self), out)
        return out.reshape(p.shape[:-1])

    @cached_property
    def _tables(self) -> dict[Any, Any]:
        """Per-component tables (free cells, bounds, hull), each computed once, read-only."""
        return {}

    def _label(self, component: int) -> int:
        """``component`` as an int, or a ValueError unless it labels a free component."""
        if component < 1:
            raise ValueError(
                f"component labels start at 1 (0 marks blocked cells), got {component}"
            )
        if not float(component).is_integer() or component > self.n_components:
            raise ValueError(
                f"no free cell in component {component}; the free components are "
                f"1 to {self.n_components}"
            )
        return int(component)

    def _free_cells(self, component: int | None) -> np.ndarray:
        """Flat indices ``iy * nx + ix`` of the free cells (of one component), ascending.

        Computed once per component and kept (int32, read-only): draws from the same
        component do not rescan the grid.
        """
        if component is not None:
            component = self._label(component)
        key = ("cells", component)
        cells = self._tables.get(key)
        if cells is None:
            mask = self.free if component is None else self.components == component
            cells = np.flatnonzero(mask).astype(np.int32)
            cells.setflags(write=False)
            cells = self._tables.setdefault(key, cells)
        return cells

    def random_free_points(
        self, rng: np.random.Generator, n: int, component: int | None = None
    ) -> np.ndarray:
        """``n`` points drawn uniformly over free cells (of one component if given).

        Each point takes one ``rng.integers`` draw for its cell and two ``rng.uniform``
        draws in ``[0.05, 0.95)`` for its place in the cell (a margin inside it). The free
        cells of each component are listed once per workspace and kept.
        """
        cells = self._free_cells(component)
        pick = rng.integers(0, cells.size, size=n)
        # Stay a margin inside the chosen cell, so the point is unambiguously in it.
        u = rng.uniform(0.05, 0.95, size=(n, 2))
        iy, ix = np.divmod(cells[pick], self.shape[1])
        return np.column_stack([(ix + u[:, 0]), (iy + u[:, 1])]) * self.cell_size

    def component_bounds(self, component: int) -> tuple[float, float, float, float]:
        """Bounding box ``(x0, y0, x1, y1)`` in metres of a free component's cell squares.

        Computed once per component. No two points of the component are farther apart in
        x than ``x1 - x0`` or in y than ``y1 - y0``, and some are that far apart.
        """
        key = ("bounds", self._label(component))
        out = self._tables.get(key)
        if out is None:
            cells = self._free_cells(component)
            nx, h = self.shape[1], self.cell_size
            ix = cells % nx
            iy0, iy1 = int(cells[0]) // nx, int(cells[-1]) // nx  # cells ascend by row
            out = (int(ix.min()) * h, iy0 * h, (int(ix.max()) + 1) * h, (iy1 + 1) * h)
            out = self._tables.setdefault(key, out)
        return out

    def component_hull(self, component: int) -> np.ndarray:
        """Vertices ``(k, 2)`` in metres of the convex hull of a free component's cells.

        The hull of the union of the component's closed cell squares, counter-clockwise,
        computed once per component, read-only. Every point of the component lies in it,
        so the farthest point of the component from any point ``p`` is at most
        ``max |vertex - p|`` away.
        """
        key = ("hull", self._label(component))
        hull = self._tables.get(key)
        if hull is None:
            cells = self._free_cells(component)
            iy, ix = np.divmod(cells.astype(np.int64), self.shape[1])
            # Only the leftmost and rightmost cell of each row can be on the hull.
            starts = np.flatnonzero(np.r_[True, iy[1:] != iy[:-1]])
            ends = np.r_[starts[1:], iy.size] - 1
            rows, left, right = iy[starts], ix[starts], ix[ends] + 1
            corners = np.concatenate(
                [
                    np.column_stack([left, rows]),
                    np.column_stack([left, rows + 1]),
                    np.column_stack([right, rows]),
                    np.column_stack([right, rows + 1]),
                ]
            )
            hull = _convex_hull(corners) * self.cell_size
            hull.setflags(write=False)
            hull = self._tables.setdefault(key, hull)
        return hull

    def component_diameter(self, component: int) -> float:
        """Largest distance in metres between two points of a free component's cells.

        The diameter of the hull of its closed cell squares (vertex to vertex), computed
        once per component. Points drawn by :meth:`random_free_points` keep a margin inside
        their cells, so they are always closer together than this.
        """
        key = ("diameter", self._label(component))
        d = self._tables.get(key)
        if d is None:
            v = self.component_hull(component)
            d = 0.0
            for k in range(0, len(v), 1024):  # pairwise, in blocks (hulls are small)
                diff = v[k : k + 1024, None, :] - v[None, :, :]
                d = max(d, float(np.sqrt((diff**2).sum(axis=-1)).max()))
            d = self._tables.setdefault(key, d)
        return d

    def check_points(self, name: str, points: Sequence[float] | np.ndarray) -> np.ndarray:
        """Validate points as free positions; return them as a float array ``(..., 2)``.

        Raises
        ------
        ValueError
            Naming ``name`` and the first offending point, when a point is non-finite,
            outside the rectangle or inside clutter.
        """
        p = self._as_points(points)
        flat = np.ascontiguousarray(p).reshape(-1, 2)
        if all_free(flat, self.occupancy, self.cell_size, self.width, self.height):
            return p
        ok = self.is_free(p)
        if not ok.all():
            bad = p.reshape(-1, 2)[~ok.reshape(-1)][0]
            if not np.isfinite(bad).all():
                where = "not finite, so outside the workspace"
            elif not (0 <= bad[0] < self.width and 0 <= bad[1] < self.height):
                where = "outside the workspace"
            else:
                where = "inside clutter"
            raise ValueError(
                f"{name} {tuple(map(float, bad))} is {where}; allowed: free points of the "
                f"{self.width} x {self.height} m workspace {self.name!r}"
            )
        return p

    def __repr__(self) -> str:
        ny, nx = self.shape
        return (
            f"Workspace({self.name!r}, {self.width} x {self.height} m, cell {self.cell_size} m, "
            f"grid {ny} x {nx}, {len(self.obstacles)} shapes, {self.n_components} free components)"
        )
