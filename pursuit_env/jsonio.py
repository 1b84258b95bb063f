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
import os
import tempfile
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
    # numpy floats are float subclasses (float64) or expose __float__ (float32). An array is
    # never a scalar here, even of one element (numpy < 1.25 converts those with float()).
    if isinstance(x, bool) or not hasattr(x, "__float__") or isinstance(x, int | str):
        return False
    if getattr(x, "ndim", 0) > 0:
        return False
    try:
        return not math.isfinite(float(x))
    except (TypeError, ValueError):
        return False


_LIST_REASON = "null where the value was not a finite number"


def _holds_nonfinite(x: Any) -> bool:
    """True for a list, tuple or array holding a non-finite number at any depth."""
    if hasattr(x, "tolist") and not isinstance(x, str | bytes) and not _is_nonfinite(x):
        x = x.tolist()
    if isinstance(x, list | tuple):
        return any(_is_nonfinite(v) or _holds_nonfinite(v) for v in x)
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
        dict value at key ``k`` becomes ``None`` with ``k + "_reason"`` beside it; a list
        (or array) at key ``k`` that holds non-finite numbers keeps its place, with each of
        them ``None``, and gets one ``k + "_reason"`` for all. Where the mapping already
        holds a ``k + "_reason"``, that one is kept.
    """
    reasons = dict(reasons or {})

    def walk(x: Any) -> Any:
        if isinstance(x, Mapping):
            out: dict[str, Any] = {}
            for k, v in x.items():
                if _is_nonfinite(v):
                    out[k] = None
                    reason = reasons.get(str(k), _DEFAULT_REASON[_kind(float(v))])
                else:
                    out[k] = walk(v)
                    if not _holds_nonfinite(v):
                        continue
                    reason = reasons.get(str(k), _LIST_REASON)
                # A reason the data already carries beside the key is kept, not overwritten.
                if f"{k}_reason" not in x:
                    out[f"{k}_reason"] = reason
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
    # A unique temporary per writer, so two writers of one path never share one.
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
