"""The shipped models (models/*.zip): each loads with what it needs to act as trained (its
JSON, its VecNormalize statistics), plays an episode of its training layout by benchmark
spec, and its JSON holds every setting that shapes the observation."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

import agents  # noqa: E402
from agents.model_config import LAYOUT_KEYS  # noqa: E402
from pursuit_env import pursuit_evasion_v0  # noqa: E402
from pursuit_env.rollout import run_episode  # noqa: E402

MODELS = sorted((Path(__file__).resolve().parents[1] / "models").glob("*.zip"))


def test_the_shipped_models_are_there():
    assert {"evader.zip", "pursuer.zip"} <= {m.name for m in MODELS}


@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.stem)
def test_a_shipped_model_loads_and_plays_its_training_layout(path):
    cfg = json.loads(path.with_suffix(".json").read_text())
    env_config = cfg["env_config"]
    if path.stem != "evader_ppo":  # 0.1.0's model predates observe_field (read from its shape)
        for key in (
            "n_rays",
            "ray_range",
            "observe_field",
            "max_cycles",
            "n_pursuers",
            "n_evaders",
        ):
            assert key in env_config, key
    if cfg.get("vecnormalize"):
        assert (path.parent / cfg["vecnormalize"]).is_file()
    pol = agents.from_spec(f"LearnedPolicy:path={path}")
    assert pol.unchecked_layout_keys == ()  # every layout key is checked at reset
    assert pol.normalizer is not None or not cfg.get("vecnormalize")
    learner = cfg["learner"]
    other = "WavePursuer" if learner.startswith("evader") else "HarmonicEvader"
    layout = {k: pol.layout[k] for k in LAYOUT_KEYS}
    env = pursuit_evasion_v0.parallel_env(map="cluttered", **layout)
    players = {
        learner: pol,
        next(a for a in env.possible_agents if a != learner): agents.from_spec(other),
    }
    ep = run_episode(env, players, seed=3, max_steps=60)
    assert len(ep.times) > 10 and not ep.entered_clutter
