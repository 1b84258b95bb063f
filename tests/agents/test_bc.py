"""agents.bc: collecting a scripted policy's steps, stacking them, cloning them into an SB3 policy."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import pursuit_env  # noqa: F401 - registers the Gymnasium ids

pytest.importorskip("stable_baselines3")

import stable_baselines3 as sb3  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack  # noqa: E402

from agents.bc import (  # noqa: E402 - needs torch
    Demonstrations,
    check_teacher,
    clone,
    collect,
    model_inputs,
    warm_start,
)

OPEN = {"map": "open", "max_cycles": 20}


def test_collect_plays_the_script_in_the_learners_seat_and_repeats():
    demos = collect("PursuitEnv/Pursue-v0", OPEN, "WavePursuer", 50, seed=3)
    assert demos.observations.shape == (50, 24) and demos.actions.shape == (50, 2)
    assert demos.observations.dtype == np.float32 and demos.actions.dtype == np.float32
    assert list(np.flatnonzero(demos.episode_start)) == [0, 20, 40] and demos.episodes == 3
    assert np.all(np.linalg.norm(demos.actions, axis=1) <= 1 + 1e-6)
    again = collect("PursuitEnv/Pursue-v0", OPEN, "WavePursuer", 50, seed=3)
    assert np.array_equal(demos.observations, again.observations)
    assert np.array_equal(demos.actions, again.actions)
    other = collect("PursuitEnv/Pursue-v0", OPEN, "WavePursuer", 50, seed=4)
    assert not np.array_equal(demos.observations, other.observations)


def test_collect_starts_as_the_training_env_seeded_the_same():
    demos = collect("PursuitEnv/Evade-v0", OPEN, "HarmonicEvader", 5, seed=11)
    env = gymnasium.make("PursuitEnv/Evade-v0", **OPEN)
    obs, _ = env.reset(seed=11)
    assert np.array_equal(demos.observations[0], obs)


def test_model_inputs_stack_as_vec_frame_stack():
    """The same stacking, zeros at each episode's start, as the training's VecFrameStack."""
    demos = collect("PursuitEnv/Evade-v0", OPEN, "HarmonicEvader", 45, seed=0)
    stacked = model_inputs(demos, frame_stack=3)
    venv = VecFrameStack(DummyVecEnv([lambda: gymnasium.make("PursuitEnv/Evade-v0", **OPEN)]), 3)
    venv.seed(0)
    obs = venv.reset()
    for t in range(45):
        np.testing.assert_array_equal(stacked[t], obs[0])
        obs, *_ = venv.step(demos.actions[t : t + 1])
    venv.close()
    halve = model_inputs(demos, normalize=lambda x: x / 2)
    np.testing.assert_allclose(halve, demos.observations / 2)


def test_clone_fits_the_policy_mean_and_measures_agreement_on_held_out_steps():
    env = gymnasium.make("PursuitEnv/Evade-v0", **OPEN)
    model = sb3.PPO("MlpPolicy", env, seed=0, policy_kwargs=dict(net_arch=[32, 32]))
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (2000, 24)).astype(np.float32)
    y = np.stack([np.tanh(x[:, 0] + x[:, 1]), np.tanh(x[:, 2] - x[:, 3])], axis=1) * 0.7
    out = clone(model.policy, x, y, epochs=15, batch_size=128, learning_rate=3e-3, seed=0)
    assert out["train_steps"] == 1800 and out["heldout_steps"] == 200
    assert out["final_loss"] < 0.02 and out["heldout_loss"] < 0.03
    assert out["agreement"] > 0.95 > out["agreement_before"]
    act, _ = model.predict(x[-200:], deterministic=True)
    assert np.mean(np.sum((np.clip(act, -1, 1) - y[-200:]) ** 2, axis=1)) < 0.06
    with pytest.raises(ValueError, match="holdout"):
        clone(model.policy, x, y, holdout=1.0)
    with pytest.raises(ValueError, match=">= 2 steps"):
        clone(model.policy, x[:1], y[:1])


def test_clone_a_sac_actor():
    env = gymnasium.make("PursuitEnv/Evade-v0", **OPEN)
    model = sb3.SAC("MlpPolicy", env, seed=0, policy_kwargs=dict(net_arch=[32, 32]))
    x = np.random.default_rng(1).uniform(-1, 1, (600, 24)).astype(np.float32)
    y = np.stack([x[:, 0], -x[:, 1]], axis=1) * 0.5
    out = clone(model.policy, x, y, epochs=20, batch_size=64, learning_rate=3e-3)
    assert out["agreement"] > 0.9 and out["final_loss"] < 0.02


def test_warm_start_records_what_model_json_says():
    env = DummyVecEnv([lambda: gymnasium.make("PursuitEnv/Pursue-v0", **OPEN)])
    model = sb3.PPO("MlpPolicy", env, seed=0, n_steps=32, batch_size=32)
    bc = warm_start(model, "PursuitEnv/Pursue-v0", OPEN, "WavePursuer", 200, seed=5, epochs=30)
    assert bc["from"] == "WavePursuer" and bc["steps"] == 200 and bc["seed"] == 5
    assert bc["episodes"] == 10 and bc["normalized"] is False and bc["frame_stack"] == 1
    assert bc["agreement"] > bc["agreement_before"] and np.isfinite(bc["final_loss"])


def test_check_teacher_names_what_is_wrong():
    assert type(check_teacher("WavePursuer", "pursuer_0")).__name__ == "WavePursuer"
    with pytest.raises(ValueError, match="plays the pursuer team; evader_0 does not"):
        check_teacher("WavePursuer", "evader_0")
    with pytest.raises(ValueError, match="unknown policy"):
        check_teacher("Nope", "evader_0")
    with pytest.raises(ValueError):
        check_teacher("HarmonicEvader:bogus=1", "evader_0")


def test_demonstrations_is_a_plain_record():
    d = Demonstrations(np.zeros((2, 3)), np.zeros((2, 2)), np.array([True, False]), 1)
    assert d.episodes == 1 and model_inputs(d).shape == (2, 3)
