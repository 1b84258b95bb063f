"""Reading maps given cell by cell: the grid checks and the grey levels of pictures.

Used by :meth:`pursuit_env.workspace.Workspace.from_array`, ``from_ascii`` and
``from_image``: in such a map one element, character or pixel is one cell, so its grid is
fixed by the data and ``cell_size`` sets only the metres per cell.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._validate import MAX_CELLS

__all__ = ["ascii_rows", "check_grid_shape", "grey_levels"]

# Pillow modes of 8 bits per channel that convert("L") turns into grey (ITU-R 601-2 luma
# for colour; alpha dropped), and the 16-bit grey modes read as they are.
_EIGHT_BIT_MODES = frozenset({"1", "L", "LA", "P", "PA", "RGB", "RGBA", "RGBX", "CMYK", "YCbCr"})
_SIXTEEN_BIT_MODES = frozenset({"I;16", "I;16L", "I;16B", "I;16N"})


def grey_levels(im: Any) -> np.ndarray:
    """Grey level of every pixel of a Pillow image as a fraction of white, ``(h, w)`` float.

    Each depth is scaled by its own white: 8-bit levels by 255, 16-bit grey by 65535 (mode
    ``"I;16"``; older Pillow versions open 16-bit grey PNGs as mode ``"I"``, which is taken
    as 16-bit for PNG files only). 1-, 2- and 4-bit grey and palette pictures come from
    Pillow as 8-bit. Pillow reads 16-bit colour PNGs at 8 bits per channel (the high byte).
    Colour becomes grey by Pillow's ``convert("L")`` (ITU-R 601-2 luma); alpha is ignored.

    Raises
    ------
    ValueError
        For modes without a defined white level (32-bit integer ``"I"`` outside PNG, float
        ``"F"``) or that Pillow cannot turn into grey, naming the mode.
    """
    mode = im.mode
    if mode in _SIXTEEN_BIT_MODES or (mode == "I" and im.format == "PNG"):
        return np.asarray(im, dtype=float) / 65535.0
    if mode in _EIGHT_BIT_MODES:
        return np.asarray(im.convert("L"), dtype=float) / 255.0
    raise ValueError(
        f"picture pixels of mode {mode!r} have no defined white level to threshold against; "
        f"allowed: 1-, 8- or 16-bit greyscale, palette, RGB or RGBA pictures (Pillow modes "
        f"{sorted(_EIGHT_BIT_MODES | _SIXTEEN_BIT_MODES)}); save the map as an 8- or 16-bit "
        f"picture"
    )


def check_grid_shape(shape: tuple[int, ...], what: str, unit: str) -> None:
    """Refuse a map given cell by cell whose grid is empty, too small or too large.

    Such a map's grid is fixed by its data (``unit`` is one cell), so unlike a
    :class:`Workspace` given in metres, ``cell_size`` cannot change it: the hint says so.

    Parameters
    ----------
    shape : tuple of int
        ``(ny, nx)`` of the data.
    what : str
        What the data is, for the message ("blocked array", "ASCII map", "picture").
    unit : str
        What one cell of the data is ("each element", "each character", "each pixel").
    """
    ny, nx = shape
    if ny == 0 or nx == 0:
        raise ValueError(
            f"{what} is empty (shape {tuple(shape)}); a map needs at least 3 x 3 cells"
        )
    if ny < 3 or nx < 3:
        raise ValueError(
            f"{what} of {ny} x {nx} cells is too small: a map needs at least 3 x 3 cells "
            f"(the outer ring is wall); {unit} is one cell whatever the cell_size, so give "
            f"a larger {what}"
        )
    if ny * nx > MAX_CELLS:
        raise ValueError(
            f"{what} of {ny} x {nx} = {ny * nx:,} cells exceeds the limit of {MAX_CELLS:,} "
            f"cells; {unit} is one cell whatever the cell_size, so downsample or crop the "
            f"{what} to at most {MAX_CELLS:,} cells (e.g. 2048 x 2048)"
        )


def ascii_rows(text: str) -> np.ndarray:
    """The blocked cells of ASCII art (``#`` blocked, ``.`` free), the top line first.

    See :meth:`pursuit_env.workspace.Workspace.from_ascii` for the rules (stripped lines,
    blank lines only around the rows, a leading byte-order mark ignored) and the errors.

    Returns
    -------
    (ny, nx) bool ndarray
        Row 0 is the first line of the text (the top of the map).
    """
    text = text[1:] if text.startswith("\ufeff") else text
    lines = text.splitlines()
    filled = [k for k, ln in enumerate(lines) if ln.strip()]
    if not filled:
        raise ValueError("ASCII map is empty")
    first, last = filled[0], filled[-1]
    for k in range(first, last + 1):
        if not lines[k].strip():
            raise ValueError(
                f"ASCII map line {k + 1} is blank, between rows of the map; rows must "
                f"be consecutive (blank lines are allowed only before the first row and "
                f"after the last)"
            )
    rows = [ln.strip() for ln in lines[first : last + 1]]
    bad = set("".join(rows)) - {"#", "."}
    if bad:
        k, col = next(
            (k, lines[k].index(c) + 1)
            for k in range(first, last + 1)
            for c in lines[k].strip()
            if c in bad
        )
        raise ValueError(
            f"ASCII map may hold only '#' and '.' ('#' blocked, '.' free), found "
            f"{sorted(bad)} (first at line {k + 1}, column {col})"
        )
    widths = {len(ln) for ln in rows}
    if len(widths) != 1:
        k = next(k for k, ln in enumerate(rows) if len(ln) != len(rows[0]))
        raise ValueError(
            f"ASCII map rows differ in length: {sorted(widths)} (line {first + 1} has "
            f"{len(rows[0])} characters, line {first + k + 1} has {len(rows[k])})"
        )
    check_grid_shape((len(rows), len(rows[0])), "ASCII map", "each character")
    codes = np.frombuffer("".join(rows).encode("ascii"), dtype=np.uint8)
    return (codes == ord("#")).reshape(len(rows), len(rows[0]))
