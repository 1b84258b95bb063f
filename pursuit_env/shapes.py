"""Obstacle shapes in metres, and their conservative rasterisation onto a grid.

A shape answers two questions: which points it contains (:meth:`contains`, the geometric
test that ``Workspace.is_free`` builds on) and which cells of a grid it touches
(:meth:`cell_mask`, conservative: a cell is blocked when any part of its interior touches
the shape). :class:`pursuit_env.workspace.Workspace` ORs the masks into its occupancy grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._validate import positive

__all__ = ["Circle", "Polygon", "Rectangle", "Shape"]


@dataclass(frozen=True)
class Rectangle:
    """Axis-aligned rectangle ``[x0, x1] x [y0, y1]`` in metres."""

    x0: float
    y0: float
    x1: float
    y1: float

    def __post_init__(self) -> None:
        vals = (self.x0, self.y0, self.x1, self.y1)
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"Rectangle corners must be finite, got {vals}")
        if not (self.x1 > self.x0 and self.y1 > self.y0):
            raise ValueError(f"Rectangle needs x1 > x0 and y1 > y0, got {vals}")

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Points strictly inside the rectangle (shape ``(N,)`` bool)."""
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        return (p[:, 0] > self.x0) & (p[:, 0] < self.x1) & (p[:, 1] > self.y0) & (p[:, 1] < self.y1)

    def cell_mask(self, xe: np.ndarray, ye: np.ndarray) -> np.ndarray:
        """Cells whose open square meets the open rectangle (grid edges ``xe``, ``ye``)."""
        cx = (xe[1:] > self.x0) & (xe[:-1] < self.x1)
        cy = (ye[1:] > self.y0) & (ye[:-1] < self.y1)
        return cy[:, None] & cx[None, :]


@dataclass(frozen=True)
class Circle:
    """Disc of radius ``r`` centred at ``(cx, cy)`` in metres."""

    cx: float
    cy: float
    r: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.cx) and math.isfinite(self.cy)):
            raise ValueError(f"Circle centre must be finite, got {(self.cx, self.cy)}")
        positive("Circle radius", self.r)

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Points strictly inside the disc (shape ``(N,)`` bool)."""
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        return (p[:, 0] - self.cx) ** 2 + (p[:, 1] - self.cy) ** 2 < self.r**2

    def cell_mask(self, xe: np.ndarray, ye: np.ndarray) -> np.ndarray:
        """Cells whose square comes nearer than ``r`` to the centre."""
        # Distance from the centre to each cell square, per axis.
        dx = np.maximum(np.maximum(xe[:-1] - self.cx, self.cx - xe[1:]), 0.0)
        dy = np.maximum(np.maximum(ye[:-1] - self.cy, self.cy - ye[1:]), 0.0)
        return dy[:, None] ** 2 + dx[None, :] ** 2 < self.r**2


@dataclass(frozen=True)
class Polygon:
    """Simple polygon given by its vertices ``((x, y), ...)`` in metres (either winding)."""

    vertices: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=float)
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
            raise ValueError(f"Polygon needs at least 3 (x, y) vertices, got shape {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError("Polygon vertices must be finite")
        object.__setattr__(self, "vertices", tuple(map(tuple, v.tolist())))

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Points inside the polygon by the even-odd rule (shape ``(N,)`` bool)."""
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        v = np.asarray(self.vertices)
        x, y = p[:, 0:1], p[:, 1:2]
        x0, y0 = v[:, 0][None, :], v[:, 1][None, :]
        x1, y1 = np.roll(v[:, 0], -1)[None, :], np.roll(v[:, 1], -1)[None, :]
        straddle = (y0 > y) != (y1 > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
        return np.count_nonzero(straddle & (x < xc), axis=1) % 2 == 1

    def cell_mask(self, xe: np.ndarray, ye: np.ndarray) -> np.ndarray:
        """Cells that contain part of the polygon: centre inside, or an edge crossing."""
        h_x, h_y = xe[1] - xe[0], ye[1] - ye[0]
        xc, yc = 0.5 * (xe[:-1] + xe[1:]), 0.5 * (ye[:-1] + ye[1:])
        gx, gy = np.meshgrid(xc, yc)
        mask = self.contains(np.column_stack([gx.ravel(), gy.ravel()])).reshape(gx.shape)
        v = np.asarray(self.vertices)
        for a, b in zip(v, np.roll(v, -1, axis=0), strict=True):
            # Cells met by the segment a-b: Liang-Barsky against every candidate cell.
            ix0 = max(int(np.floor(min(a[0], b[0]) / h_x)) - 1, 0)
            ix1 = min(int(np.floor(max(a[0], b[0]) / h_x)) + 2, len(xc))
            iy0 = max(int(np.floor(min(a[1], b[1]) / h_y)) - 1, 0)
            iy1 = min(int(np.floor(max(a[1], b[1]) / h_y)) + 2, len(yc))
            if ix0 >= ix1 or iy0 >= iy1:
                continue
            lo_x, hi_x = xe[ix0:ix1][None, :], xe[ix0 + 1 : ix1 + 1][None, :]
            lo_y, hi_y = ye[iy0:iy1][:, None], ye[iy0 + 1 : iy1 + 1][:, None]
            t0 = np.zeros((iy1 - iy0, ix1 - ix0))
            t1 = np.ones_like(t0)
            for d, lo, hi, s in ((b[0] - a[0], lo_x, hi_x, a[0]), (b[1] - a[1], lo_y, hi_y, a[1])):
                if d == 0.0:
                    inside = (s > lo) & (s < hi)
                    t1 = np.where(inside, t1, -1.0)
                else:
                    ta, tb = (lo - s) / d, (hi - s) / d
                    t0 = np.maximum(t0, np.minimum(ta, tb))
                    t1 = np.minimum(t1, np.maximum(ta, tb))
            mask[iy0:iy1, ix0:ix1] |= t0 < t1
        return mask


Shape = Rectangle | Circle | Polygon
