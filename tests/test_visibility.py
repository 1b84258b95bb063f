"""Partial observability (issue 20): line of sight through clutter, a sensing radius, and
the memory of sightings; in the observations, the PettingZoo APIs and the global state."""

from __future__ import annotations

import hashlib
import warnings

import numpy as np
import pytest

from pursuit_env import Rectangle, Workspace, pursuit_evasion_v0, reference
from pursuit_env.maps import make_map
from pursuit_env.observations import (
    LAST_SEEN_AGE,
    LAST_SEEN_POSITION,
    SLOT_PRESENT,
    ObservationLayout,
)
from pursuit_env.regions import free_space, line_of_sight

#: Every mode of the keys: full, line of sight, a radius, both, and each with memory.
MODES = {
    "full": {},
    "full_memory": {"observe_last_seen": True},
    "los": {"visibility": "line_of_sight"},
    "radius": {"sensing_radius": 4.0},
    "los_radius_memory": {
        "visibility": "line_of_sight",
        "sensing_radius": 6.0,
        "observe_last_seen": True,
    },
}


def walled(width: float = 12.0, height: float = 8.0) -> Workspace:
    """A non-square room with a wall across the middle, open at the top."""
    return Workspace(width, height, 0.5, (Rectangle(5.5, 0.0, 6.5, 6.0),), name="walled")


def layout_of(env) -> ObservationLayout:
    cfg = env.config
    n = len(env.possible_agents)
    return ObservationLayout(n, cfg.n_rays, cfg.observe_field, cfg.observe_last_seen)


# ------------------------------------------------------------------ configuration


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"visibility": "partial"}, r"visibility must be one of \['full', 'line_of_sight'\]"),
        ({"visibility": None}, "visibility must be one of"),
        ({"sensing_radius": 0.0}, "sensing_radius must be None .unlimited. or a finite"),
        ({"sensing_radius": -2}, "sensing_radius must be None"),
        ({"sensing_radius": float("inf")}, "sensing_radius must be None"),
        ({"sensing_radius": float("nan")}, "sensing_radius must be None"),
        ({"sensing_radius": "far"}, "sensing_radius must be None"),
        ({"sensing_radius": True}, "sensing_radius must be None"),
        ({"observe_last_seen": 1}, "observe_last_seen must be a bool"),
    ],
)
def test_bad_values_are_refused_naming_the_key(kwargs, match):
    with pytest.raises(ValueError, match=match):
        pursuit_evasion_v0.parallel_env(**kwargs)


def test_defaults_and_observation_sizes():
    env = pursuit_evasion_v0.parallel_env(map="open")
    assert (env.config.visibility, env.config.sensing_radius) == ("full", None)
    assert env.config.observe_last_seen is False and not env.config.partial
    assert env.observation_space("pursuer_0").shape == (24,)
    mem = pursuit_evasion_v0.parallel_env(map="open", n_pursuers=2, observe_last_seen=True)
    assert mem.observation_space("evader_0").shape == (6 + 5 * 3 + 8 + 3 * 3,)
    assert pursuit_evasion_v0.parallel_env(sensing_radius=3).config.sensing_radius == 3.0


# ------------------------------------------------------------------ the kernel


def random_pairs(ws: Workspace, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return ws.random_free_points(rng, 2 * n).reshape(n, 2, 2)


@pytest.mark.parametrize("name", ["cluttered", "maze", "rooms"])
def test_line_of_sight_agrees_with_a_dense_reference(name):
    """Against 64 samples per cell: a segment with a stretch in clutter longer than a
    quarter cell (plus the reference's error) is always hidden, one entirely free is always
    clear; they may differ only where a corner is clipped over less than a quarter cell."""
    ws = make_map(name, seed=2 if name in ("cluttered", "maze") else None)
    space = free_space(ws)
    h = ws.cell_size
    pairs = random_pairs(ws, 1500, seed=11)
    grazing = hidden = 0
    for a, b in pairs:
        run = reference.blocked_run(ws, a, b)
        seen = line_of_sight(a, b, space)
        if run == 0.0:
            assert seen, (a, b)
        elif run > 0.25 * h + 2 * h / 64:
            assert not seen, (a, b, run)
            hidden += 1
        else:
            grazing += 1
    assert hidden > 100  # the maps hide many pairs
    assert grazing <= 0.02 * len(pairs)


def test_visibility_is_symmetric_in_the_two_points_and_the_agents():
    """``visible[i, j] == visible[j, i]``, and swapping the agents' places changes nothing."""
    ws = make_map("cluttered", seed=0)
    env = pursuit_evasion_v0.parallel_env(
        map=ws, n_pursuers=2, n_evaders=2, visibility="line_of_sight", min_start_distance=0.0
    )
    rng = np.random.default_rng(3)
    for _ in range(150):
        p = ws.random_free_points(rng, 4)
        starts = dict(zip(env.possible_agents, map(tuple, p), strict=True))
        env.reset(seed=0, options={"starts": starts})
        v = env.sim.batch_visible[0].copy()
        assert np.array_equal(v, v.T) and not v.diagonal().any()
        order = rng.permutation(4)
        swapped = dict(zip(env.possible_agents, map(tuple, p[order]), strict=True))
        env.reset(seed=0, options={"starts": swapped})
        assert np.array_equal(env.sim.batch_visible[0], v[np.ix_(order, order)])


def test_a_wall_hides_and_going_round_it_shows():
    ws = walled()
    starts = {"pursuer_0": (3.0, 2.0), "evader_0": (9.0, 2.0)}
    env = pursuit_evasion_v0.parallel_env(
        map=ws, starts=starts, visibility="line_of_sight", min_start_distance=0.0
    )
    obs, _ = env.reset(seed=0)
    lay = layout_of(env)
    for a, j in (("pursuer_0", 1), ("evader_0", 0)):
        assert not obs[a][lay.slot(j)].any()  # a slot of zeros, the present flag 0
    assert not env.view().sees("pursuer_0").any()
    full = pursuit_evasion_v0.parallel_env(map=ws, starts=starts, min_start_distance=0.0)
    obs_full, _ = full.reset(seed=0)
    assert obs_full["pursuer_0"][lay.slot(1)][SLOT_PRESENT] == 1.0
    # the same observation otherwise (own state, rays)
    keep = np.ones(lay.size, dtype=bool)
    keep[lay.slot(1)] = False
    np.testing.assert_array_equal(obs["pursuer_0"][keep], obs_full["pursuer_0"][keep])
    # both climb above the wall's end (y = 6): in sight again
    up = {a: np.array([0.0, 1.0], np.float32) for a in env.agents}
    for _ in range(60):
        obs, *_ = env.step(up)
    assert obs["pursuer_0"][lay.slot(1)][SLOT_PRESENT] == 1.0
    assert obs["evader_0"][lay.slot(0)][SLOT_PRESENT] == 1.0


def test_a_radius_hides_beyond_range_and_combines_with_line_of_sight():
    starts = {"pursuer_0": (2.0, 5.0), "evader_0": (7.0, 5.0)}  # 5 m apart, open room
    cfg = dict(map="open", starts=starts, min_start_distance=0.0)
    for radius, seen in ((4.9, 0.0), (5.0, 1.0), (6.0, 1.0)):
        env = pursuit_evasion_v0.parallel_env(sensing_radius=radius, **cfg)
        obs, _ = env.reset(seed=0)
        slot = layout_of(env).slot(1)
        assert obs["pursuer_0"][slot][SLOT_PRESENT] == seen, radius
        if not seen:
            assert not obs["pursuer_0"][slot].any()
    both = pursuit_evasion_v0.parallel_env(
        map=walled(), starts={"pursuer_0": (4.0, 2.0), "evader_0": (8.0, 2.0)},
        visibility="line_of_sight", sensing_radius=10.0, min_start_distance=0.0,
    )  # fmt: skip
    obs, _ = both.reset(seed=0)
    assert obs["pursuer_0"][layout_of(both).slot(1)][SLOT_PRESENT] == 0.0  # within range, walled


def test_memory_holds_the_last_sighting_and_its_age():
    ws = walled()
    starts = {"pursuer_0": (3.0, 7.0), "evader_0": (9.0, 7.0)}  # above the wall: in sight
    env = pursuit_evasion_v0.parallel_env(
        map=ws, starts=starts, visibility="line_of_sight", observe_last_seen=True,
        min_start_distance=0.0, max_cycles=100,
    )  # fmt: skip
    obs, _ = env.reset(seed=0)
    lay = layout_of(env)
    diag = np.hypot(ws.width, ws.height)
    mem = obs["pursuer_0"][lay.memory_of(1)]
    np.testing.assert_allclose(mem[:2], (np.array([9.0, 7.0]) - [3.0, 7.0]) / diag, rtol=1e-6)
    assert mem[LAST_SEEN_AGE] == 0.0 and not obs["pursuer_0"][lay.memory_of(0)].any()
    # the evader drops behind the wall; the pursuer stays
    moves = {"pursuer_0": np.zeros(2, np.float32), "evader_0": np.array([0, -1], np.float32)}
    hidden_at = None
    for t in range(1, 40):
        obs, *_ = env.step(moves)
        if hidden_at is None and not obs["pursuer_0"][lay.slot(1)][SLOT_PRESENT]:
            hidden_at = t
            last = env.sim.batch_last_seen[0, 0, 1].copy()
    assert hidden_at is not None
    mem = obs["pursuer_0"][lay.memory_of(1)]
    np.testing.assert_allclose(
        mem[LAST_SEEN_POSITION : LAST_SEEN_POSITION + 2],
        (last - env.sim.positions[0]) / diag,
        rtol=1e-6,
    )
    age = (39 - (hidden_at - 1)) * env.config.dt / (100 * env.config.dt)
    assert mem[LAST_SEEN_AGE] == pytest.approx(age, rel=1e-6)
    # an agent never seen: 0, 0, 1
    never = pursuit_evasion_v0.parallel_env(
        map=ws, starts={"pursuer_0": (3.0, 2.0), "evader_0": (9.0, 2.0)},
        visibility="line_of_sight", observe_last_seen=True, min_start_distance=0.0,
    )  # fmt: skip
    obs, _ = never.reset(seed=0)
    assert obs["pursuer_0"][lay.memory_of(1)].tolist() == [0.0, 0.0, 1.0]
    assert never.view().known_opponents("pursuer_0").shape == (0, 2)


def test_full_visibility_with_memory_keeps_the_default_entries():
    """observe_last_seen only appends: the first entries are the default observation."""
    a = pursuit_evasion_v0.parallel_env(n_pursuers=2)
    b = pursuit_evasion_v0.parallel_env(n_pursuers=2, observe_last_seen=True)
    oa, _ = a.reset(seed=4)
    ob, _ = b.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(60):
        n = oa["pursuer_0"].size
        for k in oa:
            np.testing.assert_array_equal(oa[k], ob[k][:n])
            assert not ob[k][n + 2 :: 3].any()  # every age 0: everyone seen now
        act = {k: rng.uniform(-1, 1, 2) for k in a.agents}
        oa, *_ = a.step(act)
        ob, *_ = b.step(act)


@pytest.mark.parametrize("mode", sorted(MODES))
def test_state_is_the_full_global_state_in_every_mode(mode):
    ref = pursuit_evasion_v0.parallel_env(n_pursuers=2, n_evaders=2)
    env = pursuit_evasion_v0.parallel_env(n_pursuers=2, n_evaders=2, **MODES[mode])
    ref.reset(seed=1)
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    for _ in range(50):
        np.testing.assert_array_equal(ref.state(), env.state())
        if not env.agents:
            break
        act = {k: rng.uniform(-1, 1, 2) for k in env.agents}
        ref.step(act)
        env.step(act)


# ------------------------------------------------------------------ PettingZoo APIs

API_CONFIGS = {
    "1v1_cluttered": dict(max_cycles=60),
    "2v2_open": dict(map="open", n_pursuers=2, n_evaders=2, max_cycles=60),
    "2v2_walled": dict(map=walled(), n_pursuers=2, n_evaders=2, max_cycles=60, min_start_distance=2.0),
}  # fmt: skip
PARTIAL = ["los", "radius", "los_radius_memory"]


def other_warnings(record) -> list[str]:
    return [str(w.message) for w in record if "ignores unknown option" not in str(w.message)]


@pytest.mark.parametrize("mode", PARTIAL)
@pytest.mark.parametrize("name", sorted(API_CONFIGS))
def test_parallel_api_test(name, mode):
    from pettingzoo.test import parallel_api_test

    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        parallel_api_test(
            pursuit_evasion_v0.parallel_env(**API_CONFIGS[name], **MODES[mode]), num_cycles=100
        )
    assert other_warnings(rec) == []


@pytest.mark.parametrize("mode", PARTIAL)
@pytest.mark.parametrize("name", sorted(API_CONFIGS))
def test_aec_api_test(name, mode):
    from pettingzoo.test import api_test

    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        api_test(pursuit_evasion_v0.env(**API_CONFIGS[name], **MODES[mode]), num_cycles=100)
    assert other_warnings(rec) == []


@pytest.mark.parametrize("mode", PARTIAL)
def test_seed_tests(mode):
    from pettingzoo.test import parallel_seed_test, seed_test

    cfg = {**API_CONFIGS["2v2_walled"], **MODES[mode]}
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "reset\\(\\) ignores unknown option")
        parallel_seed_test(lambda: pursuit_evasion_v0.parallel_env(**cfg))
        seed_test(lambda: pursuit_evasion_v0.env(**cfg))


# ------------------------------------------------------------------ determinism


def digest(cfg: dict, seed: int, steps: int = 200) -> str:
    env = pursuit_evasion_v0.parallel_env(**cfg)
    h = hashlib.sha256()
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        for k in sorted(obs):
            h.update(obs[k].tobytes())
        if not env.agents:
            break
        obs, rew, *_ = env.step({k: rng.uniform(-1, 1, 2) for k in env.agents})
        h.update(np.array([rew[k] for k in sorted(rew)]).tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("mode", sorted(MODES))
def test_episodes_repeat_bit_for_bit(mode):
    cfg = dict(n_pursuers=2, n_evaders=2, **MODES[mode])
    assert digest(cfg, 5) == digest(cfg, 5)
    assert digest(cfg, 5) != digest(cfg, 6)


def test_partial_modes_change_only_what_is_seen():
    """The dynamics do not depend on the keys: with the same actions the positions agree."""
    base = pursuit_evasion_v0.parallel_env(n_pursuers=2)
    env = pursuit_evasion_v0.parallel_env(n_pursuers=2, **MODES["los_radius_memory"])
    base.reset(seed=2)
    env.reset(seed=2)
    rng = np.random.default_rng(2)
    centre = np.array([env.workspace.width, env.workspace.height]) / 2
    seen = []
    for _ in range(200):
        if not env.agents:
            break
        to_centre = centre - env.sim.positions  # everyone gathers: sightings are made
        act = {k: to_centre[i] / 3 + rng.uniform(-1, 1, 2) for i, k in enumerate(env.agents)}
        base.step(act)
        env.step(act)
        np.testing.assert_array_equal(base.sim.positions, env.sim.positions)
        seen.append(env.sim.batch_visible[0].sum())
    assert min(seen) < max(seen)  # sightings made and lost within the episode


# ------------------------------------------------------------------ rendering


def test_the_renderer_draws_who_sees_whom_only_under_partial_observability():
    starts = {"pursuer_0": (3.0, 7.0), "evader_0": (9.0, 7.0)}
    cfg = dict(map=walled(), starts=starts, min_start_distance=0.0, render_mode="rgb_array")
    frames = {}
    for mode in ("full", "los"):
        env = pursuit_evasion_v0.parallel_env(**cfg, **MODES[mode])
        env.reset(seed=0)
        frames[mode] = env.render()
    white = lambda f: int((f == 255).all(axis=-1).sum())  # noqa: E731
    assert white(frames["full"]) == 0 and white(frames["los"]) > 50
    hidden = pursuit_evasion_v0.parallel_env(
        **{**cfg, "starts": {"pursuer_0": (3.0, 2.0), "evader_0": (9.0, 2.0)}}, **MODES["los"]
    )
    hidden.reset(seed=0)
    assert white(hidden.render()) == 0
