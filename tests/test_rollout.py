"""run_episode: what the Episode records."""

from __future__ import annotations

import numpy as np
import pytest

import agents as A
from pursuit_env import pursuit_evasion_v0
from pursuit_env.rollout import policy_rng, run_episode


def test_episode_records_positions_distances_and_captures():
    env = pursuit_evasion_v0.parallel_env(
        map="open",
        n_evaders=2,
        max_cycles=400,
        min_start_distance=2.0,
        starts={"pursuer_0": (5.0, 5.0), "evader_0": (8.0, 5.0), "evader_1": (15.0, 15.0)},
    )
    pol = {
        "pursuer_0": A.PurePursuit(),
        "evader_0": A.StationaryTarget(),
        "evader_1": A.StationaryTarget(),
    }
    ep = run_episode(env, pol, seed=0)
    T = len(ep.times) - 1
    assert ep.positions.shape == (T + 1, 3, 2) and ep.distances.shape == (T + 1, 1, 2)
    np.testing.assert_allclose(ep.times, np.arange(T + 1) * 0.1)
    t0 = ep.capture_times["evader_0"]
    t1 = ep.capture_times["evader_1"]
    assert 0 < t0 < t1 and ep.capture_time == pytest.approx(t1)
    k0 = round(t0 / ep.dt)
    assert np.isfinite(ep.positions[k0, 1]).all() and np.isnan(ep.positions[k0 + 1, 1]).all()
    assert np.isnan(ep.distances[k0 + 1, 0, 0]) and np.isfinite(ep.distances[k0 + 1, 0, 1])
    d = np.linalg.norm(ep.positions[:, 1] - ep.positions[:, 0], axis=1)
    np.testing.assert_allclose(ep.distances[: k0 + 1, 0, 0], d[: k0 + 1])
    assert not ep.entered_clutter and not ep.no_path
    assert ep.config["map"] == "open" and ep.seed == 0
    np.testing.assert_allclose(
        ep.min_distance[: k0 + 1],
        np.minimum(ep.distances[: k0 + 1, 0, 0], ep.distances[: k0 + 1, 0, 1]),
    )


def test_uncaptured_episode_and_on_step():
    env = pursuit_evasion_v0.parallel_env(map="open", max_cycles=30)
    calls = []
    ep = run_episode(
        env,
        {"pursuer_0": A.StationaryTarget(), "evader_0": A.StationaryTarget()},
        seed=1,
        on_step=lambda e: calls.append(e.unwrapped.view().step_count),
    )
    assert ep.capture_time is None and ep.capture_times == {"evader_0": None}
    assert calls == list(range(31))
    assert np.isfinite(ep.positions[-1]).all()  # the truncation step is still recorded


def test_same_seed_same_episode_and_policy_streams_differ():
    def play(seed):
        env = pursuit_evasion_v0.parallel_env(map="cluttered", max_cycles=100)
        return run_episode(
            env, {"pursuer_0": A.WavePursuer(), "evader_0": A.RandomEvader()}, seed=seed
        )

    a, b, c = play(7), play(7), play(8)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert not np.array_equal(a.positions, c.positions)
    assert policy_rng(1, 0).integers(1 << 30) != policy_rng(1, 1).integers(1 << 30)


def test_missing_policy_raises():
    env = pursuit_evasion_v0.parallel_env(map="open")
    with pytest.raises(ValueError, match="no policy"):
        run_episode(env, {"pursuer_0": A.PurePursuit()}, seed=0)
