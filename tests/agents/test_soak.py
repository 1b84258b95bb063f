"""agents.soak: a phase's windows and what they say, without the command line."""

from __future__ import annotations

import math

import pytest

from agents.soak import PhaseResult, Window, check, env_soak


def test_growth_after_warmup_uses_the_end_of_the_warmup_as_baseline():
    r = PhaseResult("x", 100, warmup_windows=2)
    for i, rss in enumerate([150.0, 180.0, 181.0, 179.0, 185.0]):
        r.windows.append(Window(i, 20 * (i + 1), 1000.0, rss, 0.0))
    assert r.growth_after_warmup_mb == pytest.approx(5.0)
    assert r.throughput_ratio == pytest.approx(1.0)
    r.warmup_windows = 0
    assert r.growth_after_warmup_mb == pytest.approx(35.0)
    assert math.isnan(PhaseResult("y", 0).throughput_ratio)


def test_a_phase_counts_and_checks_every_step():
    r = env_soak("random", 60, window=20, map_name="open")
    assert (r.name, r.steps, r.nonfinite, r.left_free_space) == ("random", 60, 0, 0)
    assert [w.steps for w in r.windows] == [20, 40, 60] and r.episodes >= 1
    assert check([r], max_growth_mb=1e9, max_abs_u=10.0) == []
    with pytest.raises(ValueError, match="mode"):
        env_soak("lazy", 10, window=5)
