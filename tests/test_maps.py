"""Tests of pursuit_env.maps: presets, options, seeding, errors and file loaders."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from pursuit_env.maps import PRESETS, from_array, from_ascii, from_image, load, make_map
from pursuit_env.workspace import Circle, Rectangle, Workspace

# ------------------------------------------------------------------------ helpers

# Grid shapes (rows = y, columns = x) from the table in the maps docstring.
DOCUMENTED_SHAPES = {
    "open": (80, 80),
    "corridor": (64, 192),
    "cluttered": (128, 128),
    "rooms": (128, 128),
    "maze": (128, 128),
    "spiral": (84, 84),
    "serpentine": (84, 80),
    "comb": (24, 60),
}
SEEDED = ("cluttered", "maze")
DETERMINISTIC = ("open", "corridor", "rooms", "spiral", "serpentine", "comb")

# Width 7, height 4 (non-square), asymmetric so a flip would show.
SMALL_ASCII = """
#######
#.#...#
#.....#
#######
"""


@cache
def preset(name: str, seed: int | None = None) -> Workspace:
    """A preset with default options, built once."""
    return make_map(name, seed=seed)


def write_png(path, blocked_top_first: np.ndarray) -> None:
    """Write a black-and-white PNG; pixel row 0 is the top of the map."""
    from PIL import Image

    Image.fromarray(np.where(blocked_top_first, 0, 255).astype(np.uint8)).save(path)


# ------------------------------------------------------------------------ presets


def test_presets_table_is_complete():
    """PRESETS holds exactly the documented map names."""
    assert set(PRESETS) == set(DOCUMENTED_SHAPES)


@pytest.mark.parametrize("name", sorted(DOCUMENTED_SHAPES))
def test_preset_builds_connected_with_documented_shape(name):
    """Each preset builds, has one free component and the documented grid shape."""
    ws = preset(name)
    assert isinstance(ws, Workspace)
    assert ws.shape == DOCUMENTED_SHAPES[name]
    assert ws.n_components == 1
    assert ws.name == name
    ny, nx = ws.shape
    assert ws.width == pytest.approx(nx * ws.cell_size)
    assert ws.height == pytest.approx(ny * ws.cell_size)
    assert ws.occupancy[0].all() and ws.occupancy[-1].all()
    assert ws.occupancy[:, 0].all() and ws.occupancy[:, -1].all()


@pytest.mark.parametrize(
    ("name", "lo", "hi"),
    [("open", 0.9, 1.0), ("corridor", 0.4, 0.8), ("cluttered", 0.5, 0.95), ("rooms", 0.8, 0.99)]
    + [("maze", 0.5, 0.95)],
)
def test_preset_free_fraction_is_reasonable(name, lo, hi):
    """The free fraction of each preset is neither tiny nor everything."""
    assert lo <= preset(name).free.mean() <= hi


@pytest.mark.parametrize("name", SEEDED)
@pytest.mark.parametrize("seed", [1, 2, 3, 12345])
def test_seeded_presets_connected_for_many_seeds(name, seed):
    """cluttered and maze keep free space connected whatever the seed."""
    ws = preset(name, seed)
    assert ws.n_components == 1
    assert ws.shape == (128, 128)
    assert ws.free.mean() >= 0.5


@pytest.mark.parametrize("name", SEEDED)
@pytest.mark.parametrize("seed", [0, 1, 7])
def test_same_seed_same_map(name, seed):
    """Building twice with the same seed gives identical occupancy and shapes."""
    a = make_map(name, seed=seed)
    b = make_map(name, seed=seed)
    np.testing.assert_array_equal(a.occupancy, b.occupancy)
    assert a.obstacles == b.obstacles


@pytest.mark.parametrize("name", SEEDED)
def test_different_seeds_differ(name):
    """Different seeds give pairwise different layouts."""
    grids = [preset(name, s).occupancy for s in (0, 1, 2, 3)]
    for i in range(len(grids)):
        for j in range(i + 1, len(grids)):
            assert not np.array_equal(grids[i], grids[j]), (i, j)


@pytest.mark.parametrize("name", SEEDED)
def test_seed_none_equals_seed_zero(name):
    """The default seed is 0."""
    np.testing.assert_array_equal(make_map(name).occupancy, preset(name, 0).occupancy)
    np.testing.assert_array_equal(make_map(name, seed=None).occupancy, preset(name, 0).occupancy)


@pytest.mark.parametrize("name", DETERMINISTIC)
def test_deterministic_presets_repeat(name):
    """Deterministic presets are the same every time."""
    np.testing.assert_array_equal(make_map(name).occupancy, make_map(name).occupancy)


@pytest.mark.parametrize("n_obstacles", [0, 1, 5, 18, 30])
def test_cluttered_holds_exactly_n_obstacles(n_obstacles):
    """cluttered places exactly n_obstacles rectangles/discs, inside the room."""
    ws = make_map("cluttered", seed=4, n_obstacles=n_obstacles)
    assert len(ws.obstacles) == n_obstacles
    assert all(isinstance(s, Rectangle | Circle) for s in ws.obstacles)
    assert ws.n_components == 1
    assert ws.free.mean() >= 0.5
    if n_obstacles == 0:
        np.testing.assert_array_equal(
            ws.occupancy, make_map("open", width=32.0, height=32.0).occupancy
        )


def test_cluttered_shape_sizes_respect_options():
    """Obstacle sizes stay within [min_size, max_size]."""
    ws = make_map("cluttered", seed=9, min_size=1.5, max_size=2.5, n_obstacles=12)
    for s in ws.obstacles:
        if isinstance(s, Rectangle):
            dims = (s.x1 - s.x0, s.y1 - s.y0)
        else:
            dims = (2 * s.r,)
        assert all(1.5 - 1e-9 <= d <= 2.5 + 1e-9 for d in dims)


def test_cluttered_impossible_request_raises():
    """A request that cannot keep half the room free raises ValueError."""
    with pytest.raises(ValueError, match="could not place"):
        make_map("cluttered", size=8.0, n_obstacles=3, min_size=7.0, max_size=8.0)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"n_obstacles": -1}, "n_obstacles"),
        ({"min_size": 0.0}, "min_size"),
        ({"min_size": 3.0, "max_size": 2.0}, "min_size"),
    ],
)
def test_cluttered_bad_options(options, match):
    """Bad cluttered options raise ValueError."""
    with pytest.raises(ValueError, match=match):
        make_map("cluttered", **options)


@pytest.mark.parametrize(("n_cells", "size"), [(8, 32.0), (4, 16.0), (5, 20.0)])
@pytest.mark.parametrize("seed", [0, 3])
def test_maze_is_a_perfect_maze(n_cells, size, seed):
    """A perfect maze keeps all internal walls but n_cells**2 - 1 (a spanning tree)."""
    ws = make_map("maze", seed=seed, n_cells=n_cells, size=size)
    internal_walls = 2 * n_cells * (n_cells - 1)
    assert len(ws.obstacles) == internal_walls - (n_cells**2 - 1)
    assert ws.n_components == 1
    # The centre of every maze cell is free.
    pitch = size / n_cells
    c = (np.arange(n_cells) + 0.5) * pitch
    gx, gy = np.meshgrid(c, c)
    assert ws.is_free(np.column_stack([gx.ravel(), gy.ravel()])).all()


def free_and_blocked_runs(line: np.ndarray) -> tuple[list[int], list[int]]:
    """Lengths of the runs of free and of blocked cells along a 1-D free mask."""
    edges = np.flatnonzero(np.diff(line.astype(int))) + 1
    runs = np.split(line, edges)
    return [len(r) for r in runs if r[0]], [len(r) for r in runs if not r[0]]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_maze_walls_one_metre_corridors_three(seed):
    """Along a line through maze column 0, walls are 1 m thick and free stretches between
    two walls are 3 m plus whole 4 m maze cells."""
    ws = preset("maze", seed)
    h = ws.cell_size
    col = ws.free[:, int(2.0 / h)]
    free, blocked = free_and_blocked_runs(col)
    inner_walls = blocked[1:-1]  # the first and last blocked runs are the outer ring
    assert inner_walls, "no wall crosses maze column 0"
    assert all(b * h == pytest.approx(1.0) for b in inner_walls)
    between = free[1:-1] if len(free) > 2 else []
    assert all((f * h + 1.0) % 4.0 == pytest.approx(0.0) for f in between), free
    # The first and last stretches run from the outer ring (0.25 m thick) to a wall.
    assert (free[0] * h + 0.75) % 4.0 == pytest.approx(0.0)
    assert (free[-1] * h + 0.75) % 4.0 == pytest.approx(0.0)


@pytest.mark.parametrize(
    ("options", "match"),
    [({"n_cells": 1}, "n_cells"), ({"wall": 4.0}, "thinner"), ({"wall": 5.0}, "thinner")],
)
def test_maze_bad_options(options, match):
    """Bad maze options raise ValueError."""
    with pytest.raises(ValueError, match=match):
        make_map("maze", **options)


def test_rooms_has_four_rooms_joined_by_doorways():
    """The wall cross is blocked, its four doorways are free, all rooms connect."""
    ws = preset("rooms")
    s = 32.0
    walls = np.array(
        [[s / 2, 2.0], [s / 2, s / 2], [2.0, s / 2], [s - 2.0, s / 2], [s / 2, s - 2.0]]
    )
    doors = np.array([[s / 2, s / 4], [s / 2, 3 * s / 4], [s / 4, s / 2], [3 * s / 4, s / 2]])
    rooms = np.array([[8.0, 8.0], [24.0, 8.0], [8.0, 24.0], [24.0, 24.0]])
    assert not ws.is_free(walls).any()
    assert ws.is_free(doors).all()
    labels = ws.component_of(rooms)
    assert (labels > 0).all() and len(set(labels.tolist())) == 1


def test_open_room_has_only_the_wall():
    """The open preset blocks just the outer ring."""
    ws = preset("open")
    assert ws.obstacles == ()
    assert ws.occupancy.sum() == 2 * 80 + 2 * 78


# ------------------------------------------------------------------------ options


@pytest.mark.parametrize(
    ("name", "options", "shape"),
    [
        ("open", {"width": 30.0, "height": 10.0}, (40, 120)),
        ("open", {"width": 5.0, "height": 12.0, "cell_size": 0.5}, (24, 10)),
        ("corridor", {"length": 10.0, "hall": 5.0, "height": 8.0, "corridor_width": 2.0}, (32, 80)),
        ("corridor", {"cell_size": 0.5}, (32, 96)),
        ("cluttered", {"size": 16.0, "n_obstacles": 6}, (64, 64)),
        ("rooms", {"size": 16.0, "door": 2.0}, (64, 64)),
        ("maze", {"size": 16.0, "n_cells": 4}, (64, 64)),
        ("maze", {"cell_size": 0.5}, (64, 64)),
    ],
)
def test_options_change_the_grid(name, options, shape):
    """Size and cell_size options give the expected (ny, nx) grid, still connected."""
    ws = make_map(name, **options)
    assert ws.shape == shape
    assert ws.n_components == 1


def test_open_non_square_axes():
    """A wide open room is wide in x (columns), not in y (rows)."""
    ws = make_map("open", width=30.0, height=10.0)
    assert (ws.width, ws.height) == (30.0, 10.0)
    assert ws.is_free(np.array([29.0, 5.0]))
    assert not ws.is_free(np.array([5.0, 29.0]))


# ------------------------------------------------------------------------ corridor


def test_corridor_open_end_to_end():
    """A point in the left hall and one in the right hall share a component."""
    ws = preset("corridor")
    left, mid, right = ws.component_of(np.array([[6.0, 8.0], [24.0, 8.0], [42.0, 8.0]]))
    assert left > 0 and left == mid == right
    # The corridor block is solid above and below the passage.
    assert not ws.is_free(np.array([[24.0, 3.0], [24.0, 13.0], [12.5, 5.9], [35.5, 10.1]])).any()


def test_corridor_is_four_metres_wide():
    """At the middle of the corridor exactly 4 m of free cells lie across it."""
    ws = preset("corridor")
    col = ws.free[:, int(24.0 / ws.cell_size)]
    assert col.sum() * ws.cell_size == pytest.approx(4.0)
    rows = np.flatnonzero(col)
    assert rows.min() * ws.cell_size == pytest.approx(6.0)
    assert (rows.max() + 1) * ws.cell_size == pytest.approx(10.0)
    assert np.all(np.diff(rows) == 1)


@pytest.mark.parametrize(
    ("corridor_width", "cell_size"), [(1.0, 1.0), (0.5, 1.0), (1.5, 2.0), (0.2, 0.25)]
)
def test_corridor_closing_at_coarse_cell_size_raises(corridor_width, cell_size):
    """A corridor the grid cannot resolve closes; make_map raises naming cell_size."""
    with pytest.raises(ValueError, match="cell_size") as info:
        make_map("corridor", corridor_width=corridor_width, cell_size=cell_size)
    assert "2 components" in str(info.value)


def test_corridor_just_resolved_stays_open():
    """A corridor of a few cells is still open."""
    ws = make_map("corridor", corridor_width=3.0, cell_size=1.0)
    assert ws.n_components == 1


def test_corridor_wider_than_room_raises():
    """corridor_width >= height raises ValueError."""
    with pytest.raises(ValueError, match="corridor_width"):
        make_map("corridor", corridor_width=16.0)


# ------------------------------------------------------------------------ errors


@pytest.mark.parametrize("name", ["Open", "forest", "", "ascii:#.#"])
def test_unknown_map_name(name):
    """An unknown name raises ValueError listing all allowed names."""
    with pytest.raises(ValueError, match="unknown map") as info:
        make_map(name)
    for allowed in PRESETS:
        assert repr(allowed) in str(info.value)


@pytest.mark.parametrize(
    ("name", "option"),
    [("open", "size"), ("corridor", "n_obstacles"), ("cluttered", "width"), ("maze", "door")]
    + [("rooms", "colour")],
)
def test_unknown_option(name, option):
    """An option the preset does not take raises TypeError naming it."""
    with pytest.raises(TypeError, match=rf"unknown option\(s\) \['{option}'\]"):
        make_map(name, **{option: 1.0})


@pytest.mark.parametrize("name", DETERMINISTIC)
@pytest.mark.parametrize("seed", [0, 3])
def test_seed_for_deterministic_preset(name, seed):
    """Passing a seed to a deterministic preset raises ValueError."""
    with pytest.raises(ValueError, match="deterministic"):
        make_map(name, seed=seed)


def test_bad_cell_size_option():
    """An invalid cell_size option reaches Workspace validation."""
    with pytest.raises(ValueError, match="cell_size"):
        make_map("open", cell_size=-0.25)
    with pytest.raises(ValueError, match="whole number of cells"):
        make_map("open", cell_size=0.3)


# ------------------------------------------------------------------------ loaders


def test_loader_aliases():
    """maps.from_array/from_ascii/from_image are the Workspace constructors."""
    assert from_array == Workspace.from_array
    assert from_ascii == Workspace.from_ascii
    assert from_image == Workspace.from_image


@pytest.mark.parametrize("dtype", [bool, np.uint8, np.int64])
def test_load_npy_round_trip(tmp_path, dtype):
    """A saved .npy array loads as from_array would build it (row 0 at y = 0)."""
    rng = np.random.default_rng(11)
    arr = (rng.random((9, 14)) < 0.2).astype(dtype)
    path = tmp_path / "blocks.npy"
    np.save(path, arr)
    ws = load(path, cell_size=0.5)
    ref = from_array(arr, 0.5)
    np.testing.assert_array_equal(ws.occupancy, ref.occupancy)
    assert ws.shape == (9, 14) and ws.cell_size == 0.5
    assert ws.name == "blocks"


def test_load_txt_round_trip(tmp_path):
    """A saved ASCII .txt file loads as from_ascii would build it."""
    path = tmp_path / "small.txt"
    path.write_text(SMALL_ASCII)
    ws = load(str(path), cell_size=2.0)
    np.testing.assert_array_equal(ws.occupancy, from_ascii(SMALL_ASCII, 2.0).occupancy)
    assert ws.shape == (4, 7)
    assert not ws.is_free(np.array([5.0, 5.0]))  # the '#' on the second line, at iy = 2
    assert ws.name == "small"


def test_load_png_round_trip(tmp_path):
    """A saved PNG loads like the equivalent ASCII map (top pixel row = top)."""
    lines = [ln for ln in SMALL_ASCII.split() if ln]
    top_first = np.array([[c == "#" for c in ln] for ln in lines])
    path = tmp_path / "small.png"
    write_png(path, top_first)
    ws = load(path)
    np.testing.assert_array_equal(ws.occupancy, from_ascii(SMALL_ASCII).occupancy)
    np.testing.assert_array_equal(ws.occupancy, from_image(str(path)).occupancy)
    np.testing.assert_array_equal(ws.occupancy, from_array(top_first[::-1]).occupancy)
    assert ws.name == "small"


def test_load_suffix_is_case_insensitive(tmp_path):
    """.TXT and .NPY load like their lower-case forms."""
    (tmp_path / "a.TXT").write_text(SMALL_ASCII)
    np.testing.assert_array_equal(
        load(tmp_path / "a.TXT").occupancy, from_ascii(SMALL_ASCII).occupancy
    )
    arr = np.zeros((5, 6), dtype=bool)
    arr[2, 3] = True
    np.save(tmp_path / "b.npy", arr)
    (tmp_path / "b.npy").rename(tmp_path / "b.NPY")
    np.testing.assert_array_equal(load(tmp_path / "b.NPY").occupancy, from_array(arr).occupancy)


@pytest.mark.parametrize("suffix", [".csv", ".jpeg", ".npz", ""])
def test_load_unknown_suffix(tmp_path, suffix):
    """An unknown file type raises ValueError listing the allowed suffixes."""
    path = tmp_path / f"map{suffix}"
    path.write_text("#####\n#...#\n#####\n")
    with pytest.raises(ValueError, match="unknown map file type") as info:
        load(path)
    for allowed in (".npy", ".png", ".txt"):
        assert allowed in str(info.value)


# ------------------------------------------------------------------------ file-map errors


@pytest.mark.parametrize("shape", [(0, 0), (0, 5), (4, 0)])
def test_load_empty_npy(tmp_path, shape):
    """An empty .npy says it is empty (it said "width must be finite and > 0")."""
    path = tmp_path / "empty.npy"
    np.save(path, np.zeros(shape, dtype=bool))
    with pytest.raises(ValueError, match="empty") as info:
        load(path)
    assert "finite" not in str(info.value) and str(shape) in str(info.value)


def write_map(tmp_path, suffix: str, blocked_top_first: np.ndarray):
    """Save a map (row 0 = top) as .npy, .png or .txt; return the path."""
    path = tmp_path / f"m{suffix}"
    if suffix == ".npy":
        np.save(path, blocked_top_first[::-1])
    elif suffix == ".png":
        write_png(path, blocked_top_first)
    else:
        path.write_text("\n".join("".join("#" if b else "." for b in r) for r in blocked_top_first))
    return path


@pytest.mark.parametrize("suffix", [".npy", ".png", ".txt"])
def test_load_too_small_file_map_hint(tmp_path, suffix):
    """A file map under 3 x 3 cells is told to grow, not to change cell_size (it cannot)."""
    path = write_map(tmp_path, suffix, np.ones((2, 6), dtype=bool))
    with pytest.raises(ValueError, match="too small") as info:
        load(path, cell_size=0.25)
    msg = str(info.value)
    assert "2 x 6" in msg and "smaller cell_size" not in msg
    assert "whatever the cell_size" in msg


@pytest.mark.parametrize("suffix", [".npy", ".png", ".txt"])
def test_load_too_large_file_map_hint(tmp_path, suffix):
    """A file map over MAX_CELLS is told to downsample or crop, not to change cell_size."""
    from pursuit_env.workspace import MAX_CELLS

    blocked = np.zeros((3, MAX_CELLS // 3 + 1), dtype=bool)
    path = write_map(tmp_path, suffix, blocked)
    with pytest.raises(ValueError, match="exceeds the limit") as info:
        load(path, cell_size=0.25)
    msg = str(info.value)
    assert "larger cell_size" not in msg and "downsample" in msg


def test_load_txt_with_utf8_bom(tmp_path):
    """A .txt map saved as UTF-8 with a byte-order mark (Windows Notepad) loads."""
    path = tmp_path / "bom.txt"
    path.write_text(SMALL_ASCII.lstrip("\n"), encoding="utf-8-sig")
    assert path.read_bytes()[:3] == b"\xef\xbb\xbf"
    np.testing.assert_array_equal(load(path).occupancy, from_ascii(SMALL_ASCII).occupancy)


def test_load_txt_blank_line_inside_is_refused(tmp_path):
    """A blank line between rows of a .txt map is an error naming the line."""
    path = tmp_path / "gap.txt"
    path.write_text("#######\n#.#...#\n\n#.....#\n#######\n")
    with pytest.raises(ValueError, match="line 3 is blank"):
        load(path)


def test_load_txt_that_is_not_utf8(tmp_path):
    """A .txt map that is not UTF-8 text raises ValueError naming the file."""
    path = tmp_path / "latin.txt"
    path.write_bytes("#####\n#.\xe9.#\n#####\n".encode("latin-1"))
    with pytest.raises(ValueError, match="UTF-8") as info:
        load(path)
    assert "latin.txt" in str(info.value)


def test_load_png_16_bit(tmp_path):
    """A 16-bit grey PNG loads with its walls (it lost every wall at 20% grey)."""
    from PIL import Image

    lines = [ln for ln in SMALL_ASCII.split() if ln]
    top_first = np.array([[c == "#" for c in ln] for ln in lines])
    path = tmp_path / "deep.png"
    Image.fromarray(np.where(top_first, 13107, 65535).astype(np.uint16)).save(path)
    np.testing.assert_array_equal(load(path).occupancy, from_ascii(SMALL_ASCII).occupancy)


# --- the corridor family -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "options", "message"),
    [
        ("spiral", {"size": 6}, "size must be an odd integer >= 5"),
        ("spiral", {"size": 3}, "size must be an odd integer >= 5"),
        ("serpentine", {"legs": 1}, "legs must be an integer >= 2"),
        ("serpentine", {"leg": 1}, "leg must be an integer >= 2"),
        ("comb", {"teeth": 0}, "teeth must be an integer >= 1"),
        ("comb", {"depth": 0}, "depth must be an integer >= 1"),
        ("spiral", {"corridor_width": 1.0, "cell_size": 0.3}, "whole number of cells"),
    ],
)
def test_corridor_maps_refuse_bad_options(name, options, message):
    with pytest.raises(ValueError, match=message):
        make_map(name, **options)


@pytest.mark.parametrize("name", ["spiral", "serpentine", "comb"])
@pytest.mark.parametrize("cell_size", [1.0, 0.5, 0.25])
def test_corridor_maps_are_one_corridor_wide_with_their_ends_free(name, cell_size):
    from pursuit_env import maps

    lattice = {
        "spiral": lambda: maps.lattice_spiral(21),
        "serpentine": lambda: maps.lattice_serpentine(10, 18),
        "comb": lambda: maps.lattice_comb(6, 3),
    }[name]
    blocked, start, end = lattice()
    ws = make_map(name, cell_size=cell_size)
    assert ws.shape == (blocked.shape[0] / cell_size, blocked.shape[1] / cell_size)
    for square in (start, end):
        assert not blocked[square] and ws.is_free(maps.lattice_point(ws, square))
    # the far end is a dead end: one free neighbour on the lattice
    y, x = end
    assert sum(not blocked[y + dy, x + dx] for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0))) == 1
