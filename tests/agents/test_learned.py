"""LearnedPolicy: the observation layout of the env against the model's training, its JSON."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import agents
import pursuit_env  # noqa: F401 - registers the Gymnasium ids
from agents.model_config import LAYOUT_KEYS
from pursuit_env import pursuit_evasion_v0
from pursuit_env.rollout import run_episode

pytest.importorskip("stable_baselines3")

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "models" / "evader_ppo.zip"
#: The shipped model's training layout (models/evader_ppo.json).
TRAINED = {"map": "cluttered", "max_cycles": 300}


def shipped_copy(tmp_path: Path, config: object, name: str = "m") -> Path:
    """The shipped zip at ``tmp_path/<name>.zip`` with ``config`` as its JSON (None: none)."""
    model = tmp_path / f"{name}.zip"
    shutil.copy(SHIPPED, model)
    if config is not None:
        model.with_suffix(".json").write_text(
            config if isinstance(config, str) else json.dumps(config)
        )
    return model


def players(env, pol: agents.LearnedPolicy) -> dict:
    """``pol`` plays evader_0, PurePursuit every pursuer, RandomEvader the other evaders."""
    return {
        a: pol
        if a == "evader_0"
        else agents.PurePursuit()
        if a[0] == "p"
        else agents.RandomEvader()
        for a in env.possible_agents
    }


def shipped_config() -> dict:
    return json.loads(SHIPPED.with_suffix(".json").read_text())


# --- another layout of the same shape is refused -------------------------------------------


@pytest.mark.parametrize(
    ("env_kwargs", "differing"),
    [
        ({"n_rays": 5, "observe_field": True}, {"n_rays": (8, 5), "observe_field": (False, True)}),
        ({"n_pursuers": 2, "n_rays": 3}, {"n_pursuers": (1, 2), "n_rays": (8, 3)}),
        ({"ray_range": 4.0}, {"ray_range": (8.0, 4.0)}),
        ({"max_cycles": 200}, {"max_cycles": (300, 200)}),
        ({"n_pursuers": 2, "n_evaders": 2, "n_rays": 3}, None),  # shape (31,): also refused
    ],
)
def test_another_layout_is_refused_naming_each_key(env_kwargs, differing):
    env = pursuit_evasion_v0.parallel_env(**{**TRAINED, **env_kwargs})
    pol = agents.LearnedPolicy(SHIPPED)
    if differing is not None:
        assert env.observation_space("evader_0").shape == (24,)  # the shape cannot tell
    with pytest.raises(ValueError, match="observation layout") as err:
        run_episode(env, players(env, pol), seed=0)
    msg = str(err.value)
    assert "evader_ppo.zip" in msg and "check_layout=False" in msg and "\n" not in msg
    for key, (trained, here) in (differing or {}).items():
        assert re.search(rf"\b{key} {trained} in training, {here} here", msg), msg
    agreeing = {"n_pursuers", "n_evaders", "n_rays", "ray_range", "observe_field", "max_cycles"}
    for key in agreeing - set(differing or {}) - set(env_kwargs):
        assert f"{key} " not in msg, msg  # only the keys that differ are named


def test_the_same_layout_plays_on_any_map_and_at_any_speed():
    pol = agents.LearnedPolicy(SHIPPED)
    for kwargs in ({"map": "open"}, {"evader_speed": 0.8}, {"dt": 0.05}):
        env = pursuit_evasion_v0.parallel_env(**{**TRAINED, "max_cycles": 300, **kwargs})
        ep = run_episode(env, {"pursuer_0": agents.PurePursuit(), "evader_0": pol}, seed=1)
        assert len(ep.times) >= 2


def test_check_layout_false_plays_anyway_and_keeps_the_shape_check():
    env = pursuit_evasion_v0.parallel_env(map="open", n_rays=5, observe_field=True, max_cycles=20)
    pol = agents.LearnedPolicy.load(SHIPPED, check_layout=False)
    assert "check_layout" in repr(pol)
    ep = run_episode(env, {"pursuer_0": agents.PurePursuit(), "evader_0": pol}, seed=0)
    assert 2 <= len(ep.times) <= 21 and not env.agents
    spec = agents.from_spec(f"LearnedPolicy:path={SHIPPED},check_layout=false")
    run_episode(env, {"pursuer_0": agents.PurePursuit(), "evader_0": spec}, seed=0)
    other = pursuit_evasion_v0.parallel_env(map="open", n_rays=4)  # (20,): never playable
    other.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(20,\).*\(24,\)"):
        pol.reset(other, "evader_0")
    with pytest.raises(ValueError, match=r"check_layout must be True or False, got 'no'"):
        agents.LearnedPolicy(SHIPPED, check_layout="no")


def test_layout_is_checked_as_an_opponent_in_the_single_agent_and_batched_envs():
    kwargs = {"map": "open", "max_cycles": 40, "opponents": "LearnedPolicy"}
    env = gymnasium.make("PursuitEnv/Pursue-v0", opponent_kwargs={"path": str(SHIPPED)}, **kwargs)
    with pytest.raises(ValueError, match=r"max_cycles 300 in training, 40 here"):
        env.reset(seed=0)
    ok = gymnasium.make(
        "PursuitEnv/Pursue-v0",
        opponent_kwargs={"path": str(SHIPPED), "check_layout": False},
        **kwargs,
    )
    ok.reset(seed=0)
    from agents.envs import BatchedPursuitEnv

    batched = BatchedPursuitEnv(
        2, learner="pursuer_0", opponent_kwargs={"path": str(SHIPPED)}, n_rays=7, **kwargs
    )
    with pytest.raises(ValueError, match=r"n_rays 8 in training, 7 here"):
        batched.reset()


def test_layout_is_checked_in_the_aec_env():
    env = pursuit_evasion_v0.env(n_rays=5, observe_field=True, **TRAINED)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"observe_field False in training, True here"):
        agents.LearnedPolicy(SHIPPED).reset(env, "evader_0")


# --- models whose JSON lacks a layout key ---------------------------------------------------


def test_observe_field_is_inferred_from_the_recorded_shape(tmp_path):
    """The shipped JSON predates observe_field: 24 = 6 + 5 * 2 + 8 says it was off."""
    assert "observe_field" not in shipped_config()["env_config"]
    pol = agents.LearnedPolicy(SHIPPED)
    assert pol.layout["observe_field"] is False and pol.unchecked_layout_keys == ()


def test_keys_the_json_does_not_record_are_not_checked_and_are_listed(tmp_path):
    cfg = shipped_config()
    del cfg["env_config"]["max_cycles"], cfg["env_config"]["ray_range"]
    pol = agents.LearnedPolicy(shipped_copy(tmp_path, cfg))
    assert pol.unchecked_layout_keys == ("ray_range", "max_cycles")
    env = pursuit_evasion_v0.parallel_env(map="open", max_cycles=30, ray_range=2.0)
    run_episode(env, {"pursuer_0": agents.PurePursuit(), "evader_0": pol}, seed=0)
    refused = pursuit_evasion_v0.parallel_env(map="open", max_cycles=30, n_rays=5, observe_field=True)  # fmt: skip
    with pytest.raises(ValueError, match=r"n_rays 8 in training, 5 here"):
        run_episode(refused, {"pursuer_0": agents.PurePursuit(), "evader_0": pol}, seed=0)


def test_a_model_without_json_or_env_config_is_checked_by_shape_only(tmp_path):
    for i, cfg in enumerate((None, {"algo": "ppo"})):
        pol = agents.LearnedPolicy(shipped_copy(tmp_path, cfg, name=f"m{i}"))
        assert pol.layout == {} and len(pol.unchecked_layout_keys) == len(LAYOUT_KEYS)
        env = pursuit_evasion_v0.parallel_env(map="open", max_cycles=20, n_rays=5, observe_field=True)  # fmt: skip
        run_episode(env, {"pursuer_0": agents.PurePursuit(), "evader_0": pol}, seed=0)


# --- a model JSON that is not an object ----------------------------------------------------


@pytest.mark.parametrize(
    ("text", "kind"),
    [("[1, 2]", "a list"), ("null", "null"), ('"ppo"', "a string"), ("3", "a number")],
)
def test_a_model_json_that_is_not_an_object_is_a_clear_error(tmp_path, text, kind):
    model = shipped_copy(tmp_path, text)
    expected = rf"{re.escape(str(model.with_suffix('.json')))} must hold a JSON object .*got {kind}"
    with pytest.raises(ValueError, match=expected):
        agents.LearnedPolicy(model)
    with pytest.raises(ValueError, match=expected):
        agents.learned.load_model(model)


def test_a_model_json_whose_env_config_is_not_an_object_is_a_clear_error(tmp_path):
    cfg = {**shipped_config(), "env_config": [8, 1]}
    model = shipped_copy(tmp_path, cfg)
    with pytest.raises(
        ValueError, match=r"m\.json: 'env_config' must be a JSON object .*, got a list"
    ):
        agents.LearnedPolicy(model)


# --- the shipped model ----------------------------------------------------------------------


def test_shipped_evader_plays_a_full_episode_against_wave_pursuer():
    assert SHIPPED.stat().st_size < 400_000
    cfg = json.loads(SHIPPED.with_suffix(".json").read_text())
    assert cfg["algo"] == "ppo" and cfg["learner"] == "evader_0"
    assert cfg["env_config"]["map"] == "cluttered" and cfg["env_config"]["max_cycles"] == 300

    env = pursuit_evasion_v0.parallel_env(map="cluttered", max_cycles=300)
    pol = agents.LearnedPolicy(path=SHIPPED)
    space = env.action_space("evader_0")
    actions = []

    class Recorder:
        def reset(self, env, agent_id, *, rng=None):
            pol.reset(env, agent_id, rng=rng)

        def act(self, obs):
            a = pol.act(obs)
            assert np.array_equal(a, pol.act(obs))  # idempotent within a step
            actions.append(a)
            return a

    ep = run_episode(env, {"pursuer_0": agents.WavePursuer(), "evader_0": Recorder()}, seed=7)
    assert not env.agents  # played to the end: capture or truncation
    assert len(actions) == len(ep.times) - 1 and 1 <= len(actions) <= 300
    assert all(a.dtype == np.float32 and a.shape == (2,) and space.contains(a) for a in actions)
    assert not ep.entered_clutter
    again = run_episode(
        env, {"pursuer_0": agents.WavePursuer(), "evader_0": agents.LearnedPolicy(SHIPPED)}, seed=7
    )
    assert np.array_equal(ep.positions, again.positions, equal_nan=True)  # deterministic


def test_shipped_evader_is_an_opponent_in_the_single_agent_env():
    env = gymnasium.make(
        "PursuitEnv/Pursue-v0",
        map="open",
        max_cycles=300,  # the training's: the time-remaining entry means the same
        opponents="LearnedPolicy",
        opponent_kwargs={"path": str(SHIPPED)},
    )
    obs, _ = env.reset(seed=0)
    start = env.unwrapped.view().positions[1].copy()
    for _ in range(300):
        obs, _, term, trunc, _ = env.step(np.zeros(2, dtype=np.float32))
        if term or trunc:
            break
    assert trunc or term
    assert not np.allclose(env.unwrapped.view().positions[1], start)  # the evader moved


def test_stochastic_play_repeats_with_the_policy_rng():
    pol = agents.LearnedPolicy(SHIPPED, deterministic=False)
    obs = np.zeros(24, dtype=np.float32)
    a = pol.predict(obs, np.random.default_rng(1))
    b = pol.predict(obs, np.random.default_rng(1))
    c = pol.predict(obs, np.random.default_rng(2))
    assert np.array_equal(a, b) and not np.array_equal(a, c) and np.all(np.abs(a) <= 1)


def test_missing_model_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="no trained model at"):
        agents.LearnedPolicy(path=tmp_path / "nope.zip")
    with pytest.raises(FileNotFoundError, match="nope"):
        agents.make_policy("LearnedPolicy", path=str(tmp_path / "nope"))


def test_observation_shape_mismatch_is_a_clear_error():
    pol = agents.LearnedPolicy(SHIPPED)
    env = pursuit_evasion_v0.parallel_env(map="open", n_rays=4, max_cycles=300)  # 20, not 24
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(20,\).*\(24,\).*n_rays 8 in training, 4 here"):
        pol.reset(env, "evader_0")
    with pytest.raises(ValueError, match=r"observation has shape \(25,\)"):
        pol.predict(np.zeros(25, dtype=np.float32))
    bigger = pursuit_evasion_v0.parallel_env(map="open", n_evaders=2, max_cycles=300)
    with pytest.raises(ValueError, match="n_evaders 1 in training, 2 here"):
        run_episode(bigger, {a: pol for a in ("pursuer_0", "evader_0", "evader_1")}, seed=0)


def test_importing_agents_does_not_import_torch():
    code = "import sys, agents; assert 'torch' not in sys.modules and 'stable_baselines3' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


#: A parent that has started torch's intra-op thread pool, then plays a benchmark of a
#: [128, 128] LearnedPolicy in 2 worker processes (the issue-18 hang: forked workers of
#: such a parent wait forever inside ``Linear.forward``). A script with a main guard, as
#: a forkserver or spawn worker imports the parent's main module.
POOL_AFTER_TORCH = """
import sys
from pathlib import Path

import gymnasium
import stable_baselines3 as sb3
import torch

import agents
from agents.model_config import LAYOUT_KEYS
import pursuit_env  # noqa: F401
from agents import benchmark


def main():
    out = Path(sys.argv[1])
    torch.set_num_threads(2)
    env = gymnasium.make("PursuitEnv/Evade-v0", map="open", max_cycles=30)
    sb3.PPO("MlpPolicy", env, policy_kwargs=dict(net_arch=[128, 128]), seed=0).save(out / "big.zip")
    mlp = torch.nn.Sequential(torch.nn.Linear(128, 128), torch.nn.Tanh(), torch.nn.Linear(128, 128))
    with torch.no_grad():
        mlp(torch.randn(4096, 128))  # torch's intra-op thread pool runs in this process now
    agents.LearnedPolicy(out / "big.zip")  # as scripts/benchmark.py checks a spec
    spec = f"LearnedPolicy:path={out / 'big.zip'}"
    jobs = [benchmark.Job("WavePursuer", spec, "open", 1.0, s, 30, True) for s in range(4)]
    got = []
    assert not benchmark.run_local(jobs, 2, str(out), got.append) and len(got) == 4
    print("played", len(got))


if __name__ == "__main__":
    main()
"""


def test_a_pool_of_learned_policies_after_torch_threads_started_does_not_hang(tmp_path):
    """Issue 18 item 8: the pools start workers by forkserver (agents.pool), not fork.

    Forcing ``fork`` in agents.benchmark's pool makes this script hang (checked by hand: no
    episode after 90 s; about 11 s with forkserver on the shared 2 cores).
    """
    script = tmp_path / "pool_after_torch.py"
    script.write_text(POOL_AFTER_TORCH)
    with subprocess.Popen(
        [sys.executable, str(script), str(tmp_path)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group: a hung run's workers end with it
    ) as proc:
        try:
            out, err = proc.communicate(timeout=180)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            pytest.fail("the benchmark's pool hung after torch started its threads in the parent")
    assert proc.returncode == 0 and "played 4" in out, err


# --- batch=True: one forward pass for every copy ------------------------------------------


@pytest.mark.parametrize("deterministic", [True, False])
def test_batch_plays_every_copy_in_one_pass_as_the_per_copy_policies_do(deterministic):
    """LearnedPolicy(batch=True) in the batched env: one LearnedCopies player (no PerCopy),
    actions equal to one policy per copy up to float32 rounding, the same episode ends."""
    from agents.envs import BatchedPursuitEnv
    from agents.learned import LearnedCopies

    kw = dict(learner="pursuer_0", opponents="LearnedPolicy", map="open", max_cycles=300)
    path = {"path": str(SHIPPED), "deterministic": deterministic}
    ref = BatchedPursuitEnv(4, opponent_kwargs=path, **kw)
    bat = BatchedPursuitEnv(4, opponent_kwargs={**path, "batch": True}, **kw)
    assert isinstance(bat.opponents["evader_0"], LearnedCopies)
    assert not isinstance(ref.opponents["evader_0"], LearnedCopies)
    ref.seed(3)
    bat.seed(3)
    o1, o2 = ref.reset(), bat.reset()
    rng = np.random.default_rng(0)
    for t in range(60):
        act = rng.uniform(-1, 1, (4, 2)).astype(np.float32)
        (o1, r1, d1, _), (o2, r2, d2, _) = ref.step(act), bat.step(act)
        np.testing.assert_allclose(r1, r2, atol=1e-4)
        np.testing.assert_allclose(o1, o2, atol=1e-4, err_msg=f"step {t}")
        np.testing.assert_array_equal(d1, d2)


def test_batch_checks_the_layout_once_and_keeps_memory_models_per_copy(tmp_path):
    from agents.envs import BatchedPursuitEnv
    from agents.envs.opponents import PerCopy

    kw = dict(learner="pursuer_0", opponents="LearnedPolicy", map="open", max_cycles=40)
    with pytest.raises(ValueError, match=r"max_cycles 300 in training, 40 here"):
        BatchedPursuitEnv(2, opponent_kwargs={"path": str(SHIPPED), "batch": True}, **kw)
    env = BatchedPursuitEnv(
        2, opponent_kwargs={"path": str(SHIPPED), "batch": True}, **{**kw, "max_cycles": 300}
    )
    assert not isinstance(env.opponents["evader_0"], PerCopy)
    stacked = agents.LearnedPolicy(shipped_copy(tmp_path, shipped_config() | {"frame_stack": 2}))
    stacked.batch = True
    assert stacked.batch_player(env.sim, "evader_0") is None  # a frame stack: per copy
    with pytest.raises(ValueError, match="batch must be True or False"):
        agents.LearnedPolicy(SHIPPED, batch="yes")
