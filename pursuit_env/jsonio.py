"""Standard JSON for everything the package writes (results, model configs, metadata).

Python's ``json`` writes ``Infinity`` and ``NaN`` by default, which strict parsers
(JavaScript's ``JSON.parse``, ``jq``, most databases) refuse. Every file the package
writes goes through :func:`write_json`: a non-finite float becomes ``null``, and a sibling
key ``"<key>_reason"`` says what it was and why, so nothing is lost. Writing then uses
``allow_nan=False``, so a non-finite number that slipped through raises instead of being
written.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["to_strict_json", "dumps", "write_json"]

#: The default reason written beside a non-finite value, by the value's kind.
_DEFAULT_REASON = {
    "inf": "was +infinity",
    "-inf": "was -infinity",
    "nan": "was NaN (undefined)",
}


def _kind(x: float) -> str:
    if math.isnan(x):
        return "nan"
    return "inf" if x > 0 else "-inf"


def _is_nonfinite(x: Any) -> bool:
    # numpy floats are float subclasses (float64) or expose __float__ (float32).
    if isinstance(x, bool) or not hasattr(x, "__float__") or isinstance(x, int | str):
        return False
    try:
        return not math.isfinite(float(x))
    except (TypeError, ValueError):
        return False


def to_strict_json(obj: Any, reasons: Mapping[str, str] | None = None) -> Any:
    """Return ``obj`` with every non-finite float replaced by ``None``.

    Parameters
    ----------
    obj
        Nested dicts, lists, tuples, numbers, strings, bools, ``None``, numpy scalars and
        arrays.
    reasons
        Optional reason text per key name, written as ``"<key>_reason"`` beside a key whose
        value was non-finite (e.g. ``{"capture_time": "never captured"}``). Keys not listed
        get the value's kind (``"was +infinity"``, ``"was NaN (undefined)"``).

    Returns
    -------
    object
        Plain Python data that ``json.dumps(..., allow_nan=False)`` accepts. A non-finite
        number inside a list becomes ``None`` there (a list has no sibling key); a
        dict value ``v`` at key ``k`` becomes ``None`` with ``k + "_reason"`` added.
    """
    reasons = dict(reasons or {})

    def walk(x: Any) -> Any:
        if isinstance(x, Mapping):
            out: dict[str, Any] = {}
            for k, v in x.items():
                if _is_nonfinite(v):
                    out[k] = None
                    out[f"{k}_reason"] = reasons.get(str(k), _DEFAULT_REASON[_kind(float(v))])
                else:
                    out[k] = walk(v)
            return out
        if isinstance(x, list | tuple):
            return [walk(v) for v in x]
        if hasattr(x, "tolist") and not isinstance(x, str | bytes):  # numpy arrays/scalars
            return walk(x.tolist())
        if _is_nonfinite(x):
            return None
        if isinstance(x, float | int | str | bool) or x is None:
            return x
        if hasattr(x, "__float__"):
            return float(x)
        if isinstance(x, Path):
            return str(x)
        return x

    return walk(obj)


def dumps(obj: Any, *, reasons: Mapping[str, str] | None = None, indent: int | None = 2) -> str:
    """Serialise ``obj`` as standard JSON (see :func:`to_strict_json`)."""
    return json.dumps(to_strict_json(obj, reasons), indent=indent, allow_nan=False)


def write_json(
    path: str | Path,
    obj: Any,
    *,
    reasons: Mapping[str, str] | None = None,
    indent: int | None = 2,
) -> Path:
    """Write ``obj`` to ``path`` as standard JSON with a trailing newline; return the path.

    The file is written to a temporary sibling first and renamed into place, so a reader
    (or an interrupt) never sees half a file.
    """
    path = Path(path)
    text = dumps(obj, reasons=reasons, indent=indent) + "\n"
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    tmp.replace(path)
    return path
