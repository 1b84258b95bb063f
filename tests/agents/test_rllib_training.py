"""agents.rllib_training without Ray: the team set-up, the env config, the progress of an
iteration and config.json (training itself: tests/scale_out)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from agents.rllib_training import env_config, progress_line, summarise, team_setup, write_config


def strict_json(path: Path) -> dict:
    """``path`` parsed by a strict parser: NaN, Infinity and -Infinity are refused."""

    def refuse(name: str):
        raise ValueError(f"{path} is not standard JSON: it holds {name}")

    return json.loads(path.read_text(), parse_constant=refuse)


def test_team_setup():
    assert team_setup("rllib", "rllib") == (["pursuer", "evader"], ["pursuer", "evader"], {})
    assert team_setup("rllib", "rllib", ["evader"])[1] == ["evader"]
    assert team_setup("WavePursuer", "rllib") == (
        ["evader"],
        ["evader"],
        {"pursuer": "WavePursuer"},
    )


@pytest.mark.parametrize(
    ("teams", "message"),
    [
        (("WavePursuer", "HarmonicEvader", None), "both teams are scripted"),
        (("rllib", "HarmonicEvader", ["evader"]), r"--train \['evader'\]: scripted"),
        (("HarmonicEvader", "rllib", None), "--pursuer HarmonicEvader: HarmonicEvader plays the evaders"),
        (("NoSuch", "rllib", None), "unknown policy 'NoSuch'"),
    ],
)  # fmt: skip
def test_team_setup_refuses(teams, message):
    with pytest.raises(ValueError, match=message):
        team_setup(*teams)


def test_env_config():
    cfg = env_config("open", 40, '{"evader_speed": 1.05}', {"pursuer": "WavePursuer"})
    assert cfg == {
        "env": {"map": "open", "max_cycles": 40, "evader_speed": 1.05},
        "scripted": {"pursuer": "WavePursuer"},
    }
    with pytest.raises(ValueError, match=r"--env-kwargs must be a JSON object, got '\[1\]'"):
        env_config("open", 40, "[1]", {})
    with pytest.raises(json.JSONDecodeError):
        env_config("open", 40, "{map", {})


def test_an_iteration_summarised_and_printed():
    result = {
        "training_iteration": 3,
        "num_env_steps_sampled_lifetime": 12000,
        "time_this_iter_s": 9.14,
        "env_runners": {
            "module_episode_returns_mean": {"pursuer": -12.3, "evader": 12.3},
            "num_env_steps_sampled": 4000,
            "num_episodes": 40,
            "episode_len_mean": 100.0,
        },
    }
    row = summarise(result, ["pursuer", "evader"])
    assert row["iteration"] == 3 and row["timesteps"] == 12000 and row["episodes"] == 40
    assert progress_line(row, ["pursuer", "evader"]) == (
        "iter 3: 12,000 env steps (+4,000, 40 episodes), pursuer return -12.30, "
        "evader return 12.30, 9.1 s"
    )
    assert math.isnan(summarise({}, ["evader"])["evader_return_mean"])


def test_rllib_config_json_is_standard_json(tmp_path):
    meta = {"args": {"time_budget_s": math.inf, "lr": 3e-4}, "train_s": math.nan, "cpus": 2}
    path = write_config(tmp_path, meta)
    assert path == tmp_path / "config.json"
    cfg = strict_json(path)
    assert cfg["args"] == {
        "time_budget_s": None,
        "time_budget_s_reason": "no time budget (inf)",
        "lr": 3e-4,
    }
    assert cfg["train_s"] is None and cfg["train_s_reason"] and cfg["cpus"] == 2
