"""Partial observability (issue 20) on the agents side: scripted policies with
``information="observed"``, the single-agent and batched envs in every mode (bit-identical
to separate envs), and the learned-model layout check of the new keys."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import agents
import pursuit_env  # noqa: F401 - registers the Gymnasium ids
from agents.model_config import LAYOUT_DEFAULTS, LAYOUT_KEYS, recorded_layout
from pursuit_env import Rectangle, Workspace, pursuit_evasion_v0
from pursuit_env.rollout import run_episode

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "models" / "evader_ppo.zip"

LOS = {"visibility": "line_of_sight"}
EVERYTHING = {"visibility": "line_of_sight", "sensing_radius": 6.0, "observe_last_seen": True}


def walled() -> Workspace:
    """A non-square room with a wall across the middle, open at the top."""
    return Workspace(12.0, 8.0, 0.5, (Rectangle(5.5, 0.0, 6.5, 6.0),), name="walled")


# ------------------------------------------------------------------ scripted policies

OBSERVING = ["WavePursuer", "HarmonicPursuer", "DiffusionPursuer", "HarmonicEvader"]


@pytest.mark.parametrize("name", OBSERVING)
def test_information_is_full_or_observed_and_shows_in_the_repr_only_when_observed(name):
    cls = getattr(agents, name)
    assert cls().information == "full" and "information" not in repr(cls())
    assert "'information': 'observed'" in repr(cls(information="observed"))
    for bad in ("partial", None, 1):
        with pytest.raises(ValueError, match=r"information must be one of \['full', 'observed'\]"):
            cls(information=bad)


@pytest.mark.parametrize("pursuer", ["WavePursuer", "HarmonicPursuer", "DiffusionPursuer"])
def test_observed_equals_full_when_everyone_is_seen(pursuer):
    """Under full visibility what is observed is the truth: the same episode, bit for bit."""
    runs = []
    for info in ("full", "observed"):
        env = pursuit_evasion_v0.parallel_env(max_cycles=150, observe_last_seen=info == "observed")
        pols = {
            "pursuer_0": agents.make_policy(pursuer, information=info),
            "evader_0": agents.HarmonicEvader(information=info),
        }
        runs.append(run_episode(env, pols, seed=3).positions)
    np.testing.assert_array_equal(runs[0], runs[1])


def play_walled(pursuer, evader, starts, steps: int, **cfg):
    env = pursuit_evasion_v0.parallel_env(
        map=walled(), starts=starts, min_start_distance=0.0, max_cycles=steps, **cfg
    )
    return run_episode(env, {"pursuer_0": pursuer, "evader_0": evader}, seed=0)


@pytest.mark.parametrize("pursuer", ["WavePursuer", "HarmonicPursuer", "DiffusionPursuer"])
def test_an_observing_pursuer_waits_until_its_first_sighting_then_chases(pursuer):
    starts = {"pursuer_0": (3.0, 2.0), "evader_0": (9.0, 2.0)}  # the wall between them
    still = agents.StationaryTarget()
    ep = play_walled(agents.make_policy(pursuer, information="observed"), still, starts, 40, **LOS)
    assert np.all(ep.positions[:, 0] == ep.positions[0, 0])  # nothing seen: stands still
    # a full-information pursuer goes round the wall at once
    ep = play_walled(agents.make_policy(pursuer), agents.StationaryTarget(), starts, 40, **LOS)
    assert np.hypot(*(ep.positions[-1, 0] - ep.positions[0, 0])) > 2.0
    # the evader in sight above the wall: the observing pursuer chases it
    seen = {"pursuer_0": (3.0, 7.0), "evader_0": (9.0, 7.0)}
    ep = play_walled(agents.make_policy(pursuer, information="observed"), still, seen, 40, **LOS)
    assert ep.positions[-1, 0, 0] > 5.0


def test_an_observing_pursuer_chases_where_the_evader_was_last_seen():
    """Seen above the wall, the evader drops behind it; the pursuer heads for where it
    vanished (the last-seen position is the field's sink)."""
    starts = {"pursuer_0": (1.0, 7.0), "evader_0": (9.5, 7.0)}
    env = pursuit_evasion_v0.parallel_env(
        map=walled(), starts=starts, min_start_distance=0.0, max_cycles=80, **LOS
    )
    pursuer = agents.WavePursuer(information="observed")
    obs, _ = env.reset(seed=0)
    pursuer.reset(env, "pursuer_0")
    down = np.array([0.0, -1.0], np.float32)
    for _ in range(25):
        obs, *_ = env.step({"pursuer_0": pursuer.act(obs["pursuer_0"]), "evader_0": down})
    view = env.view()
    assert not view.sees("pursuer_0").any()
    last = view.known_opponents("pursuer_0")
    assert last.shape == (1, 2) and not np.allclose(last[0], env.sim.positions[1])
    d0 = np.hypot(*(last[0] - env.sim.positions[0]))
    for _ in range(10):
        obs, *_ = env.step({"pursuer_0": pursuer.act(obs["pursuer_0"]), "evader_0": down * 0})
    assert np.hypot(*(last[0] - env.sim.positions[0])) < d0 - 0.5


def test_an_observing_evader_ignores_a_pursuer_it_has_not_seen():
    starts = {"pursuer_0": (4.5, 2.0), "evader_0": (7.5, 2.0)}  # 3 m apart, walled off
    still = agents.StationaryTarget
    ep = play_walled(still(), agents.HarmonicEvader(information="observed"), starts, 20, **LOS)
    assert np.all(ep.positions[:, 1] == ep.positions[0, 1])
    ep = play_walled(still(), agents.HarmonicEvader(), starts, 20, **LOS)
    assert np.hypot(*(ep.positions[-1, 1] - ep.positions[0, 1])) > 0.5


# ------------------------------------------------------------------ single-agent and batched envs


@pytest.mark.parametrize("env_id", ["PursuitEnv/Evade-v0", "PursuitEnv/Pursue-v0"])
def test_registered_ids_take_the_keys_and_pass_the_env_checker(env_id):
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(f"pursuit_env:{env_id}", max_cycles=50, **EVERYTHING)
    assert env.observation_space.shape == (24 + 6,)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


sb3 = pytest.importorskip("stable_baselines3")


def same_run(**kw) -> int:
    from test_envs_batched import assert_same_run  # the batched tests' comparison

    return assert_same_run(**kw)


@pytest.mark.parametrize(
    "kw",
    [
        dict(learner="evader_0", opponents="WavePursuer", **LOS),
        dict(learner="evader_0", opponents="WavePursuer", **EVERYTHING, n_pursuers=2),
        dict(learner="pursuer_0", opponents="HarmonicEvader", **EVERYTHING, observe_field=True),
        dict(
            learner="evader_0",
            opponents="WavePursuer",
            opponent_kwargs={"information": "observed"},
            **EVERYTHING,
        ),
        dict(
            learner="pursuer_0",
            opponents="HarmonicEvader",
            opponent_kwargs={"information": "observed"},
            sensing_radius=5.0,
            n_evaders=2,
        ),
    ],
    ids=["los", "everything_2v1", "pursuer_field", "observed_pursuer", "observed_evaders"],
)
def test_batched_envs_equal_separate_envs_in_every_mode(kw):
    ended = same_run(B=3, steps=90, chase=True, max_cycles=30, map="cluttered", **kw)
    assert ended >= 3


def test_gymnasium_vector_env_equals_sync_vector_env_under_partial_observability():
    from agents.envs import BatchedPursuitVectorEnv, SingleAgentEnv

    kw = dict(learner="evader_0", opponents="WavePursuer", max_cycles=30, **EVERYTHING)
    ref = gymnasium.vector.SyncVectorEnv([lambda: SingleAgentEnv(**kw) for _ in range(3)])
    bat = BatchedPursuitVectorEnv(3, **kw)
    np.testing.assert_array_equal(ref.reset(seed=5)[0], bat.reset(seed=5)[0])
    rng = np.random.default_rng(0)
    for _ in range(70):
        act = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
        for x, y in zip(ref.step(act)[:4], bat.step(act)[:4], strict=True):
            np.testing.assert_array_equal(x, y)


# ------------------------------------------------------------------ learned models


def copy_with(tmp_path: Path, **env_config) -> Path:
    """The shipped model with its JSON's env_config updated by ``env_config``."""
    cfg = json.loads(SHIPPED.with_suffix(".json").read_text())
    cfg["env_config"].update(env_config)
    model = tmp_path / "m.zip"
    shutil.copy(SHIPPED, model)
    model.with_suffix(".json").write_text(json.dumps(cfg))
    return model


def test_layout_keys_hold_the_new_keys_and_a_json_without_them_reads_as_the_defaults():
    assert set(LAYOUT_DEFAULTS) <= set(LAYOUT_KEYS)
    cfg = json.loads(SHIPPED.with_suffix(".json").read_text())
    assert not set(LAYOUT_DEFAULTS) & set(cfg["env_config"])  # written before they existed
    layout = recorded_layout(cfg)
    assert {k: layout[k] for k in LAYOUT_DEFAULTS} == LAYOUT_DEFAULTS
    assert agents.LearnedPolicy(SHIPPED).unchecked_layout_keys == ()


@pytest.mark.parametrize(
    ("cfg", "says"),
    [
        (LOS, "visibility 'full' in training, 'line_of_sight' here"),
        ({"sensing_radius": 5.0}, "sensing_radius None in training, 5.0 here"),
        ({"observe_last_seen": True}, "observe_last_seen False in training, True here"),
    ],
)
def test_a_shipped_model_is_refused_under_other_settings_naming_them(cfg, says):
    env = pursuit_evasion_v0.parallel_env(max_cycles=300, **cfg)
    pol = agents.LearnedPolicy(SHIPPED)
    with pytest.raises(ValueError, match="another observation layout") as err:
        run_episode(env, {"pursuer_0": agents.PurePursuit(), "evader_0": pol}, seed=0)
    assert says in str(err.value)


def test_a_model_trained_under_line_of_sight_plays_there_and_is_refused_elsewhere(tmp_path):
    pol = agents.LearnedPolicy(copy_with(tmp_path, visibility="line_of_sight", sensing_radius=6))
    env = pursuit_evasion_v0.parallel_env(max_cycles=300, visibility="line_of_sight", sensing_radius=6.0)  # fmt: skip
    run_episode(env, {"pursuer_0": agents.PurePursuit(), "evader_0": pol}, seed=0, max_steps=20)
    with pytest.raises(ValueError, match="visibility 'line_of_sight' in training, 'full' here"):
        run_episode(
            pursuit_evasion_v0.parallel_env(max_cycles=300, sensing_radius=6.0),
            {"pursuer_0": agents.PurePursuit(), "evader_0": pol},
            seed=0,
        )
