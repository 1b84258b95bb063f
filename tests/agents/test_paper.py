"""agents.paper: the experiments' maps, episodes in workers, the saturated pursuers, the
claims' rules on synthetic inputs and the report's standard JSON."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from agents.paper.episodes import (
    RING_CORRIDOR,
    Run,
    corridor_room,
    corridor_starts,
    kw,
    play,
    play_all,
    ring_room,
    ring_starts,
    saddle_lever,
)
from agents.paper.report import write_results
from agents.paper.saturated import GAIN, SaturatedHarmonic, saturated_velocity
from agents.paper.scenarios import (
    A_TARGETS,
    TUNING_SEEDS,
    VERDICT_SEEDS,
    Claim,
    b3_holds,
)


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


def test_the_ring_room_gives_the_target_a_lever_of_one_on_the_saddle():
    ws = ring_room()
    starts = ring_starts(3)
    assert (ws.width, ws.height) == (24.0, 14.0)
    assert ws.is_free(np.array([starts["pursuer_0"], starts["evader_0"]])).all()
    assert not ws.is_free(np.array([[12.0, 7.0]])).any()  # the block inside the ring
    x0, x1, y0, y1 = RING_CORRIDOR
    assert x0 < starts["pursuer_0"][0] < x1 and y0 < starts["pursuer_0"][1] < y1
    lever, saddles = saddle_lever(ws, 2.0, (4.5, 19.5), 12.0, (11.0, 15.0))
    assert lever >= 0.95  # docs/paper/protocol.md: 1.00
    assert saddles[0] == pytest.approx(13.0, abs=0.1)  # opposite the target: 24 - x
    old, _ = saddle_lever(corridor_room(), 5.5, (5.5, 24.5), 14.0, (14.0, 18.0))
    assert old < 0.35  # the old map: about 1:4


def test_the_oscillation_outruns_the_pursuer():
    _, params = A_TARGETS["oscillating"]
    p = dict(params)
    assert 4 * p["frequency"] * p["amplitude"] >= 1.0  # 4 f A >= v_p
    assert p["speed"] == 0.0 and p["heading"] == pytest.approx(math.pi / 2)  # along x


def test_saturated_descent_is_min_of_top_speed_and_gain_times_gradient():
    assert np.allclose(saturated_velocity(np.array([3e-9, 4e-9]), 1e8, 1.0), [0.3, 0.4])
    assert np.allclose(saturated_velocity(np.array([3.0, 4.0]), 1e8, 1.0), [0.6, 0.8])
    assert np.array_equal(saturated_velocity(np.zeros(2), GAIN, 1.0), np.zeros(2))
    with pytest.raises(ValueError, match="gain"):
        SaturatedHarmonic(gain=0.0)
    # The gain of the protocol: saturated 1 m from the saddle with the target at its mean.
    from pursuit_env.fields import HarmonicField

    f = HarmonicField(ring_room(), target_radius=0.5).reset(np.array([[13.0, 12.0]]))
    g = np.linalg.norm(f.gradient(np.array([[10.0, 2.0], [12.0, 2.0]])), axis=1)
    assert np.all(0.8 < GAIN * g) and np.all(GAIN * g < 1.3)


def test_a_saturated_pursuer_slows_at_the_saddle_and_runs_at_top_speed_away_from_it():
    run = Run("SaturatedHarmonic", kw(), "StationaryTarget", kw(), "ring_room", 2.0, 40,
              True, 0, "ring")  # fmt: skip
    ep = play(run)
    speed = np.linalg.norm(np.diff(ep.positions[:, 0], axis=0), axis=1) / ep.dt
    assert speed.max() == pytest.approx(1.0, abs=1e-6)
    assert speed[0] < 1.0  # starts near the saddle (the target 1 m off its mirror point)


def test_verdict_and_tuning_seeds_are_disjoint():
    assert VERDICT_SEEDS >= 20
    assert not set(range(VERDICT_SEEDS)) & set(TUNING_SEEDS)


def test_the_b3_rule_holds_only_with_locks_and_a_significant_contrast():
    n = 20
    harmonic = np.linspace(0.2, 0.7, n)
    locked = np.full(n, 0.99)
    assert b3_holds(locked, harmonic)[0]  # locked in 20/20 and p < 0.05
    # 16/20 locked (80%) still holds; 15/20 does not.
    wave = locked.copy()
    wave[:4] = 0.5
    assert b3_holds(wave, harmonic)[0]
    wave[:5] = 0.5
    assert not b3_holds(wave, harmonic)[0]
    # Locked everywhere but no better than the harmonic pursuer: not significant.
    holds, c = b3_holds(locked, np.full(n, 0.99))
    assert not holds and c.p == 1.0
    holds, c = b3_holds(locked[:3], harmonic[:3])  # three pairs: p >= 1/8
    assert not holds and c.p >= 0.125
    # Lock fractions just under 0.95 are not locks, however close to the harmonic ones.
    assert not b3_holds(np.full(n, 0.949), harmonic)[0]


def test_episodes_are_the_same_in_worker_processes():
    runs = [
        Run("WavePursuer", kw(), "SinusoidalTarget", kw(speed=0.1), "corridor_room", 2.0, 20,
            True, 0, "corridor"),
        Run("SaturatedWave", kw(), "SinusoidalTarget", kw(speed=0.0), "ring_room", 2.0, 20,
            True, 0, "ring"),
        Run("HarmonicPursuer", kw(), "RandomEvader", kw(risk_level=0.6), "cluttered:0", 1.2, 20,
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
                "p (wave locks more)": math.nan,
                "p (wave tighter)": np.float64("nan"),
            },
            False,
        ),
    ]
    sweep = {
        (10.0, 2.0): {
            "A oscillating captured": 0.5,
            "B 1.05 locked": 0.0,
            "B 1.05 late mean distance": math.nan,
        }
    }
    meta = {
        "seeds": [0, 1],
        "tuning_seeds": [1000, 1001],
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
    key = "p (wave locks more)"
    assert b[key] is None and "at least 2 paired seeds" in b[f"{key}_reason"]
    assert b["p (wave tighter)"] is None and "2 paired seeds" in b["p (wave tighter)_reason"]
    cell = res["sensitivity"]["a=10,gamma=2"]
    assert cell["B 1.05 late mean distance"] is None and cell["B 1.05 late mean distance_reason"]
    assert cell["A oscillating captured"] == 0.5 and res["claims"][0]["holds"] is False
    assert "does not hold" in (tmp_path / "results.md").read_text()


def test_results_tables_split_primary_verdicts_from_variants_and_a_smoke_run_says_so(tmp_path):
    claims = [
        Claim("B", "17", "lock", "rule", {"wave locked": "1/2"}, True),
        Claim("B", "17", "lock", "rule", {"wave locked": "0/2"}, False, primary=False,
              variant={"walls": "absorbing", "wave": "tuned"}),
        Claim("D", "20", "lock", "rule", {"locked": "2/2"}, True,
              control={"pursuer": "HarmonicPursuer", "locked": "2/2"}),
    ]  # fmt: skip
    sweep = {(10.0, 12.0): {"A oscillating captured": 1.0}}
    meta = {
        "seeds": [0, 1],
        "tuning_seeds": [1000, 1001],
        "max_cycles": 30,
        "dt": 0.1,
        "wave": {},
        "elapsed_s": 1.0,
        "command": "x",
        "verdicts": False,
    }
    md = write_results(claims, {}, sweep, meta, tmp_path)
    assert "Smoke run (2 seeds, 30 steps): no verdicts" in md and "**holds**" not in md
    primary, crossed = md.split("Crossed variants")
    assert primary.count("| B | 17 |") == 1 and "walls=absorbing" in crossed
    res = strict_json(tmp_path / "results.json")
    assert [c["primary"] for c in res["claims"]] == [True, False, True]
    assert "control" not in res["claims"][0] and res["claims"][2]["control"]["pursuer"]
    md = write_results(claims, {}, sweep, {**meta, "verdicts": True}, tmp_path)
    assert "Smoke run" not in md and md.count("**holds**") == 2
