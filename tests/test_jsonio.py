"""Everything the package writes is standard JSON (no Infinity, no NaN)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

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
