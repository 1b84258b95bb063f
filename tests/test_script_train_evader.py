"""scripts/train_evader.py end to end, smoke-sized, in the default run: what a run saves,
its argument checks, Ctrl-C; and that what it trains plays through LearnedPolicy and the
benchmark. (The parts: tests/agents/test_training.py, tests/agents/test_model_config.py;
LearnedPolicy and the shipped model: tests/agents/test_learned.py.)"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from test_scripts import run_script

import agents
import pursuit_env  # noqa: F401 - registers the Gymnasium ids
from pursuit_env import pursuit_evasion_v0
from pursuit_env.rollout import run_episode

pytest.importorskip("stable_baselines3")

import agents.training  # noqa: E402 - needs stable-baselines3
from agents.training import TimeBudget  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OPEN = '{"map": "open", "max_cycles": 50}'


def train(argv: list[str]) -> int:
    """``python scripts/train_evader.py *argv`` (in this process); its exit status."""
    return run_script("train_evader", argv)


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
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
    assert cfg["training"]["interrupted"] is False
    assert sorted(p.name for p in (ppo_run / "checkpoints").iterdir()) == [
        "ppo_1024_steps.json",
        "ppo_1024_steps.zip",
        "ppo_2048_steps.json",
        "ppo_2048_steps.zip",
    ]
    evals = np.load(ppo_run / "eval" / "evaluations.npz")
    assert list(evals["timesteps"]) == [1024, 2048] and evals["results"].shape == (2, 2)
    assert (ppo_run / "eval" / "best_model.zip").is_file()


def test_every_checkpoint_and_the_best_model_have_their_json(ppo_run):
    """LearnedPolicy checks team and layout of a checkpoint as of the final model."""
    final = json.loads((ppo_run / "model.json").read_text())
    for steps in (1024, 2048):
        cp = ppo_run / "checkpoints" / f"ppo_{steps}_steps.zip"
        cfg = strict_json(cp.with_suffix(".json"))
        assert cfg["saved"] == {"as": "checkpoint", "timesteps": steps}
        assert cfg["training"]["timesteps"] == steps
        for key in ("algo", "learner", "env_config", "observation_shape", "args", "opponents"):
            assert cfg[key] == final[key], key
        pol = agents.LearnedPolicy(cp)
        assert pol.trained_as == "evader_0" and pol.unchecked_layout_keys == ()
    best = strict_json(ppo_run / "eval" / "best_model.json")
    assert best["saved"]["as"] == "best_model" and best["saved"]["timesteps"] in (1024, 2048)
    assert math.isfinite(best["saved"]["mean_reward"])
    env = pursuit_evasion_v0.parallel_env(map="open", max_cycles=60)  # trained at 50
    pol = agents.LearnedPolicy(ppo_run / "eval" / "best_model.zip")
    with pytest.raises(ValueError, match="max_cycles 50 in training, 60 here"):
        run_episode(env, {"pursuer_0": agents.WavePursuer(), "evader_0": pol}, seed=0)


def test_trained_model_plays_through_learned_policy_and_benchmark(ppo_run, tmp_path, capsys):
    model = ppo_run / "model.zip"
    pol = agents.make_policy("LearnedPolicy", path=str(model))
    assert isinstance(pol, agents.LearnedPolicy) and pol.algo == "ppo"
    env = pursuit_evasion_v0.parallel_env(map="open", max_cycles=50)
    ep = run_episode(env, {"pursuer_0": agents.WavePursuer(), "evader_0": pol}, seed=5)
    assert len(ep.times) >= 2 and not ep.entered_clutter

    spec = f"LearnedPolicy:path={model}"
    argv = [
        "--pursuers", "WavePursuer", "--evaders", spec, "--maps", "open", "--seeds", "2",
        "--max-cycles", "50", "--processes", "1", "--no-plot", "--out-dir", str(tmp_path),
    ]  # fmt: skip
    assert run_script("benchmark", argv) == 0
    with open(tmp_path / "episodes.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["evader"] for r in rows] == [spec, spec] and [r["seed"] for r in rows] == ["0", "1"]
    assert all(0 < float(r["survival_time"]) <= 5.0 for r in rows)
    assert spec in capsys.readouterr().out


def test_time_budget_stops_training_and_tensorboard_is_optional(tmp_path, capsys):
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


def test_learner_and_opponents_by_name(tmp_path):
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


def test_batched_vec_env_trains_and_records_the_same_config(tmp_path):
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


def test_grouped_vec_env_trains_across_layouts_against_a_mixture(tmp_path):
    kwargs = '{"map": "cluttered", "map_options": {"size": 48}, "map_seeds": [1, 2, 3], "max_cycles": 50}'
    argv = [
        "--vec-env", "grouped", "--groups", "2", "--rotate-every", "16", "--env-kwargs", kwargs,
        "--opponents", '["WavePursuer", "HarmonicPursuer"]', "--total-timesteps", "256",
        "--n-steps", "32", "--batch-size", "64", "--n-envs", "4", "--eval-freq", "128",
        "--n-eval-episodes", "1", "--checkpoint-freq", "0", "--out-dir", str(tmp_path),
        "--run-name", "g", "--no-progress-bar",
    ]  # fmt: skip
    assert train(argv) == 0
    cfg = json.loads((tmp_path / "g" / "model.json").read_text())
    assert cfg["opponent_mixture"] == ["WavePursuer", "HarmonicPursuer"]
    assert "WavePursuer" in cfg["opponents"]["pursuer_0"]  # the evaluation's: the first
    assert cfg["args"]["groups"] == 2 and cfg["args"]["rotate_every"] == 16
    assert (tmp_path / "g" / "curve.csv").exists()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--vec-env", "grouped", "--n-envs", "3", "--groups", "2"], "multiple of --groups"),
        (["--rotate-every", "5"], "--rotate-every goes with --vec-env grouped"),
        (["--opponents", '["WavePursuer"]'], "needs --vec-env grouped"),
        (["--vec-env", "grouped", "--n-envs", "2", "--groups", "2", "--rotate-every", "4"],
         "give map_seeds"),
        (["--vec-env", "grouped", "--n-envs", "8", "--opponents", "[1]"], "policy names or specs"),
    ],
)  # fmt: skip
def test_grouped_settings_are_checked_before_anything_is_made(tmp_path, capsys, extra, message):
    argv = ["--env-kwargs", OPEN, "--out-dir", str(tmp_path / "out"), *extra]
    assert train(argv) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_init_from_starts_from_a_saved_models_weights(ppo_run, tmp_path, capsys):
    """--init-from: the run records where it started; zero steps of training leave the saved
    weights as they were; another network or a missing file is one line, exit 2."""
    import torch as th
    from stable_baselines3 import PPO

    argv = [
        "--env-kwargs", OPEN, "--total-timesteps", "1", "--n-steps", "2", "--n-envs", "1",
        "--eval-freq", "0", "--checkpoint-freq", "0", "--out-dir", str(tmp_path),
        "--no-progress-bar", "--learning-rate", "1e-12", "--n-epochs", "1", "--batch-size", "2",
    ]  # fmt: skip
    src = ppo_run / "model.zip"
    assert train([*argv, "--run-name", "w", "--init-from", str(src)]) == 0
    cfg = json.loads((tmp_path / "w" / "model.json").read_text())
    assert cfg["init_from"] == {"from": str(src), "normalization": False}
    a, b = (
        PPO.load(src).policy.state_dict(),
        PPO.load(tmp_path / "w" / "model.zip").policy.state_dict(),
    )
    for k in a:  # lr 1e-12: Adam's first step moves a weight by about lr
        assert th.allclose(a[k], b[k], atol=1e-9), k
    assert train([*argv, "--run-name", "x", "--init-from", str(src), "--net-arch", "8"]) == 2
    assert "--init-from" in capsys.readouterr().err and not (tmp_path / "x").exists()
    assert train([*argv, "--init-from", str(tmp_path / "none.zip")]) == 2
    assert "no saved model" in capsys.readouterr().err
    assert train([*argv, "--init-from", str(src), "--bc-from", "HarmonicEvader"]) == 2
    assert "give one" in capsys.readouterr().err


def test_sac_smoke_and_algorithm_detection_without_config(tmp_path):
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


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--n-envs", "0"], "--n-envs must be an integer >= 1, got 0"),
        (["--seed", "-1"], "--seed must be an integer in [0, 4294967295], got -1"),
        (["--eval-seed-offset", "-5"], "--eval-seed-offset: the evaluation seed"),
        (["--env-kwargs", "[1]"], "--env-kwargs must be a JSON object"),
        (["--env-kwargs", "{map: open}"], "--env-kwargs is not valid JSON"),
        (["--env-kwargs", '{"n_rays": -1}'], "n_rays must be an integer in [0, 360], got -1"),
        (["--env-kwargs", '{"bogus": 1}'], "unknown configuration key(s) ['bogus']"),
        (["--opponent-kwargs", "null"], "--opponent-kwargs must be a JSON object"),
        (["--learner", "evader_7"], "learner 'evader_7' is not an agent"),
        (["--total-timesteps", "0"], "--total-timesteps must be an integer >= 1, got 0"),
        (["--time-budget-s", "nan"], "--time-budget-s must be a number >= 0"),
        (["--net-arch", "64", "0"], "--net-arch must be layer sizes >= 1, got [64, 0]"),
        (["--gamma", "1.5"], "--gamma must be a finite number in [0, 1], got 1.5"),
        (["--n-steps", "1", "--n-envs", "1"], "--n-steps x --n-envs must be > 1"),
    ],
)
def test_bad_args_exit_2_with_one_line_and_no_run_folder(tmp_path, capsys, argv, message):
    """Every argument is checked before anything is made."""
    out = tmp_path / "runs"
    small = ["--total-timesteps", "64", "--n-steps", "32", "--batch-size", "32", "--n-envs", "1"]
    small += ["--eval-freq", "0", "--checkpoint-freq", "0", "--env-kwargs", OPEN]
    small += ["--out-dir", str(out), "--run-name", "bad", "--no-progress-bar"]
    code = train([*small, *argv])  # the case's arguments last: theirs win
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and err.count("\n") == 1 and "Traceback" not in err, err
    assert not out.exists()


def test_bad_args_out_dir_a_file_and_argparse(tmp_path, capsys):
    afile = tmp_path / "f"
    afile.write_text("")
    assert train(["--out-dir", str(afile / "sub"), "--no-progress-bar"]) == 2
    assert "--out-dir" in capsys.readouterr().err
    assert train(["--algo", "dqn"]) == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert (
        last
        == "train_evader.py: error: argument --algo: invalid choice: 'dqn' (choose from 'ppo', 'sac', 'recurrent_ppo')"
    )


# --- captures of either team ---------------------------------------------------------------

#: Every episode ends by capture at the first step: the agents start 1 m apart, 2 m capture.
CAUGHT = {
    "map": "open",
    "max_cycles": 50,
    "capture_radius": 2.0,
    "starts": {"pursuer_0": [5, 5], "evader_0": [6, 5]},
}
#: No episode can end by capture: 5 steps of 0.1 m from at least 8 m apart.
FREE = {"map": "open", "max_cycles": 5}


@pytest.mark.parametrize("vec_env", ["subproc", "batched"])
@pytest.mark.parametrize(
    ("env_id", "opponents"),
    [("PursuitEnv/Pursue-v0", "HarmonicEvader"), ("PursuitEnv/Evade-v0", "PurePursuit")],
)
def test_captures_are_counted_for_either_team(tmp_path, capsys, vec_env, env_id, opponents):
    for name, env_kwargs, caught in (("c", CAUGHT, True), ("f", FREE, False)):
        if not caught and vec_env == "batched":
            continue
        argv = [
            "--env-id", env_id, "--opponents", opponents, "--env-kwargs", json.dumps(env_kwargs),
            "--total-timesteps", "128", "--n-steps", "64", "--batch-size", "32",
            "--n-envs", "2" if vec_env == "batched" else "1", "--vec-env", vec_env,
            "--eval-freq", "0", "--checkpoint-freq", "0", "--out-dir", str(tmp_path),
            "--run-name", name, "--no-progress-bar",
        ]  # fmt: skip
        assert train(argv) == 0
        tr = json.loads((tmp_path / name / "model.json").read_text())["training"]
        assert tr["episodes"] >= 25
        assert tr["captures"] == (tr["episodes"] if caught else 0), tr
        assert f"{tr['episodes']} episodes, {tr['captures']} captures" in capsys.readouterr().out


def test_pursuer_captures_without_terminate_on_capture_are_not_counted(tmp_path, capsys):
    """Nothing tells a pursuer's episode that ran to max_cycles whether it caught the evader."""
    env_kwargs = {**CAUGHT, "terminate_on_capture": False, "max_cycles": 4}
    argv = [
        "--env-id", "PursuitEnv/Pursue-v0", "--opponents", "RandomEvader",
        "--env-kwargs", json.dumps(env_kwargs), "--total-timesteps", "64", "--n-steps", "32",
        "--batch-size", "32", "--n-envs", "1", "--eval-freq", "0", "--checkpoint-freq", "0",
        "--out-dir", str(tmp_path), "--run-name", "n", "--no-progress-bar",
    ]  # fmt: skip
    assert train(argv) == 0
    tr = strict_json(tmp_path / "n" / "model.json")["training"]
    assert tr["captures"] is None and "terminate_on_capture=False" in tr["captures_reason"]
    assert tr["episodes"] == 16 and "captures not counted" in capsys.readouterr().out


# --- Ctrl-C keeps the model ------------------------------------------------------------------


def strict_json(path: Path) -> dict:
    """``path`` parsed by a strict parser: NaN, Infinity and -Infinity are refused."""

    def refuse(name: str):
        raise ValueError(f"{path} is not standard JSON: it holds {name}")

    return json.loads(path.read_text(), parse_constant=refuse)


def test_interrupt_saves_the_model_and_json_and_returns_130(tmp_path, capsys, monkeypatch):
    on_step = TimeBudget._on_step

    def ctrl_c_at_200_steps(self) -> bool:  # as a KeyboardInterrupt during learn() does
        keep_going = on_step(self)
        if self.num_timesteps >= 200:
            raise KeyboardInterrupt
        return keep_going

    monkeypatch.setattr(TimeBudget, "_on_step", ctrl_c_at_200_steps)
    argv = [
        "--env-kwargs", OPEN, "--total-timesteps", "100000", "--n-steps", "64",
        "--batch-size", "64", "--n-envs", "2", "--eval-freq", "128", "--n-eval-episodes", "1",
        "--checkpoint-freq", "128", "--out-dir", str(tmp_path), "--run-name", "i",
        "--no-progress-bar",
    ]  # fmt: skip
    assert train(argv) == 130
    run = tmp_path / "i"
    cfg = strict_json(run / "model.json")
    tr = cfg["training"]
    assert tr["interrupted"] is True and tr["stopped_by"] == "interrupt"
    assert tr["timesteps"] == 200 and tr["episodes"] >= 2
    assert "interrupted at 200 steps" in capsys.readouterr().out
    assert agents.LearnedPolicy(run / "model.zip").trained_as == "evader_0"
    assert (run / "checkpoints" / "ppo_128_steps.json").is_file()
    assert (run / "eval" / "best_model.json").is_file()
    assert not list(run.rglob(".*.tmp*"))  # no half-written file left


def test_interrupt_before_training_saves_nothing_and_returns_130(tmp_path, capsys, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    import agents.commands.train_evader as command

    monkeypatch.setattr(command, "make_venv", interrupted)  # the command imports it by name
    argv = [
        "--env-kwargs",
        OPEN,
        "--out-dir",
        str(tmp_path),
        "--run-name",
        "b",
        "--no-progress-bar",
    ]
    assert train(argv) == 130
    assert "interrupted before training started; nothing saved" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()


def test_ctrl_c_in_a_terminal_saves_the_model_and_exits_130(tmp_path):
    """The real thing: SIGINT to the process group (the script and its env workers).

    The child starts with Python's default SIGINT handler whatever this process has (a
    shell's background job ignores SIGINT, and an ignored signal is inherited).
    """
    script = str(ROOT / "scripts" / "train_evader.py")
    args = [
        "--env-kwargs", OPEN, "--total-timesteps", "1000000", "--time-budget-s", "120",
        "--n-steps", "64", "--batch-size", "64", "--n-envs", "2", "--eval-freq", "0",
        "--checkpoint-freq", "0", "--out-dir", str(tmp_path), "--run-name", "c",
        "--no-progress-bar",
    ]  # fmt: skip
    boot = (
        "import runpy, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
        f"sys.argv = {[script, *args]!r}; runpy.run_path({script!r}, run_name='__main__')"
    )
    with subprocess.Popen(
        [sys.executable, "-c", boot],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, as a terminal's foreground job
    ) as proc:
        try:
            line = proc.stdout.readline()  # the script says when it starts learning
            assert line.startswith("training "), f"no start line, got {line!r}"
            time.sleep(3.0)  # some steps and at least one update (128 steps a rollout)
            os.killpg(proc.pid, signal.SIGINT)
            out, err = proc.communicate(timeout=120)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.communicate()
    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    tr = strict_json(tmp_path / "c" / "model.json")["training"]
    assert tr["interrupted"] is True and tr["stopped_by"] == "interrupt" and tr["timesteps"] > 0
    assert f"interrupted at {tr['timesteps']} steps" in out
    agents.LearnedPolicy(tmp_path / "c" / "model.zip")


# --- standard JSON ---------------------------------------------------------------------------


def test_model_and_checkpoint_json_are_standard_json_with_an_infinite_argument(tmp_path):
    argv = [
        "--env-kwargs", OPEN, "--total-timesteps", "128", "--n-steps", "64", "--batch-size", "64",
        "--n-envs", "1", "--time-budget-s", "inf", "--eval-freq", "0", "--checkpoint-freq", "128",
        "--out-dir", str(tmp_path), "--run-name", "j", "--no-progress-bar",
    ]  # fmt: skip
    assert train(argv) == 0
    for path in (tmp_path / "j" / "model.json", tmp_path / "j" / "checkpoints" / "ppo_128_steps.json"):  # fmt: skip
        cfg = strict_json(path)
        assert cfg["args"]["time_budget_s"] is None
        assert "no time budget" in cfg["args"]["time_budget_s_reason"]


def test_help_lists_every_argument_with_its_help(capsys):
    assert train(["--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert text.startswith("usage: train_evader.py")
    for flag in ("--env-id", "--n-envs", "--net-arch NET_ARCH [NET_ARCH ...]", "--time-budget-s"):
        assert flag in text
    assert "--progress-bar, --no-progress-bar show SB3's progress bar (tqdm + rich)" in text
    assert "hidden layers of the policy and value (or Q) networks (default: [64, 64])" in text


# --- normalisation, memory, warm start, learning curves (issue 18 items 3, 7) ------------------


def replay_matches_training(run: Path, n_stack: int, steps: int = 40) -> agents.LearnedPolicy:
    """LearnedPolicy's actions equal the model's on the envs wrapped as in training."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack, VecNormalize

    from agents.learned import load_model

    pol = agents.LearnedPolicy.load(run / "model.zip")
    model, algo = load_model(run / "model.zip")
    venv = DummyVecEnv([agents.training.make_env("PursuitEnv/Evade-v0", json.loads(OPEN))])
    norm = None
    if pol.normalizer is not None:
        venv = norm = VecNormalize.load(str(run / "vecnormalize.pkl"), venv)
        norm.training, norm.norm_reward = False, False
    if n_stack > 1:
        venv = VecFrameStack(venv, n_stack)
    venv.seed(7)
    obs, state, start = venv.reset(), None, np.array([True])
    raw = norm.get_original_obs() if norm is not None else obs
    for _ in range(steps):
        if algo == "recurrent_ppo":
            want, state = model.predict(obs, state=state, episode_start=start, deterministic=True)
        else:
            want, _ = model.predict(obs, deterministic=True)
        got = pol.predict(raw[0])
        np.testing.assert_allclose(got, np.clip(want[0], -1, 1), rtol=1e-5, atol=1e-6)
        obs, _, done, _ = venv.step(want)
        raw = norm.get_original_obs() if norm is not None else obs
        start = done
        if done[0]:
            pol.reset_memory()
    venv.close()
    return pol


def test_normalize_and_frame_stack_save_statistics_curves_and_replay(tmp_path):
    argv = [
        "--env-kwargs", OPEN, "--normalize", "--frame-stack", "3", "--n-envs", "2",
        "--total-timesteps", "1024", "--n-steps", "128", "--batch-size", "64",
        "--eval-freq", "512", "--n-eval-episodes", "3", "--checkpoint-freq", "512",
        "--out-dir", str(tmp_path), "--run-name", "n", "--no-progress-bar",
    ]  # fmt: skip
    assert train(argv) == 0
    run = tmp_path / "n"
    cfg = strict_json(run / "model.json")
    assert cfg["vecnormalize"] == "vecnormalize.pkl" and (run / "vecnormalize.pkl").is_file()
    assert cfg["frame_stack"] == 3 and cfg["observation_shape"] == [24] and cfg["bc"] is None
    for zip_path, pkl in (
        (run / "checkpoints" / "ppo_512_steps.zip", "ppo_512_steps_vecnormalize.pkl"),
        (run / "eval" / "best_model.zip", "best_model_vecnormalize.pkl"),
    ):
        assert strict_json(zip_path.with_suffix(".json"))["vecnormalize"] == pkl
        assert (zip_path.parent / pkl).is_file()
        assert agents.LearnedPolicy(zip_path).normalizer is not None
    with open(run / "curve.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["timesteps"]) for r in rows] == [512, 1024]
    assert all(int(r["episodes"]) == 3 for r in rows)
    assert all(float(r["capture_ci_low"]) <= float(r["capture_rate"]) for r in rows)
    assert (run / "curve.png").read_bytes()[:4] == b"\x89PNG"
    assert (run / "curve.pdf").read_bytes()[:4] == b"%PDF"
    pol = replay_matches_training(run, 3)
    assert pol.frame_stack == 3 and pol.observation_shape == (24,)
    env = pursuit_evasion_v0.parallel_env(map="open", max_cycles=50)
    ep = run_episode(env, {"pursuer_0": agents.WavePursuer(), "evader_0": pol}, seed=1)
    assert len(ep.times) >= 2
    (run / "vecnormalize.pkl").unlink()
    with pytest.raises(FileNotFoundError, match="trained with VecNormalize"):
        agents.LearnedPolicy(run / "model.zip")


def test_recurrent_ppo_trains_and_replays_its_lstm_state(tmp_path):
    pytest.importorskip("sb3_contrib")
    argv = [
        "--env-kwargs", OPEN, "--algo", "recurrent_ppo", "--lstm-hidden-size", "16",
        "--net-arch", "16", "--n-envs", "2", "--total-timesteps", "256", "--n-steps", "64",
        "--batch-size", "64", "--eval-freq", "128", "--n-eval-episodes", "2",
        "--checkpoint-freq", "0", "--out-dir", str(tmp_path), "--run-name", "r",
        "--no-progress-bar",
    ]  # fmt: skip
    assert train(argv) == 0
    cfg = strict_json(tmp_path / "r" / "model.json")
    assert cfg["algo"] == "recurrent_ppo" and cfg["vecnormalize"] is None
    pol = replay_matches_training(tmp_path / "r", 1, steps=60)  # across an episode's end
    assert pol.algo == "recurrent_ppo" and pol._lstm_state is not None
    pol.reset_memory()
    assert pol._lstm_state is None and pol._episode_start
    env = pursuit_evasion_v0.parallel_env(map="open", max_cycles=50)
    for det in (True, False):
        p = agents.LearnedPolicy(tmp_path / "r" / "model.zip", deterministic=det)
        ep = run_episode(env, {"pursuer_0": agents.WavePursuer(), "evader_0": p}, seed=2)
        assert len(ep.times) >= 2


def test_recurrent_ppo_without_sb3_contrib_is_a_one_line_error(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "sb3_contrib", None)  # import sb3_contrib fails
    argv = ["--algo", "recurrent_ppo", "--out-dir", str(tmp_path / "o"), "--no-progress-bar"]
    assert train(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "--algo recurrent_ppo needs the sb3-contrib package, which is not installed" in err
    assert not (tmp_path / "o").exists()


def test_bc_warm_start_clones_the_script_and_records_it(tmp_path, capsys):
    argv = [
        "--env-id", "PursuitEnv/Pursue-v0", "--env-kwargs", OPEN, "--bc-from", "WavePursuer",
        "--bc-steps", "500", "--bc-epochs", "20", "--n-envs", "1", "--total-timesteps", "128",
        "--n-steps", "64", "--batch-size", "64", "--eval-freq", "0", "--checkpoint-freq", "0",
        "--out-dir", str(tmp_path), "--run-name", "b", "--no-progress-bar",
    ]  # fmt: skip
    assert train(argv) == 0
    bc = strict_json(tmp_path / "b" / "model.json")["bc"]
    assert bc["from"] == "WavePursuer" and bc["steps"] == 500 and bc["epochs"] == 20
    assert bc["heldout_steps"] == 50 and bc["train_steps"] == 450 and bc["episodes"] == 10
    assert 0 <= bc["final_loss"] < 0.1 and bc["agreement"] > max(0.9, bc["agreement_before"])
    assert "held-out agreement (mean cosine)" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--frame-stack", "0"], "--frame-stack must be an integer >= 1, got 0"),
        (["--bc-from", "WavePursuer", "--bc-steps", "1"], "--bc-steps must be an integer >= 2"),
        (["--bc-from", "WavePursuer"], "--bc-from: WavePursuer plays the pursuer team"),
        (["--bc-from", "Nope"], "--bc-from: unknown policy 'Nope'"),
        (["--bc-from", "HarmonicEvader:bogus=1"], "--bc-from: "),
        (["--bc-from", "HarmonicEvader", "--algo", "recurrent_ppo"], "--bc-from clones into"),
        (["--lstm-hidden-size", "0"], "--lstm-hidden-size must be an integer >= 1, got 0"),
        (["--algo", "sac", "--normalize", "--frame-stack", "2"], "SAC stores raw frames"),
        (["--log-std-init", "-9"], "--log-std-init must be a finite number in [-5, 1], got -9"),
    ],
)
def test_bad_new_args_exit_2_with_one_line(tmp_path, capsys, argv, message):
    out = tmp_path / "runs"
    small = ["--total-timesteps", "64", "--n-steps", "32", "--n-envs", "1", "--eval-freq", "0"]
    small += ["--env-kwargs", OPEN, "--out-dir", str(out), "--no-progress-bar"]
    assert train([*small, *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err, err
    assert not out.exists()


def test_help_documents_the_new_options(capsys):
    assert train(["--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    for flag in ("--normalize", "--frame-stack", "--bc-from", "--bc-steps", "--bc-epochs"):
        assert flag in text
    assert "recurrent_ppo (sb3-contrib's RecurrentPPO, MlpLstmPolicy; needs sb3-contrib)" in text


# --- the README's batched PPO snippet ----------------------------------------------------------

#: The snippet between these markers in README.md is run as it is written.
SNIPPET = re.compile(
    r"<!-- batched-ppo-snippet -->\s*```python\n(.*?)\n```\s*<!-- /batched-ppo-snippet -->", re.S
)


def run_batched_ppo_snippet(code: str, monkeypatch) -> list:
    """Run ``code`` with every ``PPO.learn`` cut to one rollout; the models it trained."""
    from stable_baselines3 import PPO

    trained, learn = [], PPO.learn

    def one_rollout(self, total_timesteps, *args, **kwargs):
        trained.append(self)
        return learn(self, min(total_timesteps, self.n_steps * self.n_envs), *args, **kwargs)

    monkeypatch.setattr(PPO, "learn", one_rollout)
    exec(compile(code, "README.md (batched-ppo-snippet)", "exec"), {"__name__": "__snippet__"})
    return trained


def test_docs_batched_ppo_snippet_runs_and_is_set_up_to_learn(tmp_path, monkeypatch):
    """Issue 18: the snippet monitors its episodes and updates every few thousand steps
    (64 copies x SB3's default n_steps of 2048 gave one update per 131k steps)."""
    from stable_baselines3.common.vec_env import VecMonitor, is_vecenv_wrapped

    match = SNIPPET.search((ROOT / "docs" / "train.md").read_text())
    assert match is not None, (
        "docs/train.md has no <!-- batched-ppo-snippet --> ... <!-- /batched-ppo-snippet --> "
        "markers around the batched PPO snippet"
    )
    monkeypatch.chdir(tmp_path)  # where the snippet saves its model
    (model,) = run_batched_ppo_snippet(match.group(1), monkeypatch)
    rollout = model.n_steps * model.n_envs
    assert is_vecenv_wrapped(model.get_env(), VecMonitor), "the snippet logs no episodes"
    assert rollout <= 8192 and rollout % model.batch_size == 0, (model.n_steps, model.n_envs)
    assert model.num_timesteps >= rollout and model._n_updates >= 1


def test_log_std_init_sets_the_policys_initial_exploration():
    from stable_baselines3.common.vec_env import DummyVecEnv

    from agents.training import make_env, make_model

    venv = DummyVecEnv([make_env("PursuitEnv/Evade-v0", {"map": "open", "max_cycles": 20}, 0)])
    hyper = {"n_steps": 32, "batch_size": 32, "log_std_init": -1.5}
    model = make_model("ppo", venv, net_arch=[8], hyper=hyper)
    assert model.policy.log_std.detach().numpy().tolist() == [-1.5, -1.5]
    venv.close()
