"""Tests of pursuit_env.observations: the documented layout, the global state, the rays."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pursuit_env import pursuit_evasion_v0
from pursuit_env.config import EnvConfig
from pursuit_env.maps import make_map
from pursuit_env.observations import (
    FIELD_DIRECTION,
    FIELD_REACHABLE,
    POSITION,
    SLOT_POSITION,
    SLOT_PRESENT,
    SLOT_VELOCITY,
    TEAM,
    TIME_LEFT,
    VELOCITY,
    ObservationLayout,
    RayCaster,
    observation_size,
    state_size,
)
from pursuit_env.sim import PursuitSim
from pursuit_env.workspace import Rectangle, Workspace

W, H = 12.0, 8.0
DIAG = math.hypot(W, H)
STARTS = {
    "pursuer_0": (2.0, 2.0),
    "pursuer_1": (3.0, 6.0),
    "evader_0": (9.0, 3.0),
    "evader_1": (10.0, 6.5),
}


def make_env(n_pursuers=2, n_evaders=2, **kw):
    ids = [f"pursuer_{i}" for i in range(n_pursuers)] + [f"evader_{i}" for i in range(n_evaders)]
    cfg = dict(
        map=make_map("open", width=W, height=H),
        n_pursuers=n_pursuers,
        n_evaders=n_evaders,
        starts={a: STARTS[a] for a in ids},
        min_start_distance=0.0,
        max_cycles=50,
        n_rays=8,
        ray_range=4.0,
    )
    cfg.update(kw)
    return pursuit_evasion_v0.parallel_env(**cfg)


OWN_POSITION, OWN_VELOCITY = slice(POSITION, POSITION + 2), slice(VELOCITY, VELOCITY + 2)
REL_POSITION = slice(SLOT_POSITION, SLOT_POSITION + 2)
REL_VELOCITY = slice(SLOT_VELOCITY, SLOT_VELOCITY + 2)


def slot(obs: np.ndarray, j: int) -> np.ndarray:
    return obs[ObservationLayout(j + 1, 0).slot(j)]


def test_the_layout_is_the_documented_one():
    """The offsets of the README's table and DESIGN.md (agent j's slot: 6 + 5j ... 10 + 5j)."""
    layout = ObservationLayout(n_agents=4, n_rays=8, field=True)
    assert (POSITION, VELOCITY, TEAM, TIME_LEFT) == (0, 2, 4, 5)
    assert [layout.slot(j) for j in range(4)] == [slice(6 + 5 * j, 11 + 5 * j) for j in range(4)]
    assert (SLOT_POSITION, SLOT_VELOCITY, SLOT_PRESENT) == (0, 2, 4)
    assert layout.rays == slice(26, 34) and layout.field_features == slice(34, 37)
    assert (FIELD_DIRECTION, FIELD_REACHABLE) == (0, 2)
    assert layout.size == observation_size(4, 8, True) == 37
    assert ObservationLayout(4, 8).field_features == slice(34, 34)


@pytest.mark.parametrize(("n_p", "n_e", "k"), [(1, 1, 8), (2, 2, 8), (2, 1, 0), (1, 2, 16)])
def test_observation_shape(n_p, n_e, k):
    env = make_env(n_p, n_e, n_rays=k)
    obs, _ = env.reset(seed=0)
    n = n_p + n_e
    assert observation_size(n, k) == 6 + 5 * n + k
    assert state_size(n) == 1 + 5 * n
    for o in obs.values():
        assert o.shape == (6 + 5 * n + k,) and o.dtype == np.float32
    assert env.state().shape == (1 + 5 * n,)


def test_layout_at_reset():
    env = make_env()
    obs, _ = env.reset(seed=0)
    ids = env.possible_agents
    for i, a in enumerate(ids):
        o = obs[a].astype(float)
        x, y = STARTS[a]
        np.testing.assert_allclose(o[OWN_POSITION], [2 * x / W - 1, 2 * y / H - 1], atol=1e-6)
        np.testing.assert_array_equal(o[OWN_VELOCITY], [0.0, 0.0])  # at rest
        assert o[TEAM] == (1.0 if a.startswith("pursuer") else -1.0)
        assert o[TIME_LEFT] == 1.0  # all the time remains
        np.testing.assert_array_equal(slot(o, i), np.zeros(5))  # the self slot
        for j, b in enumerate(ids):
            if j == i:
                continue
            rel = (np.array(STARTS[b]) - np.array(STARTS[a])) / DIAG
            np.testing.assert_allclose(slot(o, j)[REL_POSITION], rel, atol=1e-6)
            np.testing.assert_array_equal(slot(o, j)[REL_VELOCITY], [0.0, 0.0])
            assert slot(o, j)[SLOT_PRESENT] == 1.0
        rays = o[ObservationLayout(len(ids), 8).rays]
        assert rays.shape == (8,) and np.all((rays >= 0) & (rays <= 1))


def test_velocities_and_time_remaining_after_steps():
    env = make_env(
        n_pursuers=1,
        n_evaders=1,
        pursuer_speed=2.0,
        evader_speed=1.0,
        dt=0.1,
        max_cycles=40,
        n_rays=0,
    )
    env.reset(seed=0)
    prev = 1.0
    for k in range(1, 11):
        obs, *_ = env.step({"pursuer_0": [1.0, 0.0], "evader_0": [0.0, -1.0]})
        t_left = obs["pursuer_0"][TIME_LEFT]
        assert t_left == pytest.approx(1 - k / 40, abs=1e-6)
        assert obs["evader_0"][TIME_LEFT] == t_left
        assert t_left < prev
        prev = t_left
    p, e = obs["pursuer_0"].astype(float), obs["evader_0"].astype(float)
    v_ref = 2.0  # the largest top speed
    np.testing.assert_allclose(p[OWN_VELOCITY], [2.0 / v_ref, 0.0], atol=1e-6)
    np.testing.assert_allclose(e[OWN_VELOCITY], [0.0, -1.0 / v_ref], atol=1e-6)
    # relative velocity of the other agent / (2 v_ref)
    np.testing.assert_allclose(slot(p, 1)[REL_VELOCITY], [-2.0 / 4.0, -1.0 / 4.0], atol=1e-6)
    np.testing.assert_allclose(slot(e, 0)[REL_VELOCITY], [2.0 / 4.0, 1.0 / 4.0], atol=1e-6)
    # relative positions follow the motion: p_j - p_i over the diagonal
    pp = np.array(STARTS["pursuer_0"]) + [2.0, 0.0]
    pe = np.array(STARTS["evader_0"]) + [0.0, -1.0]
    np.testing.assert_allclose(slot(p, 1)[REL_POSITION], (pe - pp) / DIAG, atol=1e-6)
    np.testing.assert_allclose(p[OWN_POSITION], [2 * pp[0] / W - 1, 2 * pp[1] / H - 1], atol=1e-6)
    # state: per agent position, velocity / v_ref, active flag; then time left
    s = env.state().astype(float)
    np.testing.assert_allclose(s[0:5], [p[0], p[1], 1.0, 0.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(s[5:10], [e[0], e[1], 0.0, -0.5, 1.0], atol=1e-6)
    assert s[10] == pytest.approx(1 - 10 / 40, abs=1e-6)


def test_time_remaining_reaches_zero_at_truncation():
    env = make_env(1, 1, max_cycles=3)
    env.reset(seed=0)
    for _ in range(3):
        obs, *_ = env.step({a: np.zeros(2) for a in env.agents})
    assert obs["pursuer_0"][TIME_LEFT] == 0.0
    assert env.agents == []


def test_present_flag_drops_for_a_captured_evader():
    starts = dict(STARTS, evader_0=(2.3, 2.0))  # within capture range of pursuer_0
    env = make_env(starts=starts, capture_radius=0.5)
    obs, _ = env.reset(seed=0)
    assert slot(obs["pursuer_0"], 2)[SLOT_PRESENT] == 1.0
    obs, _, term, _, _ = env.step({a: np.zeros(2) for a in env.agents})
    assert term["evader_0"] and not term["evader_1"]
    for a in ("pursuer_0", "pursuer_1", "evader_1"):
        np.testing.assert_array_equal(slot(obs[a], 2), np.zeros(5))  # gone: all zero
    assert slot(obs["pursuer_0"], 3)[SLOT_PRESENT] == 1.0  # the other evader is still there
    assert slot(obs["pursuer_1"], 3)[SLOT_PRESENT] == 1.0
    assert (
        slot(obs["evader_1"], 0)[SLOT_PRESENT] == 1.0
        and slot(obs["evader_1"], 1)[SLOT_PRESENT] == 1.0
    )
    obs, *_ = env.step({a: np.zeros(2) for a in env.agents})
    assert set(obs) == {"pursuer_0", "pursuer_1", "evader_1"}
    np.testing.assert_array_equal(slot(obs["pursuer_1"], 2), np.zeros(5))
    assert env.state()[2 * 5 + 4] == 0.0  # evader_0's active flag in the state


def test_present_flag_stays_without_terminate_on_capture():
    starts = dict(STARTS, evader_0=(2.3, 2.0))
    env = make_env(starts=starts, capture_radius=0.5, terminate_on_capture=False)
    env.reset(seed=0)
    obs, _, _, _, infos = env.step({a: np.zeros(2) for a in env.agents})
    assert infos["evader_0"]["captured"]
    assert slot(obs["pursuer_0"], 2)[SLOT_PRESENT] == 1.0


def test_observations_in_bounds_on_random_play():
    env = make_env(pursuer_speed=3.0, evader_speed=3.0, max_cycles=100)
    space = env.observation_space("pursuer_0")
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    while env.agents:
        for o in obs.values():
            assert space.contains(o)
            assert np.all(np.abs(o) <= 1.0)
        obs, *_ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})


# ------------------------------------------------------------------ rays


def ray_caster(ws: Workspace, n_rays: int, ray_range: float) -> RayCaster:
    sim = PursuitSim(EnvConfig(map=ws, n_rays=n_rays, ray_range=ray_range), ws)
    return RayCaster(sim, n_rays, ray_range)


def test_rays_in_an_open_room_read_the_wall_distance():
    ws = make_map("open")  # 20 x 20 m, free from 0.25 to 19.75 (the outer ring is wall)
    rays = ray_caster(ws, 4, 12.0)
    got = rays(np.array([[10.0, 10.0]]))
    assert got.shape == (1, 4)
    wall = 9.75  # to the faces of the wall cells along +x, +y, -x, -y
    np.testing.assert_allclose(got[0] * 12.0, [wall] * 4, atol=ws.cell_size)
    # off-centre: (6, 14) is 13.75 from the +x wall (beyond range), 5.75 from +y, 5.75 from -x
    got = rays(np.array([[6.0, 14.0]]))[0] * 12.0
    np.testing.assert_allclose(got, [12.0, 5.75, 5.75, 12.0], atol=ws.cell_size)
    assert got[0] == 12.0  # nothing in range reads exactly ray_range


def test_eight_rays_include_the_axes_and_diagonals():
    ws = make_map("open")
    rays = ray_caster(ws, 8, 16.0)
    got = rays(np.array([[10.0, 10.0]]))[0] * 16.0
    np.testing.assert_allclose(got[::2], [9.75] * 4, atol=ws.cell_size)
    np.testing.assert_allclose(got[1::2], [9.75 * math.sqrt(2)] * 4, atol=ws.cell_size * 1.5)


def test_ray_at_an_obstacle_two_metres_away():
    ws = Workspace(20.0, 20.0, 0.25, obstacles=(Rectangle(12.0, 8.0, 13.0, 12.0),), name="block")
    rays = ray_caster(ws, 4, 8.0)
    got = rays(np.array([[10.0, 10.0]]))[0]
    assert got[0] == pytest.approx(2.0 / 8.0, abs=ws.cell_size / 8.0)
    # the other directions reach the outer wall at 9.75 m: beyond range
    np.testing.assert_array_equal(got[1:], [1.0, 1.0, 1.0])
    # from the other side of the block, the -x ray sees it 2 m away too
    got = rays(np.array([[15.0, 10.0]]))[0]
    assert got[2] == pytest.approx(2.0 / 8.0, abs=ws.cell_size / 8.0)


def test_ray_values_in_unit_interval_everywhere():
    ws = make_map("cluttered")
    rays = ray_caster(ws, 12, 6.0)
    pts = ws.random_free_points(np.random.default_rng(0), 200)
    got = rays(pts)
    assert got.shape == (200, 12)
    assert np.all((got >= 0.0) & (got <= 1.0))
    assert got.min() < 0.2 and got.max() == 1.0  # both near walls and open views occur


def test_zero_rays():
    ws = make_map("open", width=W, height=H)
    rays = ray_caster(ws, 0, 4.0)
    assert rays(np.array([[5.0, 5.0], [6.0, 6.0]])).shape == (2, 0)


def test_rays_in_the_observation_match_the_ray_caster():
    env = make_env(1, 1, n_rays=8, ray_range=4.0)
    obs, _ = env.reset(seed=0)
    rays = ray_caster(env.workspace, 8, 4.0)
    want = rays(np.array([STARTS["pursuer_0"]]))[0]
    got = obs["pursuer_0"][ObservationLayout(2, 8).rays]
    np.testing.assert_allclose(got, want, atol=1e-6)
    # pursuer_0 at (2, 2): the -x and -y walls (rays 4 and 6) are 1.75 m away
    assert got[4] * 4.0 == pytest.approx(1.75, abs=0.25)
    assert got[6] * 4.0 == pytest.approx(1.75, abs=0.25)


def test_field_features_point_the_way_round_clutter_and_flag_reachability():
    """observe_field adds 3 entries: the harmonic descent direction towards the opponents
    (what HarmonicPursuer follows) and a reachable flag; 0 across separate components."""
    import agents
    from pursuit_env.workspace import Workspace

    env = pursuit_evasion_v0.parallel_env(map="maze", observe_field=True)
    obs, _ = env.reset(seed=2)
    space = env.observation_space("pursuer_0")
    layout = ObservationLayout(2, 8, field=True)
    assert space.shape == (layout.size,) and space.contains(obs["pursuer_0"])
    features = {a: o[layout.field_features] for a, o in obs.items()}
    p = agents.HarmonicPursuer()
    p.reset(env, "pursuer_0")
    direction = features["pursuer_0"][FIELD_DIRECTION : FIELD_DIRECTION + 2]
    np.testing.assert_allclose(direction, p.act(obs["pursuer_0"]), atol=1e-6)
    assert features["pursuer_0"][FIELD_REACHABLE] == 1.0
    assert features["evader_0"][FIELD_REACHABLE] == 1.0
    two_rooms = Workspace.from_ascii(
        """
        ##########
        #...#....#
        #...#....#
        ##########
        """
    )
    env = pursuit_evasion_v0.parallel_env(
        map=two_rooms,
        observe_field=True,
        min_start_distance=0.0,
        starts={"pursuer_0": (2.0, 2.0), "evader_0": (7.0, 2.0)},
    )
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs["pursuer_0"][layout.field_features], [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="observe_field"):
        pursuit_evasion_v0.parallel_env(map="open", observe_field=1)
