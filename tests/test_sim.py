"""Tests of pursuit_env.sim without PettingZoo: closest approach, kinematics, capture, starts."""

from __future__ import annotations

import numpy as np
import pytest

from pursuit_env.config import EnvConfig
from pursuit_env.maps import make_map
from pursuit_env.sim import PursuitSim, closest_approach
from pursuit_env.workspace import Circle, Rectangle, Workspace


def open_ws() -> Workspace:
    return make_map("open", width=12.0, height=8.0)


def cluttered_ws() -> Workspace:
    return Workspace(
        12.0,
        8.0,
        0.25,
        obstacles=(Rectangle(3.0, 2.0, 4.5, 6.0), Circle(8.0, 4.0, 1.2), Rectangle(5.5, 0, 6, 3)),
        name="small-clutter",
    )


def make_sim(ws: Workspace | None = None, **kw) -> PursuitSim:
    ws = ws if ws is not None else open_ws()
    kw.setdefault("min_start_distance", 0.0)
    return PursuitSim(EnvConfig(map=ws, **kw), ws)


# ------------------------------------------------------------------ closest approach


def brute_force(p0, p1, e0, e1, n=20001):
    s = np.linspace(0.0, 1.0, n)[:, None, None, None]
    p = p0[None, :, None, :] + s * (p1 - p0)[None, :, None, :]
    e = e0[None, None, :, :] + s * (e1 - e0)[None, None, :, :]
    return np.linalg.norm(e - p, axis=-1).min(axis=0)


@pytest.mark.parametrize("seed", range(5))
def test_closest_approach_matches_dense_sampling(seed):
    rng = np.random.default_rng(seed)
    n_p, n_e = rng.integers(1, 4, size=2)
    p0 = rng.uniform(0, 10, (n_p, 2))
    e0 = rng.uniform(0, 10, (n_e, 2))
    p1 = p0 + rng.uniform(-5, 5, (n_p, 2))
    e1 = e0 + rng.uniform(-5, 5, (n_e, 2))
    got = closest_approach(p0, p1, e0, e1)
    assert got.shape == (n_p, n_e)
    np.testing.assert_allclose(got, brute_force(p0, p1, e0, e1), atol=1e-3)
    # never above either end distance, never negative
    d0 = np.linalg.norm(e0[None] - p0[:, None], axis=-1)
    d1 = np.linalg.norm(e1[None] - p1[:, None], axis=-1)
    assert np.all(got <= np.minimum(d0, d1) + 1e-12)
    assert np.all(got >= 0)


def test_closest_approach_near_crossings():
    # segments that pass close to each other, where end-point checks would miss it
    rng = np.random.default_rng(42)
    for _ in range(50):
        mid = rng.uniform(2, 8, 2)
        vp, ve = rng.uniform(-3, 3, (2, 2))
        p0, p1 = mid - vp, mid + vp
        off = rng.uniform(-0.3, 0.3, 2)
        e0, e1 = mid + off - ve, mid + off + ve
        got = closest_approach(p0[None], p1[None], e0[None], e1[None])
        np.testing.assert_allclose(
            got, brute_force(p0[None], p1[None], e0[None], e1[None]), atol=1e-3
        )
        assert got[0, 0] <= np.linalg.norm(off) + 1e-12


def test_closest_approach_exact_cases():
    a = lambda *xy: np.array([xy], dtype=float)  # noqa: E731
    # head-on crossing meets exactly in the middle
    assert closest_approach(a(0, 0), a(2, 0), a(2, 0), a(0, 0))[0, 0] == pytest.approx(
        0.0, abs=1e-15
    )
    # perpendicular crossing through the same point at the same time
    assert closest_approach(a(0, 0), a(2, 0), a(1, -1), a(1, 1))[0, 0] == pytest.approx(
        0.0, abs=1e-15
    )
    # both standing still: the plain distance (dd == 0 branch)
    assert closest_approach(a(0, 0), a(0, 0), a(3, 4), a(3, 4))[0, 0] == pytest.approx(5.0)
    # same velocity: the distance never changes
    assert closest_approach(a(0, 0), a(5, 1), a(0, 2), a(5, 3))[0, 0] == pytest.approx(2.0)
    # passing each other 1 m apart
    assert closest_approach(a(0, 0), a(4, 0), a(4, 1), a(0, 1))[0, 0] == pytest.approx(1.0)
    # moving apart: the start distance
    assert closest_approach(a(1, 0), a(0, 0), a(2, 0), a(3, 0))[0, 0] == pytest.approx(1.0)
    # approaching but not reaching: the end distance
    assert closest_approach(a(0, 0), a(1, 0), a(5, 0), a(5, 0))[0, 0] == pytest.approx(4.0)
    # a stationary pursuer and a passing evader
    assert closest_approach(a(0, 0), a(0, 0), a(-3, 0.5), a(3, 0.5))[0, 0] == pytest.approx(0.5)


def test_closest_approach_pairs_are_independent():
    p0 = np.array([[0.0, 0.0], [10.0, 10.0]])
    p1 = np.array([[2.0, 0.0], [10.0, 10.0]])
    e0 = np.array([[2.0, 0.0], [0.0, 3.0], [10.0, 12.0]])
    e1 = np.array([[0.0, 0.0], [0.0, 3.0], [10.0, 12.0]])
    got = closest_approach(p0, p1, e0, e1)
    for i in range(2):
        for j in range(3):
            single = closest_approach(p0[i : i + 1], p1[i : i + 1], e0[j : j + 1], e1[j : j + 1])
            assert got[i, j] == single[0, 0]
    assert got[0, 0] == pytest.approx(0.0)
    assert got[1, 2] == pytest.approx(2.0)


# ------------------------------------------------------------------ kinematics


def test_step_moves_by_dt_speed_action_in_free_space():
    sim = make_sim(n_pursuers=2, n_evaders=1, pursuer_speed=[1.0, 2.5], evader_speed=0.5, dt=0.2)
    start = np.array([[2.0, 2.0], [2.0, 6.0], [9.0, 4.0]])
    sim.reset(start)
    u = np.array([[1.0, 0.0], [0.6, -0.8], [-0.3, 0.4]])
    newly = sim.step(u)
    assert newly.tolist() == [False]
    want = start + 0.2 * np.array([1.0, 2.5, 0.5])[:, None] * u
    np.testing.assert_allclose(sim.positions, want, atol=1e-12)
    np.testing.assert_allclose(sim.velocities, (want - start) / 0.2, atol=1e-12)
    assert sim.step_count == 1 and sim.time == pytest.approx(0.2)


def test_reset_puts_everyone_at_rest_and_active():
    sim = make_sim(n_evaders=2)
    sim.reset([[1.0, 1.0], [5.0, 5.0], [9.0, 5.0]])
    sim.step(np.ones((3, 2)) * 0.5)
    sim.active[1] = False
    sim.captured[0] = True
    sim.reset([[1.0, 1.0], [5.0, 5.0], [9.0, 5.0]])
    assert sim.active.all() and not sim.captured.any() and np.isnan(sim.capture_times).all()
    assert sim.step_count == 0 and not sim.velocities.any()
    with pytest.raises(ValueError, match="start"):
        sim.reset([[0.1, 1.0], [5.0, 5.0], [9.0, 5.0]])  # in the outer wall


def test_step_never_enters_clutter_and_velocity_is_displacement_over_dt():
    ws = cluttered_ws()
    sim = make_sim(ws, n_pursuers=2, n_evaders=2, pursuer_speed=8.0, evader_speed=5.0, dt=0.1)
    rng = np.random.default_rng(3)
    sim.reset(sim.sample_starts(rng))
    blocked_steps = 0
    for k in range(400):
        if k % 10 == 0:
            u = rng.uniform(-1, 1, (4, 2))
            u /= np.maximum(1.0, np.linalg.norm(u, axis=1))[:, None]
        old = sim.positions.copy()
        sim.step(u)
        assert ws.is_free(sim.positions).all(), k
        np.testing.assert_allclose(sim.velocities, (sim.positions - old) / 0.1, atol=1e-9)
        wanted = 0.1 * sim.speeds[:, None] * u
        moved = sim.positions - old
        assert np.all(np.linalg.norm(moved, axis=1) <= np.linalg.norm(wanted, axis=1) + 1e-9)
        blocked_steps += int(np.any(np.abs(moved - wanted) > 1e-9))
    assert blocked_steps > 10  # walls were hit


def test_inactive_agents_do_not_move():
    sim = make_sim(n_pursuers=1, n_evaders=2)
    start = np.array([[2.0, 2.0], [6.0, 6.0], [10.0, 2.0]])
    sim.reset(start)
    sim.active[1] = False
    sim.step(np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0]]))
    np.testing.assert_array_equal(sim.positions[1], start[1])
    np.testing.assert_array_equal(sim.velocities[1], [0.0, 0.0])
    np.testing.assert_allclose(sim.positions[0], [2.1, 2.0])
    np.testing.assert_allclose(sim.positions[2], [10.0, 2.1])


def test_inactive_pursuer_does_not_capture():
    sim = make_sim(capture_radius=0.5)
    sim.reset([[5.0, 4.0], [5.2, 4.0]])
    sim.active[0] = False
    assert sim.step(np.zeros((2, 2))).tolist() == [False]
    assert not sim.captured.any()


def test_capture_times_at_step_end_and_termination():
    sim = make_sim(n_pursuers=1, n_evaders=2, dt=0.25, capture_radius=0.5, pursuer_speed=2.0)
    sim.reset([[2.0, 4.0], [4.2, 4.0], [10.0, 4.0]])
    # step 1: 2 -> 2.5, evader at 4.2: 1.7 m apart
    assert sim.step(np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]])).tolist() == [False, False]
    assert np.isnan(sim.capture_times).all()
    newly = []
    for _ in range(6):
        newly.append(sim.step(np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]])))
        if newly[-1].any():
            break
    # captured once the pursuer is within 0.5 of 4.2, i.e. at x >= 3.7: after 4 steps (x = 4.0)
    assert len(newly) == 3 and newly[-1].tolist() == [True, False]
    assert sim.step_count == 4
    assert sim.capture_times[0] == pytest.approx(4 * 0.25)
    assert np.isnan(sim.capture_times[1])
    assert sim.captured.tolist() == [True, False]
    assert sim.active.tolist() == [True, False, True]
    # no double counting
    assert sim.step(np.zeros((3, 2))).tolist() == [False, False]
    assert sim.capture_times[0] == pytest.approx(1.0)


def test_all_captured_deactivates_pursuers_too():
    sim = make_sim(n_pursuers=2, n_evaders=1, capture_radius=0.5)
    sim.reset([[2.0, 4.0], [8.0, 4.0], [2.3, 4.0]])
    assert sim.step(np.zeros((3, 2))).tolist() == [True]
    assert not sim.active.any()


def test_without_terminate_on_capture_everyone_stays_active():
    sim = make_sim(terminate_on_capture=False, capture_radius=0.5, dt=0.1)
    sim.reset([[2.0, 4.0], [2.3, 4.0]])
    assert sim.step(np.zeros((2, 2))).tolist() == [True]
    assert sim.active.all() and sim.captured.tolist() == [True]
    assert sim.capture_times[0] == pytest.approx(0.1)
    # still captured-in-range, but not "newly" captured; the time stays the first one
    assert sim.step(np.array([[0.0, 0.0], [1.0, 0.0]])).tolist() == [False]
    assert sim.capture_times[0] == pytest.approx(0.1)
    np.testing.assert_allclose(sim.positions[1], [2.4, 4.0])  # the evader keeps moving


def test_capture_by_closest_approach_within_a_step():
    sim = make_sim(dt=1.0, pursuer_speed=2.0, evader_speed=2.0, capture_radius=0.5)
    sim.reset([[5.0, 4.0], [7.0, 4.0]])
    newly = sim.step(np.array([[1.0, 0.0], [-1.0, 0.0]]))
    assert np.linalg.norm(sim.positions[0] - sim.positions[1]) == pytest.approx(2.0)
    assert newly.tolist() == [True]
    assert sim.capture_times[0] == pytest.approx(1.0)


def test_distances_and_view():
    sim = make_sim(n_pursuers=2, n_evaders=1)
    sim.reset([[1.0, 1.0], [4.0, 5.0], [1.0, 5.0]])
    np.testing.assert_allclose(sim.distances(), [[4.0], [3.0]])
    view = sim.view()
    assert view.agent_ids == ("pursuer_0", "pursuer_1", "evader_0")
    assert view.positions.flags.writeable is False
    assert view.opponents("evader_0").tolist() == [[1.0, 1.0], [4.0, 5.0]]
    sim.active[1] = False
    assert sim.view().opponents("evader_0").tolist() == [[1.0, 1.0]]
    assert sim.view().opponents("evader_0", active_only=False).shape == (2, 2)
    with pytest.raises(KeyError, match="nobody"):
        view.index("nobody")


def test_view_is_the_dataclass_built_field_by_field():
    """view() fills the frozen dataclass directly: the same fields as SimView(...), still
    frozen, copies marked read-only, and opponents read-only with or without leavers."""
    import dataclasses

    from pursuit_env.sim import SimView

    sim = make_sim(n_pursuers=2, n_evaders=2)
    sim.reset([[1.0, 1.0], [4.0, 5.0], [1.0, 5.0], [6.0, 2.0]])
    view = sim.view()
    names = [f.name for f in dataclasses.fields(SimView)]
    ref = SimView(**{k: getattr(view, k) for k in names})
    assert vars(view).keys() == vars(ref).keys()
    assert view == ref and dataclasses.replace(view, step_count=3).step_count == 3
    with pytest.raises(dataclasses.FrozenInstanceError):
        view.dt = 1.0
    for arr in (view.positions, view.velocities, view.active, view.captured):
        assert not arr.flags.writeable and not np.shares_memory(arr, sim.batch_positions)
    for live in (True, False):
        sim.active[3] = live
        v = sim.view()
        opp = v.opponents("pursuer_0")
        assert not opp.flags.writeable
        assert opp.tolist() == ([[1.0, 5.0], [6.0, 2.0]] if live else [[1.0, 5.0]])
        assert v.opponents("pursuer_0") is opp  # memoised per view
        assert v.opponents("evader_1").tolist() == [[1.0, 1.0], [4.0, 5.0]]


# ------------------------------------------------------------------ starts


def test_sample_starts_reproducible_and_valid():
    ws = cluttered_ws()
    sim = make_sim(ws, n_pursuers=2, n_evaders=2, min_start_distance=3.0, capture_radius=0.4)
    a = sim.sample_starts(np.random.default_rng(5))
    b = sim.sample_starts(np.random.default_rng(5))
    c = sim.sample_starts(np.random.default_rng(6))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    for pos in (a, c):
        assert pos.shape == (4, 2)
        assert ws.is_free(pos).all()
        assert (ws.component_of(pos) == sim.main_component).all()
        d = np.linalg.norm(pos[:2, None] - pos[None, 2:], axis=-1)
        assert d.min() >= 3.0
        assert np.linalg.norm(pos[0] - pos[1]) >= 0.8
        assert np.linalg.norm(pos[2] - pos[3]) >= 0.8


def test_sample_starts_keeps_fixed_ones_and_checks_them():
    ws = cluttered_ws()
    sim = make_sim(ws, n_pursuers=1, n_evaders=2, min_start_distance=2.0)
    pos = sim.sample_starts(np.random.default_rng(0), {"evader_1": (1.0, 1.0)})
    assert pos[2].tolist() == [1.0, 1.0]
    assert np.linalg.norm(pos[0] - pos[2]) >= 2.0
    with pytest.raises(ValueError, match="clutter"):
        sim.sample_starts(np.random.default_rng(0), {"pursuer_0": (3.5, 4.0)})


def test_sample_starts_impossible_distance_raises():
    sim = make_sim(open_ws(), min_start_distance=40.0)
    with pytest.raises(ValueError, match="min_start_distance"):
        sim.sample_starts(np.random.default_rng(0))


def test_main_component_is_the_largest():
    ws = Workspace.from_ascii(
        """
        ##########
        #..#.....#
        #..#.....#
        ##########
        """
    )
    sim = make_sim(ws, min_start_distance=0.5, capture_radius=0.2)
    big = ws.component_of(np.array([6.5, 1.5]))
    assert sim.main_component == big
    for seed in range(5):
        pos = sim.sample_starts(np.random.default_rng(seed))
        assert (ws.component_of(pos) == big).all()


# ------------------------------------------------------------------ unsatisfiable starts


def rng_state(rng: np.random.Generator) -> dict:
    return rng.bit_generator.state


def test_unsatisfiable_start_distance_fails_before_any_draw():
    """min_start_distance above the start component's diameter fails at once.

    The open 12 x 8 m room's free cells span 11.5 x 7.5 m (diameter 13.73 m). It took
    10,000 draws to fail; now no draw is made and the message says how far is possible.
    """
    sim = make_sim(open_ws(), min_start_distance=40.0)
    rng = np.random.default_rng(0)
    before = rng_state(rng)
    with pytest.raises(ValueError, match=r"min_start_distance=40\.0") as info:
        sim.sample_starts(rng)
    assert rng_state(rng) == before  # no draw: the failure is known before sampling
    msg = str(info.value)
    assert "13.73 m" in msg  # the largest distance between two free points
    assert "lower min_start_distance" in msg and "starts" in msg


def test_unsatisfiable_start_distance_on_a_fine_grid_is_immediate():
    """The issue's case at 1024^2 cells: a 2.048 m map with the default 8 m took 56 s."""
    from pursuit_env import pursuit_evasion_v0

    ws = Workspace(2.048, 2.048, 0.002)
    assert ws.shape == (1024, 1024)
    env = pursuit_evasion_v0.parallel_env(map=ws)
    with pytest.raises(ValueError, match=r"min_start_distance=8\.0") as info:
        env.reset(seed=0)
    assert "2.89 m" in str(info.value)
    assert rng_state(env._rng) == rng_state(np.random.default_rng(0))


def test_unsatisfiable_distance_from_a_fixed_start():
    """A fixed pursuer at the centre of the room leaves no point 8 m away: at once."""
    sim = make_sim(open_ws(), min_start_distance=8.0)
    rng = np.random.default_rng(0)
    before = rng_state(rng)
    with pytest.raises(ValueError, match="pursuer_0") as info:
        sim.sample_starts(rng, {"pursuer_0": (6.0, 4.0)})
    assert rng_state(rng) == before
    msg = str(info.value)
    assert "min_start_distance=8.0" in msg and "evader_0" in msg
    assert f"{np.hypot(5.75, 3.75):.2f} m" in msg  # the farthest corner of the free cells


def test_unsatisfiable_teammate_spacing():
    """Two pursuers 2 capture radii apart cannot fit in a 2 x 1 m pocket: at once."""
    ws = Workspace.from_ascii(
        """
        ####
        #..#
        ####
        """
    )
    sim = make_sim(ws, n_pursuers=2, capture_radius=1.5)
    rng = np.random.default_rng(0)
    before = rng_state(rng)
    with pytest.raises(ValueError, match="capture_radius") as info:
        sim.sample_starts(rng)
    assert rng_state(rng) == before
    assert f"{np.hypot(2.0, 1.0):.2f} m" in str(info.value)


def test_start_after_an_unlucky_placement_fails_at_once():
    """An evader that cannot be far enough from the pursuer already placed fails at once.

    Starts are drawn one agent at a time. In the 12 x 8 m room with 13 m, a pursuer drawn
    away from the corners leaves no point 13 m away: the next draw fails without 10,000
    tries, naming the placed pursuer. (Seed 0 puts it there; the layout is possible.)
    """
    sim = make_sim(open_ws(), min_start_distance=13.0)
    rng = np.random.default_rng(0)
    p = open_ws().random_free_points(np.random.default_rng(0), 1)[0]
    assert np.hypot(max(p[0] - 0.25, 11.75 - p[0]), max(p[1] - 0.25, 7.75 - p[1])) < 13.0
    with pytest.raises(ValueError, match="placed at random") as info:
        sim.sample_starts(rng)
    msg = str(info.value)
    assert "pursuer_0" in msg and "evader_0" in msg and "13.73 m" in msg
    # one draw (the pursuer's) was made, not 10,000
    ref = np.random.default_rng(0)
    open_ws().random_free_points(ref, 1)
    assert rng_state(rng) == rng_state(ref)


def test_satisfiable_starts_near_the_diameter_still_succeed():
    """A distance just under the largest possible is not refused by the quick test."""
    ws = Workspace.from_ascii(
        """
        ##########
        #........#
        ##########
        """
    )  # free cells span 8 x 1 m: diameter 8.06 m, sample points up to ~7.96 m apart
    sim = make_sim(ws, min_start_distance=7.0, capture_radius=0.2)
    ok = 0
    for seed in range(40):
        try:
            pos = sim.sample_starts(np.random.default_rng(seed))
        except ValueError as exc:
            assert "placed at random" in str(exc)
            continue
        ok += 1
        assert np.linalg.norm(pos[0] - pos[1]) >= 7.0
    assert ok > 0
