"""Named workspace presets and map loaders.

``make_map(name, seed=None, **options)`` builds a :class:`~pursuit_env.workspace.Workspace`.
Presets (sizes in metres; every preset's free space is one connected component):

============  ============  =========  =========================================================
name          size          grid       what it is
============  ============  =========  =========================================================
open          20 x 20       80 x 80    an empty room
corridor      48 x 16       192 x 64   two halls joined by a 24 m long, 4 m wide corridor
                                       (the setting of the paper's Figs. 11-13)
cluttered     32 x 32       128 x 128  seeded random rectangles and discs, free space connected
rooms         32 x 32       128 x 128  four rooms with doorways
maze          32 x 32       128 x 128  a seeded perfect maze with 3 m corridors
spiral        21 x 21       84 x 84    a square spiral of 1 m corridors, ~200 m end to end
serpentine    20 x 21       80 x 84    ten 18 m legs of a 1 m corridor, ~190 m end to end
comb          15 x 6        60 x 24    a 1 m corridor with six 3 m dead-end pockets
============  ============  =========  =========================================================

The last three are the planners' hard cases (long 1 m corridors, dead ends): each is drawn
on a lattice of corridor-wide squares (``lattice_spiral``, ``lattice_serpentine``,
``lattice_comb`` give it with its two ends, ``lattice_point`` their centres in metres) and
scaled to ``cell_size``.

Loaders: ``ascii:<text>`` is not a name; use :func:`from_ascii`, :func:`from_array`,
:func:`from_image` (PNG), or :func:`load` for a ``.npy``/``.png``/``.txt`` file.

Precision note: with Dirichlet walls, ``U = C - V`` decays like ``exp(-pi L / w)`` along a
corridor of length ``L`` and width ``w``; float64 holds it while ``L / w`` stays below about
200. The presets keep their geodesic ``L / w`` far below that (the maze's longest corridor
path is about 40 widths).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .workspace import Circle, Rectangle, Shape, Workspace

__all__ = [
    "PRESETS",
    "comb",
    "from_array",
    "from_ascii",
    "from_image",
    "lattice_comb",
    "lattice_point",
    "lattice_serpentine",
    "lattice_spiral",
    "load",
    "make_map",
    "serpentine",
    "spiral",
]

from_array = Workspace.from_array
from_ascii = Workspace.from_ascii
from_image = Workspace.from_image


def _require_connected(ws: Workspace, what: str) -> Workspace:
    if ws.n_components != 1:
        raise ValueError(
            f"{what}: free space splits into {ws.n_components} components at cell_size "
            f"{ws.cell_size} m (a passage closes when rasterised); use a smaller cell_size"
        )
    return ws


def open_room(*, width: float = 20.0, height: float = 20.0, cell_size: float = 0.25) -> Workspace:
    """An empty rectangular room (only the outer wall)."""
    return Workspace(width, height, cell_size, name="open")


def corridor(
    *,
    length: float = 24.0,
    corridor_width: float = 4.0,
    hall: float = 12.0,
    height: float = 16.0,
    cell_size: float = 0.25,
) -> Workspace:
    """Two halls, each ``hall`` m long, joined by a horizontal corridor through a block.

    The corridor runs along x at mid-height, ``length`` m long and ``corridor_width`` m wide.
    """
    if corridor_width >= height:
        raise ValueError(f"corridor_width {corridor_width} must be less than height {height}")
    width = length + 2 * hall
    y_lo = 0.5 * (height - corridor_width)
    y_hi = y_lo + corridor_width
    shapes = (
        Rectangle(hall, 0.0, hall + length, y_lo),
        Rectangle(hall, y_hi, hall + length, height),
    )
    ws = Workspace(width, height, cell_size, shapes, name="corridor")
    return _require_connected(ws, "corridor")


def cluttered(
    seed: int | None = None,
    *,
    size: float = 32.0,
    cell_size: float = 0.25,
    n_obstacles: int = 18,
    min_size: float = 1.0,
    max_size: float = 4.0,
) -> Workspace:
    """Seeded random clutter: axis-aligned blocks and discs, free space kept connected.

    Shapes are drawn one at a time; a shape that would split free space, or that would
    leave less than half the room free, is dropped and another drawn, so the map holds
    exactly ``n_obstacles`` shapes (or raises if that cannot be reached).
    """
    if n_obstacles < 0:
        raise ValueError(f"n_obstacles must be >= 0, got {n_obstacles}")
    if not 0 < min_size <= max_size:
        raise ValueError(f"need 0 < min_size <= max_size, got {min_size}, {max_size}")
    rng = np.random.default_rng(0 if seed is None else seed)
    shapes: list[Shape] = []
    base = Workspace(size, size, cell_size, name="cluttered")
    occ = base.occupancy.copy()
    xe = ye = np.arange(base.shape[1] + 1) * cell_size
    from scipy import ndimage

    attempts = 0
    while len(shapes) < n_obstacles:
        attempts += 1
        if attempts > 50 * max(n_obstacles, 1):
            raise ValueError(
                f"could not place {n_obstacles} obstacles of size {min_size}-{max_size} m "
                f"in a {size} m room while keeping free space connected"
            )
        w, hgt = rng.uniform(min_size, max_size, size=2)
        x, y = rng.uniform(1.0, size - 1.0, size=2)
        if rng.random() < 0.6:
            s: Shape = Rectangle(x - w / 2, y - hgt / 2, x + w / 2, y + hgt / 2)
        else:
            s = Circle(x, y, w / 2)
        trial = occ | s.cell_mask(xe, ye)
        _, n = ndimage.label(~trial)
        if n != 1 or trial.mean() > 0.5:
            continue
        shapes.append(s)
        occ = trial
    ws = Workspace(size, size, cell_size, tuple(shapes), name="cluttered")
    return _require_connected(ws, "cluttered")


def rooms(
    *, size: float = 32.0, cell_size: float = 0.25, door: float = 3.0, wall: float = 0.5
) -> Workspace:
    """Four rooms separated by a cross of walls, with a doorway in each wall arm."""
    c = size / 2
    hw = wall / 2
    d0 = size / 4 - door / 2
    d1 = size / 4 + door / 2
    shapes = (
        # vertical wall x = c, doorways centred at y = size/4 and 3 size/4
        Rectangle(c - hw, 0.0, c + hw, d0),
        Rectangle(c - hw, d1, c + hw, c + d0),
        Rectangle(c - hw, c + d1, c + hw, size),
        # horizontal wall y = c, doorways centred at x = size/4 and 3 size/4
        Rectangle(0.0, c - hw, d0, c + hw),
        Rectangle(d1, c - hw, c + d0, c + hw),
        Rectangle(c + d1, c - hw, size, c + hw),
    )
    ws = Workspace(size, size, cell_size, shapes, name="rooms")
    return _require_connected(ws, "rooms")


def maze(
    seed: int | None = None,
    *,
    size: float = 32.0,
    cell_size: float = 0.25,
    n_cells: int = 8,
    wall: float = 1.0,
) -> Workspace:
    """A seeded perfect maze (depth-first backtracker) of ``n_cells x n_cells`` rooms.

    Each maze cell is ``size / n_cells`` m wide; its walls are ``wall`` m thick, leaving
    corridors ``size / n_cells - wall`` m wide (3 m by default).
    """
    if n_cells < 2:
        raise ValueError(f"n_cells must be >= 2, got {n_cells}")
    pitch = size / n_cells
    if wall >= pitch:
        raise ValueError(f"wall {wall} m must be thinner than the maze pitch {pitch} m")
    Workspace(size, size, cell_size, name="maze")  # size checks (cell limit) before the search
    rng = np.random.default_rng(0 if seed is None else seed)
    # open_e[i, j]: passage from maze cell (i, j) to (i, j + 1); open_n likewise to (i + 1, j).
    open_e = np.zeros((n_cells, n_cells), dtype=bool)
    open_n = np.zeros((n_cells, n_cells), dtype=bool)
    seen = np.zeros((n_cells, n_cells), dtype=bool)
    stack = [(0, 0)]
    seen[0, 0] = True
    while stack:
        i, j = stack[-1]
        nbrs = [
            (a, b)
            for a, b in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1))
            if 0 <= a < n_cells and 0 <= b < n_cells and not seen[a, b]
        ]
        if not nbrs:
            stack.pop()
            continue
        a, b = nbrs[rng.integers(len(nbrs))]
        if a != i:
            open_n[min(a, i), j] = True
        else:
            open_e[i, min(b, j)] = True
        seen[a, b] = True
        stack.append((a, b))
    hw = wall / 2
    shapes: list[Shape] = []
    for i in range(n_cells):
        for j in range(n_cells):
            x1, y1 = (j + 1) * pitch, (i + 1) * pitch
            if j < n_cells - 1 and not open_e[i, j]:
                shapes.append(Rectangle(x1 - hw, i * pitch, x1 + hw, y1 + hw))
            if i < n_cells - 1 and not open_n[i, j]:
                shapes.append(Rectangle(j * pitch, y1 - hw, x1 + hw, y1 + hw))
    ws = Workspace(size, size, cell_size, tuple(shapes), name="maze")
    return _require_connected(ws, "maze")


# --- long, narrow corridors: the planners' hard cases ---------------------------------------
#
# Each is drawn on a lattice of corridor-wide squares (free or wall), then scaled to
# ``cell_size``: a corridor ``corridor_width`` metres wide is ``corridor_width / cell_size``
# cells. ``lattice_*`` return the lattice and its two ends (row, column), row 0 at the top.


def lattice_spiral(size: int) -> tuple[np.ndarray, tuple[int, int], tuple[int, int]]:
    """A square spiral on a ``size x size`` lattice (odd, >= 5): one corridor from the
    outer corner ``(1, 1)`` to the centre, walls one square thick; about ``size**2 / 2``
    squares long."""
    if not (isinstance(size, int | np.integer) and size >= 5 and size % 2 == 1):
        raise ValueError(f"size must be an odd integer >= 5, got {size!r}")
    blocked = np.ones((size, size), dtype=bool)
    y, x = 1, 1
    blocked[y, x] = False
    lengths = [size - 3] * 3 + [L for L in range(size - 5, 0, -2) for _ in (0, 1)]
    for i, length in enumerate(lengths):
        dy, dx = ((0, 1), (1, 0), (0, -1), (-1, 0))[i % 4]
        for _ in range(length):
            y, x = y + dy, x + dx
            blocked[y, x] = False
    return blocked, (1, 1), (y, x)


def lattice_serpentine(legs: int, leg: int) -> tuple[np.ndarray, tuple[int, int], tuple[int, int]]:
    """``legs`` horizontal corridors of ``leg`` squares (>= 2 each), joined at alternate
    ends: about ``legs * (leg + 1)`` squares from the top left to the far end."""
    if not (isinstance(legs, int | np.integer) and legs >= 2):
        raise ValueError(f"legs must be an integer >= 2, got {legs!r}")
    if not (isinstance(leg, int | np.integer) and leg >= 2):
        raise ValueError(f"leg must be an integer >= 2, got {leg!r}")
    blocked = np.ones((2 * legs + 1, leg + 2), dtype=bool)
    for i in range(legs):
        blocked[2 * i + 1, 1 : leg + 1] = False
        if i < legs - 1:  # the join to the next leg, right then left
            blocked[2 * i + 2, leg if i % 2 == 0 else 1] = False
    end = (2 * legs - 1, leg if legs % 2 == 1 else 1)
    return blocked, (1, 1), end


def lattice_comb(teeth: int, depth: int) -> tuple[np.ndarray, tuple[int, int], tuple[int, int]]:
    """A corridor along the top with ``teeth`` dead-end pockets of ``depth`` squares
    hanging below it, one square wide; the ends are the corridor's left end and the bottom
    of the last pocket (walls on three sides)."""
    if not (isinstance(teeth, int | np.integer) and teeth >= 1):
        raise ValueError(f"teeth must be an integer >= 1, got {teeth!r}")
    if not (isinstance(depth, int | np.integer) and depth >= 1):
        raise ValueError(f"depth must be an integer >= 1, got {depth!r}")
    width = 2 * teeth + 1
    blocked = np.ones((depth + 3, width + 2), dtype=bool)
    blocked[1, 1 : width + 1] = False
    for t in range(teeth):
        blocked[2 : depth + 2, 2 * t + 2] = False
    return blocked, (1, 1), (depth + 1, 2 * teeth)


def _from_lattice(
    blocked: np.ndarray, name: str, corridor_width: float, cell_size: float
) -> Workspace:
    k = corridor_width / cell_size
    if not (np.isfinite(k) and k >= 1 and abs(k - round(k)) < 1e-9):
        raise ValueError(
            f"corridor_width / cell_size = {corridor_width} / {cell_size} must be a whole "
            f"number of cells >= 1"
        )
    k = int(round(k))
    grid = np.kron(blocked, np.ones((k, k), dtype=bool))[::-1]  # row 0 at y = 0
    return _require_connected(Workspace.from_array(grid, cell_size, name=name), name)


def spiral(*, size: int = 21, corridor_width: float = 1.0, cell_size: float = 0.25) -> Workspace:
    """A square spiral corridor (:func:`lattice_spiral`): ``size * corridor_width`` m wide,
    about ``size**2 / 2`` corridor widths of geodesic from its outer corner to its centre."""
    return _from_lattice(lattice_spiral(size)[0], "spiral", corridor_width, cell_size)


def serpentine(
    *, legs: int = 10, leg: int = 18, corridor_width: float = 1.0, cell_size: float = 0.25
) -> Workspace:
    """A serpentine corridor (:func:`lattice_serpentine`) of ``legs`` legs ``leg`` corridor
    widths long."""
    return _from_lattice(lattice_serpentine(legs, leg)[0], "serpentine", corridor_width, cell_size)


def comb(
    *, teeth: int = 6, depth: int = 3, corridor_width: float = 1.0, cell_size: float = 0.25
) -> Workspace:
    """A corridor with dead-end pockets (:func:`lattice_comb`)."""
    return _from_lattice(lattice_comb(teeth, depth)[0], "comb", corridor_width, cell_size)


def lattice_point(
    ws: Workspace, square: tuple[int, int], corridor_width: float = 1.0
) -> tuple[float, float]:
    """The centre in metres of the lattice square ``(row, column)`` (row 0 at the top) of a
    corridor map built with ``corridor_width``."""
    rows = ws.height / corridor_width
    return ((square[1] + 0.5) * corridor_width, (rows - square[0] - 0.5) * corridor_width)


PRESETS: dict[str, Callable[..., Workspace]] = {
    "open": open_room,
    "corridor": corridor,
    "cluttered": cluttered,
    "rooms": rooms,
    "maze": maze,
    "spiral": spiral,
    "serpentine": serpentine,
    "comb": comb,
}
_SEEDED = {"cluttered", "maze"}


def make_map(name: str, seed: int | None = None, **options: float) -> Workspace:
    """Build a preset workspace by name.

    Parameters
    ----------
    name : {"open", "corridor", "cluttered", "rooms", "maze", "spiral", "serpentine", "comb"}
        The preset.
    seed : int, optional
        Seed of the random layout (``cluttered`` and ``maze``; the default is seed 0).
        Other presets are deterministic and reject a seed.
    **options
        The preset's keyword options (see each builder), e.g. ``cell_size``.

    Raises
    ------
    ValueError
        An unknown name, or a bad option value.
    TypeError
        An option the preset does not take.
    """
    if name not in PRESETS:
        raise ValueError(f"unknown map {name!r}; allowed: {sorted(PRESETS)}")
    builder = PRESETS[name]
    allowed = [p for p in inspect.signature(builder).parameters if p != "seed"]
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise TypeError(f"map {name!r} got unknown option(s) {unknown}; allowed: {allowed}")
    if name in _SEEDED:
        return builder(seed, **options)
    if seed is not None:
        raise ValueError(f"map {name!r} is deterministic and takes no seed (got seed={seed})")
    return builder(**options)


def load(path: str | Path, cell_size: float = 1.0) -> Workspace:
    """Load a map file: ``.npy`` (bool array, row 0 at y = 0), ``.png`` or ASCII ``.txt``.

    One array element, pixel or character is one cell of ``cell_size`` metres, so the
    file fixes the grid; ``cell_size`` only sets its size in metres. ``.txt`` files are
    read as UTF-8 (a byte-order mark at the start is ignored); see
    :meth:`Workspace.from_ascii` for blank lines and :meth:`Workspace.from_image` for
    bit depths and transparency.

    Raises
    ------
    ValueError
        An unknown suffix, a ``.txt`` file that is not UTF-8 text, or a map the loaders
        refuse (empty, smaller than 3 x 3 or larger than ``MAX_CELLS`` cells, bad content).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".npy":
        return from_array(np.load(path), cell_size, name=path.stem)
    if suffix == ".png":
        return from_image(str(path), cell_size, name=path.stem)
    if suffix == ".txt":
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError as exc:
            raise ValueError(
                f"ASCII map file {str(path)!r} is not UTF-8 text ({exc.reason} at byte "
                f"{exc.start}); allowed: '#', '.' and line breaks, saved as UTF-8 or ASCII"
            ) from None
        return from_ascii(text, cell_size, name=path.stem)
    raise ValueError(f"unknown map file type {suffix!r}; allowed: .npy, .png, .txt")
