"""Passive targets follow their prescribed motions."""

from __future__ import annotations

import numpy as np
import pytest

import agents as A
from pursuit_env import pursuit_evasion_v0
from pursuit_env.rollout import run_episode


def run(target, start=(5.0, 10.0), steps=40):
    env = pursuit_evasion_v0.parallel_env(
        map="open",
        max_cycles=steps,
        terminate_on_capture=False,
        min_start_distance=0.0,
        starts={"pursuer_0": (18.0, 18.0), "evader_0": start},
    )
    return run_episode(env, {"pursuer_0": A.StationaryTarget(), "evader_0": target}, seed=0)


def test_stationary():
    ep = run(A.StationaryTarget())
    np.testing.assert_array_equal(ep.positions[:, 1], np.broadcast_to([5.0, 10.0], (41, 2)))


def test_linear():
    ep = run(A.LinearTarget(heading=np.pi / 2, speed=0.5))
    np.testing.assert_allclose(ep.positions[-1, 1], [5.0, 10.0 + 0.5 * 4.0], atol=1e-9)


def test_sinusoidal_follows_its_formula():
    s, amp, f = 0.3, 0.5, 0.25  # peak speed 0.84 m/s, below the top speed of 1
    ep = run(A.SinusoidalTarget(speed=s, amplitude=amp, frequency=f), steps=80)
    t = ep.times
    # forward Euler of the velocity: sin sampled at the left ends, O(dt) from the exact curve
    np.testing.assert_allclose(ep.positions[:, 1, 0], 5.0 + s * t, atol=1e-9)
    np.testing.assert_allclose(
        ep.positions[:, 1, 1], 10.0 + amp * np.sin(2 * np.pi * f * t), atol=0.1
    )
    assert A.SinusoidalTarget(speed=s, amplitude=amp, frequency=f).peak_speed() == pytest.approx(
        np.hypot(s, 2 * np.pi * f * amp)
    )


def test_bad_parameters():
    with pytest.raises(ValueError):
        A.LinearTarget(speed=-1.0)
    with pytest.raises(ValueError):
        A.SinusoidalTarget(amplitude=float("nan"))
    with pytest.raises(ValueError):
        A.LinearTarget(heading=float("inf"))
