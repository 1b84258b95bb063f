"""Evaders: what the harmonic evader's boundary conditions do, the protean evader's risk."""

from __future__ import annotations

import numpy as np
import pytest

import agents as A
from pursuit_env import pursuit_evasion_v0
from pursuit_env.rollout import run_episode


def test_harmonic_evader_flees_a_static_pursuer_within_safe_distance():
    env = pursuit_evasion_v0.parallel_env(
        map="open",
        max_cycles=80,
        min_start_distance=0.0,
        starts={"pursuer_0": (10.0, 10.0), "evader_0": (12.0, 10.5)},
    )
    ep = run_episode(
        env, {"pursuer_0": A.StationaryTarget(), "evader_0": A.HarmonicEvader()}, seed=0
    )
    d = ep.distances[:, 0, 0]
    assert d[-1] > 4.0 > d[0]  # escaped beyond the safe distance
    assert np.all(np.diff(d[: np.argmax(d > 4.0)]) > 0)  # distance grew every step until safe
    assert np.allclose(d[-5:], d[-1])  # then it rests


def test_harmonic_evader_ignores_a_far_pursuer():
    env = pursuit_evasion_v0.parallel_env(
        map="open", max_cycles=20, starts={"pursuer_0": (3.0, 3.0), "evader_0": (15.0, 15.0)}
    )
    ep = run_episode(
        env, {"pursuer_0": A.StationaryTarget(), "evader_0": A.HarmonicEvader()}, seed=0
    )
    np.testing.assert_allclose(ep.positions[-1, 1], [15.0, 15.0])


def test_a_faster_pursuer_pins_the_harmonic_evader():
    for seed in range(3):
        env = pursuit_evasion_v0.parallel_env(map="cluttered", max_cycles=600, evader_speed=0.5)
        ep = run_episode(
            env, {"pursuer_0": A.HarmonicPursuer(), "evader_0": A.HarmonicEvader()}, seed=seed
        )
        assert ep.capture_time is not None


def test_reflecting_walls_keep_the_evader_off_the_wall():
    """The documented choice: with reflecting walls the evader slides along a wall and away,
    instead of running into it and staying pinned (what absorbing walls do)."""
    env = pursuit_evasion_v0.parallel_env(
        map="open",
        max_cycles=100,
        min_start_distance=0.0,
        terminate_on_capture=False,
        starts={"pursuer_0": (10.0, 6.0), "evader_0": (10.0, 3.0)},
    )
    ep = run_episode(
        env, {"pursuer_0": A.StationaryTarget(), "evader_0": A.HarmonicEvader()}, seed=0
    )
    # pushed towards the bottom wall, it escapes sideways: it ends more than 4 m away
    assert ep.distances[-1, 0, 0] > 4.0


def test_random_evader_is_seeded_and_keeps_headings():
    def run(seed):
        env = pursuit_evasion_v0.parallel_env(map="open", max_cycles=60, terminate_on_capture=False)
        return run_episode(
            env,
            {"pursuer_0": A.StationaryTarget(), "evader_0": A.RandomEvader(hold_time=1.0)},
            seed=seed,
        )

    a, b, c = run(5), run(5), run(6)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert not np.array_equal(a.positions, c.positions)
    v = np.diff(a.positions[:, 1], axis=0)
    heading = np.arctan2(v[:, 1], v[:, 0])
    changes = np.count_nonzero(np.abs(np.diff(heading)) > 1e-6)
    assert changes <= 6 + 3  # about one change per second of 6 s (plus risk-driven ones)


def test_random_evader_risk():
    env = pursuit_evasion_v0.parallel_env(
        map="open",
        min_start_distance=0.0,
        starts={"pursuer_0": (10.0, 10.0), "evader_0": (11.0, 1.0)},
    )
    env.reset(seed=0)
    e = A.RandomEvader(look_ahead=1.5)
    e.reset(env, "evader_0")
    view = env.view()
    r = e.risk(view, np.array([[0.0, -1.0], [0.0, 1.0], [1.0, 0.0]]))
    assert r[0] == 1.0  # into the wall
    assert 0.0 < r[2] < r[1] < 1.0  # towards the pursuer is riskier than sideways
    for bad in ({"risk_level": 0.0}, {"risk_level": 1.5}, {"hold_time": 0.0}, {"n_candidates": 0}):
        with pytest.raises(ValueError):
            A.RandomEvader(**bad)


def test_straight_flee_runs_directly_away():
    env = pursuit_evasion_v0.parallel_env(
        map="open",
        max_cycles=10,
        min_start_distance=0.0,
        starts={"pursuer_0": (8.0, 10.0), "evader_0": (10.0, 10.0)},
    )
    ep = run_episode(env, {"pursuer_0": A.StationaryTarget(), "evader_0": A.StraightFlee()}, seed=0)
    np.testing.assert_allclose(ep.positions[-1, 1], [11.0, 10.0], atol=1e-9)


def test_counter_evader_moves_against_the_pursuer():
    env = pursuit_evasion_v0.parallel_env(
        map="open",
        max_cycles=10,
        min_start_distance=0.0,
        evader_speed=2.0,
        starts={"pursuer_0": (5.0, 10.0), "evader_0": (12.0, 10.0)},
    )
    ep = run_episode(
        env,
        {
            "pursuer_0": A.LinearTarget(speed=1.0),
            "evader_0": A.CounterEvader(gain=1.0, drift_heading=np.pi / 2, drift_speed=0.2),
        },
        seed=0,
    )
    v = np.diff(ep.positions[:, 1], axis=0) / ep.dt
    # after the pursuer's first move (+x at top speed), the evader runs -x at its top speed 2 m/s
    np.testing.assert_allclose(v[2:, 0], -2.0 / np.hypot(1.0, 0.1), rtol=1e-6)
    assert np.all(v[2:, 1] > 0)
