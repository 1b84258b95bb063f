"""Training script, LearnedPolicy and the shipped model: smoke-sized, in the default run."""

from __future__ import annotations

import csv
import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import agents
import pursuit_env  # noqa: F401 - registers the Gymnasium ids
from pursuit_env import pursuit_evasion_v0
from pursuit_env.rollout import run_episode

pytest.importorskip("stable_baselines3")

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "models" / "evader_ppo.zip"
OPEN = '{"map": "open", "max_cycles": 50}'


def load_script(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # dataclasses and worker processes look modules up by name
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def train():
    return load_script("train_evader").main


@pytest.fixture(scope="module")
def ppo_run(train, tmp_path_factory):
    """PPO for 2048 steps on the open map, two subprocess envs, evaluation and checkpoints."""
    out = tmp_path_factory.mktemp("runs")
    argv = [
        "--env-kwargs", OPEN, "--total-timesteps", "2048", "--n-steps", "256",
        "--n-envs", "2", "--eval-freq", "1024", "--n-eval-episodes", "2",
        "--checkpoint-freq", "1024", "--out-dir", str(out), "--run-name", "ppo",
        "--no-progress-bar", "--seed", "3",
    ]  # fmt: skip
    assert train(argv) == 0
    return out / "ppo"


def test_ppo_run_saves_model_config_evaluations_and_checkpoints(ppo_run):
    assert (ppo_run / "model.zip").is_file()
    cfg = json.loads((ppo_run / "model.json").read_text())
    assert cfg["algo"] == "ppo" and cfg["learner"] == "evader_0"
    assert cfg["env_config"]["map"] == "open" and cfg["env_config"]["max_cycles"] == 50
    assert cfg["args"]["seed"] == 3 and cfg["args"]["net_arch"] == [64, 64]
    assert cfg["observation_shape"] == [24]
    assert cfg["training"]["timesteps"] == 2048
    assert cfg["training"]["stopped_by"] == "total_timesteps"
    assert cfg["training"]["episodes"] >= 2048 // 51  # every episode lasts <= 50 steps
    assert "WavePursuer" in cfg["opponents"]["pursuer_0"]
    assert sorted(p.name for p in (ppo_run / "checkpoints").iterdir()) == [
        "ppo_1024_steps.zip",
        "ppo_2048_steps.zip",
    ]
    evals = np.load(ppo_run / "eval" / "evaluations.npz")
    assert list(evals["timesteps"]) == [1024, 2048] and evals["results"].shape == (2, 2)


def test_trained_model_plays_through_learned_policy_and_benchmark(ppo_run, tmp_path, capsys):
    model = ppo_run / "model.zip"
    pol = agents.make_policy("LearnedPolicy", path=str(model))
    assert isinstance(pol, agents.LearnedPolicy) and pol.algo == "ppo"
    env = pursuit_evasion_v0.parallel_env(map="open", max_cycles=50)
    ep = run_episode(env, {"pursuer_0": agents.WavePursuer(), "evader_0": pol}, seed=5)
    assert len(ep.times) >= 2 and not ep.entered_clutter

    spec = f"LearnedPolicy:path={model}"
    bench = load_script("benchmark")
    argv = [
        "--pursuers", "WavePursuer", "--evaders", spec, "--maps", "open", "--seeds", "2",
        "--max-cycles", "50", "--processes", "1", "--no-plot", "--out-dir", str(tmp_path),
    ]  # fmt: skip
    assert bench.main(argv) == 0
    with open(tmp_path / "episodes.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["evader"] for r in rows] == [spec, spec] and [r["seed"] for r in rows] == ["0", "1"]
    assert all(0 < float(r["survival_time"]) <= 5.0 for r in rows)
    assert spec in capsys.readouterr().out


def test_time_budget_stops_training_and_tensorboard_is_optional(train, tmp_path, capsys):
    argv = [
        "--env-kwargs", OPEN, "--total-timesteps", "100000", "--n-envs", "1",
        "--time-budget-s", "0", "--eval-freq", "0", "--checkpoint-freq", "0",
        "--out-dir", str(tmp_path), "--run-name", "b", "--no-progress-bar",
        "--tensorboard-log", str(tmp_path / "tb"),
    ]  # fmt: skip
    assert train(argv) == 0
    cfg = json.loads((tmp_path / "b" / "model.json").read_text())
    assert cfg["training"]["stopped_by"] == "time_budget"
    assert cfg["training"]["timesteps"] < 100000
    assert (tmp_path / "b" / "model.zip").is_file()
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        assert "tensorboard is not installed" in capsys.readouterr().err


def test_learner_and_opponents_by_name(train, tmp_path):
    argv = [
        "--learner", "pursuer_0", "--opponents", "RandomEvader", "--env-kwargs", OPEN,
        "--total-timesteps", "128", "--n-steps", "64", "--batch-size", "32", "--n-envs", "1",
        "--eval-freq", "0", "--checkpoint-freq", "0", "--out-dir", str(tmp_path),
        "--run-name", "p", "--no-progress-bar",
    ]  # fmt: skip
    assert train(argv) == 0
    cfg = json.loads((tmp_path / "p" / "model.json").read_text())
    assert cfg["learner"] == "pursuer_0" and "RandomEvader" in cfg["opponents"]["evader_0"]
    pol = agents.LearnedPolicy(tmp_path / "p" / "model.zip")
    assert pol.trained_as == "pursuer_0"


def test_batched_vec_env_trains_and_records_the_same_config(train, tmp_path):
    argv = [
        "--vec-env", "batched", "--env-kwargs", OPEN, "--total-timesteps", "256",
        "--n-steps", "32", "--batch-size", "64", "--n-envs", "4", "--eval-freq", "0",
        "--checkpoint-freq", "0", "--out-dir", str(tmp_path), "--run-name", "v",
        "--no-progress-bar",
    ]  # fmt: skip
    assert train(argv) == 0
    cfg = json.loads((tmp_path / "v" / "model.json").read_text())
    assert cfg["training"]["timesteps"] >= 256 and "WavePursuer" in cfg["opponents"]["pursuer_0"]
    assert agents.LearnedPolicy(tmp_path / "v" / "model.zip").trained_as == "evader_0"


def test_sac_smoke_and_algorithm_detection_without_config(train, tmp_path):
    argv = [
        "--algo", "sac", "--env-kwargs", OPEN, "--total-timesteps", "300",
        "--learning-starts", "100", "--batch-size", "32", "--n-envs", "1", "--net-arch", "32", "32",
        "--eval-freq", "0", "--checkpoint-freq", "0", "--out-dir", str(tmp_path),
        "--run-name", "sac", "--no-progress-bar",
    ]  # fmt: skip
    assert train(argv) == 0
    model = tmp_path / "sac" / "model.zip"
    assert json.loads(model.with_suffix(".json").read_text())["algo"] == "sac"
    bare = tmp_path / "bare" / "m.zip"  # no JSON next to it: PPO is tried, then SAC
    bare.parent.mkdir()
    shutil.copy(model, bare)
    pol = agents.LearnedPolicy.load(bare.with_suffix(""))  # SB3 style: ".zip" left off
    assert pol.algo == "sac"
    a = pol.predict(np.zeros(24, dtype=np.float32))
    assert a.dtype == np.float32 and a.shape == (2,) and np.all(np.abs(a) <= 1)


def test_bad_args_are_clear(train, tmp_path):
    with pytest.raises(SystemExit, match="env-kwargs"):
        train(["--env-kwargs", "{map: open}", "--out-dir", str(tmp_path)])
    with pytest.raises(SystemExit):
        train(["--algo", "dqn"])


def test_help_comes_from_field_docstrings():
    mod = load_script("train_evader")
    docs = mod.field_docs(mod.Args)
    import dataclasses

    assert set(docs) == {f.name for f in dataclasses.fields(mod.Args)}
    assert all(docs.values())
    args = mod.parse_args(["--net-arch", "32", "16", "--no-progress-bar", "--time-budget-s", "5"])
    assert args.net_arch == [32, 16] and args.progress_bar is False and args.time_budget_s == 5.0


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
