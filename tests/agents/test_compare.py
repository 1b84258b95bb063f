"""agents.compare: the pre-registered tests of the learned adversaries, on synthetic episodes."""

from __future__ import annotations

import math

import pytest

from agents.benchmark import Result
from agents.compare import compare, markdown


def episode(evader: str, seed: int, survival: float, pursuer: str = "WavePursuer") -> Result:
    caught = survival < 30.0
    return Result(
        pursuer, evader, "cluttered", 1.0, seed, caught, survival if caught else math.nan,
        survival, 5.0, 0.4,
    )  # fmt: skip


def test_an_evader_that_survives_longer_wins_and_one_that_does_not_loses():
    long = [episode("L", s, 30.0 if s % 10 else 25.0) for s in range(100)]
    short = [episode("H", s, 30.0 if s % 3 else 20.0) for s in range(100)]
    (row,) = compare(long + short, "evader", "L", "H")
    assert row["n"] == 100 and row["candidate_captured"] == 10 and row["reference_captured"] == 34
    assert row["p"] < 1e-3 and "Mann-Whitney" in row["test"]
    (back,) = compare(long + short, "evader", "H", "L")
    assert back["p"] > 0.99
    assert "| WavePursuer | cluttered | 1 | 100 |" in markdown([row], "L", "H")


def test_pursuers_are_compared_on_captures_with_fisher():
    a = [episode("E", s, 20.0, pursuer="A") for s in range(30)]  # catches all
    b = [episode("E", s, 20.0 if s < 10 else 30.0, pursuer="B") for s in range(30)]
    (row,) = compare(a + b, "pursuer", "A", "B")
    assert row["candidate_captured"] == 30 and row["reference_captured"] == 10
    assert row["p"] < 1e-6 and "Fisher" in row["test"]
    assert row["candidate_median_capture"] == 20.0


def test_cells_with_other_seeds_or_a_bad_team_are_refused():
    a = [episode("L", s, 30.0) for s in range(5)]
    b = [episode("H", s, 30.0) for s in range(1, 6)]
    with pytest.raises(ValueError, match="different seeds"):
        compare(a + b, "evader", "L", "H")
    with pytest.raises(ValueError, match="team must be"):
        compare(a, "both", "L", "H")
    assert compare(a, "evader", "L", "H") == []  # the reference never played
