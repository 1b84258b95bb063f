"""scripts/reproduce_paper.py: its statistics on known inputs, and --quick end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_scripts import load_script

from pursuit_env.rollout import Episode

rp = load_script("reproduce_paper")


def synthetic(positions_e: np.ndarray, d: np.ndarray, dt: float = 0.1) -> Episode:
    T = len(d)
    pos = np.zeros((T, 2, 2))
    pos[:, 1] = positions_e
    pos[:, 0] = positions_e - np.column_stack([d, np.zeros(T)])
    return Episode(
        ("pursuer_0", "evader_0"),
        dt,
        np.arange(T) * dt,
        pos,
        d.reshape(T, 1, 1),
        {"evader_0": None},
        None,
        False,
        False,
        0,
        {},
    )


def test_curvature_of_a_circle():
    t = np.arange(0, 20, 0.1)
    R = 3.0
    xy = np.column_stack([R * np.cos(t / R), R * np.sin(t / R)])  # 1 m/s
    k = rp.curvature(xy, 0.1)
    assert np.median(k[10:-10]) == pytest.approx(1 / R, rel=0.02)


def test_drop_curvature_correlation_detects_coincidence_and_not_chance():
    rng = np.random.default_rng(0)
    dt, T = 0.1, 900
    heading = np.zeros(T)
    turns = np.sort(rng.choice(np.arange(50, T - 50), 12, replace=False))
    for k in turns:
        heading[k:] += rng.choice([-1, 1]) * 1.2
    xy = np.cumsum(np.column_stack([np.cos(heading), np.sin(heading)]) * dt, axis=0)
    rate = np.full(T, -0.02)  # distance grows slowly...
    for k in turns:
        rate[k - 5 : k + 5] = 0.15  # ...and drops at every turn
    d = 5.0 - np.cumsum(rate)
    r, p = rp.curvature_drop_correlation(synthetic(xy, d), seed=1)
    assert r > 0.2 and p < 0.05
    d_shuffled = 5.0 - np.cumsum(np.roll(rate, 200))
    r0, p0 = rp.curvature_drop_correlation(synthetic(xy, d_shuffled), seed=1)
    assert r0 < r and p0 > 0.05


def test_lock_metrics():
    d = np.array([5, 4, 3, 1.4, 1.2, 1.6, 1.0])
    ep = synthetic(np.zeros((7, 2)), d)
    assert rp.closing_time(ep) == 3
    assert rp.max_after_close(ep) == pytest.approx(1.6)
    assert rp.max_after_close(synthetic(np.zeros((3, 2)), np.array([5.0, 4, 3]))) == np.inf
    assert rp.fraction_within(ep, 1.5) == pytest.approx(3 / 7)


def test_wilson_interval():
    lo, hi = rp.wilson(10, 10)
    assert hi == 1.0 and lo == pytest.approx(0.722, abs=1e-3)
    lo, hi = rp.wilson(5, 10)
    assert lo == pytest.approx(0.237, abs=1e-3) and hi == pytest.approx(0.763, abs=1e-3)


def test_quick_run_writes_every_file_with_verdicts(tmp_path):
    pytest.importorskip("matplotlib")
    assert rp.main(["--quick", "--out-dir", str(tmp_path)]) == 0
    assert len(rp.FIGURES) == 5
    for name in rp.FIGURES.values():
        assert (tmp_path / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
    res = json.loads((tmp_path / "results.json").read_text())
    assert [c["scenario"] for c in res["claims"]] == ["A", "A", "A", "B", "B", "B", "C", "D"]
    assert all(isinstance(c["holds"], bool) and c["measured"] and c["rule"] for c in res["claims"])
    md = (tmp_path / "results.md").read_text()
    assert md.count("**holds**") + md.count("**does not hold**") == 8
    assert len(res["sensitivity"]) == 2
