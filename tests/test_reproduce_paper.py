"""scripts/reproduce_paper.py: its statistics on known inputs, and --quick end to end."""

from __future__ import annotations

import json
import math
from pathlib import Path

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
    res = strict_json(tmp_path / "results.json")  # standard JSON: no NaN, no Infinity
    assert [c["scenario"] for c in res["claims"]] == ["A", "A", "A", "B", "B", "B", "C", "D"]
    assert all(isinstance(c["holds"], bool) and c["measured"] and c["rule"] for c in res["claims"])
    md = (tmp_path / "results.md").read_text()
    assert md.count("**holds**") + md.count("**does not hold**") == 8
    assert len(res["sensitivity"]) == 2


def strict_json(path: Path):
    """``path`` parsed as standard JSON: ``NaN``, ``Infinity`` and ``-Infinity`` raise."""

    def refuse(name: str):
        raise ValueError(f"{path.name} holds {name}, which is not JSON")

    return json.loads(path.read_text(), parse_constant=refuse)


def test_results_json_is_standard_json_with_the_reason_for_each_missing_number(tmp_path):
    """Issue 15, item 4: a median of infinite distances and an undefined p-value were
    written as ``Infinity`` and ``NaN``, which strict parsers refuse."""
    claims = [
        rp.Claim(
            "A",
            "11-13",
            "equal",
            "rule",
            {
                "stationary": {
                    "capture_rates": [1.0, 0.0],
                    "mean_capture_times_s": [3.2, math.nan],
                    "relative_spread": math.inf,
                }
            },
            False,
        ),
        rp.Claim(
            "B",
            "17",
            "lock",
            "rule",
            {
                "closed in": "0/2 [0.00, 0.66]",
                "largest distance after closing (m), median": math.inf,
                "p (wave tighter)": np.float64("nan"),
            },
            False,
        ),
    ]
    sens = {
        (10.0, 2.0): {
            "A oscillating captured": 0.5,
            "B 1.05 stayed within 1.5 m": 0.0,
            "B 1.05 late mean distance": math.nan,
        }
    }
    meta = {
        "seeds": "0..1",
        "max_cycles": 30,
        "dt": 0.1,
        "wave": {"wave_speed": 10.0},
        "elapsed_s": 1.0,
        "command": "python scripts/reproduce_paper.py",
    }
    rp.report(claims, {"A": {"Wave / linear": {"captured": "2/2"}}}, sens, meta, tmp_path)
    res = strict_json(tmp_path / "results.json")
    a, b = (c["measured"] for c in res["claims"])
    assert a["stationary"]["mean_capture_times_s"] == [3.2, None]
    assert "captured the target in no episode" in a["stationary"]["mean_capture_times_s_reason"]
    assert a["stationary"]["relative_spread"] is None
    assert "captured the target in no episode" in a["stationary"]["relative_spread_reason"]
    key = "largest distance after closing (m), median"
    assert b[key] is None and "never came within 1.5 m" in b[f"{key}_reason"]
    assert b["p (wave tighter)"] is None and "2 seeds" in b["p (wave tighter)_reason"]
    cell = res["sensitivity"]["a=10,gamma=2"]
    assert cell["B 1.05 late mean distance"] is None and cell["B 1.05 late mean distance_reason"]
    assert cell["A oscillating captured"] == 0.5 and res["claims"][0]["holds"] is False
    assert "does not hold" in (tmp_path / "results.md").read_text()


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["--seeds", "0"], "--seeds"),  # a ZeroDivisionError before
        (["--seeds", "-3"], "--seeds"),
        (["--seeds", "two"], "--seeds"),
        (["--max-cycles", "0"], "--max-cycles"),
        (["--processes", "0"], "--processes"),
    ],
)
def test_a_bad_argument_is_one_line_and_status_2(tmp_path, capsys, argv, option):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as e:
        rp.main([*argv, "--out-dir", str(out)])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"reproduce_paper.py: error: argument {option}: must be an integer >= 1")
    assert not out.exists()


def test_an_out_dir_under_a_file_is_one_line_and_status_2(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    with pytest.raises(SystemExit) as e:
        rp.main(["--quick", "--out-dir", str(tmp_path / "file" / "sub")])
    assert e.value.code == 2
    assert "argument --out-dir: cannot create" in capsys.readouterr().err.strip().splitlines()[-1]
