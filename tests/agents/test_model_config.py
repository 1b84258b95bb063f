"""agents.model_config: the JSON beside a trained model, written and read back."""

from __future__ import annotations

import json
import math

import pytest

from agents.model_config import (
    LAYOUT_KEYS,
    config_path,
    json_type_name,
    read_config,
    recorded_layout,
    write_config,
)

pytest.importorskip("stable_baselines3")  # versions() names SB3's and torch's

SETTINGS = {
    "algo": "ppo",
    "env_id": "PursuitEnv/Evade-v0",
    "learner": "evader_0",
    "opponents": {"pursuer_0": "WavePursuer()"},
    "gym_kwargs": {"map": "open"},
    "env_config": {"n_pursuers": 1, "n_evaders": 1, "n_rays": 8, "ray_range": 10.0,
                   "max_cycles": 50, "map": "open"},
    "observation_shape": [24],
    "args": {"seed": 3, "time_budget_s": math.inf},
    "command": "python scripts/train_evader.py",
}  # fmt: skip


def test_written_config_reads_back_in_the_documented_order(tmp_path):
    model = tmp_path / "model.zip"
    path = write_config(model, SETTINGS, {"as": "final", "timesteps": 64}, {"episodes": 2})
    assert path == config_path(model) == tmp_path / "model.json"
    cfg = read_config(model)
    assert list(cfg) == [*SETTINGS, "saved", "training", "versions"]
    assert cfg["saved"] == {"as": "final", "timesteps": 64} and cfg["training"] == {"episodes": 2}
    assert set(cfg["versions"]) >= {"python", "stable_baselines3", "torch", "pursuit_env"}
    # Standard JSON: the infinite budget is null, with why.
    assert cfg["args"]["time_budget_s"] is None
    assert cfg["args"]["time_budget_s_reason"] == "no time budget (inf)"
    json.loads(path.read_text(), parse_constant=lambda name: pytest.fail(f"{name} in JSON"))


def test_recorded_layout_and_observe_field_inferred_from_the_shape():
    layout = recorded_layout(SETTINGS)
    assert set(layout) == set(LAYOUT_KEYS)  # observe_field inferred: 24 entries, 8 rays
    assert layout["observe_field"] is False
    assert recorded_layout({**SETTINGS, "observation_shape": [27]})["observe_field"] is True
    assert "observe_field" not in recorded_layout({**SETTINGS, "observation_shape": [25]})
    assert recorded_layout({}) == {}


def test_no_json_is_an_empty_config_and_a_bad_one_names_the_file(tmp_path):
    assert read_config(tmp_path / "none.zip") == {}
    (tmp_path / "m.json").write_text("[1]")
    with pytest.raises(ValueError, match=r"m\.json must hold a JSON object .* got a list"):
        read_config(tmp_path / "m.zip")


@pytest.mark.parametrize(
    ("value", "name"),
    [(None, "null"), (True, "a boolean"), (1.5, "a number"), ("x", "a string"), ([], "a list"),
     ({}, "an object")],
)  # fmt: skip
def test_json_type_name(value, name):
    assert json_type_name(value) == name
