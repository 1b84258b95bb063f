"""Hostile input: every bad input is a clear error naming what is wrong, or a documented
behaviour. Long runs must not die (or hang, or exhaust memory) on a surprising value.

Cases already covered elsewhere are not repeated here:

* tests/test_env.py: NaN / inf / wrong-shape / str / bool / complex / None actions
  (``test_invalid_actions_raise_value_error_naming_the_agent``), huge finite actions,
  missing and unknown agent keys, NaN actions for departed agents, unknown config keys,
  bad config values, starts inside clutter or outside, different free components with
  random actions (``test_no_path_between_separate_rooms_and_episode_truncates``);
* tests/test_workspace.py: maps with no free cell, ``Workspace(10000, 10000, 1.0)``
  without allocating (``test_grid_larger_than_max_cells_fails_without_allocating``);
* tests/fields/test_stepping.py: forcing a substep twice the CFL bound.

Nine cases here first failed (ragged and timedelta actions, bools as float settings,
unbounded dt, rewards, ray range and substep counts, a refused field step that moved the
targets, the maze's late size check); the package was fixed and they pass.
"""

from __future__ import annotations

import importlib.util
import math
import re
import tracemalloc
import types
from decimal import Decimal
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import agents
from pursuit_env import Polygon, Workspace, pursuit_evasion_v0
from pursuit_env.fields import DiffusionField, WaveField
from pursuit_env.fields.stepping import MAX_SUBSTEPS
from pursuit_env.maps import make_map
from pursuit_env.workspace import MAX_CELLS

pytestmark = pytest.mark.filterwarnings("ignore:reset\\(\\) ignores unknown option")

#: A start far from the walls of the 12 x 8 m test room.
STARTS = {"pursuer_0": (3.0, 4.0), "evader_0": (9.0, 4.0)}


def room():
    return make_map("open", width=12.0, height=8.0, cell_size=0.5)


def duel(**kw):
    cfg = dict(map=room(), starts=STARTS, min_start_distance=0.0, max_cycles=50)
    cfg.update(kw)
    env = pursuit_evasion_v0.parallel_env(**cfg)
    env.reset(seed=0)
    return env


def peak_bytes(fn):
    """Run ``fn`` under tracemalloc; return (the exception it raised or None, peak bytes)."""
    tracemalloc.start()
    try:
        try:
            fn()
            exc = None
        except Exception as e:  # returned to the caller to inspect
            exc = e
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return exc, peak


class TooMuchWork(BaseException):
    """Raised by a work counter: the call would run (practically) forever."""


def limit_calls(monkeypatch, owner, name: str, limit: int) -> list[int]:
    """Make ``owner.name`` raise TooMuchWork after ``limit`` calls (a hang detector that
    counts work instead of timing it)."""
    original = getattr(owner, name)
    calls = [0]

    def counted(*args, **kwargs):
        calls[0] += 1
        if calls[0] > limit:
            raise TooMuchWork(f"{owner.__name__}.{name} called more than {limit} times")
        return original(*args, **kwargs)

    monkeypatch.setattr(owner, name, counted)
    return calls


# ------------------------------------------------------------------ actions

MALFORMED_ACTIONS = {
    # non-numeric dtypes beyond str / bool / complex (those are in test_env.py)
    "object array": (np.array([1.0, None], dtype=object), "dtype"),
    "python big int": ([10**400, 0], "dtype"),
    "decimals": ([Decimal("0.5"), Decimal("0.1")], "dtype"),
    "datetime64": (np.array(["2020-01-01", "2020-01-02"], dtype="datetime64[D]"), "dtype"),
    "bytes": (b"\x00\x01", "dtype"),
    "dict": ({"x": 1.0, "y": 0.0}, "dtype"),
    "set": ({0.25, 0.5}, "dtype"),
    "generator": ((c for c in (1.0, 0.0)), "dtype"),
    "object": (object(), "dtype"),
    # wrong shapes beyond (3,), (1, 2) and scalars
    "empty": (np.empty(0), "shape"),
    "column": (np.zeros((2, 1)), "shape"),
    "nested list": ([[0.1, 0.2]], "shape"),
    "python float": (0.5, "shape"),
    "4 numbers": ([0.1, 0.2, 0.3, 0.4], "shape"),
    # not finite once taken as float64
    "float16 inf": (np.array([np.inf, 0.0], dtype=np.float16), "finite"),
    "float32 nan": (np.array([0.0, np.nan], dtype=np.float32), "finite"),
    "longdouble beyond float64": (np.array([np.longdouble(10) ** 400, 1.0]), "finite"),
    "negative inf": ([-math.inf, -math.inf], "finite"),
}


@pytest.mark.parametrize(("bad", "what"), MALFORMED_ACTIONS.values(), ids=MALFORMED_ACTIONS)
@pytest.mark.parametrize("agent", ["pursuer_0", "evader_0"])
def test_malformed_actions_raise_value_error_naming_agent_and_problem(bad, what, agent):
    if what == "finite" and np.asarray(bad).dtype == np.longdouble:
        if np.finfo(np.longdouble).max <= np.finfo(np.float64).max:
            pytest.skip("long double is float64 on this platform")
    env = duel()
    actions = {"pursuer_0": np.zeros(2), "evader_0": np.zeros(2), agent: bad}
    with pytest.raises(ValueError) as info:
        env.step(actions)
    msg = str(info.value)
    assert agent in msg, msg
    assert what in msg, msg


def test_a_rejected_step_has_no_side_effects():
    """After a refused step the env continues exactly like one that never saw it."""
    a, b = duel(), duel()
    good = {"pursuer_0": np.array([0.3, -0.2]), "evader_0": np.array([-1.0, 0.5])}
    for bad in (np.array([np.nan, 0.0]), np.zeros(3), "up", [10**400, 0]):
        with pytest.raises(ValueError):
            a.step({"pursuer_0": np.zeros(2), "evader_0": bad})
    with pytest.raises(ValueError):
        a.step({"pursuer_0": np.zeros(2)})
    for _ in range(5):
        out_a, out_b = a.step(good), b.step(good)
        obs_a, rew_a, term_a, trunc_a, info_a = out_a
        obs_b, rew_b, term_b, trunc_b, info_b = out_b
        assert (rew_a, term_a, trunc_a) == (rew_b, term_b, trunc_b)
        for k in obs_a:
            np.testing.assert_array_equal(obs_a[k], obs_b[k])
            np.testing.assert_array_equal(info_a[k]["position"], info_b[k]["position"])
    np.testing.assert_array_equal(a.sim.positions, b.sim.positions)
    assert a.sim.step_count == b.sim.step_count == 5


def test_ragged_action_raises_value_error_naming_the_agent():
    env = duel()
    with pytest.raises(ValueError, match="evader_0"):
        env.step({"pursuer_0": np.zeros(2), "evader_0": [[1.0], [0.0, 1.0]]})


def test_timedelta_action_raises_value_error_naming_the_agent():
    env = duel()
    with pytest.raises(ValueError, match="pursuer_0"):
        env.step({"pursuer_0": np.array([1, 0], dtype="timedelta64[s]"), "evader_0": [0, 0]})


BIG = np.finfo(np.float64).max
EXTREME_VALID_ACTIONS = {
    # documented: a norm above 1 is scaled back to 1, whatever its size or dtype
    "max float64, mixed signs": ([BIG, -BIG], (1.0, -1.0)),
    "max float64 on one axis": ([0.0, -BIG], (0.0, -1.0)),
    "max float32": (np.array([np.finfo(np.float32).max, 0.0], np.float32), (1.0, 0.0)),
    "max float16": (np.array([65504.0, 65504.0], np.float16), (1.0, 1.0)),
    "max uint64": (np.array([2**64 - 1, 0], np.uint64), (1.0, 0.0)),
    "min int8": (np.array([-128, 0], np.int8), (-1.0, 0.0)),
    "subnormal": ([5e-324, -5e-324], (5e-324, -5e-324)),
    "tuple": ((0.0, 0.5), (0.0, 0.5)),
    "read-only array": (np.array([0.6, 0.8]).view(), (0.6, 0.8)),
}


@pytest.mark.parametrize(
    ("action", "direction"), EXTREME_VALID_ACTIONS.values(), ids=EXTREME_VALID_ACTIONS
)
def test_extreme_but_valid_actions_move_at_most_top_speed(action, direction):
    env = duel(dt=0.2, pursuer_speed=2.0)
    if isinstance(action, np.ndarray):
        action.setflags(write=False)
    env.step({"pursuer_0": action, "evader_0": np.zeros(2)})
    moved = env.sim.positions[0] - np.array(STARTS["pursuer_0"])
    d = np.array(direction, dtype=float)
    want = 0.2 * 2.0 * d / max(1.0, float(np.hypot(*d)))
    np.testing.assert_allclose(moved, want, atol=1e-12)
    assert np.isfinite(env.sim.positions).all()
    if isinstance(action, np.ndarray):
        assert not action.flags.writeable  # the caller's array is not modified


def test_actions_may_come_in_any_mapping():
    env = duel()
    env.step(types.MappingProxyType({"pursuer_0": [1.0, 0.0], "evader_0": [0.0, 0.0]}))
    assert env.sim.positions[0].tolist() == pytest.approx([3.1, 4.0])


@pytest.mark.parametrize(
    ("actions", "named"),
    [
        ({}, ["pursuer_0", "evader_0"]),
        ({"evader_0": np.zeros(2)}, ["pursuer_0"]),
        ({"Pursuer_0": np.zeros(2), "evader_0": np.zeros(2)}, ["Pursuer_0"]),
        ({0: np.zeros(2), "pursuer_0": np.zeros(2), "evader_0": np.zeros(2)}, ["0"]),
        ({None: np.zeros(2), "pursuer_0": np.zeros(2), "evader_0": np.zeros(2)}, ["None"]),
    ],
    ids=["empty", "one missing", "wrong case", "int key", "None key"],
)
def test_missing_or_misnamed_agent_keys_are_named(actions, named):
    env = duel()
    with pytest.raises(ValueError) as info:
        env.step(actions)
    for a in named:
        assert a in str(info.value)
    assert env.sim.step_count == 0


@pytest.mark.parametrize(
    "garbage",
    ["run", None, np.zeros(7), {"x": 1}, [10**400, 1], np.array([np.inf, np.inf])],
    ids=["str", "None", "shape 7", "dict", "big int", "inf"],
)
def test_any_action_for_a_captured_agent_is_ignored(garbage):
    """Documented: actions for agents that left are ignored, not validated."""
    env = duel(
        n_evaders=2,
        starts={"pursuer_0": (3.0, 4.0), "evader_0": (3.2, 4.0), "evader_1": (10.0, 6.0)},
    )
    _, _, term, _, _ = env.step({a: np.zeros(2) for a in env.agents})
    assert term["evader_0"] and env.agents == ["pursuer_0", "evader_1"]
    frozen = env.sim.positions[1].copy()
    for _ in range(3):
        out = env.step({"pursuer_0": [0.0, 1.0], "evader_1": [0.0, 0.0], "evader_0": garbage})
        assert "evader_0" not in out[0]
    np.testing.assert_array_equal(env.sim.positions[1], frozen)


def test_a_captured_agent_that_plays_on_is_still_validated():
    """With terminate_on_capture=False a captured evader is live: its actions count."""
    env = duel(terminate_on_capture=False, starts={"pursuer_0": (3.0, 4.0), "evader_0": (3.2, 4.0)})
    _, _, _, _, infos = env.step({a: np.zeros(2) for a in env.agents})
    assert infos["evader_0"]["captured"] and "evader_0" in env.agents
    with pytest.raises(ValueError, match="evader_0"):
        env.step({"pursuer_0": np.zeros(2), "evader_0": [np.nan, 0.0]})


# ------------------------------------------------------------------ configuration


@pytest.mark.parametrize(
    "make",
    [
        lambda: pursuit_evasion_v0.env(map="open", n_persuers=2),
        lambda: pursuit_evasion_v0.raw_env(map="open", n_persuers=2),
        lambda: gymnasium.make("PursuitEnv/Evade-v0", map="open", n_persuers=2),
        lambda: gymnasium.make("PursuitEnv/Pursue-v0", n_persuers=2),
    ],
    ids=["aec", "raw_env", "gym Evade", "gym Pursue"],
)
def test_unknown_config_key_is_a_type_error_in_every_form(make):
    with pytest.raises(TypeError, match="n_persuers"):
        make()


def test_every_unknown_config_key_is_named():
    with pytest.raises(TypeError) as info:
        pursuit_evasion_v0.parallel_env(map="open", spead=1.0, colour="red", dt=0.1)
    assert "spead" in str(info.value) and "colour" in str(info.value)
    assert "dt" in str(info.value)  # the allowed keys are listed


def test_unknown_map_option_is_a_type_error_naming_it():
    with pytest.raises(TypeError, match="cell_sise"):
        pursuit_evasion_v0.parallel_env(map="open", map_options={"cell_sise": 0.5})


def test_unknown_opponent_parameter_is_a_type_error_naming_it():
    with pytest.raises(TypeError, match="wave_sped"):
        gymnasium.make("PursuitEnv/Evade-v0", map="open", opponent_kwargs={"wave_sped": 3.0})


@pytest.mark.parametrize("key", ["dt", "pursuer_speed", "capture_radius", "ray_range"])
def test_bool_for_a_float_setting_is_refused(key):
    with pytest.raises(ValueError, match=key):
        pursuit_evasion_v0.parallel_env(map="open", **{key: True})


@pytest.mark.parametrize("dt", [1e300, 1e308])
def test_absurd_dt_fails_fast_with_a_value_error(dt, monkeypatch):
    try:
        env = pursuit_evasion_v0.parallel_env(map="open", dt=dt)
    except ValueError as exc:
        assert "dt" in str(exc)
        return
    env.reset(seed=0)
    limit_calls(monkeypatch, Workspace, "cell_of", 10_000)  # a normal step makes ~10 calls
    try:
        env.step({a: np.array([1.0, 0.5]) for a in env.agents})
    except ValueError as exc:
        assert "dt" in str(exc)


def test_huge_reward_settings_give_finite_rewards_or_are_refused():
    try:
        env = duel(reward_alive=1e308, dt=10.0)
    except ValueError as exc:
        assert "reward_alive" in str(exc)
        return
    _, rew, _, _, _ = env.step({a: np.zeros(2) for a in env.agents})
    assert all(math.isfinite(r) for r in rew.values()), rew


@pytest.mark.parametrize("ray_range", [2e4, 1e308])
def test_absurd_ray_range_is_cheap_or_refused(ray_range):
    exc, peak = peak_bytes(lambda: pursuit_evasion_v0.parallel_env(map="open", ray_range=ray_range))
    if exc is not None:
        assert isinstance(exc, ValueError) and "ray_range" in str(exc), repr(exc)
    assert peak < 5_000_000, peak


# ------------------------------------------------------------------ maps and starts


def test_maps_with_no_free_cell_fail_at_construction():
    covering = Polygon(((-1.0, -1.0), (9.0, -1.0), (9.0, 9.0), (-1.0, 9.0)))
    with pytest.raises(ValueError, match="no free cell"):
        pursuit_evasion_v0.parallel_env(map=Workspace(8.0, 8.0, 0.5, obstacles=(covering,)))
    with pytest.raises(ValueError, match="no free cell"):
        Workspace.from_array(np.ones((6, 7), dtype=np.uint8))


def test_a_map_with_a_single_free_cell():
    """Documented: random starts need min_start_distance; with 0 both share the cell."""
    ws = Workspace.from_ascii("###\n#.#\n###")
    env = pursuit_evasion_v0.parallel_env(map=ws)
    with pytest.raises(ValueError, match="min_start_distance"):
        env.reset(seed=0)
    env = pursuit_evasion_v0.parallel_env(map=ws, min_start_distance=0.0, max_cycles=20)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    while env.agents:
        env.step({a: rng.uniform(-5, 5, 2) for a in env.agents})
        assert ws.is_free(env.sim.positions).all()


@pytest.mark.parametrize(
    ("xy", "where"),
    [
        ((12.0, 4.0), "outside"),  # on the far edge: the rectangle is half-open
        ((-0.0, 4.0), "inside clutter"),  # in the outer wall
        ((0.4999, 4.0), "inside clutter"),  # a hair inside the wall's inner face
        ((3.0, 1e300), "outside"),
        ((3.0, -1e-300), "outside"),
    ],
)
def test_bad_starts_name_the_agent_and_the_point(xy, where):
    with pytest.raises(ValueError) as info:
        duel(starts={"pursuer_0": (3.0, 4.0), "evader_0": xy})
    msg = str(info.value)
    assert "evader_0" in msg and where in msg and str(xy[1]) in msg, msg


def test_a_start_on_the_inner_face_of_a_wall_is_free():
    """Cell 1 covers [0.5, 1.0): x = 0.5 exactly is free, and moving into the wall stays."""
    env = duel(starts={"pursuer_0": (0.5, 4.0), "evader_0": (9.0, 4.0)})
    assert env.sim.positions[0].tolist() == [0.5, 4.0]
    env.step({"pursuer_0": [-1.0, 0.0], "evader_0": [0.0, 0.0]})
    assert env.sim.positions[0].tolist() == [0.5, 4.0]
    assert env.workspace.is_free(env.sim.positions).all()


def test_coincident_starts_capture_in_the_first_step():
    """Documented: capture is checked in steps, so a start inside the capture radius is
    not a capture at reset, but the first step captures."""
    env = duel(starts={"pursuer_0": (3.0, 4.0), "evader_0": (3.0, 4.0)})
    assert not env.sim.captured.any()
    _, rew, term, _, infos = env.step({"pursuer_0": [0.0, 0.0], "evader_0": [1.0, 0.0]})
    assert infos["evader_0"]["captured"] and term["evader_0"]
    assert math.isfinite(rew["evader_0"]) and rew["evader_0"] == -rew["pursuer_0"]


# Two rooms of 4 x 4 cells (1 m) split by a wall: two free components.
TWO_ROOMS = """
###########
#....#....#
#....#....#
#....#....#
#....#....#
###########
"""


@pytest.mark.parametrize(
    ("pursuer", "kw"),
    [
        ("WavePursuer", {}),
        ("WavePursuer", {"boundary": "neumann"}),
        ("HarmonicPursuer", {}),
        ("HarmonicPursuer", {"boundary": "neumann"}),
        ("DiffusionPursuer", {}),
        ("ShortestPathPursuer", {}),
    ],
)
@pytest.mark.parametrize("evader", ["HarmonicEvader", "RandomEvader", "StraightFlee"])
def test_scripted_policies_in_separate_components_stand_still_until_truncation(pursuer, kw, evader):
    """Documented: no_path is True in infos, the episode runs to truncation, pursuers
    stand still when no evader is reachable, nothing crashes."""
    ws = Workspace.from_ascii(TWO_ROOMS)
    assert ws.n_components == 2
    env = pursuit_evasion_v0.parallel_env(
        map=ws,
        starts={"pursuer_0": (2.5, 2.5), "evader_0": (7.5, 2.5)},
        min_start_distance=0.0,
        max_cycles=25,
    )
    obs, infos = env.reset(seed=0)
    policies = {
        "pursuer_0": agents.make_policy(pursuer, **kw),
        "evader_0": agents.make_policy(evader),
    }
    for k, (a, pol) in enumerate(policies.items()):
        pol.reset(env, a, rng=np.random.default_rng(k))
    evader_room = ws.component_of(np.array([7.5, 2.5]))
    steps = 0
    while True:
        assert infos["pursuer_0"]["no_path"] and infos["evader_0"]["no_path"]
        if not env.agents:
            break
        actions = {a: policies[a].act(obs[a]) for a in env.agents}
        np.testing.assert_array_equal(actions["pursuer_0"], [0.0, 0.0])  # stands still
        obs, _, term, trunc, infos = env.step(actions)
        steps += 1
        assert not any(term.values())
        assert ws.component_of(env.sim.positions[1]) == evader_room
    assert steps == 25 and all(trunc.values()) and not env.sim.captured.any()
    assert env.sim.positions[0].tolist() == [2.5, 2.5]


# ------------------------------------------------------------------ fields


@pytest.mark.parametrize("cls", [WaveField, DiffusionField])
@pytest.mark.parametrize("dt", [1.0, 10.0, 1e6])
def test_forced_substeps_beyond_the_cfl_bound_raise_and_leave_the_field_unchanged(cls, dt):
    ws = make_map("cluttered", cell_size=0.5)
    target = ws.random_free_points(np.random.default_rng(0), 1)
    f = cls(ws, substeps=1).reset(target)
    f.step(0.5 * f.stability_limit, target)
    u0, t0 = f.u.copy(), f.time
    with pytest.raises(ValueError) as info:
        f.step(dt, target)
    msg = str(info.value)
    assert "exceeds the stability bound" in msg and "substeps" in msg and cls.__name__ in msg
    np.testing.assert_array_equal(f.u, u0)
    assert f.time == t0
    f.step(0.5 * f.stability_limit, target)  # still usable
    assert np.isfinite(f.u).all()


@pytest.mark.parametrize("cls", [WaveField, DiffusionField])
def test_a_refused_field_step_keeps_the_old_targets(cls):
    ws = make_map("open", cell_size=0.5)
    f = cls(ws, substeps=1).reset([5.0, 5.0])
    with pytest.raises(ValueError, match="stability bound"):
        f.step(10.0, [12.0, 12.0])
    np.testing.assert_array_equal(f.targets, [[5.0, 5.0]])


@pytest.mark.parametrize(
    "make",
    [
        lambda ws: WaveField(ws, wave_speed=1e300),
        lambda ws: DiffusionField(ws, diffusivity=1e300),
    ],
    ids=["wave_speed", "diffusivity"],
)
def test_absurd_field_parameters_fail_fast(make, monkeypatch):
    ws = make_map("open", cell_size=0.5)
    try:
        f = make(ws).reset([5.0, 5.0])
    except ValueError:
        return
    try:
        assert f.substeps_for(0.1) <= MAX_SUBSTEPS  # bounded work, or refused below
        f.step(0.1, [5.0, 5.0])
    except ValueError:
        return
    assert np.isfinite(f.u).all()


# ------------------------------------------------------------------ absurd sizes


@pytest.mark.parametrize(
    "make",
    [
        lambda: make_map("open", width=1e4, height=1e4, cell_size=1.0),
        lambda: make_map("open", width=1e300, height=1e300, cell_size=1.0),
        lambda: make_map("open", cell_size=1e-6),
        lambda: make_map("cluttered", size=1e4, cell_size=1.0),
        lambda: make_map("rooms", size=1e4, cell_size=1.0),
        lambda: make_map("corridor", length=1e5, height=1e3, cell_size=1.0),
        lambda: pursuit_evasion_v0.parallel_env(map="open", map_options={"cell_size": 1e-3}),
        lambda: gymnasium.make("PursuitEnv/Evade-v0", map="open", map_options={"cell_size": 1e-3}),
    ],
    ids=[
        "open 1e4",
        "open 1e300",
        "open tiny cells",
        "cluttered",
        "rooms",
        "corridor",
        "env",
        "gym",
    ],
)
def test_absurd_sizes_fail_fast_without_allocating(make):
    exc, peak = peak_bytes(make)
    assert isinstance(exc, ValueError), repr(exc)
    assert "exceeds the limit" in str(exc) and f"{MAX_CELLS:,}" in str(exc)
    assert peak < 2_000_000, peak  # the grids would be gigabytes


def test_absurd_maze_fails_fast_without_allocating():
    exc, peak = peak_bytes(lambda: make_map("maze", size=1e4, cell_size=1.0, n_cells=120))
    assert isinstance(exc, ValueError) and "exceeds the limit" in str(exc), repr(exc)
    assert peak < 1_000_000, peak


# ------------------------------------------------------------------ layouts

#: The shipped evader's training layout (models/evader_ppo.json): 1v1, 8 rays of 8 m, no
#: field features, 300 steps. Every layout key is drawn below, most often at this value.
SHIPPED_LAYOUT = {
    "n_pursuers": 1,
    "n_evaders": 1,
    "n_rays": 8,
    "ray_range": 8.0,
    "observe_field": False,
    "max_cycles": 300,
}
_LEARNED: list = []  # the shipped model, loaded once for every example


def shipped_evader():
    if not _LEARNED:
        path = Path(__file__).resolve().parents[1] / "models" / "evader_ppo.zip"
        _LEARNED.append(agents.LearnedPolicy(path))
    return _LEARNED[0]


def _layouts():
    def near(key, others):  # the training's value half of the time, so few keys differ
        return st.one_of(st.just(SHIPPED_LAYOUT[key]), others)

    return st.fixed_dictionaries(
        {
            "n_pursuers": near("n_pursuers", st.integers(1, 3)),
            "n_evaders": near("n_evaders", st.integers(1, 2)),
            "n_rays": near("n_rays", st.integers(0, 12)),
            "ray_range": near("ray_range", st.sampled_from([0.5, 4.0, 7.999, 12.0])),
            "observe_field": near("observe_field", st.booleans()),
            "max_cycles": near("max_cycles", st.integers(1, 600)),
        }
    )


@pytest.mark.skipif(
    importlib.util.find_spec("stable_baselines3") is None, reason="needs the train extra"
)
@settings(max_examples=30, deadline=None, derandomize=True, database=None)
@given(layout=_layouts())
def test_a_learned_policy_refuses_every_other_layout_naming_exactly_the_keys(layout):
    """Whatever mix of layout keys differs from the model's training (the observation's
    shape often the same, as with ``n_rays=5, observe_field=True``), ``reset`` refuses with
    one line naming each differing key with both values, and no other key; the training's
    layout plays."""
    pol = shipped_evader()
    env = pursuit_evasion_v0.parallel_env(map="open", **layout)
    env.reset(seed=0)
    differ = {k: v for k, v in layout.items() if v != SHIPPED_LAYOUT[k]}
    if not differ:
        pol.reset(env, "evader_0")
        return
    with pytest.raises(ValueError, match="another observation layout") as info:
        pol.reset(env, "evader_0")
    msg = str(info.value)
    assert "\n" not in msg and "check_layout=False" in msg, msg
    for key in SHIPPED_LAYOUT:
        named = re.search(rf"\b{key} \S+ in training, \S+ here", msg)
        assert (named is not None) == (key in differ), (key, msg)
        if key in differ:
            assert f"{key} {SHIPPED_LAYOUT[key]!r} in training, {layout[key]!r} here" in msg
