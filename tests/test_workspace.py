"""Tests of pursuit_env.workspace: axes, conservative rasterisation, motion, topology."""

from __future__ import annotations

import math
import tracemalloc
from functools import cache

import numpy as np
import pytest

from pursuit_env.maps import make_map
from pursuit_env.workspace import MAX_CELLS, Circle, Polygon, Rectangle, Workspace

# ------------------------------------------------------------------------ helpers

# Width 11, height 6 (non-square); interior blocks at (iy=4, ix=2) and (iy=2, ix=7..8).
AXES_ASCII = """
###########
#.#.......#
#.........#
#......##.#
#.........#
###########
"""

# Two rooms (9 x 5) separated by a one-cell wall.
TWO_ROOMS = """
#########
#...#...#
#...#...#
#...#...#
#########
"""

# Two free regions meeting only at the corner point (4, 4): the blocked cells
# (iy=4, ix=4) and (iy=3, ix=3) touch corner to corner (width 10, height 8).
DIAGONAL_GAP = """
##########
#...######
#...######
#...######
####.....#
####.....#
####.....#
##########
"""

# Free cells (iy=2, ix=1) and (iy=1, ix=2) touch only at a corner.
CORNER_TOUCH = """
######
#.####
##...#
######
"""


def ascii_to_pixels(text: str) -> np.ndarray:
    """Grey pixels (top text line = pixel row 0): '#' -> 0 (black), '.' -> 255."""
    lines = [ln.strip() for ln in text.strip("\n").splitlines() if ln.strip()]
    return np.array([[0 if c == "#" else 255 for c in ln] for ln in lines], dtype=np.uint8)


def ring_mask(shape: tuple[int, int]) -> np.ndarray:
    """The outer ring of cells of a grid."""
    m = np.zeros(shape, dtype=bool)
    m[0, :] = m[-1, :] = m[:, 0] = m[:, -1] = True
    return m


def segment_samples(a, b, spacing: float) -> np.ndarray:
    """Points along the segment a-b, no further than ``spacing`` apart."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    n = max(2, int(np.ceil(np.linalg.norm(b - a) / spacing)) + 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    return a + t * (b - a)


def boundary_samples(shape, spacing: float) -> np.ndarray:
    """Points on the boundary of a shape, no further than ``spacing`` apart."""
    if isinstance(shape, Circle):
        n = int(np.ceil(2 * np.pi * shape.r / spacing)) + 2
        t = np.linspace(0.0, 2 * np.pi, n)
        return np.column_stack([shape.cx + shape.r * np.cos(t), shape.cy + shape.r * np.sin(t)])
    if isinstance(shape, Rectangle):
        v = [(shape.x0, shape.y0), (shape.x1, shape.y0), (shape.x1, shape.y1), (shape.x0, shape.y1)]
    else:
        v = list(shape.vertices)
    return np.vstack([segment_samples(v[i], v[(i + 1) % len(v)], spacing) for i in range(len(v))])


def cells_met_by_shape(ws: Workspace, shape, eps: float) -> np.ndarray:
    """Cells that the shape meets, allowing a slack ``eps`` around each cell.

    A cell counts when one of a lattice of interior points is inside the shape, or when
    a boundary sample of the shape lies within ``eps`` of the (closed) cell. With the
    boundary sampled much finer than ``eps``, every cell that the shape really meets is
    found, and touching a cell along its edge is counted too.
    """
    ny, nx = ws.shape
    h = ws.cell_size
    met = np.zeros((ny, nx), dtype=bool)
    k = 6
    offs = (np.arange(k) + 0.5) / k
    iy, ix = np.mgrid[0:ny, 0:nx]
    for ox in offs:
        for oy in offs:
            pts = np.column_stack([(ix.ravel() + ox) * h, (iy.ravel() + oy) * h])
            met |= shape.contains(pts).reshape(ny, nx)
    b = boundary_samples(shape, eps / 4)
    for dx in (-eps, eps):
        for dy in (-eps, eps):
            jx = np.floor((b[:, 0] + dx) / h).astype(int)
            jy = np.floor((b[:, 1] + dy) / h).astype(int)
            ok = (jx >= 0) & (jx < nx) & (jy >= 0) & (jy < ny)
            met[jy[ok], jx[ok]] = True
    return met


def probe_points(ws: Workspace, shape, rng: np.random.Generator) -> np.ndarray:
    """Random points, a lattice through the grid lines, and points hugging the boundary."""
    h = ws.cell_size
    uni = rng.uniform([0.0, 0.0], [ws.width, ws.height], size=(20000, 2))
    gx, gy = np.meshgrid(np.arange(0.0, ws.width, h / 4), np.arange(0.0, ws.height, h / 4))
    lattice = np.column_stack([gx.ravel(), gy.ravel()])
    b = boundary_samples(shape, h / 20)
    near = np.vstack([b + rng.normal(scale=s, size=b.shape) for s in (1e-9, 1e-6, 1e-3, 0.05)])
    return np.vstack([uni, lattice, b, near])


def any_blocked_in_box(ws: Workspace, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """True where the cells of the bounding box of a[i] and b[i] include a blocked cell."""
    ny, nx = ws.shape
    sat = np.zeros((ny + 1, nx + 1), dtype=np.int64)
    sat[1:, 1:] = ws.occupancy.astype(np.int64).cumsum(0).cumsum(1)
    iy0, ix0 = ws.cell_of(np.minimum(a, b))
    iy1, ix1 = ws.cell_of(np.maximum(a, b))
    total = sat[iy1 + 1, ix1 + 1] - sat[iy0, ix1 + 1] - sat[iy1 + 1, ix0] + sat[iy0, ix0]
    return total > 0


@cache
def motion_map(name: str, seed: int | None) -> Workspace:
    """A preset or one of the ASCII maps above, built once."""
    if name == "two_rooms":
        return Workspace.from_ascii(TWO_ROOMS)
    if name == "diagonal_gap":
        return Workspace.from_ascii(DIAGONAL_GAP)
    return make_map(name, seed=seed)


def random_displacements(rng: np.random.Generator, n: int, scale: float) -> np.ndarray:
    """Moves of many lengths: tiny, about a cell, long, and long axis/diagonal wall-bangers."""
    q = n // 4
    dirs = np.array([[1, 0], [-1, 0], [0, 1], [0, -1], [1, 1], [1, -1], [-1, 1], [-1, -1]])
    banger = dirs[rng.integers(0, len(dirs), size=n - 3 * q)] * rng.uniform(
        2.0 * scale, 10.0 * scale, size=(n - 3 * q, 1)
    )
    return np.vstack(
        [
            rng.normal(scale=0.02 * scale, size=(q, 2)),
            rng.normal(scale=0.3 * scale, size=(q, 2)),
            rng.normal(scale=3.0 * scale, size=(q, 2)),
            banger,
        ]
    )


# ------------------------------------------------------------------------ axes


def test_shape_and_axes_on_non_square_workspace():
    """A 12 x 7 m room has 7 rows (y) and 12 columns (x); a block lands at [iy, ix]."""
    ws = Workspace(12.0, 7.0, 1.0, obstacles=(Rectangle(2.2, 4.3, 2.8, 4.7),))
    assert ws.shape == (7, 12)
    assert ws.occupancy.shape == (7, 12)
    xc, yc = ws.cell_centres
    np.testing.assert_allclose(xc, np.arange(12) + 0.5)
    np.testing.assert_allclose(yc, np.arange(7) + 0.5)
    expected = ring_mask((7, 12))
    expected[4, 2] = True
    np.testing.assert_array_equal(ws.occupancy, expected)
    assert not ws.is_free(np.array([2.5, 4.5]))
    assert ws.is_free(np.array([4.5, 2.5]))


def test_cell_of_returns_iy_ix_tuple_usable_as_index():
    """cell_of gives (iy, ix) with the points' leading shape, indexing occupancy."""
    ws = Workspace(12.0, 7.0, 0.5, obstacles=(Rectangle(8.0, 1.0, 9.0, 2.0),))
    pts = np.array([[[8.25, 1.75], [0.1, 6.9]], [[11.9, 0.2], [3.3, 2.6]]])
    idx = ws.cell_of(pts)
    assert isinstance(idx, tuple) and len(idx) == 2
    iy, ix = idx
    assert iy.shape == ix.shape == (2, 2)
    np.testing.assert_array_equal(iy, [[3, 13], [0, 5]])
    np.testing.assert_array_equal(ix, [[16, 0], [23, 6]])
    np.testing.assert_array_equal(ws.occupancy[idx], [[True, True], [True, False]])


def test_cell_of_clips_outside_points_to_border_cells():
    """Points outside the rectangle map to the nearest border (wall) cell."""
    ws = Workspace(12.0, 7.0, 1.0)
    iy, ix = ws.cell_of(np.array([[-5.0, 3.5], [100.0, 100.0], [4.5, -0.1], [12.0, 7.0]]))
    np.testing.assert_array_equal(iy, [3, 6, 0, 6])
    np.testing.assert_array_equal(ix, [0, 11, 4, 11])


def test_from_ascii_top_line_is_top_of_map():
    """The first text line is the largest y; the grid has height rows and width columns."""
    ws = Workspace.from_ascii(AXES_ASCII, cell_size=0.5)
    assert ws.shape == (6, 11)
    assert ws.width == pytest.approx(5.5) and ws.height == pytest.approx(3.0)
    expected = ring_mask((6, 11))
    expected[4, 2] = True
    expected[2, 7] = expected[2, 8] = True
    np.testing.assert_array_equal(ws.occupancy, expected)
    # The block on the second text line is near the top of the map, not the bottom.
    assert not ws.is_free(np.array([2.5 * 0.5, 4.5 * 0.5]))
    assert ws.is_free(np.array([2.5 * 0.5, 1.5 * 0.5]))


def test_from_array_row_zero_is_bottom():
    """Row 0 of the array is y = 0; the ring is wall whatever the array says."""
    arr = np.zeros((5, 9), dtype=int)
    arr[1, 6] = 1
    ws = Workspace.from_array(arr, cell_size=2.0)
    assert ws.shape == (5, 9)
    assert (ws.width, ws.height) == (18.0, 10.0)
    expected = ring_mask((5, 9))
    expected[1, 6] = True
    np.testing.assert_array_equal(ws.occupancy, expected)
    assert not ws.is_free(np.array([13.0, 3.0]))
    assert ws.is_free(np.array([13.0, 7.0]))


def test_from_array_matches_from_ascii_flipped():
    """from_ascii equals from_array of the text rows read bottom-up."""
    lines = [ln for ln in AXES_ASCII.split() if ln]
    rows = np.array([[c == "#" for c in ln] for ln in lines])
    np.testing.assert_array_equal(
        Workspace.from_ascii(AXES_ASCII).occupancy, Workspace.from_array(rows[::-1]).occupancy
    )


def test_from_image_agrees_with_ascii(tmp_path):
    """A PNG (dark = blocked, top pixel row = top) reads like the same ASCII map."""
    from PIL import Image

    path = tmp_path / "axes.png"
    Image.fromarray(ascii_to_pixels(AXES_ASCII)).save(path)
    ws = Workspace.from_image(str(path), cell_size=0.5)
    ref = Workspace.from_ascii(AXES_ASCII, cell_size=0.5)
    assert ws.shape == ref.shape == (6, 11)
    np.testing.assert_array_equal(ws.occupancy, ref.occupancy)
    assert ws.name == str(path)


def test_from_image_rgb_and_threshold(tmp_path):
    """RGB pictures work; grey levels are compared with the threshold fraction of white."""
    from PIL import Image

    grey = ascii_to_pixels(AXES_ASCII).astype(np.int64)
    grey = np.where(grey == 0, 60, 230)
    grey[3, 4] = 150  # 0.588 of white: free at threshold 0.5, blocked at 0.7
    rgb = np.repeat(grey[:, :, None], 3, axis=2).astype(np.uint8)
    path = tmp_path / "axes_rgb.png"
    Image.fromarray(rgb).save(path)
    ref = Workspace.from_ascii(AXES_ASCII).occupancy
    np.testing.assert_array_equal(Workspace.from_image(str(path)).occupancy, ref)
    dark = Workspace.from_image(str(path), threshold=0.7).occupancy
    # pixel row 3 of 6 is grid row 6 - 1 - 3 = 2
    assert dark[2, 4] and not ref[2, 4]
    assert np.count_nonzero(dark != ref) == 1


def test_occupancy_free_components_are_read_only():
    """The grid arrays cannot be modified in place."""
    ws = Workspace.from_ascii(TWO_ROOMS)
    for arr in (ws.occupancy, ws.free, ws.components):
        with pytest.raises(ValueError):
            arr[1, 1] = arr[0, 0]
    np.testing.assert_array_equal(ws.free, ~ws.occupancy)


# ------------------------------------------------------------------------ rasterisation


@pytest.mark.parametrize(
    ("width", "height", "cell_size"), [(12.0, 7.0, 1.0), (3.0, 5.0, 1.0), (7.5, 2.5, 0.25)]
)
def test_outer_ring_always_blocked(width, height, cell_size):
    """The outer ring is wall with or without obstacles and a zero `blocked` array."""
    ws = Workspace(width, height, cell_size)
    ring = ring_mask(ws.shape)
    np.testing.assert_array_equal(ws.occupancy, ring)
    arr = Workspace.from_array(np.zeros(ws.shape, dtype=bool), cell_size)
    np.testing.assert_array_equal(arr.occupancy, ring)


def test_blocked_array_is_ored_with_shapes():
    """Extra blocked cells and shape cells both end up blocked."""
    extra = np.zeros((7, 12), dtype=bool)
    extra[2, 9] = True
    ws = Workspace(12.0, 7.0, 1.0, obstacles=[Circle(3.5, 3.5, 0.3)], blocked=extra)
    assert isinstance(ws.obstacles, tuple)
    expected = ring_mask((7, 12))
    expected[2, 9] = expected[3, 3] = True
    np.testing.assert_array_equal(ws.occupancy, expected)


SHAPES = {
    "rectangle": Rectangle(1.3, 1.1, 3.7, 2.45),
    "rectangle_aligned": Rectangle(2.0, 1.0, 4.0, 3.0),
    "rectangle_thin": Rectangle(5.01, 0.5, 5.02, 6.5),
    "rectangle_overhanging": Rectangle(-2.0, 5.3, 4.1, 9.0),
    "circle": Circle(6.2, 3.4, 1.13),
    "circle_on_grid_corner": Circle(6.0, 3.0, 1.0),
    "circle_tiny": Circle(5.1, 3.1, 0.01),
    "circle_overhanging": Circle(11.5, 6.5, 2.0),
    "triangle": Polygon(((8.1, 0.9), (11.2, 1.7), (9.05, 5.6))),
    "triangle_through_grid_corners": Polygon(((1.0, 1.0), (3.0, 1.0), (1.0, 3.0))),
    "triangle_sliver": Polygon(((2.0, 2.0), (9.0, 2.3), (2.0, 2.31))),
    "triangle_tiny": Polygon(((4.31, 4.32), (4.33, 4.34), (4.30, 4.36))),
    "polygon_l_shape": Polygon(
        ((1.2, 3.3), (4.6, 3.1), (4.4, 6.2), (3.6, 6.0), (3.5, 4.1), (1.4, 4.3))
    ),
    "polygon_star_clockwise": Polygon(
        tuple(
            (
                8.0 + (2.5 if k % 2 == 0 else 0.9) * math.cos(-k * math.pi / 5),
                3.5 + (2.5 if k % 2 == 0 else 0.9) * math.sin(-k * math.pi / 5),
            )
            for k in range(10)
        )
    ),
    "polygon_u_shape": Polygon(
        (
            (6.0, 1.0),
            (10.0, 1.0),
            (10.0, 5.0),
            (9.0, 5.0),
            (9.0, 2.0),
            (7.0, 2.0),
            (7.0, 5.0),
            (6.0, 5.0),
        )
    ),
}


@pytest.mark.parametrize("cell_size", [0.25, 0.5])
@pytest.mark.parametrize("name", sorted(SHAPES))
def test_rasterisation_is_conservative(name, cell_size):
    """Every point inside the shape lies in a blocked cell (is not free)."""
    shape = SHAPES[name]
    ws = Workspace(12.0, 7.0, cell_size, obstacles=(shape,))
    rng = np.random.default_rng(1234)
    pts = probe_points(ws, shape, rng)
    inside = shape.contains(pts)
    assert inside.sum() > 0
    in_rect = (pts[:, 0] >= 0) & (pts[:, 0] < ws.width) & (pts[:, 1] >= 0) & (pts[:, 1] < ws.height)
    sel = inside & in_rect
    assert ws.occupancy[ws.cell_of(pts[sel])].all()
    assert not ws.is_free(pts[inside]).any()


@pytest.mark.parametrize("cell_size", [0.25, 0.5])
@pytest.mark.parametrize("name", sorted(SHAPES))
def test_rasterisation_blocks_only_cells_the_shape_meets(name, cell_size):
    """Every blocked cell off the outer ring meets the shape (up to touching its edge)."""
    shape = SHAPES[name]
    ws = Workspace(12.0, 7.0, cell_size, obstacles=(shape,))
    interior_blocked = ws.occupancy & ~ring_mask(ws.shape)
    assert interior_blocked.any()
    met = cells_met_by_shape(ws, shape, eps=cell_size / 50)
    bad = np.argwhere(interior_blocked & ~met)
    assert bad.size == 0, f"cells blocked without meeting {name}: {bad[:5].tolist()}"


def test_rasterisation_of_several_shapes_is_their_union():
    """A workspace of several shapes blocks the union of the single-shape grids."""
    names = ["rectangle", "circle", "triangle", "polygon_l_shape"]
    ws = Workspace(12.0, 7.0, 0.25, obstacles=tuple(SHAPES[n] for n in names))
    union = np.zeros(ws.shape, dtype=bool)
    for n in names:
        union |= Workspace(12.0, 7.0, 0.25, obstacles=(SHAPES[n],)).occupancy
    np.testing.assert_array_equal(ws.occupancy, union)


def test_grid_aligned_rectangle_blocks_exactly_its_cells():
    """A rectangle on grid lines blocks its own cells and not the neighbours it touches."""
    ws = Workspace(12.0, 7.0, 0.5, obstacles=(Rectangle(2.0, 1.0, 4.0, 3.0),))
    expected = ring_mask(ws.shape)
    expected[2:6, 4:8] = True
    np.testing.assert_array_equal(ws.occupancy, expected)
    # The same square as a polygon, in both windings, gives the same grid.
    square = ((2.0, 1.0), (4.0, 1.0), (4.0, 3.0), (2.0, 3.0))
    for verts in (square, square[::-1]):
        poly = Workspace(12.0, 7.0, 0.5, obstacles=(Polygon(verts),))
        np.testing.assert_array_equal(poly.occupancy, expected)


def test_circle_cells_match_brute_force_distance():
    """A circle blocks exactly the cells whose closed square is nearer than r to its centre."""
    c = Circle(6.2, 3.4, 1.13)
    ws = Workspace(12.0, 7.0, 0.25, obstacles=(c,))
    ny, nx = ws.shape
    iy, ix = np.mgrid[0:ny, 0:nx]
    h = 0.25
    qx = np.clip(c.cx, ix * h, (ix + 1) * h)
    qy = np.clip(c.cy, iy * h, (iy + 1) * h)
    expected = ((qx - c.cx) ** 2 + (qy - c.cy) ** 2 < c.r**2) | ring_mask(ws.shape)
    np.testing.assert_array_equal(ws.occupancy, expected)


# ------------------------------------------------------------------------ is_free


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_is_free_agrees_with_grid(seed):
    """is_free(p) == (p inside the rectangle and its cell free), for random points."""
    shapes = tuple(SHAPES[n] for n in ("rectangle", "circle", "triangle", "polygon_l_shape"))
    ws = Workspace(12.0, 7.0, 0.25, obstacles=shapes)
    rng = np.random.default_rng(seed)
    pts = rng.uniform([-2.0, -2.0], [14.0, 9.0], size=(5000, 2))
    inside = (pts[:, 0] >= 0) & (pts[:, 0] < 12.0) & (pts[:, 1] >= 0) & (pts[:, 1] < 7.0)
    expected = inside & ~ws.occupancy[ws.cell_of(pts)]
    got = ws.is_free(pts)
    assert got.dtype == bool
    np.testing.assert_array_equal(got, expected)
    assert 0 < got.sum() < got.size


def test_is_free_outside_rectangle_and_infinite_points():
    """Points outside the rectangle or infinite are not free, even next to free cells."""
    ws = Workspace.from_array(np.zeros((7, 12), dtype=bool))
    pts = np.array(
        [
            [-0.5, 3.5],
            [12.0, 3.5],
            [3.5, 7.0],
            [3.5, -1e-12],
            [np.inf, 3.5],
            [-np.inf, 3.5],
            [3.5, np.inf],
            [3.5, -np.inf],
            [3.5, 3.5],
        ]
    )
    np.testing.assert_array_equal(ws.is_free(pts), [False] * 8 + [True])


@pytest.mark.parametrize("point", [[np.nan, 3.5], [3.5, np.nan], [np.nan, np.nan]])
def test_is_free_nan_points_are_not_free(point):
    """NaN points are not free (is_free documents: non-finite points are not free)."""
    ws = Workspace(12.0, 7.0, 1.0)
    pts = np.array([[3.5, 3.5], point])
    np.testing.assert_array_equal(ws.is_free(pts), [True, False])


@pytest.mark.parametrize("method", ["component_of", "check_points", "clip_motion"])
def test_nan_points_handled_by_is_free_callers(method):
    """component_of gives 0, check_points and clip_motion raise ValueError for NaN points."""
    ws = Workspace(12.0, 7.0, 1.0)
    p = np.array([np.nan, 3.5])
    if method == "component_of":
        assert ws.component_of(p) == 0
    elif method == "check_points":
        with pytest.raises(ValueError, match="outside the workspace"):
            ws.check_points("pursuer", p)
    else:
        with pytest.raises(ValueError):
            ws.clip_motion(p, np.array([0.1, 0.0]))


def test_is_free_is_vectorised_over_leading_shapes():
    """A (3, 4, 2) input gives a (3, 4) output equal to the flat result."""
    ws = Workspace.from_ascii(AXES_ASCII)
    rng = np.random.default_rng(7)
    pts = rng.uniform([-1.0, -1.0], [12.0, 7.0], size=(3, 4, 2))
    got = ws.is_free(pts)
    assert got.shape == (3, 4)
    np.testing.assert_array_equal(got.ravel(), ws.is_free(pts.reshape(-1, 2)))
    assert ws.is_free(np.array([1.5, 1.5])).shape == ()


@pytest.mark.parametrize("bad", [np.zeros(3), np.zeros((4, 3)), np.zeros((2, 1))])
def test_points_need_last_axis_two(bad):
    """Point arrays whose last axis is not (x, y) raise ValueError."""
    ws = Workspace(12.0, 7.0, 1.0)
    for fn in (ws.is_free, ws.cell_of, ws.component_of):
        with pytest.raises(ValueError, match="last axis"):
            fn(bad)


# ------------------------------------------------------------------------ clip_motion

MOTION_CASES = [
    ("cluttered", 0),
    ("cluttered", 1),
    ("cluttered", 2),
    ("maze", 0),
    ("maze", 1),
    ("maze", 2),
    ("rooms", None),
    ("two_rooms", None),
    ("diagonal_gap", None),
]


@pytest.mark.parametrize(("name", "seed"), MOTION_CASES)
def test_clip_motion_properties(name, seed):
    """End points are free, in the start's component, no further than asked per axis,
    and exact when no blocked cell lies in the move's bounding box."""
    ws = motion_map(name, seed)
    rng = np.random.default_rng(100 + (seed or 0))
    n = 400
    start = ws.random_free_points(rng, n)
    d = random_displacements(rng, n, scale=ws.cell_size * 8)
    end = ws.clip_motion(start, d)
    assert end.shape == start.shape
    assert ws.is_free(end).all()
    np.testing.assert_array_equal(ws.component_of(end), ws.component_of(start))
    moved = end - start
    assert np.all(np.abs(moved) <= np.abs(d) + 1e-9)
    assert np.all(moved * d >= -1e-12), "moved against the requested direction"
    assert np.all(np.hypot(*moved.T) <= np.hypot(*d.T) + 1e-9)
    clear = ~any_blocked_in_box(ws, start, start + d)
    assert clear.sum() > 20 and (~clear).sum() > 20
    np.testing.assert_allclose(end[clear], (start + d)[clear], rtol=0, atol=1e-9)
    # Moves that fell short really met something blocked.
    short = ~np.isclose(end, start + d, rtol=0, atol=1e-9).all(axis=1)
    assert short.any()
    assert (~clear[short]).all()


@pytest.mark.parametrize(("name", "seed"), MOTION_CASES)
def test_clip_motion_chained_moves_stay_free(name, seed):
    """Many consecutive clipped moves (sliding along walls) never leave free space."""
    ws = motion_map(name, seed)
    rng = np.random.default_rng(200 + (seed or 0))
    p = ws.random_free_points(rng, 100)
    comp = ws.component_of(p)
    for _ in range(25):
        d = random_displacements(rng, 100, scale=ws.cell_size * 4)
        q = ws.clip_motion(p, d)
        assert ws.is_free(q).all()
        assert np.all(np.abs(q - p) <= np.abs(d) + 1e-9)
        np.testing.assert_array_equal(ws.component_of(q), comp)
        p = q


def test_clip_motion_exact_in_open_space():
    """A move with nothing in the way ends exactly at start + displacement."""
    ws = make_map("open")
    start = np.array([[5.0, 5.0], [10.3, 2.2], [1.0, 18.0], [7.7, 7.7]])
    d = np.array([[3.3, -2.1], [0.0, 0.0], [12.0, -15.0], [-0.01, 0.013]])
    np.testing.assert_allclose(ws.clip_motion(start, d), start + d, rtol=0, atol=1e-12)


def test_clip_motion_slides_along_horizontal_wall():
    """Moving diagonally into the top wall keeps the x-component and stops below the wall."""
    ws = make_map("open")  # 20 x 20 m, cell 0.25 m: the top wall starts at y = 19.75
    end = ws.clip_motion(np.array([5.3, 18.0]), np.array([1.7, 5.0]))
    assert end[0] == pytest.approx(7.0, abs=1e-12)
    assert 19.75 - 1e-3 < end[1] < 19.75
    assert ws.is_free(end)


def test_clip_motion_slides_along_vertical_wall():
    """Moving diagonally into the left wall keeps the y-component."""
    ws = make_map("open")  # the left wall ends at x = 0.25
    end = ws.clip_motion(np.array([2.0, 6.0]), np.array([-8.0, -3.5]))
    assert end[1] == pytest.approx(2.5, abs=1e-12)
    # it may stop on the wall's face itself: that point belongs to the free cell
    assert 0.25 <= end[0] < 0.25 + 1e-3
    assert ws.is_free(end)


def test_clip_motion_slides_along_internal_wall():
    """An internal wall stops the blocked axis only; the agent stays on its side."""
    ws = Workspace(12.0, 7.0, 0.5, obstacles=(Rectangle(1.0, 4.0, 11.0, 4.5),))
    end = ws.clip_motion(np.array([3.2, 2.0]), np.array([5.0, 6.0]))
    assert end[0] == pytest.approx(8.2, abs=1e-12)
    assert 4.0 - 1e-3 < end[1] < 4.0


@pytest.mark.parametrize(
    ("d", "corner"),
    [((30.0, 30.0), (19.75, 19.75)), ((-30.0, 30.0), (0.25, 19.75)), ((-30.0, -30.0), (0.25, 0.25))]
    + [((30.0, -30.0), (19.75, 0.25))],
)
def test_clip_motion_into_corner(d, corner):
    """A long diagonal move ends in the corner, just inside both walls."""
    ws = make_map("open")
    end = ws.clip_motion(np.array([10.1, 9.9]), np.array(d))
    np.testing.assert_allclose(end, corner, rtol=0, atol=1e-3)
    assert ws.is_free(end)


def test_clip_motion_long_move_does_not_tunnel():
    """A move many cells long cannot jump over a one-cell wall."""
    ws = Workspace.from_ascii(TWO_ROOMS)  # wall at x in [4, 5)
    end = ws.clip_motion(np.array([[2.5, 2.5], [6.5, 2.5]]), np.array([[50.0, 0.3], [-50.0, -0.3]]))
    np.testing.assert_allclose(end[:, 0], [4.0, 5.0], atol=1e-3)
    np.testing.assert_allclose(end[:, 1], [2.8, 2.2], atol=1e-12)
    assert end[0, 0] < 4.0 < 5.0 <= end[1, 0]


@pytest.mark.parametrize(
    ("start", "d"),
    [
        ((3.5, 4.5), (1.0, -1.0)),
        ((3.75, 4.25), (0.5, -0.5)),
        ((3.9, 4.1), (0.2, -0.2)),
        ((3.2, 6.8), (3.6, -3.6)),
        ((4.5, 3.5), (-1.0, 1.0)),
        ((4.1, 3.9), (-0.2, 0.2)),
        ((6.0, 1.5), (-4.5, 4.5)),
    ],
)
def test_clip_motion_blocks_diagonal_gap(start, d):
    """Moving through the corner point between two corner-touching blocks is impossible."""
    ws = Workspace.from_ascii(DIAGONAL_GAP)
    assert ws.n_components == 2
    s = np.array(start)
    end = ws.clip_motion(s, np.array(d))
    assert ws.is_free(end)
    assert ws.component_of(end) == ws.component_of(s)
    # In small steps, too.
    p = s.copy()
    for _ in range(200):
        p = ws.clip_motion(p, np.array(d) / 50)
    assert ws.component_of(p) == ws.component_of(s)
    if s[0] < 4.0:
        assert p[0] < 4.0 and p[1] >= 4.0
    else:
        assert p[0] >= 4.0 and p[1] < 4.0


def test_clip_motion_is_vectorised_over_leading_shapes():
    """A (3, 4, 2) batch gives a (3, 4, 2) result equal to the flat result."""
    ws = motion_map("cluttered", 0)
    rng = np.random.default_rng(5)
    start = ws.random_free_points(rng, 12).reshape(3, 4, 2)
    d = rng.normal(scale=2.0, size=(3, 4, 2))
    end = ws.clip_motion(start, d)
    assert end.shape == (3, 4, 2)
    np.testing.assert_allclose(
        end.reshape(-1, 2), ws.clip_motion(start.reshape(-1, 2), d.reshape(-1, 2))
    )
    one = ws.clip_motion(start[0, 0], d[0, 0])
    assert one.shape == (2,)
    np.testing.assert_array_equal(one, ws.clip_motion(start[0, 0][None], d[0, 0][None])[0])


def test_clip_motion_does_not_modify_inputs():
    """clip_motion returns a new array and leaves start and displacement untouched."""
    ws = make_map("open")
    start = np.array([[10.0, 19.5]])
    d = np.array([[0.0, 3.0]])
    s0, d0 = start.copy(), d.copy()
    ws.clip_motion(start, d)
    np.testing.assert_array_equal(start, s0)
    np.testing.assert_array_equal(d, d0)


@pytest.mark.parametrize(
    ("start", "d", "match"),
    [
        ([[5.0, 5.0]], [[np.nan, 0.0]], "finite"),
        ([[5.0, 5.0]], [[0.0, np.inf]], "finite"),
        ([[5.0, 5.0]], [[-np.inf, 1.0]], "finite"),
        ([[0.1, 5.0]], [[1.0, 0.0]], "free space"),  # in the outer wall
        ([[-3.0, 5.0]], [[1.0, 0.0]], "free space"),  # outside the rectangle
        ([[5.0, 5.0], [3.0, 5.5]], [[1.0, 0.0], [0.0, 1.0]], "free space"),  # in the block
        ([[5.0, 5.0], [6.0, 6.0]], [[1.0, 0.0]], "shape"),
        ([[5.0, 5.0]], [[1.0, 0.0], [1.0, 0.0]], "shape"),
        ([[5.0, 5.0]], [[1.0, 0.0, 0.0]], "last axis"),
    ],
)
def test_clip_motion_rejects_bad_input(start, d, match):
    """Non-finite moves, starts off free space and mismatched shapes raise ValueError."""
    ws = Workspace(12.0, 7.0, 1.0, obstacles=(Rectangle(2.5, 5.5, 3.5, 6.5),))
    with pytest.raises(ValueError, match=match):
        ws.clip_motion(np.array(start), np.array(d))


@pytest.mark.parametrize(
    ("start", "d"),
    [
        ((1.0, 3.5), (-1e-9, 0.0)),  # on the lower face of a free cell, left wall below
        ((3.5, 1.0), (0.0, -0.5)),  # on the lower face, bottom wall below
        ((11.0 - 1e-9, 3.5), (1e-8, 0.0)),  # a hair below the right wall's face
    ],
)
def test_clip_motion_never_moves_backwards_near_a_face(start, d):
    """From a free start touching a wall, a move into the wall never moves the agent away
    from it or further than the displacement."""
    ws = Workspace(12.0, 7.0, 1.0)
    s, dd = np.array(start), np.array(d)
    assert ws.is_free(s)
    moved = ws.clip_motion(s, dd) - s
    assert np.all(moved * dd >= 0.0)
    assert np.all(np.abs(moved) <= np.abs(dd))


# ------------------------------------------------------------------------ topology


def test_two_rooms_have_two_components():
    """A one-cell wall splits the free space in two; labels are 0 on blocked cells."""
    ws = Workspace.from_ascii(TWO_ROOMS)
    assert ws.n_components == 2
    assert ws.components.shape == ws.shape
    assert set(np.unique(ws.components)) == {0, 1, 2}
    assert (ws.components[ws.occupancy] == 0).all()
    assert (ws.components[ws.free] > 0).all()
    a, b = ws.component_of(np.array([[2.5, 2.5], [6.5, 2.5]]))
    assert a > 0 and b > 0 and a != b
    assert "2 free components" in repr(ws)


def test_corner_touching_cells_are_separate_components():
    """Free space is 4-connected: cells meeting only at a corner are not joined."""
    ws = Workspace.from_ascii(CORNER_TOUCH)
    assert ws.n_components == 2
    a, b = ws.component_of(np.array([[1.5, 2.5], [2.5, 1.5]]))
    assert a != b and a > 0 and b > 0
    assert ws.component_of(np.array([3.5, 1.5])) == b


def test_connected_map_has_one_component():
    """An open room (and one with an island) is a single component."""
    assert Workspace(12.0, 7.0, 0.5).n_components == 1
    assert Workspace(12.0, 7.0, 0.5, obstacles=(Circle(6.0, 3.5, 1.0),)).n_components == 1


def test_component_of_is_zero_off_free_space():
    """Blocked, outside and infinite points get label 0; free points their cell's label."""
    ws = Workspace.from_ascii(TWO_ROOMS)
    pts = np.array([[4.5, 2.5], [0.5, 0.5], [-1.0, 2.0], [20.0, 2.0], [np.inf, 2.0], [2.5, 2.5]])
    labels = ws.component_of(pts)
    np.testing.assert_array_equal(labels[:5], 0)
    assert labels[5] == ws.components[2, 2] > 0
    assert ws.component_of(pts.reshape(2, 3, 2)).shape == (2, 3)


# ------------------------------------------------------------------------ random points


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_free_points_are_free_and_reproducible(seed):
    """Points are free, inside their cell's margin, and the same for the same seed."""
    ws = motion_map("cluttered", 0)
    p = ws.random_free_points(np.random.default_rng(seed), 500)
    assert p.shape == (500, 2)
    assert ws.is_free(p).all()
    frac = p / ws.cell_size - np.floor(p / ws.cell_size)
    assert ((frac >= 0.05 - 1e-9) & (frac <= 0.95 + 1e-9)).all()
    np.testing.assert_array_equal(p, ws.random_free_points(np.random.default_rng(seed), 500))
    other = ws.random_free_points(np.random.default_rng(seed + 10), 500)
    assert not np.array_equal(p, other)


def test_random_free_points_cover_every_free_cell():
    """Draws are spread over all free cells (every cell of a small map gets hit)."""
    ws = Workspace.from_ascii(AXES_ASCII)
    n_free = int(ws.free.sum())
    p = ws.random_free_points(np.random.default_rng(3), 200 * n_free)
    counts = np.zeros(ws.shape, dtype=int)
    np.add.at(counts, ws.cell_of(p), 1)
    assert (counts[ws.occupancy] == 0).all()
    assert counts[ws.free].min() > 100
    assert counts[ws.free].max() < 300


def test_random_free_points_in_a_component():
    """Asking for a component draws only from it; an empty component raises ValueError."""
    ws = Workspace.from_ascii(TWO_ROOMS)
    rng = np.random.default_rng(0)
    for k in (1, 2):
        p = ws.random_free_points(rng, 200, component=k)
        assert ws.is_free(p).all()
        assert (ws.component_of(p) == k).all()
    for k, match in ((3, "no free cell"), (-1, "labels start at 1")):
        with pytest.raises(ValueError, match=match):
            ws.random_free_points(rng, 5, component=k)
    assert ws.random_free_points(rng, 0).shape == (0, 2)


def test_random_free_points_component_zero_is_not_blocked_space():
    """Label 0 (what component_of gives for blocked points) never yields blocked points."""
    ws = Workspace.from_ascii(TWO_ROOMS)
    rng = np.random.default_rng(0)
    try:
        p = ws.random_free_points(rng, 20, component=0)
    except ValueError:
        return
    assert ws.is_free(p).all()


# ------------------------------------------------------------------------ check_points


def test_check_points_accepts_free_points():
    """Free points come back as a float array of the same shape."""
    ws = Workspace(12.0, 7.0, 1.0, obstacles=(Rectangle(2.5, 2.5, 4.5, 4.5),))
    out = ws.check_points("pursuers", [[1, 1], [6.5, 5.5]])
    assert out.dtype == float
    np.testing.assert_array_equal(out, [[1.0, 1.0], [6.5, 5.5]])
    assert ws.check_points("e", np.full((3, 4, 2), 5.5)).shape == (3, 4, 2)


@pytest.mark.parametrize(
    ("point", "where"),
    [
        ((3.5, 3.5), "inside clutter"),
        ((0.5, 3.0), "inside clutter"),  # the outer wall
        ((-0.5, 3.0), "outside the workspace"),
        ((12.0, 3.0), "outside the workspace"),
        ((5.0, 70.0), "outside the workspace"),
        ((np.inf, 3.0), "outside the workspace"),
    ],
)
def test_check_points_names_the_problem(point, where):
    """A bad point raises ValueError naming the argument, the point and what is wrong."""
    ws = Workspace(12.0, 7.0, 1.0, obstacles=(Rectangle(2.5, 2.5, 4.5, 4.5),), name="testroom")
    with pytest.raises(ValueError, match=where) as info:
        ws.check_points("evader", [[6.5, 5.5], list(point)])
    msg = str(info.value)
    assert msg.startswith("evader ")
    assert "testroom" in msg
    assert repr(float(point[0])) in msg or str(float(point[0])) in msg


# ------------------------------------------------------------------------ bad input


@pytest.mark.parametrize("cell_size", [0.0, -1.0, np.nan, np.inf, -np.inf])
def test_bad_cell_size(cell_size):
    """A non-positive or non-finite cell_size raises ValueError naming cell_size."""
    with pytest.raises(ValueError, match="cell_size"):
        Workspace(12.0, 7.0, cell_size)


@pytest.mark.parametrize(
    ("width", "height"), [(0.0, 7.0), (12.0, -1.0), (np.nan, 7.0), (12.0, np.inf)]
)
def test_bad_width_height(width, height):
    """A non-positive or non-finite width/height raises ValueError."""
    with pytest.raises(ValueError, match="width|height"):
        Workspace(width, height, 1.0)


@pytest.mark.parametrize(
    ("width", "height", "cell_size", "label"),
    [(12.3, 7.0, 1.0, "width"), (12.0, 7.1, 0.5, "height"), (10.0, 10.0, 3.0, "width")],
)
def test_size_not_a_multiple_of_cell_size(width, height, cell_size, label):
    """Width/height must be whole numbers of cells."""
    with pytest.raises(ValueError, match=f"{label} .* whole number of cells"):
        Workspace(width, height, cell_size)


def test_grid_too_small():
    """Fewer than 3 cells along an axis leaves no room inside the wall."""
    with pytest.raises(ValueError, match="too small"):
        Workspace(10.0, 10.0, 5.0)
    with pytest.raises(ValueError, match="too small"):
        Workspace.from_array(np.zeros((2, 9), dtype=bool))


def test_grid_larger_than_max_cells_fails_without_allocating():
    """Workspace(10000, 10000, 1.0) raises ValueError at once, allocating almost nothing."""
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match="exceeds the limit"):
            Workspace(10000.0, 10000.0, 1.0)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 1_000_000  # the grid alone would be 100 MB


def test_max_cells_boundary():
    """A grid of exactly MAX_CELLS cells is accepted; one more column is not."""
    assert MAX_CELLS == 2048 * 2048
    ws = Workspace(2048.0, 2048.0, 1.0)
    assert ws.shape == (2048, 2048)
    with pytest.raises(ValueError, match="exceeds the limit"):
        Workspace(2049.0, 2048.0, 1.0)


def test_no_free_cell():
    """A map that is all wall raises ValueError."""
    with pytest.raises(ValueError, match="no free cell"):
        Workspace(3.0, 3.0, 1.0, obstacles=(Circle(1.5, 1.5, 0.1),))
    with pytest.raises(ValueError, match="no free cell"):
        Workspace.from_ascii("####\n####\n####")
    with pytest.raises(ValueError, match="no free cell"):
        Workspace(12.0, 7.0, 1.0, blocked=np.ones((7, 12), dtype=bool))


@pytest.mark.parametrize(
    "obstacle", [(1.0, 1.0, 2.0, 2.0), "circle", None, {"cx": 1.0, "cy": 1.0, "r": 1.0}]
)
def test_wrong_obstacle_type(obstacle):
    """Obstacles that are not Rectangle/Circle/Polygon raise TypeError."""
    with pytest.raises(TypeError, match="Rectangle, Circle or Polygon"):
        Workspace(12.0, 7.0, 1.0, obstacles=(Circle(3.0, 3.0, 1.0), obstacle))


@pytest.mark.parametrize(
    "make",
    [
        lambda: Rectangle(2.0, 1.0, 2.0, 3.0),
        lambda: Rectangle(3.0, 1.0, 2.0, 3.0),
        lambda: Rectangle(1.0, 3.0, 2.0, 3.0),
        lambda: Rectangle(1.0, 4.0, 2.0, 3.0),
        lambda: Rectangle(1.0, np.nan, 2.0, 3.0),
        lambda: Rectangle(1.0, 1.0, np.inf, 3.0),
        lambda: Circle(1.0, 1.0, 0.0),
        lambda: Circle(1.0, 1.0, -0.5),
        lambda: Circle(1.0, 1.0, np.nan),
        lambda: Circle(np.inf, 1.0, 1.0),
        lambda: Polygon(((0.0, 0.0), (1.0, 1.0))),
        lambda: Polygon(()),
        lambda: Polygon(((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (2.0, 0.0, 0.0))),
        lambda: Polygon(((0.0, 0.0), (1.0, np.nan), (2.0, 0.0))),
    ],
)
def test_bad_shapes(make):
    """Degenerate or non-finite shapes raise ValueError."""
    with pytest.raises(ValueError):
        make()


def test_shape_contains_is_strict_and_vectorised():
    """contains is True strictly inside, False on and outside the boundary."""
    r = Rectangle(1.0, 1.0, 3.0, 2.0)
    np.testing.assert_array_equal(
        r.contains([[2.0, 1.5], [1.0, 1.5], [3.5, 1.5]]), [True, False, False]
    )
    c = Circle(0.0, 0.0, 1.0)
    np.testing.assert_array_equal(
        c.contains([[0.5, 0.5], [1.0, 0.0], [0.8, 0.8]]), [True, False, False]
    )
    p = SHAPES["polygon_u_shape"]
    np.testing.assert_array_equal(
        p.contains([[6.5, 4.0], [8.0, 4.0], [8.0, 1.5], [9.5, 3.0]]), [True, False, True, True]
    )
    assert p.contains([6.5, 4.0]).shape == (1,)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("#####\n#..#\n#####", "differ in length"),
        ("#####\n#.x.#\n#####", "only '#' and '.'"),
        ("#####\n#.0.#\n#####", "only '#' and '.'"),
        ("\n\n   \n", "empty"),
    ],
)
def test_bad_ascii(text, match):
    """Ragged rows, unknown characters and empty text raise ValueError."""
    with pytest.raises(ValueError, match=match):
        Workspace.from_ascii(text)


@pytest.mark.parametrize(
    ("arr", "match"),
    [
        (np.zeros((4, 5, 2), dtype=bool), "2-D"),
        (np.zeros(5, dtype=bool), "2-D"),
        (np.full((4, 5), 2), "only 0 and 1"),
        (np.full((4, 5), 0.5), "only 0 and 1"),
    ],
)
def test_bad_from_array(arr, match):
    """A blocked array that is not 2-D or holds values other than 0/1 raises ValueError."""
    with pytest.raises(ValueError, match=match):
        Workspace.from_array(arr)


@pytest.mark.parametrize("shape", [(12, 7), (7, 11), (8, 12), (7,)])
def test_blocked_array_of_wrong_shape(shape):
    """A `blocked` array that does not match (ny, nx) raises ValueError."""
    with pytest.raises(ValueError, match="blocked has shape"):
        Workspace(12.0, 7.0, 1.0, blocked=np.zeros(shape, dtype=bool))


# ------------------------------------------------------------------------ picture depths

# Grey levels of a test picture, 8-bit: walls at 20% grey (51), free at white, and two
# levels either side of the default threshold (120 = 0.47 blocked, 135 = 0.53 free).
DEPTH_LEVELS = np.array(
    [
        [51, 51, 51, 51, 51, 51, 51],
        [51, 255, 255, 120, 255, 255, 51],
        [51, 255, 51, 255, 135, 255, 51],
        [51, 255, 255, 255, 255, 255, 51],
        [51, 51, 51, 51, 51, 51, 51],
    ],
    dtype=np.uint8,
)
# Alpha of the RGBA/LA pictures: transparent on a wall, on a free and on a grey pixel.
DEPTH_ALPHA = np.full(DEPTH_LEVELS.shape, 255, dtype=np.uint8)
DEPTH_ALPHA[2, 2] = DEPTH_ALPHA[1, 1] = DEPTH_ALPHA[1, 3] = 0


def png_bytes(pixels: np.ndarray, bit_depth: int, colour_type: int) -> bytes:
    """A PNG file (no filter, one IDAT) of ``pixels`` ``(h, w[, channels])`` at ``bit_depth``.

    For the depths Pillow reads but cannot write (2- and 4-bit grey, 16-bit colour).
    ``colour_type``: 0 grey, 2 RGB, 4 grey + alpha, 6 RGBA (the PNG specification's codes).
    """
    import struct
    import zlib

    a = np.asarray(pixels)
    h, w = a.shape[:2]
    a = a.reshape(h, w, -1)
    rows = []
    for r in a:
        if bit_depth == 16:
            raw = r.astype(">u2").tobytes()
        elif bit_depth == 8:
            raw = r.astype(np.uint8).tobytes()
        else:  # 1, 2 or 4 bits per sample, packed from the high bit, rows padded to a byte
            bits = np.unpackbits(r.astype(np.uint8).reshape(-1, 1), axis=1)[:, 8 - bit_depth :]
            raw = np.packbits(bits.ravel()).tobytes()
        rows.append(b"\0" + raw)

    def chunk(kind: bytes, data: bytes) -> bytes:
        crc = zlib.crc32(kind + data) & 0xFFFFFFFF
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)

    ihdr = struct.pack(">IIBBBBB", w, h, bit_depth, colour_type, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", ihdr)
        + chunk(b"IDAT", zlib.compress(b"".join(rows)))
        + chunk(b"IEND", b"")
    )


def depth_picture(tmp_path, kind: str):
    """Write ``DEPTH_LEVELS`` as one kind of picture; return its path and Pillow's mode."""
    from PIL import Image

    g8 = DEPTH_LEVELS
    g16 = g8.astype(np.uint16) * 257  # the same fractions of white at 16 bits
    rgb8 = np.repeat(g8[:, :, None], 3, axis=2)
    path = tmp_path / f"{kind}.png"
    if kind == "L8":
        Image.fromarray(g8).save(path)
    elif kind == "I16":
        Image.fromarray(g16).save(path)  # Pillow writes uint16 as a 16-bit grey PNG
    elif kind == "RGB8":
        Image.fromarray(rgb8).save(path)
    elif kind == "RGBA8":
        Image.fromarray(np.dstack([rgb8, DEPTH_ALPHA])).save(path)
    elif kind == "LA8":
        Image.fromarray(np.dstack([g8, DEPTH_ALPHA]), mode="LA").save(path)
    elif kind == "P8":
        Image.fromarray(rgb8).convert("P").save(path)
    elif kind == "RGB16":
        path.write_bytes(png_bytes(np.repeat(g16[:, :, None], 3, axis=2), 16, 2))
    elif kind == "RGBA16":
        a16 = DEPTH_ALPHA.astype(np.uint16) * 257
        path.write_bytes(png_bytes(np.dstack([np.repeat(g16[:, :, None], 3, 2), a16]), 16, 6))
    elif kind == "LA16":
        a16 = DEPTH_ALPHA.astype(np.uint16) * 257
        path.write_bytes(png_bytes(np.dstack([g16, a16]), 16, 4))
    else:
        raise AssertionError(kind)
    with Image.open(path) as im:
        return path, im.mode


DEPTH_KINDS = ["L8", "I16", "RGB8", "RGBA8", "LA8", "P8", "RGB16", "RGBA16", "LA16"]


@pytest.mark.parametrize("threshold", [0.2, 0.5, 0.7])
@pytest.mark.parametrize("kind", DEPTH_KINDS)
def test_from_image_same_cells_at_every_bit_depth(tmp_path, kind, threshold):
    """Grey, RGB(A), LA and palette pictures at 8 and 16 bits give the 8-bit grey cells.

    A wall at 20% grey is blocked in a 16-bit picture as in an 8-bit one (``convert("L")``
    clipped every 16-bit level above 255 to white, so such walls vanished). Threshold 0.2
    is exactly the walls' level: they are free there at every depth (``<`` is strict).
    Transparency is ignored: the transparent wall, free and grey pixels read by colour.
    """
    path, mode = depth_picture(tmp_path, kind)
    if kind == "I16":
        assert mode.startswith("I")  # a 16-bit greyscale image, not 8-bit
    expected = Workspace.from_array(DEPTH_LEVELS[::-1] / 255.0 < threshold).occupancy
    got = Workspace.from_image(str(path), threshold=threshold).occupancy
    np.testing.assert_array_equal(got, expected)
    if threshold == 0.5:
        assert np.count_nonzero(got) == np.count_nonzero(DEPTH_LEVELS < 128)


def test_from_image_16_bit_wall_at_20_percent_grey(tmp_path):
    """The issue's case: a 16-bit wall at 20% grey blocks the cells the 8-bit one does."""
    from PIL import Image

    wall = np.zeros((40, 60), dtype=bool)
    wall[5:35, 29:31] = True  # a vertical wall across the middle
    p8, p16 = tmp_path / "w8.png", tmp_path / "w16.png"
    Image.fromarray(np.where(wall, 51, 255).astype(np.uint8)).save(p8)
    Image.fromarray(np.where(wall, 13107, 65535).astype(np.uint16)).save(p16)
    a, b = Workspace.from_image(str(p8)), Workspace.from_image(str(p16))
    assert np.count_nonzero(a.occupancy[1:-1, 1:-1]) == wall.sum() == 60
    np.testing.assert_array_equal(b.occupancy, a.occupancy)
    assert a.n_components == b.n_components == 1


@pytest.mark.parametrize("bit_depth", [1, 2, 4, 8, 16])
def test_from_image_grey_png_of_any_bit_depth(tmp_path, bit_depth):
    """Black-and-white grey PNGs of 1, 2, 4, 8 and 16 bits read as the same map.

    The 1-bit one is Pillow's mode "1"; the others are scaled by their white level.
    """
    top = max(2**bit_depth - 1, 1)
    pixels = np.where(DEPTH_LEVELS < 128, 0, top)
    path = tmp_path / f"grey{bit_depth}.png"
    if bit_depth == 1:
        from PIL import Image

        Image.fromarray(pixels.astype(bool)).save(path)
    else:
        path.write_bytes(png_bytes(pixels, bit_depth, 0))
    expected = Workspace.from_array(DEPTH_LEVELS[::-1] < 128).occupancy
    np.testing.assert_array_equal(Workspace.from_image(str(path)).occupancy, expected)
    # a mid grey (just under half) is blocked, just over half is free, at every depth
    if bit_depth >= 2:
        pixels2 = np.full(DEPTH_LEVELS.shape, top)
        pixels2[2, 2], pixels2[2, 4] = top // 2, top // 2 + 1
        path.write_bytes(png_bytes(pixels2, bit_depth, 0))
        occ = Workspace.from_image(str(path)).occupancy
        assert occ[2, 2] and not occ[2, 4]  # picture row 2 of 5 is grid row 2


@pytest.mark.parametrize("mode", ["I", "F"])
def test_from_image_refuses_pixels_without_a_white_level(tmp_path, mode):
    """32-bit integer or float pictures (TIFF) have no white level: a clear ValueError.

    ``convert("L")`` clipped them to 0-255, silently.
    """
    from PIL import Image

    arr = np.where(DEPTH_LEVELS < 128, 0, 1000).astype(np.int32 if mode == "I" else np.float32)
    path = tmp_path / "deep.tif"
    Image.fromarray(arr).save(path)
    with pytest.raises(ValueError, match=f"mode {mode!r}") as info:
        Workspace.from_image(str(path))
    assert "8- or 16-bit" in str(info.value)


def test_grey_levels_of_a_16_bit_png_opened_as_mode_i():
    """Older Pillow versions open 16-bit grey PNGs as mode "I" (0-65535): scaled as 16-bit."""
    from PIL import Image

    from pursuit_env.loaders import grey_levels as _grey_levels

    im = Image.fromarray(DEPTH_LEVELS.astype(np.int32) * 257).convert("I")
    assert im.mode == "I"
    im.format = "PNG"
    np.testing.assert_array_equal(_grey_levels(im), DEPTH_LEVELS / 255.0)


# ------------------------------------------------------------------------ file-map errors


@pytest.mark.parametrize("shape", [(0, 0), (0, 7), (6, 0)])
def test_from_array_empty(shape):
    """An empty array is named as empty (it said "width must be finite and > 0")."""
    with pytest.raises(ValueError, match=r"blocked array is empty \(shape") as info:
        Workspace.from_array(np.zeros(shape, dtype=bool))
    assert "finite" not in str(info.value)


@pytest.mark.parametrize(
    ("make", "what"),
    [
        (lambda: Workspace.from_array(np.zeros((2, 9), dtype=bool), cell_size=0.5), "array"),
        (lambda: Workspace.from_ascii("#########\n#########", cell_size=0.5), "ASCII map"),
    ],
)
def test_file_map_too_small_hint_is_not_cell_size(make, what):
    """A map too small in cells says that cell_size cannot change its grid."""
    with pytest.raises(ValueError, match="too small") as info:
        make()
    msg = str(info.value)
    assert what in msg and "2 x 9" in msg and "at least 3 x 3" in msg
    assert "smaller cell_size" not in msg and "whatever the cell_size" in msg


def test_file_map_too_large_hint_is_not_cell_size():
    """A map larger than MAX_CELLS says to downsample or crop it, not to change cell_size."""
    with pytest.raises(ValueError, match="exceeds the limit") as info:
        Workspace.from_array(np.zeros((2049, 2049), dtype=bool))
    msg = str(info.value)
    assert f"{MAX_CELLS:,}" in msg and "2049 x 2049" in msg
    assert "larger cell_size" not in msg and "downsample" in msg


# ------------------------------------------------------------------------ ASCII text


def test_from_ascii_accepts_a_leading_byte_order_mark():
    """A UTF-8 BOM (U+FEFF) before the map is ignored (it said "rows differ in length")."""
    ref = Workspace.from_ascii(AXES_ASCII)
    for text in ("\ufeff" + AXES_ASCII, "\ufeff" + AXES_ASCII.lstrip("\n")):
        np.testing.assert_array_equal(Workspace.from_ascii(text).occupancy, ref.occupancy)


def test_from_ascii_refuses_a_byte_order_mark_inside():
    """U+FEFF anywhere but the start is a bad character, named with its line."""
    text = "#####\n\ufeff#...#\n#####"
    with pytest.raises(ValueError, match="only '#' and '.'") as info:
        Workspace.from_ascii(text)
    assert "\\ufeff" in str(info.value) and "line 2" in str(info.value)


@pytest.mark.parametrize(
    ("text", "line"),
    [
        ("#####\n#...#\n\n#...#\n#####\n", 3),
        ("\n#####\n#...#\n   \n#...#\n#####", 4),
        ("#####\n#...#\n#...#\n\n\n#####\n", 4),
    ],
)
def test_from_ascii_refuses_a_blank_line_inside(text, line):
    """A blank line between rows is refused, naming it (it silently dropped the row)."""
    with pytest.raises(ValueError, match=f"line {line} is blank"):
        Workspace.from_ascii(text)


def test_from_ascii_blank_lines_around_the_map_are_fine():
    """Blank or white-space lines before the first row and after the last are ignored."""
    core = "#####\n#...#\n#.#.#\n#####"
    ref = Workspace.from_ascii(core)
    for text in ("\n\n" + core + "\n\n", "   \n" + core + "\n    ", core + "\r\n", core):
        np.testing.assert_array_equal(Workspace.from_ascii(text).occupancy, ref.occupancy)
    assert ref.shape == (4, 5)


# ------------------------------------------------------------------------ free-cell tables


def test_random_free_points_computes_the_free_cells_once(monkeypatch):
    """Repeated draws from a component do not rescan the grid (np.nonzero once, not per draw).

    Reference: the draws are the same numbers as the formula ``np.nonzero(components == c)``,
    one cell index and a (0.05, 0.95) offset per point.
    """
    ws = Workspace.from_ascii(TWO_ROOMS)
    calls = []
    real = np.nonzero

    def counting(a):
        calls.append(1)
        return real(a)

    monkeypatch.setattr(np, "nonzero", counting)
    got = [ws.random_free_points(np.random.default_rng(s), 3, component=2) for s in range(50)]
    got += [ws.random_free_points(np.random.default_rng(s), 2) for s in range(50)]
    assert len(calls) <= 2, len(calls)
    monkeypatch.setattr(np, "nonzero", real)
    for s in range(50):
        rng = np.random.default_rng(s)
        iy, ix = np.nonzero(ws.components == 2)
        pick = rng.integers(0, iy.size, size=3)
        u = rng.uniform(0.05, 0.95, size=(3, 2))
        ref = np.column_stack([(ix[pick] + u[:, 0]), (iy[pick] + u[:, 1])]) * ws.cell_size
        np.testing.assert_array_equal(got[s], ref)


@pytest.mark.parametrize("component", [3, 99, 1.5, -1, 0])
def test_random_free_points_unknown_component(component):
    """A label that is not a free component raises ValueError naming it."""
    ws = Workspace.from_ascii(TWO_ROOMS)
    with pytest.raises(ValueError, match="component"):
        ws.random_free_points(np.random.default_rng(0), 1, component=component)


def test_component_hull_and_diameter():
    """The hull holds every free cell square of the component; the diameter is its width.

    TWO_ROOMS: component 1 is the 3 x 3 room at x in [1, 4], y in [1, 4] (cell 1 m).
    """
    ws = Workspace.from_ascii(TWO_ROOMS)
    c = int(ws.component_of(np.array([2.5, 2.5])))
    hull = ws.component_hull(c)
    assert sorted(map(tuple, hull.tolist())) == [(1.0, 1.0), (1.0, 4.0), (4.0, 1.0), (4.0, 4.0)]
    assert ws.component_diameter(c) == pytest.approx(3.0 * math.sqrt(2.0))
    assert ws.component_hull(c) is hull  # computed once
    with pytest.raises(ValueError):
        hull[0, 0] = 0.0
    # an L-shaped room: the diameter is corner to corner of the L, less than its bbox diagonal
    ell = Workspace.from_ascii(
        """
        #######
        #.#####
        #.#####
        #.....#
        #######
        """
    )
    d = ell.component_diameter(1)
    assert d == pytest.approx(math.hypot(5.0, 3.0))
    pts = ell.random_free_points(np.random.default_rng(0), 2000)
    far = np.linalg.norm(pts[:, None] - pts[None], axis=-1).max()
    assert far <= d


@pytest.mark.parametrize("threshold", [0.0, -0.5, 1.5, float("nan"), float("inf"), "dark"])
def test_from_image_bad_threshold(tmp_path, threshold):
    """A threshold outside (0, 1] raises ValueError naming it (NaN blocked nothing)."""
    path, _ = depth_picture(tmp_path, "L8")
    with pytest.raises(ValueError, match="threshold"):
        Workspace.from_image(str(path), threshold=threshold)
