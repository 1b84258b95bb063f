"""agents.envs.SingleAgentEnv: registration, checkers, learner/opponent wiring, seeding."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import agents as A
import pursuit_env  # noqa: F401 - registers the ids
from agents.envs import SingleAgentEnv
from pursuit_env.registration import GYM_IDS

IDS = sorted(GYM_IDS)


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_make_and_checker(env_id):
    env = gymnasium.make(f"pursuit_env:{env_id}", map="open", max_cycles=50)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_stable_baselines3_check_env_without_warnings(env_id):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = gymnasium.make(env_id, map="open", max_cycles=50)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_checker.check_env(env.unwrapped, warn=True)


def test_ids_wire_the_documented_learner_and_opponents():
    evade = gymnasium.make("PursuitEnv/Evade-v0", map="open").unwrapped
    assert evade.learner == "evader_0" and isinstance(evade.policies["pursuer_0"], A.WavePursuer)
    harm = gymnasium.make("PursuitEnv/EvadeHarmonic-v0", map="open").unwrapped
    assert isinstance(harm.policies["pursuer_0"], A.HarmonicPursuer)
    pursue = gymnasium.make("PursuitEnv/Pursue-v0", map="open").unwrapped
    assert pursue.learner == "pursuer_0" and isinstance(
        pursue.policies["evader_0"], A.HarmonicEvader
    )


def test_registering_again_skips_existing_ids():
    from pursuit_env.registration import register

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        register()


def rollout(env, seed, steps=80):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [obs]
    for _ in range(steps):
        obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        out.append(np.append(obs, r))
        if term or trunc:
            break
    return out


def test_seeded_episodes_repeat_and_seeds_differ():
    def make():
        return SingleAgentEnv(
            opponents="RandomEvader", learner="pursuer_0", map="open", max_cycles=200
        )

    a, b, c = rollout(make(), 3), rollout(make(), 3), rollout(make(), 4)
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=False))


def test_learner_terminates_when_captured():
    env = SingleAgentEnv(
        learner="evader_0",
        opponents="PurePursuit",
        map="open",
        min_start_distance=0.0,
        starts={"pursuer_0": (5.0, 5.0), "evader_0": (7.0, 5.0)},
    )
    env.reset(seed=0)
    for _ in range(50):
        _, r, term, trunc, info = env.step(np.zeros(2, np.float32))
        if term:
            break
    assert term and not trunc and info["captured"]
    assert r < 0
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2, np.float32))


def test_opponents_by_mapping_instance_and_errors():
    env = SingleAgentEnv(
        learner="evader_0", opponents={"pursuer_0": A.HarmonicPursuer()}, map="open"
    )
    assert isinstance(env.policies["pursuer_0"], A.HarmonicPursuer)
    env = SingleAgentEnv(learner="evader_0", opponents=A.PurePursuit(), map="open")
    assert isinstance(env.policies["pursuer_0"], A.PurePursuit)
    env = SingleAgentEnv(
        learner="evader_0", opponents="WavePursuer", opponent_kwargs={"ode": "paper"}, map="open"
    )
    assert env.policies["pursuer_0"].ode == "paper"
    with pytest.raises(ValueError, match="learner"):
        SingleAgentEnv(learner="evader_7", map="open")
    with pytest.raises(ValueError, match="no policy"):
        SingleAgentEnv(
            learner="evader_0", n_pursuers=2, opponents={"pursuer_0": "PurePursuit"}, map="open"
        )
    with pytest.raises(ValueError, match="single policy instance"):
        SingleAgentEnv(learner="evader_0", n_pursuers=2, opponents=A.PurePursuit(), map="open")
    with pytest.raises(TypeError, match="unknown configuration key"):
        SingleAgentEnv(learner="evader_0", mapp="open")


def test_rgb_render():
    env = SingleAgentEnv(map="open", render_mode="rgb_array", max_cycles=5)
    env.reset(seed=0)
    env.step(np.zeros(2, np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3


def test_gymnasium_seed_is_the_benchmark_seed():
    """reset(seed=s) plays run_episode's seed s: same starts, same opponent random stream."""
    from pursuit_env import pursuit_evasion_v0
    from pursuit_env.rollout import run_episode

    cfg = {"map": "cluttered", "max_cycles": 60}
    env = SingleAgentEnv(learner="pursuer_0", opponents="RandomEvader", **cfg)
    env.reset(seed=123)
    positions = [env.view().positions.copy()]
    for _ in range(60):
        *_, term, trunc, _ = env.step(np.zeros(2, np.float32))
        positions.append(env.view().positions.copy())
        if term or trunc:
            break
    ep = run_episode(
        pursuit_evasion_v0.parallel_env(**cfg),
        {"pursuer_0": A.StationaryTarget(), "evader_0": A.RandomEvader()},
        seed=123,
    )
    np.testing.assert_array_equal(np.array(positions), ep.positions)
