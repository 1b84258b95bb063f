"""Everything the package writes is standard JSON (no Infinity, no NaN)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pursuit_env import jsonio


def strict_loads(text: str):
    def refuse(name: str):
        raise ValueError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def test_non_finite_values_become_null_with_a_reason(tmp_path):
    data = {
        "capture_time": math.inf,
        "mean": np.float64("nan"),
        "low": np.float32("-inf"),
        "rates": [1.0, math.inf, np.nan],
        "nested": {"p": np.array([0.5, np.inf])},
        "n": np.int64(3),
        "ok": True,
        "name": "x",
    }
    path = jsonio.write_json(tmp_path / "r.json", data, reasons={"capture_time": "never caught"})
    out = strict_loads(path.read_text())
    assert out["capture_time"] is None and out["capture_time_reason"] == "never caught"
    assert out["mean"] is None and "NaN" in out["mean_reason"]
    assert out["low"] is None and "-infinity" in out["low_reason"]
    assert out["rates"] == [1.0, None, None] and "finite" in out["rates_reason"]
    assert out["nested"]["p"] == [0.5, None] and "p_reason" in out["nested"]
    assert out["n"] == 3 and out["ok"] is True and out["name"] == "x"
    assert not list(tmp_path.glob(".*.tmp"))  # written through a temporary, then renamed


def test_plain_json_would_not_be_strict():
    """The hazard the module exists for: the standard library writes Infinity by default."""
    with pytest.raises(ValueError, match="Infinity"):
        strict_loads(json.dumps({"x": math.inf}))
    assert strict_loads(jsonio.dumps({"x": math.inf})) == {"x": None, "x_reason": "was +infinity"}


def test_a_reason_the_data_carries_is_kept_and_finite_lists_get_none():
    data = {"t": math.inf, "t_reason": "never caught", "ok": [1.0, 2.0], "m": [[1.0, math.nan]]}
    out = strict_loads(jsonio.dumps(data, reasons={"m": "undefined for one seed"}))
    assert out == {
        "t": None,
        "t_reason": "never caught",
        "ok": [1.0, 2.0],
        "m": [[1.0, None]],
        "m_reason": "undefined for one seed",
    }


def test_writers_of_one_path_use_separate_temporaries(tmp_path, monkeypatch):
    """A failed write leaves neither its temporary nor a half file behind."""
    target = tmp_path / "x.json"
    jsonio.write_json(target, {"a": 1})

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(jsonio.os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        jsonio.write_json(target, {"a": 2})
    assert strict_loads(target.read_text()) == {"a": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.json"]


# --- properties: any data, standard JSON, nothing lost ---------------------------------------


_KEYS = st.text(alphabet="ab_reason", min_size=1, max_size=8)  # "a" and "a_reason" collide
_FLOATS = st.floats(allow_nan=True, allow_infinity=True)
_LEAVES = st.one_of(
    _FLOATS,
    _FLOATS.map(np.float64),
    st.floats(allow_nan=True, allow_infinity=True, width=32).map(np.float32),
    st.integers(-(2**70), 2**70),
    st.integers(-(2**31), 2**31).map(np.int64),
    st.booleans(),
    st.none(),
    st.text(max_size=5),
    st.lists(_FLOATS, max_size=4).map(lambda v: np.array(v, dtype=float)),
)
_DATA = st.recursive(
    _LEAVES,
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(_KEYS, kids, max_size=4),
    max_leaves=20,
)


def _nonfinite(x) -> bool:
    return isinstance(x, float | np.floating) and not math.isfinite(x)


def _holds_nonfinite(x) -> bool:
    if isinstance(x, np.ndarray):
        x = x.tolist()
    return isinstance(x, list) and any(_nonfinite(v) or _holds_nonfinite(v) for v in x)


def _expected(x):
    """The documented output: non-finite -> None, a reason beside each key that held one
    (or a list holding one) unless the data carries it, everything else unchanged."""
    if isinstance(x, dict):
        out = {k: _expected(v) for k, v in x.items()}
        for k, v in x.items():
            if (_nonfinite(v) or _holds_nonfinite(v)) and f"{k}_reason" not in x:
                out[f"{k}_reason"] = out.get(f"{k}_reason")  # a string; checked below
        return out
    if isinstance(x, np.ndarray):
        return _expected(x.tolist())
    if isinstance(x, list):
        return [_expected(v) for v in x]
    if _nonfinite(x):
        return None
    if isinstance(x, np.generic):
        return x.item()
    return x


def _same(got, want, data) -> None:
    if isinstance(want, dict):
        assert isinstance(got, dict) and set(got) == set(want), (got, want)
        for k, w in want.items():
            if k not in data:  # a reason the writer added
                assert isinstance(got[k], str) and got[k], (k, got)
            else:
                _same(got[k], w, data[k])
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), (got, want)
        inner = data.tolist() if isinstance(data, np.ndarray) else data
        for g, w, d in zip(got, want, inner, strict=True):
            _same(g, w, d)
    elif isinstance(want, float):
        assert isinstance(got, float) and got == want, (got, want)  # every finite bit kept
    else:
        assert got == want and type(got) is type(want), (got, want)


@settings(max_examples=300, deadline=None, derandomize=True, database=None)
@given(data=st.dictionaries(_KEYS, _DATA, max_size=5))
def test_any_data_is_written_as_standard_json_losing_nothing(tmp_path_factory, data):
    """Whatever the data holds (NaN, +-inf, numpy scalars and arrays, nested lists and
    dicts, keys that collide with the reasons' names), the file parses with non-standard
    constants refused, finite numbers round-trip exactly, and each null has its reason."""
    path = jsonio.write_json(tmp_path_factory.mktemp("j") / "x.json", data)
    got = strict_loads(path.read_text())
    _same(got, _expected(data), data)
    assert strict_loads(jsonio.dumps(data)) == got


@pytest.mark.parametrize("interrupt", [KeyboardInterrupt, SystemExit])
def test_an_interrupted_write_keeps_the_old_file_and_leaves_no_temporary(
    tmp_path, monkeypatch, interrupt
):
    """Ctrl-C (or an exit) between writing and renaming: the old file stays whole."""
    target = jsonio.write_json(tmp_path / "model.json", {"steps": 1})
    real = jsonio.os.replace

    def interrupted(*args, **kwargs):
        raise interrupt()

    monkeypatch.setattr(jsonio.os, "replace", interrupted)
    with pytest.raises(interrupt):
        jsonio.write_json(target, {"steps": 2, "loss": math.nan})
    monkeypatch.setattr(jsonio.os, "replace", real)
    assert strict_loads(target.read_text()) == {"steps": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.json"]


def test_a_one_element_array_keeps_its_shape():
    """``[inf]`` as an array is ``[null]``, as the same list is, at every numpy version."""
    data = {"x": np.array([math.inf]), "y": [math.inf]}
    out = strict_loads(jsonio.dumps(data))
    assert out["x"] == out["y"] == [None]
    assert out["x_reason"] == out["y_reason"]
