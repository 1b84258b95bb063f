"""A map with a rectangular region for eigenmode tests and a pocket for the target."""

from __future__ import annotations

import numpy as np

from pursuit_env.workspace import Workspace

H = 0.25
M, K = 23, 15  # free cells of the mode region along x and y


def mode_setup(field_cls, **kwargs):
    """A field whose target sits in a separate pocket, and the (1, 1) mode of the region.

    Returns the field (reset), the mode on the grid, the region mask, and the number of
    free cells across the region along x and y.
    """
    ny, nx = K + 2, M + 6
    blocked = np.zeros((ny, nx), dtype=bool)
    blocked[:, M + 1] = True  # separator: the region is cells 1..M, the pocket beyond
    ws = Workspace.from_array(blocked, cell_size=H)
    target = [(M + 3.5) * H, (K // 2 + 0.5) * H]
    f = field_cls(ws, target_radius=0.5 * H + 1e-9, **kwargs).reset(target)
    region = np.zeros((ny, nx), dtype=bool)
    region[1 : K + 1, 1 : M + 1] = True
    i = np.arange(nx)
    j = np.arange(ny)
    mode = np.outer(np.sin(np.pi * j / (K + 1)), np.sin(np.pi * i / (M + 1)))
    mode = np.where(region, mode, 0.0)
    u = f.u.copy()
    assert np.all(u[region] == 0.0)  # no source in the region
    u[region] = mode[region]
    f.set_state(u)
    return f, mode, region


def mode_eigenvalue() -> float:
    """Eigenvalue of the (1, 1) mode for the grid operator A (grid units)."""
    return 4 * np.sin(np.pi / (2 * (M + 1))) ** 2 + 4 * np.sin(np.pi / (2 * (K + 1))) ** 2


def continuum_eigenvalue() -> float:
    """-lap eigenvalue of the (1, 1) mode of the rectangle with walls at the wall-cell centres."""
    return np.pi**2 * (1 / ((M + 1) * H) ** 2 + 1 / ((K + 1) * H) ** 2)
