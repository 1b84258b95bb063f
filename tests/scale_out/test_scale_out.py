"""Scaling out on Ray: RLlib training of both teams, checkpoints played through
the policy interface, and the benchmark as Ray tasks giving the process pool's tables.

On a local Ray instance with 2 CPUs, smoke-sized: one training iteration on the open map
with tiny batches. Skipped where RLlib is not installed; ``.ci/ray`` runs them.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

if os.environ.get("PURSUIT_ENV_REQUIRE_RAY") == "1":  # set by .ci/ray
    import ray.rllib  # noqa: F401 - there a missing RLlib fails here instead of skipping

# "ray.rllib", not "ray": with tests/ on sys.path this directory passes for a namespace
# package called ray where Ray is not installed, and only the real one has rllib.
pytest.importorskip("ray.rllib")
torch = pytest.importorskip("torch")

import agents  # noqa: E402
from agents.rllib import RLlibPolicy, make_rllib_env, module_dir  # noqa: E402
from agents.rllib_training import build_config, env_config, init_modules, team_setup  # noqa: E402
from pursuit_env import cli, pursuit_evasion_v0  # noqa: E402
from pursuit_env.rollout import policy_rng, run_episode  # noqa: E402

pytestmark = pytest.mark.ray

ROOT = Path(__file__).resolve().parents[2]

#: A small, quick set-up: the open map, 4 s episodes, 160 env steps per iteration.
TINY = [
    "--map",
    "open",
    "--max-cycles",
    "40",
    "--train-batch-size",
    "160",
    "--minibatch-size",
    "80",
    "--num-epochs",
    "1",
    "--hidden",
    "16",
    "16",
]


def run_script(name: str, argv: list[str]) -> int:
    """``python scripts/<name>.py *argv`` in this process (:func:`pursuit_env.cli.run_script`)."""
    return cli.run_script(ROOT / "scripts" / f"{name}.py", argv)


@pytest.fixture(scope="module")
def script_run(ray_local, tmp_path_factory):
    """``scripts/train_rllib.py``: one iteration, both teams, one remote env runner."""
    out = tmp_path_factory.mktemp("rllib")
    args = [*TINY, "--iterations", "1", "--num-env-runners", "1", "--out-dir", str(out)]
    rc = run_script("train_rllib", [*args, "--run-name", "both"])
    return rc, out / "both"


def test_one_training_iteration_of_both_teams_saves_a_checkpoint(script_run, capsys):
    rc, run = script_run
    assert rc == 0
    rows = (run / "progress.csv").read_text().splitlines()
    header, row = rows[0].split(","), dict(zip(rows[0].split(","), rows[1].split(","), strict=True))
    assert len(rows) == 2 and "pursuer_return_mean" in header and "evader_return_mean" in header
    assert int(row["timesteps"]) >= 160
    # zero-sum rewards, 1 v 1: the teams' mean returns are opposite (40 steps -> 4 episodes)
    assert float(row["pursuer_return_mean"]) == pytest.approx(-float(row["evader_return_mean"]))
    meta = json.loads((run / "config.json").read_text())
    assert meta["trained"] == ["pursuer", "evader"] and meta["num_env_runners"] == 1
    assert meta["versions"]["gymnasium"].startswith("1.")
    for team in ("pursuer", "evader"):
        assert module_dir(run / "checkpoint", team).name == team


def test_frozen_team_keeps_its_weights_and_a_checkpoint_plays_the_modules_actions(
    ray_local, script_run, tmp_path
):
    """policies_to_train, --init-from, algo.save() and RLlibPolicy on one algorithm."""
    from ray.tune.registry import register_env

    _, run = script_run
    source = run / "checkpoint"
    learned, to_train, scripted = team_setup("rllib", "rllib", ["pursuer"])
    assert (learned, to_train, scripted) == (["pursuer", "evader"], ["pursuer"], {})
    register_env("pursuit_evasion_v0", make_rllib_env)
    config = build_config(
        "pursuit_evasion_v0",
        env_config("open", 40, "{}", scripted),  # TINY's
        learned,
        to_train,
        num_env_runners=0,
        train_batch_size=160,
        minibatch_size=80,
        num_epochs=1,
        lr=3e-4,
        gamma=0.99,
        hidden=[16, 16],
        seed=3,
    )
    algo = config.build_algo()
    try:
        assert init_modules(algo, source, learned) == ["pursuer", "evader"]
        obs = np.random.default_rng(0).uniform(-1, 1, (12, 24)).astype(np.float32)

        def module_actions(module) -> np.ndarray:
            from ray.rllib.core.columns import Columns

            out = []
            for o in obs:  # one at a time, as a policy acts
                with torch.no_grad():
                    fwd = module.forward_inference({Columns.OBS: torch.as_tensor(o[None])})
                dist = module.get_inference_action_dist_cls().from_logits(
                    fwd[Columns.ACTION_DIST_INPUTS]
                )
                out.append(np.clip(dist.to_deterministic().sample().numpy()[0], -1, 1))
            return np.array(out, dtype=np.float32)

        before = {t: module_actions(algo.get_module(t)) for t in learned}
        for team in learned:  # --init-from: the source checkpoint's modules, exactly
            src = RLlibPolicy(source, module=team)
            np.testing.assert_array_equal(before[team], [src.predict(o) for o in obs])
        result = algo.train()
        assert result["env_runners"]["num_env_steps_sampled_lifetime"] > 0
        after = {t: module_actions(algo.get_module(t)) for t in learned}
        np.testing.assert_array_equal(after["evader"], before["evader"])  # frozen
        assert np.abs(after["pursuer"] - before["pursuer"]).max() > 0  # trained
        ckpt = tmp_path / "ckpt"
        algo.save(str(ckpt))
    finally:
        algo.stop()
    for team in learned:
        pol = agents.from_spec(f"RLlibPolicy:path={ckpt},module={team}")
        np.testing.assert_array_equal([pol.predict(o) for o in obs], after[team])
    # the module chosen by the agent's team when none is named; stochastic play repeats
    env = pursuit_evasion_v0.parallel_env(map="open", max_cycles=40)
    env.reset(seed=0)
    pol = RLlibPolicy(ckpt)
    pol.reset(env, "evader_0")
    np.testing.assert_array_equal(pol.predict(obs[0]), after["evader"][0])
    noisy = RLlibPolicy(ckpt, module="pursuer", deterministic=False)
    a1 = noisy.predict(obs[0], np.random.default_rng(5))
    a2 = noisy.predict(obs[0], np.random.default_rng(5))
    np.testing.assert_array_equal(a1, a2)
    assert not np.array_equal(a1, after["pursuer"][0])
    with pytest.raises(ValueError, match="shape"):
        pol.predict(np.zeros(7, dtype=np.float32))


def test_a_scripted_team_plays_inside_the_rllib_env_as_in_run_episode(ray_local):
    """RLlib sees only the learning team; the episode is run_episode's with the same seed."""
    menv = make_rllib_env(
        {"env": {"map": "open", "max_cycles": 80}, "scripted": {"evader": "HarmonicEvader"}}
    )
    assert sorted(menv.observation_space.keys()) == ["pursuer_0"]
    obs, _ = menv.reset(seed=3)
    core = menv.par_env.env
    pursuer = agents.WavePursuer()
    pursuer.reset(core, "pursuer_0", rng=policy_rng(3, 0))
    positions = [core.sim.positions.copy()]
    while True:
        assert set(obs) == {"pursuer_0"}
        obs, rewards, terms, truncs, _ = menv.step({"pursuer_0": pursuer.act(obs["pursuer_0"])})
        assert set(rewards) == {"pursuer_0"}
        positions.append(core.sim.positions.copy())
        if terms["__all__"] or truncs["__all__"]:
            break
    env = pursuit_evasion_v0.parallel_env(map="open", max_cycles=80)
    ep = run_episode(
        env, {"pursuer_0": agents.WavePursuer(), "evader_0": agents.HarmonicEvader()}, seed=3
    )
    np.testing.assert_array_equal(np.array(positions), ep.positions)


def test_the_rllib_env_takes_the_partial_observability_keys(ray_local):
    """Line of sight, a radius and memory through RLlib's env: the learning team's
    observations are those of the parallel env with the same keys and seed, and an
    observing scripted evader plays inside it."""
    keys = dict(visibility="line_of_sight", sensing_radius=6.0, observe_last_seen=True)
    env_cfg = {"map": "cluttered", "max_cycles": 30, **keys}
    menv = make_rllib_env(
        {"env": env_cfg, "scripted": {"evader": "HarmonicEvader:information=observed"}}
    )
    obs, _ = menv.reset(seed=5)
    par = pursuit_evasion_v0.parallel_env(**env_cfg)
    ref, _ = par.reset(seed=5)
    np.testing.assert_array_equal(obs["pursuer_0"], ref["pursuer_0"])
    n = len(par.possible_agents)
    assert obs["pursuer_0"].shape == (6 + 5 * n + 8 + 3 * n,)
    for _ in range(10):
        obs, _, terms, truncs, _ = menv.step({"pursuer_0": np.zeros(2, dtype=np.float32)})
        if terms["__all__"] or truncs["__all__"]:
            break
    with pytest.raises(ValueError, match="visibility"):
        make_rllib_env({"env": {"visibility": "xray"}})


def test_ray_backend_gives_the_process_pool_tables(ray_local, script_run, tmp_path, monkeypatch):
    """The same matrix, scripted and RLlib policies (a relative checkpoint path)."""
    _, run = script_run
    monkeypatch.chdir(run)
    args = [
        "--pursuers",
        "HarmonicPursuer",
        "RLlibPolicy:path=checkpoint,module=pursuer",
        "--evaders",
        "RandomEvader",
        "RLlibPolicy:path=checkpoint,module=evader",
        "--maps",
        "open",
        "--seeds",
        "2",
        "--max-cycles",
        "50",
        "--no-plot",
    ]
    # The process pool in a fresh interpreter: forking this one, connected to Ray, is unsafe.
    pool = [sys.executable, str(ROOT / "scripts" / "benchmark.py"), *args, "--processes", "2"]
    subprocess.run([*pool, "--out-dir", str(tmp_path / "p")], check=True, capture_output=True)
    assert (
        run_script("benchmark", [*args, "--backend", "ray", "--out-dir", str(tmp_path / "r")]) == 0
    )
    for name in ("episodes.csv", "summary.csv", "summary.md"):
        assert (tmp_path / "r" / name).read_bytes() == (tmp_path / "p" / name).read_bytes(), name
    table = (tmp_path / "r" / "summary.md").read_text()
    assert table.count("\n") == 6 and table.count("RLlibPolicy") == 4


def test_train_script_refuses_bad_team_setups(capsys):
    for bad in (
        ["--pursuer", "WavePursuer", "--evader", "HarmonicEvader"],  # nothing to learn
        ["--evader", "HarmonicEvader", "--train", "evader"],  # a scripted team to train
        ["--pursuer", "HarmonicEvader"],  # an evader's policy for the pursuers
    ):
        assert run_script("train_rllib", [*TINY, *bad]) == 2
    assert "error:" in capsys.readouterr().err


def test_rllib_policy_refuses_a_missing_checkpoint_or_module(tmp_path, script_run):
    _, run = script_run
    with pytest.raises(FileNotFoundError):
        RLlibPolicy(tmp_path / "nope")
    with pytest.raises(ValueError, match="no module 'goalie'"):
        RLlibPolicy(run / "checkpoint", module="goalie")
    assert os.path.isdir(run / "checkpoint")
