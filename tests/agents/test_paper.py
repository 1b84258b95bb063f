"""agents.paper: the experiments' episodes in workers and the report's standard JSON."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from agents.paper.episodes import Run, corridor_room, corridor_starts, kw, play_all
from agents.paper.report import write_results
from agents.paper.scenarios import Claim


def strict_json(path: Path):
    """``path`` parsed as standard JSON: ``NaN``, ``Infinity`` and ``-Infinity`` raise."""

    def refuse(name: str):
        raise ValueError(f"{path.name} holds {name}, which is not JSON")

    return json.loads(path.read_text(), parse_constant=refuse)


def test_the_corridor_room_and_its_starts():
    ws = corridor_room()
    starts = corridor_starts(3)
    assert (ws.width, ws.height) == (30.0, 20.0)
    assert ws.is_free(np.array([starts["pursuer_0"], starts["evader_0"]])).all()
    assert not ws.is_free(np.array([[15.0, 3.5], [15.0, 7.5]])).any()  # floor and roof
    assert corridor_starts(3) == starts != corridor_starts(4)


def test_episodes_are_the_same_in_worker_processes():
    runs = [
        Run("WavePursuer", kw(), "SinusoidalTarget", kw(speed=0.1), "corridor_room", 2.0, 20,
            True, 0, "corridor"),
        Run("HarmonicPursuer", kw(), "RandomEvader", kw(risk_level=0.6), "cluttered", 1.2, 20,
            False, 1, "random"),
    ]  # fmt: skip
    here, there = play_all(runs, 1), play_all(runs, 2)  # workers import agents.paper
    for a, b in zip(here, there, strict=True):
        assert np.array_equal(a.positions, b.positions, equal_nan=True)


def test_results_json_is_standard_json_with_the_reason_for_each_missing_number(tmp_path):
    """A median of infinite distances and an undefined p-value were written as ``Infinity``
    and ``NaN``, which strict parsers refuse."""
    claims = [
        Claim(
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
        Claim(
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
    sweep = {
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
    write_results(claims, {"A": {"Wave / linear": {"captured": "2/2"}}}, sweep, meta, tmp_path)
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
