"""The one place where scalar arguments are checked: a clear ValueError naming the value."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["MAX_CELLS", "at_most", "finite", "non_negative", "positive", "positive_int"]

#: Largest grid a Workspace accepts (about 4 million cells, 2048 x 2048). A larger
#: request fails at once instead of exhausting memory in the field solvers.
MAX_CELLS = 2048 * 2048


def at_most(name: str, value: float, bound: float, why: str) -> float:
    """``value``, or a ValueError naming ``name`` when it exceeds ``bound`` (``why`` says why)."""
    if value > bound:
        raise ValueError(f"{name} = {value!r} is above the limit {bound:g} ({why})")
    return value


def finite(name: str, value: Any) -> float:
    """``float(value)``, or a ValueError naming ``name`` unless it is a finite number.

    Booleans are refused: ``dt=True`` is a mistake, not one second.
    """
    if isinstance(value, bool | np.bool_):
        raise ValueError(f"{name} must be a finite number, got the bool {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return v


def positive(name: str, value: Any) -> float:
    """``float(value)``, or a ValueError naming ``name`` unless finite and > 0."""
    v = finite(name, value)
    if v <= 0.0:
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return v


def non_negative(name: str, value: Any) -> float:
    """``float(value)``, or a ValueError naming ``name`` unless finite and >= 0."""
    v = finite(name, value)
    if v < 0.0:
        raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
    return v


def positive_int(name: str, value: Any) -> int:
    """``int(value)``, or a ValueError naming ``name`` unless an integer >= 1 (not a bool)."""
    if not isinstance(value, int | np.integer) or isinstance(value, bool) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)
