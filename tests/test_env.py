"""Tests of the PettingZoo env: API conformance, configuration, starts, actions, capture,
rewards, infos, views and training through SuperSuit / Stable-Baselines3."""

from __future__ import annotations

import dataclasses
import functools
import importlib
import math
import warnings

import numpy as np
import pytest

import pursuit_env
from pursuit_env import Rectangle, Workspace, pursuit_evasion_v0
from pursuit_env.env import PursuitEvasionEnv
from pursuit_env.maps import make_map

pytestmark = pytest.mark.filterwarnings("ignore:reset\\(\\) ignores unknown option")

ENV_ID = "pursuit_env/PursuitEvasion-v0"

# Two rooms (9 x 5 cells of 1 m) split by a one-cell wall: two free components.
TWO_ROOMS = """
#########
#...#...#
#...#...#
#...#...#
#########
"""


def small_map() -> Workspace:
    """A non-square 12 x 8 m empty room (48 x 32 cells)."""
    return make_map("open", width=12.0, height=8.0)


def zero_actions(env) -> dict[str, np.ndarray]:
    return {a: np.zeros(2) for a in env.agents}


def duel(**kw) -> PursuitEvasionEnv:
    """One pursuer, one evader, in the small map with fixed starts unless overridden."""
    cfg = dict(
        map=small_map(),
        starts={"pursuer_0": (2.0, 4.0), "evader_0": (10.0, 4.0)},
        min_start_distance=0.0,
        max_cycles=100,
    )
    cfg.update(kw)
    return pursuit_evasion_v0.parallel_env(**cfg)


def chase_actions(env, rng) -> dict[str, np.ndarray]:
    """Pursuers head for their nearest active evader (plus noise); evaders wander."""
    view = env.view()
    out = {}
    for a in env.agents:
        u = rng.uniform(-1.0, 1.0, 2)
        if view.is_pursuer(a):
            opp = view.opponents(a)
            if len(opp):
                me = view.positions[view.index(a)]
                tgt = opp[np.argmin(np.linalg.norm(opp - me, axis=1))]
                u = 0.3 * u + (tgt - me) / max(np.linalg.norm(tgt - me), 1e-9)
        out[a] = u
    return out


# ------------------------------------------------------------------ conformance

CONFORMANCE_CONFIGS = {
    "open": dict(map="open", max_cycles=60),
    "non_square": dict(map=small_map(), max_cycles=60, min_start_distance=4.0),
    "2v2": dict(map=small_map(), n_pursuers=2, n_evaders=2, max_cycles=60, min_start_distance=3.0),
    "2v2_capture": dict(  # evader_0 is caught in the first step and leaves mid-episode
        map=small_map(),
        n_pursuers=2,
        n_evaders=2,
        max_cycles=60,
        starts={"pursuer_0": (3.0, 4.0), "evader_0": (3.3, 4.0), "evader_1": (10.0, 6.0)},
        min_start_distance=3.0,
    ),
    "2v2_no_terminate": dict(
        map="open",
        n_pursuers=2,
        n_evaders=2,
        max_cycles=60,
        terminate_on_capture=False,
        capture_radius=2.0,
    ),
}


def other_warnings(record) -> list[str]:
    """Messages of recorded warnings except the by-design one about ignored reset options."""
    return [str(w.message) for w in record if "ignores unknown option" not in str(w.message)]


@pytest.mark.parametrize("name", sorted(CONFORMANCE_CONFIGS))
def test_parallel_api_test(name):
    from pettingzoo.test import parallel_api_test

    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        parallel_api_test(
            pursuit_evasion_v0.parallel_env(**CONFORMANCE_CONFIGS[name]), num_cycles=200
        )
    assert other_warnings(rec) == []


@pytest.mark.parametrize("name", sorted(CONFORMANCE_CONFIGS))
def test_aec_api_test(name):
    from pettingzoo.test import api_test

    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        api_test(pursuit_evasion_v0.env(**CONFORMANCE_CONFIGS[name]), num_cycles=200)
    assert other_warnings(rec) == []


@pytest.mark.parametrize("name", sorted(CONFORMANCE_CONFIGS))
def test_seed_tests(name):
    from pettingzoo.test import parallel_seed_test, seed_test

    cfg = CONFORMANCE_CONFIGS[name]
    seed_test(functools.partial(pursuit_evasion_v0.env, **cfg), num_cycles=60)
    parallel_seed_test(functools.partial(pursuit_evasion_v0.parallel_env, **cfg), num_cycles=60)


@pytest.mark.filterwarnings("ignore:render_mode='human' needs a display")
@pytest.mark.parametrize("name", ["non_square", "2v2", "2v2_capture"])
def test_render_test(name, monkeypatch):
    from pettingzoo.test import render_test

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    cfg = CONFORMANCE_CONFIGS[name]
    render_test(functools.partial(pursuit_evasion_v0.env, **cfg))


def test_max_cycles_test_on_the_module():
    from pettingzoo.test import max_cycles_test

    max_cycles_test(pursuit_evasion_v0)


def test_max_cycles_test_on_a_small_non_square_2v2_map():
    from types import SimpleNamespace

    from pettingzoo.test import max_cycles_test

    cfg = dict(map=small_map(), n_pursuers=2, n_evaders=2, min_start_distance=3.0)
    mod = SimpleNamespace(
        parallel_env=functools.partial(pursuit_evasion_v0.parallel_env, **cfg),
        env=functools.partial(pursuit_evasion_v0.env, **cfg),
    )
    max_cycles_test(mod)


# ------------------------------------------------------------------ registration, metadata


def test_registration_parallel_and_aec():
    import pettingzoo
    from pettingzoo import AECEnv, ParallelEnv

    assert ENV_ID in pettingzoo.parallel_registry
    assert ENV_ID in pettingzoo.aec_registry
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        par = pettingzoo.make("parallel", ENV_ID, map="open", max_cycles=7)
        aec = pettingzoo.make("aec", ENV_ID, map="open", max_cycles=7)
    assert isinstance(par, ParallelEnv) and isinstance(par, PursuitEvasionEnv)
    assert isinstance(aec, AECEnv)
    assert par.config.max_cycles == 7
    assert aec.unwrapped.config.max_cycles == 7
    obs, _ = par.reset(seed=0)
    assert sorted(obs) == ["evader_0", "pursuer_0"]
    aec.reset(seed=0)
    assert aec.agents == ["pursuer_0", "evader_0"]


def test_importing_the_package_registers_in_a_fresh_interpreter():
    import subprocess
    import sys

    code = (
        "import warnings; warnings.simplefilter('error');"
        "import pettingzoo;"
        f"assert {ENV_ID!r} not in pettingzoo.parallel_registry;"
        "import pursuit_env;"
        f"assert {ENV_ID!r} in pettingzoo.parallel_registry;"
        f"assert {ENV_ID!r} in pettingzoo.aec_registry;"
        f"e = pettingzoo.make('parallel', {ENV_ID!r}, map='open');"
        "print(type(e).__name__)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "PursuitEvasionEnv"


def test_registering_twice_does_not_raise_or_warn():
    import pettingzoo

    before_p = pettingzoo.parallel_registry[ENV_ID]
    before_a = pettingzoo.aec_registry[ENV_ID]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "Overriding environment" would be a warning
        importlib.import_module("pursuit_env")
        import pursuit_env as again

        again._register()
        pursuit_env._register()
        # re-running the package's import code (it registers at import) is harmless too;
        # only __init__ is re-executed, the submodules and their classes stay as they are
        reloaded = importlib.reload(pursuit_env)
    assert reloaded.Workspace is Workspace
    assert pettingzoo.parallel_registry[ENV_ID] is before_p
    assert pettingzoo.aec_registry[ENV_ID] is before_a


def test_metadata():
    md = PursuitEvasionEnv.metadata
    assert md["name"] == "pursuit_evasion_v0"
    assert md["render_modes"] == ["human", "rgb_array"]
    assert isinstance(md["render_fps"], int) and md["render_fps"] > 0
    assert md["is_parallelizable"] is True
    assert pursuit_evasion_v0.parallel_env(map="open").metadata == md
    assert pursuit_evasion_v0.env(map="open").metadata["name"] == "pursuit_evasion_v0"


# ------------------------------------------------------------------ determinism


def run_trajectory(seed: int, action_seed: int, steps: int):
    env = pursuit_evasion_v0.parallel_env(
        map="open", terminate_on_capture=False, max_cycles=steps, n_pursuers=1, n_evaders=1
    )
    rng = np.random.default_rng(action_seed)
    obs, infos = env.reset(seed=seed)
    out = [(obs, {}, {}, {}, {a: i["position"] for a, i in infos.items()})]
    for _ in range(steps):
        acts = {a: rng.uniform(-1.2, 1.2, size=2) for a in env.agents}
        obs, rew, term, trunc, infos = env.step(acts)
        out.append((obs, rew, term, trunc, {a: i["position"] for a, i in infos.items()}))
    return env, out


def test_thousand_step_determinism():
    env1, t1 = run_trajectory(seed=11, action_seed=5, steps=1000)
    env2, t2 = run_trajectory(seed=11, action_seed=5, steps=1000)
    assert len(t1) == len(t2) == 1001
    assert env1.agents == env2.agents == []  # truncated exactly at step 1000
    assert all(t1[-1][3].values())
    for k, (a, b) in enumerate(zip(t1, t2, strict=True)):
        obs1, rew1, term1, trunc1, pos1 = a
        obs2, rew2, term2, trunc2, pos2 = b
        assert obs1.keys() == obs2.keys(), k
        for ag in obs1:
            assert np.array_equal(obs1[ag], obs2[ag]), (k, ag)
            assert np.array_equal(pos1[ag], pos2[ag]), (k, ag)
        assert rew1 == rew2, k
        assert term1 == term2, k
        assert trunc1 == trunc2, k
    # another seed gives other starts
    _, t3 = run_trajectory(seed=12, action_seed=5, steps=5)
    assert not np.array_equal(t1[0][4]["pursuer_0"], t3[0][4]["pursuer_0"])
    assert not np.array_equal(t1[0][0]["evader_0"], t3[0][0]["evader_0"])


def test_reset_with_same_seed_repeats_and_unseeded_reset_continues():
    env = pursuit_evasion_v0.parallel_env(map="open")
    _, i1 = env.reset(seed=3)
    _, i2 = env.reset()
    _, i3 = env.reset(seed=3)
    assert np.array_equal(i1["evader_0"]["position"], i3["evader_0"]["position"])
    assert not np.array_equal(i1["evader_0"]["position"], i2["evader_0"]["position"])


# ------------------------------------------------------------------ spaces


def test_spaces_shared_and_observations_inside():
    env = pursuit_evasion_v0.parallel_env(
        map=small_map(), n_pursuers=2, n_evaders=2, min_start_distance=3.0, max_cycles=40
    )
    sp = env.observation_space("pursuer_0")
    assert env.observation_space("pursuer_0") is sp
    for a in env.possible_agents:
        assert env.observation_space(a) is sp  # parameter sharing: one space for all
        assert env.action_space(a) is env.action_space("pursuer_0")
    assert sp.dtype == np.float32
    assert sp.shape == (6 + 5 * 4 + env.config.n_rays,)
    aec = pursuit_evasion_v0.env(map="open")
    assert aec.observation_space("evader_0") is aec.observation_space("pursuer_0")
    assert aec.observation_space("evader_0") is aec.observation_space("evader_0")
    assert env.state_space.shape == (1 + 5 * 4,)
    rng = np.random.default_rng(0)
    for ep in range(2):
        obs, _ = env.reset(seed=ep)
        while True:
            for a, o in obs.items():
                assert o.dtype == np.float32, a
                assert sp.contains(o), (a, o)
            s = env.state()
            assert s.dtype == np.float32 and env.state_space.contains(s)
            if not env.agents:
                break
            obs, *_ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})


def test_unknown_agent_space_raises():
    env = pursuit_evasion_v0.parallel_env(map="open")
    with pytest.raises(KeyError, match="evader_9"):
        env.observation_space("evader_9")
    with pytest.raises(KeyError, match="evader_9"):
        env.action_space("evader_9")


# ------------------------------------------------------------------ configuration


def test_unknown_config_key_is_a_type_error_naming_it():
    with pytest.raises(TypeError, match="n_persuers"):
        pursuit_evasion_v0.parallel_env(map="open", n_persuers=2)


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        (dict(dt=-0.1), "dt"),
        (dict(dt=0.0), "dt"),
        (dict(dt=math.nan), "dt"),
        (dict(pursuer_speed=0.0), "pursuer_speed"),
        (dict(evader_speed=-1.0), "evader_speed"),
        (dict(evader_speed=math.inf), "evader_speed"),
        (dict(n_pursuers=0), "n_pursuers"),
        (dict(n_evaders=0), "n_evaders"),
        (dict(n_pursuers=1.5), "n_pursuers"),
        (dict(n_pursuers=True), "n_pursuers"),
        (dict(n_pursuers=2, pursuer_speed=[1.0, 2.0, 3.0]), "pursuer_speed"),
        (dict(evader_speed=[1.0, 0.0], n_evaders=2), "evader_speed"),
        (dict(render_mode="rgb"), "render_mode"),
        (dict(max_cycles=0), "max_cycles"),
        (dict(capture_radius=0.0), "capture_radius"),
        (dict(min_start_distance=-1.0), "min_start_distance"),
        (dict(terminate_on_capture=1), "terminate_on_capture"),
        (dict(n_rays=-1), "n_rays"),
        (dict(ray_range=0.0), "ray_range"),
        (dict(reward_alive=-1.0), "reward_alive"),
        (dict(capture_penalty=math.nan), "capture_penalty"),
        (dict(distance_shaping=-0.5), "distance_shaping"),
        (dict(starts={"evader_7": (1.0, 1.0)}), "starts"),
        (dict(starts={"pursuer_0": (math.nan, 1.0)}), "starts"),
        (dict(starts={"pursuer_0": (1.0, math.inf)}), "starts"),
        (dict(starts={"pursuer_0": (1.0,)}), "starts"),
        (dict(starts=[(1.0, 1.0)]), "starts"),
        (dict(map_options=[("seed", 1)]), "map_options"),
        (dict(map=3), "map"),
    ],
)
def test_bad_config_values_raise_value_error_naming_the_key(kwargs, key):
    cfg = dict(map="open")
    cfg.update(kwargs)
    with pytest.raises(ValueError, match=key):
        pursuit_evasion_v0.parallel_env(**cfg)


def test_unknown_map_name_raises_value_error():
    with pytest.raises(ValueError, match="nowhere"):
        pursuit_evasion_v0.parallel_env(map="nowhere")


def test_map_options_with_a_workspace_raise():
    with pytest.raises(ValueError, match="map_options"):
        pursuit_evasion_v0.parallel_env(map=small_map(), map_options={"seed": 1})


def test_per_agent_speed_sequences():
    ws = small_map()
    starts = {
        "pursuer_0": (2.0, 2.0),
        "pursuer_1": (2.0, 6.0),
        "evader_0": (10.0, 2.0),
        "evader_1": (10.0, 6.0),
    }
    env = pursuit_evasion_v0.parallel_env(
        map=ws,
        n_pursuers=2,
        n_evaders=2,
        pursuer_speed=[1.0, 2.0],
        evader_speed=(0.5, 3.0),
        dt=0.1,
        starts=starts,
        min_start_distance=0.0,
    )
    assert env.config.speeds == (1.0, 2.0, 0.5, 3.0)
    assert env.view().speeds.tolist() == [1.0, 2.0, 0.5, 3.0]
    env.reset(seed=0)
    _, _, _, _, infos = env.step({a: np.array([0.0, 1.0]) for a in env.agents})
    for a, v in zip(env.possible_agents, (1.0, 2.0, 0.5, 3.0), strict=True):
        moved = infos[a]["position"] - np.array(starts[a])
        np.testing.assert_allclose(moved, [0.0, 0.1 * v], atol=1e-12)


@pytest.mark.parametrize(
    "kwargs",
    [dict(max_cycles=np.int64(50)), dict(n_pursuers=np.int64(2)), dict(n_rays=np.int32(4))],
    ids=str,
)
def test_numpy_integer_settings_are_accepted(kwargs):
    env = pursuit_evasion_v0.parallel_env(map="open", **kwargs)
    for k, v in kwargs.items():
        assert getattr(env.config, k) == v


def test_numpy_array_speeds_are_per_agent():
    env = pursuit_evasion_v0.parallel_env(
        map="open", n_pursuers=2, pursuer_speed=np.array([1.0, 2.0])
    )
    assert env.config.speeds == (1.0, 2.0, 1.0)


def test_numpy_scalar_speed_is_accepted():
    env = pursuit_evasion_v0.parallel_env(map="open", pursuer_speed=np.float32(2.0))
    assert env.config.speeds == (2.0, 1.0)


def test_map_as_workspace_is_used_as_is():
    ws = small_map()
    env = pursuit_evasion_v0.parallel_env(map=ws)
    assert env.unwrapped.workspace is ws
    aec = pursuit_evasion_v0.env(map=ws)
    assert aec.unwrapped.workspace is ws


def test_map_options_seed_is_reproducible():
    a = pursuit_evasion_v0.parallel_env(map="cluttered", map_options={"seed": 3})
    b = pursuit_evasion_v0.parallel_env(map="cluttered", map_options={"seed": 3})
    c = pursuit_evasion_v0.parallel_env(map="cluttered", map_options={"seed": 4})
    assert np.array_equal(a.workspace.occupancy, b.workspace.occupancy)
    assert not np.array_equal(a.workspace.occupancy, c.workspace.occupancy)
    d = pursuit_evasion_v0.parallel_env(map="open", map_options={"cell_size": 0.5})
    assert d.workspace.cell_size == 0.5 and d.workspace.shape == (40, 40)


# ------------------------------------------------------------------ starts


def test_random_starts_free_connected_and_apart():
    env = pursuit_evasion_v0.parallel_env(
        map="cluttered", n_pursuers=2, n_evaders=2, min_start_distance=6.0, capture_radius=0.5
    )
    ws = env.workspace
    for seed in range(8):
        _, infos = env.reset(seed=seed)
        pos = np.array([infos[a]["position"] for a in env.possible_agents])
        assert ws.is_free(pos).all()
        comp = ws.component_of(pos)
        assert (comp == comp[0]).all() and comp[0] > 0
        p, e = pos[:2], pos[2:]
        d = np.linalg.norm(p[:, None] - e[None], axis=-1)
        assert d.min() >= 6.0
        assert np.linalg.norm(p[0] - p[1]) >= 1.0  # teammates two capture radii apart
        assert np.linalg.norm(e[0] - e[1]) >= 1.0


def test_reset_options_starts_override_exactly():
    env = pursuit_evasion_v0.parallel_env(
        map=small_map(), n_pursuers=1, n_evaders=2, min_start_distance=2.0
    )
    _, infos = env.reset(seed=0, options={"starts": {"evader_1": (9.25, 3.5)}})
    assert infos["evader_1"]["position"].tolist() == [9.25, 3.5]
    assert np.linalg.norm(infos["pursuer_0"]["position"] - [9.25, 3.5]) >= 2.0
    # the override is for one episode only; the config has none
    _, infos = env.reset(seed=0)
    assert infos["evader_1"]["position"].tolist() != [9.25, 3.5]


def test_reset_options_override_config_starts():
    env = duel()
    _, infos = env.reset(seed=0, options={"starts": {"pursuer_0": (3.0, 3.0)}})
    assert infos["pursuer_0"]["position"].tolist() == [3.0, 3.0]
    assert infos["evader_0"]["position"].tolist() == [10.0, 4.0]  # from the config


def test_reset_options_starts_validated():
    env = duel()
    with pytest.raises(ValueError, match="starts"):
        env.reset(seed=0, options={"starts": {"evader_3": (1.0, 1.0)}})
    with pytest.raises(ValueError, match="starts"):
        env.reset(seed=0, options={"starts": {"evader_0": (math.nan, 1.0)}})


def test_unknown_reset_option_warns():
    env = duel()
    with pytest.warns(UserWarning, match="ignores unknown option"):
        env.reset(seed=0, options={"bogus": 1})
    assert env.agents == ["pursuer_0", "evader_0"]


def test_starts_inside_clutter_or_outside_raise():
    ws = Workspace(12.0, 8.0, 0.25, obstacles=(Rectangle(5.0, 3.0, 7.0, 5.0),), name="block")
    with pytest.raises(ValueError, match="clutter"):
        env = pursuit_evasion_v0.parallel_env(map=ws, starts={"evader_0": (6.0, 4.0)})
        env.reset(seed=0)
    env = pursuit_evasion_v0.parallel_env(map=ws, min_start_distance=1.0)
    with pytest.raises(ValueError, match="clutter"):
        env.reset(seed=0, options={"starts": {"pursuer_0": (6.0, 4.0)}})
    with pytest.raises(ValueError, match="clutter"):  # the outer wall is clutter too
        env.reset(seed=0, options={"starts": {"pursuer_0": (0.1, 4.0)}})
    with pytest.raises(ValueError, match="outside"):
        env.reset(seed=0, options={"starts": {"pursuer_0": (30.0, 4.0)}})


def test_impossible_min_start_distance_raises_clearly():
    env = pursuit_evasion_v0.parallel_env(map=small_map(), min_start_distance=50.0)
    with pytest.raises(ValueError, match="min_start_distance"):
        env.reset(seed=0)


# ------------------------------------------------------------------ actions


@pytest.mark.parametrize(
    ("action", "scale"),
    [((3.0, 4.0), (0.6, 0.8)), ((0.3, 0.4), (0.3, 0.4)), ((-10.0, 0.0), (-1.0, 0.0))],
)
def test_action_norm_above_one_is_scaled_to_one(action, scale):
    env = duel(
        pursuer_speed=2.0, dt=0.25, starts={"pursuer_0": (5.0, 4.0), "evader_0": (10.0, 6.0)}
    )
    env.reset(seed=0)
    _, _, _, _, infos = env.step({"pursuer_0": np.array(action), "evader_0": np.zeros(2)})
    moved = infos["pursuer_0"]["position"] - np.array([5.0, 4.0])
    np.testing.assert_allclose(moved, 0.25 * 2.0 * np.array(scale), atol=1e-12)
    assert np.linalg.norm(moved) <= 0.25 * 2.0 + 1e-12
    np.testing.assert_allclose(env.view().velocities[0], moved / 0.25, atol=1e-12)


def test_huge_finite_action_is_scaled_to_norm_one():
    env = duel(starts={"pursuer_0": (5.0, 4.0), "evader_0": (10.0, 6.0)})
    env.reset(seed=0)
    _, _, _, _, infos = env.step({"pursuer_0": np.array([1.5e308, 1.5e308]), "evader_0": [0, 0]})
    moved = infos["pursuer_0"]["position"] - np.array([5.0, 4.0])
    np.testing.assert_allclose(moved, 0.1 * np.array([1, 1]) / math.sqrt(2), atol=1e-12)


@pytest.mark.parametrize(
    "bad",
    [
        np.array([np.nan, 0.0]),
        np.array([0.0, np.inf]),
        np.array([-np.inf, 0.0]),
        np.zeros(3),
        np.zeros((1, 2)),
        np.float64(0.5),
        np.array(["a", "b"]),
        np.array([True, False]),
        np.array([1 + 1j, 0]),
        None,
        "up",
        [0.1, "x"],
    ],
    ids=repr,
)
def test_invalid_actions_raise_value_error_naming_the_agent(bad):
    env = duel()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="evader_0"):
        env.step({"pursuer_0": np.zeros(2), "evader_0": bad})
    with pytest.raises(ValueError, match="pursuer_0"):
        env.step({"pursuer_0": bad, "evader_0": np.zeros(2)})
    assert env.view().step_count == 0  # nothing happened


def test_missing_and_unknown_actions_raise():
    env = duel()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="missing.*evader_0"):
        env.step({"pursuer_0": np.zeros(2)})
    with pytest.raises(ValueError, match="evader_4"):
        env.step({"pursuer_0": np.zeros(2), "evader_0": np.zeros(2), "evader_4": np.zeros(2)})
    with pytest.raises(ValueError, match="dict"):
        env.step([np.zeros(2), np.zeros(2)])
    assert env.view().step_count == 0


def test_integer_and_list_actions_are_accepted():
    env = duel(starts={"pursuer_0": (5.0, 4.0), "evader_0": (10.0, 6.0)})
    env.reset(seed=0)
    _, _, _, _, infos = env.step(
        {"pursuer_0": np.array([1, 0], dtype=np.int64), "evader_0": [0, -1]}
    )
    np.testing.assert_allclose(infos["pursuer_0"]["position"], [5.1, 4.0], atol=1e-12)
    np.testing.assert_allclose(infos["evader_0"]["position"], [10.0, 5.9], atol=1e-12)
    _, _, _, _, infos = env.step(
        {"pursuer_0": np.array([1, 1], dtype=np.int8), "evader_0": np.zeros(2, np.float32)}
    )
    step = 0.1 / math.sqrt(2)
    np.testing.assert_allclose(infos["pursuer_0"]["position"], [5.1 + step, 4.0 + step])


def test_actions_for_agents_that_left_are_ignored():
    env = duel(
        n_evaders=2,
        starts={"pursuer_0": (3.0, 4.0), "evader_0": (3.3, 4.0), "evader_1": (10.0, 6.0)},
    )
    env.reset(seed=0)
    _, _, term, _, _ = env.step(zero_actions(env))
    assert term["evader_0"] and "evader_0" not in env.agents
    pos0 = env.view().positions[1].copy()
    # garbage for the departed evader is not even validated
    _, _, _, _, infos = env.step(
        {"pursuer_0": np.zeros(2), "evader_1": np.zeros(2), "evader_0": np.array([np.nan, 1.0])}
    )
    assert "evader_0" not in infos
    env.step({"pursuer_0": np.zeros(2), "evader_1": np.zeros(2), "evader_0": [1.0, 0.0]})
    assert np.array_equal(env.view().positions[1], pos0)  # inactive: does not move


def test_step_without_live_agents_raises_runtime_error():
    env = duel(max_cycles=2)
    with pytest.raises(RuntimeError):
        env.step({})  # before reset
    env.reset(seed=0)
    env.step(zero_actions(env))
    env.step(zero_actions(env))
    assert env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})
    with pytest.raises(RuntimeError):
        env.step({"pursuer_0": np.zeros(2), "evader_0": np.zeros(2)})


# ------------------------------------------------------------------ capture


def test_capture_counts_the_closest_approach_within_a_step():
    # Head-on crossing in one step: end positions 2 m apart, paths meet in the middle.
    kw = dict(
        dt=1.0,
        pursuer_speed=2.0,
        evader_speed=2.0,
        capture_radius=0.5,
        starts={"pursuer_0": (5.0, 4.0), "evader_0": (7.0, 4.0)},
    )
    env = duel(**kw)
    env.reset(seed=0)
    _, rew, term, _, infos = env.step({"pursuer_0": [1.0, 0.0], "evader_0": [-1.0, 0.0]})
    end = np.linalg.norm(env.view().positions[0] - env.view().positions[1])
    assert end == pytest.approx(2.0) and end > 0.5
    assert term == {"pursuer_0": True, "evader_0": True}
    assert infos["evader_0"]["captured"] is True
    assert env.view().captured.tolist() == [True]
    assert env.agents == []
    # the same moves apart from each other: no capture
    env = duel(**kw)
    env.reset(seed=0)
    _, _, term, _, infos = env.step({"pursuer_0": [-1.0, 0.0], "evader_0": [1.0, 0.0]})
    assert term == {"pursuer_0": False, "evader_0": False}
    assert infos["evader_0"]["captured"] is False


def test_capture_terminates_evader_and_episode_ends_when_all_captured():
    env = duel(
        n_evaders=2,
        pursuer_speed=5.0,
        capture_radius=0.5,
        starts={"pursuer_0": (3.0, 4.0), "evader_0": (3.3, 4.0), "evader_1": (6.0, 4.0)},
    )
    env.reset(seed=0)
    _, _, term, trunc, infos = env.step(zero_actions(env))
    assert term == {"pursuer_0": False, "evader_0": True, "evader_1": False}
    assert not any(trunc.values())
    assert env.agents == ["pursuer_0", "evader_1"]
    assert infos["evader_0"]["captured"] and not infos["evader_1"]["captured"]
    steps = 1
    while env.agents:
        _, _, term, trunc, infos = env.step({"pursuer_0": [1.0, 0.0], "evader_1": [0.0, 0.0]})
        steps += 1
        assert steps < 20
    assert term == {"pursuer_0": True, "evader_1": True}
    assert not any(trunc.values())
    assert infos["evader_1"]["captured"]
    assert env.view().active.tolist() == [False, False, False]


def test_without_terminate_on_capture_the_evader_keeps_playing():
    env = duel(
        terminate_on_capture=False,
        max_cycles=5,
        starts={"pursuer_0": (3.0, 4.0), "evader_0": (3.3, 4.0)},
    )
    env.reset(seed=0)
    _, _, term, trunc, infos = env.step(zero_actions(env))
    assert term == {"pursuer_0": False, "evader_0": False}
    assert infos["evader_0"]["captured"] is True
    assert env.agents == ["pursuer_0", "evader_0"]
    assert env.sim.capture_times[0] == pytest.approx(0.1)
    n = 1
    while env.agents:
        _, _, term, trunc, infos = env.step({"pursuer_0": [0.0, 0.0], "evader_0": [1.0, 0.0]})
        n += 1
        assert infos["evader_0"]["captured"] is True
    assert n == 5
    assert trunc == {"pursuer_0": True, "evader_0": True}
    assert term == {"pursuer_0": False, "evader_0": False}
    assert env.sim.capture_times[0] == pytest.approx(0.1)  # the first capture's time


def test_truncation_at_max_cycles():
    env = duel(max_cycles=7)
    env.reset(seed=0)
    for k in range(1, 8):
        _, _, term, trunc, _ = env.step(zero_actions(env))
        assert not any(term.values())
        assert all(trunc.values()) == (k == 7)
        assert any(trunc.values()) == (k == 7)
    assert env.agents == []


# ------------------------------------------------------------------ rewards


@pytest.mark.parametrize(
    "kw",
    [
        dict(),
        dict(distance_shaping=0.7),
        dict(n_pursuers=2, n_evaders=1, distance_shaping=0.3),
        dict(n_pursuers=2, n_evaders=3, distance_shaping=1.5, capture_penalty=4.0),
        dict(n_pursuers=3, n_evaders=2, terminate_on_capture=False, distance_shaping=0.2),
    ],
    ids=str,
)
def test_rewards_are_zero_sum_every_step(kw):
    cfg = dict(
        map=small_map(),
        min_start_distance=1.5,
        capture_radius=1.0,
        pursuer_speed=3.0,
        max_cycles=60,
    )
    cfg.update(kw)
    env = pursuit_evasion_v0.parallel_env(**cfg)
    rng = np.random.default_rng(1)
    captures = 0
    for ep in range(4):
        env.reset(seed=ep)
        while env.agents:
            _, rew, _, _, infos = env.step(chase_actions(env, rng))
            assert abs(sum(rew.values())) <= 1e-9
            assert set(rew) == set(infos)
        captures += int(env.view().captured.sum())
    assert captures > 0  # the capture penalty was exercised too


def test_reward_values_alive_and_capture():
    env = duel(
        n_pursuers=2,
        n_evaders=2,
        dt=0.2,
        reward_alive=1.5,
        capture_penalty=10.0,
        starts={
            "pursuer_0": (2.0, 2.0),
            "pursuer_1": (2.0, 6.0),
            "evader_0": (10.0, 2.0),
            "evader_1": (10.0, 6.0),
        },
    )
    env.reset(seed=0)
    _, rew, _, _, _ = env.step(zero_actions(env))
    assert rew["evader_0"] == pytest.approx(0.3) and rew["evader_1"] == pytest.approx(0.3)
    assert rew["pursuer_0"] == pytest.approx(-0.3) and rew["pursuer_1"] == pytest.approx(-0.3)
    # capture evader_0: it pays the penalty (and still earns the step it started alive)
    env.reset(seed=0, options={"starts": {"evader_0": (2.3, 2.0)}})
    _, rew, term, _, _ = env.step(zero_actions(env))
    assert term["evader_0"] and not term["evader_1"]
    assert rew["evader_0"] == pytest.approx(0.3 - 10.0)
    assert rew["evader_1"] == pytest.approx(0.3)
    assert rew["pursuer_0"] == pytest.approx((10.0 - 0.6) / 2)
    assert rew["pursuer_1"] == rew["pursuer_0"]
    _, rew, _, _, _ = env.step(zero_actions(env))
    assert "evader_0" not in rew
    assert rew["evader_1"] == pytest.approx(0.3)
    assert rew["pursuer_0"] == pytest.approx(-0.15)


def test_distance_shaping_reward_value():
    env = duel(distance_shaping=2.0, starts={"pursuer_0": (2.0, 4.0), "evader_0": (6.0, 4.0)})
    env.reset(seed=0)
    _, rew, _, _, _ = env.step({"pursuer_0": [0.0, 0.0], "evader_0": [1.0, 0.0]})
    assert rew["evader_0"] == pytest.approx(0.1 + 2.0 * 0.1)
    assert rew["pursuer_0"] == pytest.approx(-rew["evader_0"])
    _, rew, _, _, _ = env.step({"pursuer_0": [1.0, 0.0], "evader_0": [0.0, 0.0]})
    assert rew["evader_0"] == pytest.approx(0.1 - 2.0 * 0.1)


# ------------------------------------------------------------------ infos, views


def test_info_keys_and_distances():
    env = pursuit_evasion_v0.parallel_env(
        map=small_map(),
        n_pursuers=2,
        n_evaders=2,
        min_start_distance=2.0,
        capture_radius=1.0,
        pursuer_speed=3.0,
        max_cycles=60,
    )
    keys = {"position", "captured", "distance_to_nearest_opponent", "no_path"}
    rng = np.random.default_rng(2)
    captured_seen = captors_seen = 0
    for ep in range(3):
        _, infos = env.reset(seed=ep)
        live = list(env.agents)
        just_captured: set[str] = set()
        while True:
            assert set(infos) == set(live)  # the agents live before the step
            view = env.view()
            pos = {a: view.positions[view.index(a)] for a in env.possible_agents}
            for a, info in infos.items():
                assert set(info) == keys
                assert info["position"].shape == (2,)
                assert isinstance(info["captured"], bool) and isinstance(info["no_path"], bool)
                np.testing.assert_array_equal(info["position"], pos[a])
                opps = [
                    b for b in env.possible_agents if b[0] != a[0] and view.active[view.index(b)]
                ]
                want = min(math.dist(pos[a], pos[b]) for b in opps) if opps else math.inf
                d = info["distance_to_nearest_opponent"]
                if a in just_captured or (view.is_pursuer(a) and opps and d < want - 1e-12):
                    # the capture step: the evader and its captor get the capture's distance
                    assert d <= 1.0 and info["no_path"] is False  # capture_radius
                    captors_seen += view.is_pursuer(a)
                elif view.is_pursuer(a) and just_captured and not opps:
                    # the capture ended the episode: the closest approach to the captured
                    assert math.isfinite(d) and info["no_path"] is False  # one free component
                    captors_seen += d <= 1.0
                else:
                    assert d == pytest.approx(want, abs=1e-12)
                    assert info["no_path"] is (not opps)
                if view.is_pursuer(a):
                    assert info["captured"] is False
                else:
                    assert info["captured"] is bool(view.captured[view.index(a) - 2])
                    captured_seen += info["captured"]
            if not env.agents:
                break
            live = list(env.agents)
            _, _, _, _, infos = env.step(chase_actions(env, rng))
            just_captured = {a for a, info in infos.items() if info["captured"]}
    assert captured_seen > 0 and captors_seen >= 1


def test_info_position_is_a_copy():
    env = duel()
    _, infos = env.reset(seed=0)
    infos["pursuer_0"]["position"][0] = 7.0
    assert env.view().positions[0, 0] == 2.0


def test_no_path_between_separate_rooms_and_episode_truncates():
    ws = Workspace.from_ascii(TWO_ROOMS)
    assert ws.n_components == 2
    env = pursuit_evasion_v0.parallel_env(
        map=ws,
        starts={"pursuer_0": (2.5, 2.5), "evader_0": (6.5, 2.5)},
        min_start_distance=0.0,
        capture_radius=0.4,
        max_cycles=30,
        n_rays=4,
        ray_range=3.0,
    )
    _, infos = env.reset(seed=0)
    assert infos["pursuer_0"]["no_path"] and infos["evader_0"]["no_path"]
    assert infos["pursuer_0"]["distance_to_nearest_opponent"] == pytest.approx(4.0)
    rng = np.random.default_rng(0)
    steps = 0
    while env.agents:
        _, _, term, trunc, infos = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
        steps += 1
        assert infos["pursuer_0"]["no_path"] and infos["evader_0"]["no_path"]
        assert not any(term.values())
    assert steps == 30 and all(trunc.values())
    # in one room there is a path
    _, infos = env.reset(seed=0, options={"starts": {"evader_0": (2.5, 1.5)}})
    assert not infos["pursuer_0"]["no_path"] and not infos["evader_0"]["no_path"]


def test_unwrapped_workspace_and_read_only_view():
    env = duel()
    aec = pursuit_evasion_v0.env(map=small_map())
    assert isinstance(env.unwrapped.workspace, Workspace)
    assert isinstance(aec.unwrapped.workspace, Workspace)
    env.reset(seed=0)
    view = env.unwrapped.view()
    with pytest.raises(ValueError):
        view.positions[0, 0] = 1.0
    with pytest.raises(ValueError):
        view.velocities[0] = 1.0
    with pytest.raises(ValueError):
        view.active[0] = False
    with pytest.raises(ValueError):
        view.speeds[0] = 9.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        view.positions = np.zeros((2, 2))
    assert env.view().positions[0].tolist() == [2.0, 4.0]
    # a snapshot: later steps do not change it
    env.step({"pursuer_0": [1.0, 0.0], "evader_0": [0.0, 0.0]})
    assert view.positions[0].tolist() == [2.0, 4.0]
    assert view.index("evader_0") == 1 and view.is_pursuer("pursuer_0")
    assert view.opponents("pursuer_0").tolist() == [[10.0, 4.0]]


@pytest.mark.parametrize("name", ["cluttered", "maze", "rooms"])
def test_agents_never_enter_clutter(name):
    env = pursuit_evasion_v0.parallel_env(
        map=name,
        n_pursuers=2,
        n_evaders=2,
        pursuer_speed=6.0,
        evader_speed=4.0,
        terminate_on_capture=False,
        max_cycles=300,
        min_start_distance=4.0,
    )
    ws = env.workspace
    assert ws.occupancy.sum() > 4 * ws.shape[0]  # there is clutter beyond the outer wall
    rng = np.random.default_rng(7)
    _, infos = env.reset(seed=1)
    dirs = {a: rng.uniform(-1.5, 1.5, 2) for a in env.agents}
    speeds = np.array(env.config.speeds)
    steps = clipped = 0
    pos = np.array([infos[a]["position"] for a in env.possible_agents])
    while env.agents:
        if steps % 15 == 0:  # persistent directions, so agents run into walls and slide
            dirs = {a: rng.uniform(-1.5, 1.5, 2) for a in env.agents}
        _, _, _, _, infos = env.step(dirs)
        steps += 1
        new = np.array([infos[a]["position"] for a in env.possible_agents])
        assert ws.is_free(new).all(), (steps, new)
        u = np.array([dirs[a] for a in env.possible_agents])
        u = u / np.maximum(1.0, np.linalg.norm(u, axis=1))[:, None]
        wanted = env.config.dt * speeds[:, None] * u
        clipped += int((np.linalg.norm(new - pos - wanted, axis=1) > 1e-9).sum())
        pos = new
    assert steps == 300
    assert clipped > 20  # the walls were actually hit (and slid along)


# ------------------------------------------------------------------ training through SuperSuit


def test_supersuit_stable_baselines3_ppo():
    ss = pytest.importorskip("supersuit")
    sb3 = pytest.importorskip("stable_baselines3")
    penv = pursuit_evasion_v0.parallel_env(
        map="open", terminate_on_capture=False, max_cycles=40, n_rays=4
    )
    venv = ss.pettingzoo_env_to_vec_env_v1(penv)
    venv = ss.concat_vec_envs_v1(venv, 1, num_cpus=0, base_class="stable_baselines3")
    assert venv.num_envs == 2  # one per agent, parameters shared
    assert venv.observation_space.shape == penv.observation_space("pursuer_0").shape
    model = sb3.PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, device="cpu")
    model.learn(total_timesteps=256)
    assert model.num_timesteps >= 256
    obs = venv.reset()
    assert obs.shape == (2, penv.observation_space("pursuer_0").shape[0])
    for o in obs:
        action, _ = model.predict(o, deterministic=True)
        assert venv.action_space.contains(np.asarray(action, dtype=np.float32))
    actions, _ = model.predict(obs)
    assert actions.shape == (2, 2)
    venv.close()


# --- map_seeds: a pool of layouts, one drawn per reset ---------------------------------------


def test_map_seeds_draw_a_layout_per_reset_reproducibly_and_keep_a_bounded_cache():
    from pursuit_env.config import MAP_CACHE
    from pursuit_env.maps import make_map

    seeds = list(range(20, 20 + MAP_CACHE + 3))
    env = pursuit_evasion_v0.parallel_env(map_seeds=seeds, max_cycles=5)
    drawn = []
    for s in range(40):
        env.reset(seed=s)
        drawn.append(env.map_seed)
        assert env.workspace is env.sim.workspace
        np.testing.assert_array_equal(
            env.workspace.occupancy, make_map("cluttered", seed=env.map_seed).occupancy
        )
        assert env.workspace.is_free(env.sim.positions).all()
    assert set(drawn) <= set(seeds) and len(set(drawn)) > MAP_CACHE
    assert len(env._maps) <= MAP_CACHE
    again = pursuit_evasion_v0.parallel_env(map_seeds=seeds, max_cycles=5)
    for s in range(40):
        again.reset(seed=s)
        assert again.map_seed == drawn[s]  # a seed gives the same layout and starts
    # one reset RNG per episode: the same draw as a fresh env given the same seed
    fresh = pursuit_evasion_v0.parallel_env(map_seeds=seeds, max_cycles=5)
    fresh.reset(seed=7)
    assert fresh.map_seed == drawn[7]


def test_map_seeds_observations_match_the_fixed_map_env():
    """An episode on a drawn layout is the episode of an env built on that layout (the
    draw comes first from the reset RNG, so starts differ; compare with the same starts)."""
    env = pursuit_evasion_v0.parallel_env(map_seeds=[5, 6], max_cycles=5, observe_field=True)
    obs, _ = env.reset(seed=3)
    fixed = pursuit_evasion_v0.parallel_env(
        map_options={"seed": env.map_seed}, max_cycles=5, observe_field=True
    )
    starts = {a: tuple(p) for a, p in zip(env.possible_agents, env.sim.positions, strict=True)}
    obs2, _ = fixed.reset(seed=0, options={"starts": starts})
    for a in obs:
        np.testing.assert_array_equal(obs[a], obs2[a])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"map_seeds": []}, "map_seeds must be a non-empty list"),
        ({"map_seeds": [1.5]}, "map_seeds must hold integers >= 0"),
        ({"map_seeds": [True]}, "map_seeds must hold integers >= 0"),
        ({"map_seeds": [-1]}, "map_seeds must hold integers >= 0"),
        ({"map_seeds": "12"}, "map_seeds must be a non-empty list"),
        ({"map": "open", "map_seeds": [1]}, "map_seeds needs a seeded preset map"),
        ({"map_options": {"seed": 1}, "map_seeds": [1]}, "give one of them"),
    ],
)
def test_bad_map_seeds_name_the_key(kwargs, message):
    with pytest.raises(ValueError, match=message):
        pursuit_evasion_v0.parallel_env(**kwargs)
