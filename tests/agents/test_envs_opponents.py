"""agents.envs.opponents: the one resolution and seeding of scripted opponents, and
ScriptedTeamEnv (RLlib's env) without Ray."""

from __future__ import annotations

import numpy as np
import pytest

import agents as A
from agents.envs import ScriptedTeamEnv, SingleAgentEnv
from agents.envs.opponents import EpisodeSeeds, Opponents
from pursuit_env import pursuit_evasion_v0
from pursuit_env.rollout import run_episode

IDS = ("pursuer_0", "pursuer_1", "evader_0")


def test_names_specs_instances_and_mappings_resolve_alike():
    opp = Opponents(IDS, ["pursuer_0", "pursuer_1"], "WavePursuer", {"ode": "lead"})
    pols = opp.policies()
    assert [type(p) for p in pols.values()] == [A.WavePursuer, A.WavePursuer]
    assert pols["pursuer_0"] is not pols["pursuer_1"] and pols["pursuer_1"].ode == "lead"
    spec = Opponents(IDS, ["pursuer_0"], "WavePursuer:ode=paper,damping=8").make("pursuer_0")
    assert spec.ode == "paper" and spec.damping == 8
    mine = A.PurePursuit()
    mixed = Opponents(
        IDS, ["pursuer_0", "pursuer_1"], {"pursuer_1": mine, "pursuer_0": "PurePursuit"}
    )
    assert mixed.make("pursuer_1") is mine and mixed.make("pursuer_1", fresh=True) is not mine
    assert Opponents(IDS, ["evader_0"], mine).make("evader_0") is mine


def test_bad_opponents_are_refused_naming_what():
    with pytest.raises(ValueError, match=r"no policy for \['pursuer_1'\]"):
        Opponents(IDS, ["pursuer_0", "pursuer_1"], {"pursuer_0": "PurePursuit"})
    with pytest.raises(ValueError, match=r"names agent\(s\) \['evader_0'\]"):
        Opponents(IDS, ["pursuer_0"], {"pursuer_0": "PurePursuit", "evader_0": "RandomEvader"})
    with pytest.raises(ValueError, match="single policy instance"):
        Opponents(IDS, ["pursuer_0", "pursuer_1"], A.PurePursuit())
    with pytest.raises(TypeError, match="must be a policy name"):
        Opponents(IDS, ["pursuer_0"], 3)
    with pytest.raises(TypeError, match=r"opponents\['pursuer_0'\] must be"):
        Opponents(IDS, ["pursuer_0"], {"pursuer_0": 3})
    with pytest.raises(ValueError, match=r"both set \['ode'\]"):
        Opponents(IDS, ["pursuer_0"], "WavePursuer:ode=paper", {"ode": "lead"}).make("pursuer_0")
    with pytest.raises(ValueError, match="unknown policy"):
        SingleAgentEnv(opponents="NoSuchPursuer", map="open")


def test_episode_seeds_follow_the_gymnasium_rule():
    a, b = EpisodeSeeds(), EpisodeSeeds()
    assert a.next(5) == 5 and b.next(5) == 5
    assert [a.next(None) for _ in range(3)] == [b.next(None) for _ in range(3)]
    rng = np.random.default_rng(5)  # what SingleAgentEnv's np_random draws after reset(seed=5)
    want = [int(rng.integers(2**31 - 1)) for _ in range(4)]
    assert a.next(None) == want[3]
    assert EpisodeSeeds().next(None) != EpisodeSeeds().next(None)  # unseeded: fresh entropy


def test_scripted_team_env_plays_run_episode_s_episode():
    cfg = dict(map="open", max_cycles=40, n_pursuers=2)
    env = ScriptedTeamEnv(
        pursuit_evasion_v0.parallel_env(**cfg),
        {"pursuer_0": "WavePursuer", "evader_0": "HarmonicEvader"},
    )
    assert env.possible_agents == ["pursuer_1"]
    obs, infos = env.reset(seed=9)
    assert list(obs) == list(infos) == ["pursuer_1"]
    positions = [env.view().positions.copy()]
    while env.agents:
        env.step({"pursuer_1": np.zeros(2, np.float32)})
        positions.append(env.view().positions.copy())
    ep = run_episode(
        pursuit_evasion_v0.parallel_env(**cfg),
        {
            "pursuer_0": A.WavePursuer(),
            "pursuer_1": A.StationaryTarget(),
            "evader_0": A.HarmonicEvader(),
        },
        seed=9,
    )
    np.testing.assert_array_equal(np.array(positions), ep.positions)
    with pytest.raises(ValueError, match=r"scripted agent\(s\) \['evader_3'\]"):
        ScriptedTeamEnv(pursuit_evasion_v0.parallel_env(**cfg), {"evader_3": "RandomEvader"})
    with pytest.raises(ValueError, match="every agent is scripted"):
        ScriptedTeamEnv(
            pursuit_evasion_v0.parallel_env(map="open"),
            {"pursuer_0": "PurePursuit", "evader_0": "RandomEvader"},
        )
