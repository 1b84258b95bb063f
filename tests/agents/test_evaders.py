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


# ------------------------------------------------------------------ walls= (issue 17)


def _flee(walls, starts, max_cycles, evader=None):
    env = pursuit_evasion_v0.parallel_env(
        map="open",
        max_cycles=max_cycles,
        min_start_distance=0.0,
        terminate_on_capture=False,
        starts=starts,
    )
    evader = A.HarmonicEvader(walls=walls) if evader is None else evader
    return run_episode(env, {"pursuer_0": A.StationaryTarget(), "evader_0": evader}, seed=0)


@pytest.mark.parametrize("cls", [A.HarmonicEvader, A.RandomEvader])
def test_walls_default_is_reflecting_bit_for_bit(cls):
    def run(**kw):
        env = pursuit_evasion_v0.parallel_env(map="cluttered", max_cycles=150, evader_speed=0.95)
        return run_episode(env, {"pursuer_0": A.HarmonicPursuer(), "evader_0": cls(**kw)}, seed=0)

    default, reflecting, absorbing = run(), run(walls="reflecting"), run(walls="absorbing")
    assert np.array_equal(default.positions, reflecting.positions)
    assert not np.array_equal(default.positions, absorbing.positions)  # the keyword is read
    assert cls().params == cls(walls="reflecting").params
    assert cls().params["walls"] == "reflecting"
    assert "'walls': 'absorbing'" in repr(cls(walls="absorbing"))


def test_absorbing_evader_still_runs_away_from_a_pursuer_in_open_space():
    ep = _flee("absorbing", {"pursuer_0": (10.0, 10.0), "evader_0": (12.0, 10.0)}, 30)
    d = ep.distances[:, 0, 0]
    assert d[-1] > 4.0 > d[0]
    assert np.all(np.diff(d[: np.argmax(d > 4.0)]) > 0)
    v = np.diff(ep.positions[:3, 1], axis=0)  # straight away (+x), at top speed
    np.testing.assert_allclose(v, [[0.1, 0.0], [0.1, 0.0]], atol=1e-6)


def test_absorbing_walls_pull_the_evader_to_the_wall_reflecting_ones_do_not():
    """Fleeing along the bottom wall: the absorbing evader's heading dips towards the wall
    (P = 0 there), the reflecting one's rises off it; pushed into the wall, the absorbing
    evader stays pinned within reach while the reflecting one slides out to safety."""
    along = {"pursuer_0": (8.0, 1.5), "evader_0": (10.0, 1.5)}
    v_abs = np.diff(_flee("absorbing", along, 3).positions[:, 1], axis=0)
    v_ref = np.diff(_flee("reflecting", along, 3).positions[:, 1], axis=0)
    assert np.all(v_abs[:, 0] > 0) and np.all(v_ref[:, 0] > 0)  # both away from the pursuer
    assert np.all(v_abs[:, 1] < -0.02)  # towards the wall
    assert np.all(v_ref[:, 1] > 0.02)  # off the wall

    into = {"pursuer_0": (10.0, 3.0), "evader_0": (10.3, 1.0)}
    absorbing, reflecting = _flee("absorbing", into, 100), _flee("reflecting", into, 100)
    assert reflecting.distances[-1, 0, 0] > 4.0  # escaped along the wall
    assert absorbing.distances[-1, 0, 0] < 3.0  # pinned
    np.testing.assert_allclose(absorbing.positions[20:, 1, 1], absorbing.positions[-1, 1, 1])
    assert absorbing.positions[-1, 1, 1] < 0.3  # on the wall (the free space ends at 0.25)


@pytest.mark.parametrize("cls", [A.HarmonicEvader, A.RandomEvader])
@pytest.mark.parametrize("bad", ["Absorbing", "dirichlet", "neumann", "", None, 1])
def test_walls_must_be_reflecting_or_absorbing(cls, bad):
    with pytest.raises(ValueError) as err:
        cls(walls=bad)
    msg = str(err.value)
    assert "walls" in msg and repr(bad) in msg
    assert "'reflecting'" in msg and "'absorbing'" in msg


def test_random_evader_reads_the_absorbing_field():
    starts = {"pursuer_0": (10.0, 10.0), "evader_0": (11.0, 1.0)}
    env = pursuit_evasion_v0.parallel_env(map="open", min_start_distance=0.0, starts=starts)
    env.reset(seed=0)
    headings = np.array([[0.0, -1.0], [0.0, 1.0], [1.0, 0.0]])
    risks = {}
    for walls, boundary in (("reflecting", "neumann"), ("absorbing", "dirichlet")):
        e = A.RandomEvader(walls=walls)
        e.reset(env, "evader_0")
        risks[walls] = e.risk(env.view(), headings)
        assert e.field.boundary == boundary
        assert e.params["walls"] == walls
    assert risks["absorbing"][0] == risks["reflecting"][0] == 1.0  # into the wall
    # the walk may end on a wall first, so every heading is less risky, more so near the wall
    assert np.all(risks["absorbing"][1:] < risks["reflecting"][1:])
    assert 0.0 < risks["absorbing"][2] < risks["absorbing"][1]  # the pursuer is still riskier
    ep = _flee(None, starts, 40, evader=A.RandomEvader(walls="absorbing"))
    assert np.isfinite(ep.positions).all() and not np.allclose(ep.positions[-1, 1], [11.0, 1.0])


def test_walls_in_a_policy_spec():
    """The benchmark's and the reproduction's spec strings carry ``walls`` as a string."""
    e = A.from_spec("HarmonicEvader:walls=absorbing,safe_distance=3")
    assert isinstance(e, A.HarmonicEvader) and e.params["walls"] == "absorbing"
    assert A.from_spec("RandomEvader:walls=absorbing").walls == "absorbing"
    with pytest.raises(ValueError, match="walls"):
        A.from_spec("HarmonicEvader:walls=none")  # parses as None
