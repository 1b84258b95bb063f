"""pursuit_env.analysis: the episode metrics on episodes built by hand, and the statistics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pursuit_env.analysis import (
    LOCK_RADIUS,
    bootstrap_mean_ci,
    closing_step,
    curvature_drop_correlation,
    format_contrast,
    format_mean_ci,
    format_rate,
    fraction_within,
    late_evader_spread,
    late_mean_distance,
    lock_fraction,
    max_distance_after_closing,
    newcombe_interval,
    paired_contrast,
    path_curvature,
    post_closing_quantile,
    relative_distance,
    time_in_box,
    wilson_interval,
    x_reversals_in_box,
)
from pursuit_env.rollout import Episode


def episode(evader_xy: np.ndarray, d: np.ndarray, dt: float = 0.1) -> Episode:
    """A 1 v 1 episode: the evader along ``evader_xy``, the pursuer ``d`` metres to its left."""
    T = len(d)
    pos = np.zeros((T, 2, 2))
    pos[:, 1] = evader_xy
    pos[:, 0] = evader_xy - np.column_stack([d, np.zeros(T)])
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


def test_lock_metrics():
    d = np.array([5, 4, 3, 1.4, 1.2, 1.6, 1.0])
    ep = episode(np.zeros((7, 2)), d)
    assert LOCK_RADIUS == 1.5
    assert np.array_equal(relative_distance(ep), d)
    assert closing_step(ep) == 3
    assert closing_step(ep, radius=1.1) == 6
    assert max_distance_after_closing(ep) == pytest.approx(1.6)
    never = episode(np.zeros((3, 2)), np.array([5.0, 4, 3]))
    assert closing_step(never) is None and max_distance_after_closing(never) == math.inf
    assert fraction_within(ep, 1.5) == pytest.approx(3 / 7)
    assert fraction_within(ep, 1.5, after=0.35) == pytest.approx(2 / 3)  # 1.2, 1.6, 1.0
    assert late_mean_distance(ep) == pytest.approx(np.mean([1.4, 1.2, 1.6, 1.0]))


def test_robust_lock_metrics_count_time_from_the_first_closing():
    d = np.array([5, 4, 3, 1.4, 1.2, 1.6, 1.0, 1.5])
    ep = episode(np.zeros((8, 2)), d)
    assert lock_fraction(ep) == pytest.approx(4 / 5)  # 1.4, 1.2, 1.0, 1.5 of 5 post-closing
    assert lock_fraction(ep, radius=1.0) == pytest.approx(0.5)  # from the 1.0 step: 1.0, 1.5
    assert post_closing_quantile(ep, 1.0) == pytest.approx(1.6)
    assert post_closing_quantile(ep, 0.5) == pytest.approx(1.4)
    never = episode(np.zeros((3, 2)), np.array([5.0, 4, 3]))
    assert lock_fraction(never) == 0.0
    assert post_closing_quantile(never, 0.5) == pytest.approx(4.0)  # the whole episode's
    with_gap = episode(np.zeros((4, 2)), np.array([1.0, np.nan, 2.0, 1.0]))
    assert lock_fraction(with_gap) == pytest.approx(2 / 3)  # the NaN step does not count


def test_late_evader_spread_is_the_rms_distance_from_the_late_mean_position():
    xy = np.zeros((8, 2))
    xy[4:] = [[0, 0], [2, 0], [0, 0], [2, 0]]  # about (1, 0), 1 m off at every sample
    assert late_evader_spread(episode(xy, np.ones(8))) == pytest.approx(1.0)


def test_time_and_reversals_in_a_box():
    # The pursuer (1 m left of the evader) goes right, left, right inside x in (0, 10).
    x = np.concatenate([np.arange(1, 6), np.arange(4, 1, -1), np.arange(3, 7)]).astype(float)
    xy = np.column_stack([x + 1.0, np.full(len(x), 5.0)])
    ep = episode(xy, np.ones(len(x)))
    box = (0.0, 10.0, 4.0, 6.0)
    assert time_in_box(ep, box) == pytest.approx(len(x) * 0.1)
    assert time_in_box(ep, (0.0, 10.0, 6.0, 8.0)) == 0.0  # y = 5 is outside
    assert x_reversals_in_box(ep, box) == 2


def test_curvature_of_a_circle():
    t = np.arange(0, 20, 0.1)
    R = 3.0
    xy = np.column_stack([R * np.cos(t / R), R * np.sin(t / R)])  # 1 m/s
    k = path_curvature(xy, 0.1)
    assert np.median(k[10:-10]) == pytest.approx(1 / R, rel=0.02)
    assert np.all(path_curvature(np.zeros((50, 2)), 0.1) == 0.0)  # at rest: no heading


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
    r, p = curvature_drop_correlation(episode(xy, d), seed=1)
    assert r > 0.2 and p < 0.05
    d_shuffled = 5.0 - np.cumsum(np.roll(rate, 200))
    r0, p0 = curvature_drop_correlation(episode(xy, d_shuffled), seed=1)
    assert r0 < r and p0 > 0.05
    short = episode(xy[:15], d[:15])
    assert all(math.isnan(v) for v in curvature_drop_correlation(short, seed=1))


def test_wilson_interval():
    lo, hi = wilson_interval(10, 10)
    assert hi == 1.0 and lo == pytest.approx(0.722, abs=1e-3)
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.237, abs=1e-3) and hi == pytest.approx(0.763, abs=1e-3)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_newcombe_interval_matches_the_papers_example_and_its_edges():
    """Newcombe (1998), example (a): 56/70 - 48/80, method 10: [0.0524, 0.3339]."""
    lo, hi = newcombe_interval(56, 70, 48, 80)
    assert lo == pytest.approx(0.0524, abs=1e-4) and hi == pytest.approx(0.3339, abs=1e-4)
    lo, hi = newcombe_interval(48, 80, 56, 70)  # the other way round: mirrored
    assert lo == pytest.approx(-0.3339, abs=1e-4) and hi == pytest.approx(-0.0524, abs=1e-4)
    lo, hi = newcombe_interval(10, 10, 0, 10)
    assert -1 <= lo < 1 and hi == 1.0
    assert all(math.isnan(v) for v in newcombe_interval(1, 0, 1, 5))


def test_bootstrap_mean_ci_drops_undefined_values_and_repeats():
    assert all(math.isnan(v) for v in bootstrap_mean_ci([None, math.nan]))
    assert bootstrap_mean_ci([2.0, None]) == (2.0, 2.0, 2.0)
    m, lo, hi = bootstrap_mean_ci([1.0, 2.0, 3.0, math.inf])
    assert m == 2.0 and 1.0 <= lo < m < hi <= 3.0
    assert bootstrap_mean_ci([1.0, 2.0, 3.0]) == (m, lo, hi)  # seeded


def test_formats():
    assert format_rate(5, 10) == "5/10 [0.24, 0.76]"
    assert format_mean_ci((1.234, 1.0, 1.5)) == "1.23 [1.00, 1.50]"
    assert format_mean_ci((1.234, 1.0, 1.5), unit=" m", digits=1) == "1.2 m [1.0, 1.5]"
    assert format_mean_ci((math.nan, math.nan, math.nan)) == "-"


def test_paired_contrast_is_a_wilcoxon_on_matched_seeds():
    a = np.arange(10, dtype=float) + 1.0
    b = np.zeros(10)
    c = paired_contrast(a, b, alternative="greater")
    assert c.mean == pytest.approx(5.5) and c.low < 5.5 < c.high and c.n == 10
    assert c.p == pytest.approx(2.0**-10)  # exact: all ten ranks positive
    assert paired_contrast(a, b, alternative="less").p > 0.99
    assert paired_contrast(b, b).p == 1.0  # no difference at all: no evidence
    # Pairs with a non-finite side are dropped, pair by pair.
    d = paired_contrast([1.0, math.nan, 3.0], [0.0, 1.0, math.inf])
    assert d.n == 1 and d.mean == 1.0 and math.isnan(d.p)
    assert paired_contrast(a, b) == c  # seeded
    with pytest.raises(ValueError, match="differ in length"):
        paired_contrast([1.0], [1.0, 2.0])
    empty = paired_contrast([math.nan], [1.0])
    assert empty.n == 0 and math.isnan(empty.mean)
    assert format_contrast(c).endswith("p = 0.00098 (n = 10)")
    assert format_contrast(empty) == "- (n = 0)"
