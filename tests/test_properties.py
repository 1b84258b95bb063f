"""Property-based invariants of the env and the fields (hypothesis, derandomised).

Random maps (small workspaces of random rectangles and discs, and the presets at small
sizes), random starts (``reset(seed)``), speeds, ``dt``, capture radii and random
actions, including norms far above 1. Every step checks:

* every agent's true position is free (inside the rectangle, outside clutter), and no
  agent moved further than ``dt x`` its top speed;
* observations, rewards, the global state and infos hold no NaN or inf, observations
  and the state lie in their spaces;
* captures agree with distances: a newly captured evader had an active pursuer within
  ``capture_radius`` at the closest approach of the step (recomputed with
  :func:`pursuit_env.sim.closest_approach` from the positions before and after), and no
  uncaptured evader whose path came clearly within the radius of an active pursuer
  (dense sampling of the two segments, so independent of ``closest_approach``) or ends
  the step within it stays uncaptured;
* rewards sum to zero (zero-sum default, with and without ``distance_shaping``);
* under every mode of ``visibility``, ``sensing_radius`` and ``observe_last_seen``:
  visibility is symmetric, present flags mark exactly the agents seen now, unseen slots
  are zeros, and nobody is seen beyond the radius or through clutter (against the dense
  reference :func:`pursuit_env.reference.blocked_run`).

The fields (wave, diffusion, harmonic) are driven along random target paths and must
stay finite; the harmonic and diffusion fields also keep ``0 <= U <= C``.

Hypothesis runs derandomised and without an example database, so CI sees the same
examples every run; a failure prints the ``@reproduce_failure`` blob.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

import agents
from pursuit_env import Circle, Rectangle, Workspace, pursuit_evasion_v0, reference
from pursuit_env.fields import DiffusionField, HarmonicField, WaveField
from pursuit_env.maps import make_map
from pursuit_env.observations import SLOT_PRESENT, ObservationLayout
from pursuit_env.sim import closest_approach

pytestmark = pytest.mark.filterwarnings("ignore:reset\\(\\) ignores unknown option")


def reliable(max_examples: int) -> settings:
    """Deterministic, database-free hypothesis settings (same examples on every run)."""
    return settings(
        max_examples=max_examples,
        deadline=None,
        derandomize=True,
        database=None,
        print_blob=True,
        suppress_health_check=[
            HealthCheck.too_slow,
            HealthCheck.filter_too_much,
            HealthCheck.data_too_large,
        ],
    )


# ------------------------------------------------------------------ strategies: maps


@st.composite
def shapes(draw, width: float, height: float):
    """A rectangle or a disc somewhere in (or poking out of) a ``width x height`` room."""
    if draw(st.booleans()):
        x0 = draw(st.floats(-0.5, width, allow_nan=False))
        y0 = draw(st.floats(-0.5, height, allow_nan=False))
        w = draw(st.floats(0.05, max(0.1, width / 2), allow_nan=False))
        h = draw(st.floats(0.05, max(0.1, height / 2), allow_nan=False))
        return Rectangle(x0, y0, x0 + w, y0 + h)
    cx = draw(st.floats(0.0, width, allow_nan=False))
    cy = draw(st.floats(0.0, height, allow_nan=False))
    r = draw(st.floats(0.05, max(0.1, min(width, height) / 3), allow_nan=False))
    return Circle(cx, cy, r)


@st.composite
def random_workspaces(draw) -> Workspace:
    """A small room (8-24 cells a side) with up to five random rectangles and discs."""
    h = draw(st.sampled_from([0.25, 0.5, 1.0]))
    nx, ny = draw(st.integers(8, 24)), draw(st.integers(8, 24))
    width, height = nx * h, ny * h
    obstacles = draw(st.lists(shapes(width, height), max_size=5))
    try:
        ws = Workspace(width, height, h, tuple(obstacles), name="hypothesis")
    except ValueError:  # no free cell left
        assume(False)
    counts = np.bincount(ws.components.ravel())[1:]
    assume(counts.max() >= 4)  # room for random starts in the largest component
    return ws


#: Presets at small sizes (and small cells where the preset allows), built once each.
SMALL_PRESETS = [
    ("open", None, (("width", 6.0), ("height", 4.0), ("cell_size", 0.5))),
    ("open", None, (("width", 5.0), ("height", 3.0), ("cell_size", 0.125))),
    (
        "corridor",
        None,
        (
            ("length", 4.0),
            ("corridor_width", 2.0),
            ("hall", 3.0),
            ("height", 6.0),
            ("cell_size", 0.5),
        ),
    ),
    ("cluttered", 0, (("size", 8.0), ("cell_size", 0.5), ("n_obstacles", 3), ("max_size", 2.0))),
    ("cluttered", 3, (("size", 8.0), ("cell_size", 0.25), ("n_obstacles", 4), ("max_size", 2.5))),
    ("rooms", None, (("size", 8.0), ("cell_size", 0.25), ("door", 2.0), ("wall", 0.5))),
    ("maze", 1, (("size", 8.0), ("n_cells", 3), ("cell_size", 0.25), ("wall", 0.5))),
]


@functools.cache
def preset(name: str, seed: int | None, options: tuple) -> Workspace:
    return make_map(name, seed=seed, **dict(options))


maps = st.one_of(
    random_workspaces(),
    st.sampled_from(SMALL_PRESETS).map(lambda p: preset(*p)),
)


# ------------------------------------------------------------------ strategies: episodes

speeds = st.floats(0.1, 3.0, allow_nan=False)


@st.composite
def env_configs(draw) -> dict:
    ws = draw(maps)
    n_p, n_e = draw(st.integers(1, 2)), draw(st.integers(1, 2))
    short = min(ws.width, ws.height)
    # teammates start two capture radii apart: keep that possible in small rooms
    r_max = 2.0 if n_p == n_e == 1 else max(0.05, min(2.0, short / 8))
    cfg = dict(
        map=ws,
        n_pursuers=n_p,
        n_evaders=n_e,
        dt=draw(st.floats(0.02, 0.5, allow_nan=False)),
        capture_radius=draw(st.floats(0.05, r_max, allow_nan=False)),
        min_start_distance=draw(st.sampled_from([0.0, 0.0, short / 4])),
        terminate_on_capture=draw(st.booleans()),
        distance_shaping=draw(st.sampled_from([0.0, 0.0, 0.5, 3.0])),
        reward_alive=draw(st.sampled_from([1.0, 0.0, 2.5])),
        capture_penalty=draw(st.sampled_from([10.0, 0.0, 1.0])),
        n_rays=draw(st.integers(0, 8)),
        ray_range=draw(st.floats(0.5, 10.0, allow_nan=False)),
        max_cycles=draw(st.integers(1, 40)),
    )
    if draw(st.booleans()):  # one speed per team
        cfg["pursuer_speed"], cfg["evader_speed"] = draw(speeds), draw(speeds)
    else:  # one per agent
        cfg["pursuer_speed"] = draw(st.lists(speeds, min_size=n_p, max_size=n_p))
        cfg["evader_speed"] = draw(st.lists(speeds, min_size=n_e, max_size=n_e))
    # every mode of partial observability (issue 20), the defaults most often
    cfg["visibility"] = draw(st.sampled_from(["full", "full", "line_of_sight"]))
    cfg["sensing_radius"] = draw(st.sampled_from([None, None, short / 3, 2 * short]))
    cfg["observe_last_seen"] = draw(st.booleans())
    return cfg


#: How random actions are drawn: the scale of each component (norms up to ~1e300).
ACTION_SCALES = [0.3, 1.0, 1.5, 10.0, 1e6, 1e300]


def draw_actions(rng: np.random.Generator, agents_: list[str], scale: float, mode: str):
    out = {}
    for a in agents_:
        u = rng.uniform(-scale, scale, 2)
        if mode == "axis":  # along an axis: slides along walls
            u[rng.integers(2)] = 0.0
        elif mode == "mixed" and rng.random() < 0.2:
            u = rng.choice([np.zeros(2), np.array([scale, -scale]), np.array([1e-300, 0.0])])
        if scale < 1e30 and rng.random() < 0.5:
            u = u.astype(np.float32)
        out[a] = u
    return out


def make_env(cfg: dict):
    return pursuit_evasion_v0.parallel_env(**cfg)


def reset_or_reject(env, seed: int):
    try:
        return env.reset(seed=seed)
    except ValueError as exc:  # no layout satisfies the start constraints on this map
        assert "could not place" in str(exc)
        assume(False)


# ------------------------------------------------------------------ the invariants


def segment_min_distance(p0, p1, e0, e1, n: int = 65) -> np.ndarray:
    """Smallest sampled distance between linearly moving pursuers and evaders, ``(n_p, n_e)``."""
    s = np.linspace(0.0, 1.0, n)[:, None, None, None]
    p = p0[None, :, None, :] + s * (p1 - p0)[None, :, None, :]
    e = e0[None, None, :, :] + s * (e1 - e0)[None, None, :, :]
    return np.linalg.norm(e - p, axis=-1).min(axis=0)


def check_observations(env, obs: dict) -> None:
    space = env.observation_space(env.possible_agents[0])
    for a, o in obs.items():
        assert o.dtype == np.float32, a
        assert np.isfinite(o).all(), (a, o)
        assert space.contains(o), (a, o)
    s = env.state()
    assert np.isfinite(s).all() and env.state_space.contains(s), s
    check_visibility(env, obs)


def check_visibility(env, obs: dict) -> None:
    """Who is seen (issue 20): symmetric; a present flag is 1 exactly for the active others
    seen now, whose slot is otherwise zeros; nobody is seen beyond the sensing radius or
    through a stretch of clutter longer than a quarter cell (the dense reference); with
    memory, an agent seen now has age 0 and one never seen reads 0, 0, 1."""
    sim, cfg, ws = env.sim, env.config, env.workspace
    n = len(env.possible_agents)
    lay = ObservationLayout(n, cfg.n_rays, cfg.observe_field, cfg.observe_last_seen)
    view = env.view()
    vis = sim.batch_visible[0]
    assert np.array_equal(vis, vis.T)
    for a, o in obs.items():
        i = env.possible_agents.index(a)
        sees = view.sees(a)
        for j in range(n):
            slot = o[lay.slot(j)]
            assert slot[SLOT_PRESENT] == float(sees[j]), (a, j)
            if not sees[j]:
                assert not slot.any(), (a, j, slot)
                continue
            d = float(np.hypot(*(sim.positions[j] - sim.positions[i])))
            assert cfg.sensing_radius is None or d <= cfg.sensing_radius
            if cfg.visibility == "line_of_sight":
                run = reference.blocked_run(ws, sim.positions[i], sim.positions[j])
                assert run <= 0.25 * ws.cell_size + 2 * ws.cell_size / 64, (a, j, run)
            if cfg.observe_last_seen:
                assert o[lay.memory_of(j)][2] == 0.0
        if cfg.observe_last_seen:
            for j in range(n):
                if j != i and sim.active[j] and sim.batch_seen_step[0, i, j] < 0:
                    assert o[lay.memory_of(j)].tolist() == [0.0, 0.0, 1.0]


def check_infos(env, infos: dict, before: dict | None = None) -> None:
    """The infos after a reset, or after a step from the state ``before``."""
    sim = env.sim
    n_p = sim.n_pursuers
    newly = np.zeros(sim.n_evaders, bool) if before is None else sim.captured & ~before["captured"]
    for a, info in infos.items():
        i = env.possible_agents.index(a)
        assert np.isfinite(info["position"]).all()
        assert np.array_equal(info["position"], sim.positions[i])
        d = info["distance_to_nearest_opponent"]
        assert not math.isnan(d) and d >= 0.0
        rows = slice(n_p, None) if i < n_p else slice(0, n_p)
        has_opponent = bool(sim.active[rows].any())
        if i >= n_p and newly[i - n_p]:  # captured in this step: the capture's distance
            assert d <= env.config.capture_radius * (1 + 1e-9) and info["no_path"] is False
        elif i < n_p and newly.any() and not has_opponent:  # the capture ended the episode
            assert math.isfinite(d), (a, d)
        else:
            assert math.isfinite(d) == has_opponent, (a, d)
        if i >= sim.n_pursuers:
            assert info["captured"] is bool(sim.captured[i - sim.n_pursuers])


def check_step(env, before: dict, live: list[str], out) -> None:
    """All invariants of one parallel ``step``; ``before`` is the sim state before it."""
    obs, rew, term, trunc, infos = out
    sim, cfg, ws = env.sim, env.config, env.workspace
    n_p = sim.n_pursuers
    old, new = before["positions"], sim.positions
    # -- motion: free, bounded by top speed, inactive agents still
    assert ws.is_free(new).all(), new
    moved = np.linalg.norm(new - old, axis=1)
    assert np.all(moved <= cfg.dt * sim.speeds * (1 + 1e-9) + 1e-12), (moved, sim.speeds)
    assert np.array_equal(new[~before["active"]], old[~before["active"]])
    assert np.isfinite(sim.velocities).all()
    # -- dictionaries: keyed by the agents live before the step
    assert set(obs) == set(rew) == set(term) == set(trunc) == set(infos) == set(live)
    check_observations(env, obs)
    check_infos(env, infos, before)
    # -- rewards: finite and zero-sum
    r = np.array(list(rew.values()))
    assert np.isfinite(r).all(), rew
    assert abs(r.sum()) <= 1e-9 * max(1.0, np.abs(r).sum()), rew
    # -- captures against distances
    act_p, act_e = before["active"][:n_p], before["active"][n_p:]
    pair_on = act_p[:, None] & act_e[None, :]
    newly = sim.captured & ~before["captured"]
    closest = closest_approach(old[:n_p], new[:n_p], old[n_p:], new[n_p:])
    sampled = segment_min_distance(old[:n_p], new[:n_p], old[n_p:], new[n_p:])
    end = np.linalg.norm(new[None, n_p:] - new[:n_p, None], axis=-1)
    rc = cfg.capture_radius
    for j in range(sim.n_evaders):
        on = pair_on[:, j]
        if newly[j]:
            assert on.any() and (closest[on, j] <= rc).any(), (j, closest[:, j], rc)
            assert (sampled[on, j] <= rc + np.linalg.norm(new - old, axis=1).max()).any()
            assert sim.capture_times[j] == pytest.approx(sim.step_count * cfg.dt)
        elif not before["captured"][j] and act_e[j]:
            assert not (sampled[on, j] < rc * (1 - 1e-9)).any(), (j, sampled[:, j], rc)
            assert not (end[on, j] < rc * (1 - 1e-9)).any(), (j, end[:, j], rc)
    assert np.array_equal(sim.captured, before["captured"] | newly)  # captures are permanent
    # -- episode end
    if cfg.terminate_on_capture:
        for j in np.flatnonzero(newly):
            assert term[env.possible_agents[n_p + j]] is True
    assert all(t == (sim.step_count >= cfg.max_cycles) for t in trunc.values())
    assert set(env.agents) <= set(live)


def snapshot(env) -> dict:
    sim = env.sim
    return {
        "positions": sim.positions.copy(),
        "active": sim.active.copy(),
        "captured": sim.captured.copy(),
    }


def play(env, seed: int, choose_actions) -> int:
    """Reset with ``seed`` and step to the end, checking every invariant; returns the steps."""
    obs, infos = reset_or_reject(env, seed)
    sim, ws = env.sim, env.workspace
    assert ws.is_free(sim.positions).all()
    # random starts: one free component (the largest), evaders min_start_distance away
    assert (ws.component_of(sim.positions) == sim.main_component).all()
    assert sim.distances().min() >= env.config.min_start_distance
    assert set(obs) == set(infos) == set(env.possible_agents)
    check_observations(env, obs)
    check_infos(env, infos)
    steps = 0
    while env.agents:
        live = list(env.agents)
        before = snapshot(env)
        out = env.step(choose_actions(obs, live))
        check_step(env, before, live, out)
        obs = out[0]
        steps += 1
    assert steps <= env.config.max_cycles
    event(f"captures: {int(env.sim.captured.sum())}")
    event(f"map: {env.workspace.name}")
    return steps


# ------------------------------------------------------------------ env properties


@reliable(150)
@given(
    cfg=env_configs(),
    seed=st.integers(0, 2**31 - 1),
    action_seed=st.integers(0, 2**32 - 1),
    scale=st.sampled_from(ACTION_SCALES),
    mode=st.sampled_from(["uniform", "axis", "mixed"]),
)
def test_random_play_keeps_every_invariant(cfg, seed, action_seed, scale, mode):
    env = make_env(cfg)
    rng = np.random.default_rng(action_seed)
    play(env, seed, lambda obs, live: draw_actions(rng, live, scale, mode))


@reliable(60)
@given(
    cfg=env_configs(),
    seed=st.integers(0, 2**31 - 1),
    action_seed=st.integers(0, 2**32 - 1),
)
def test_chasing_play_keeps_every_invariant_and_captures_agree(cfg, seed, action_seed):
    """Pursuers run at their nearest evader (captures happen), evaders wander."""
    cfg = dict(cfg, max_cycles=max(cfg["max_cycles"], 30))
    env = make_env(cfg)
    rng = np.random.default_rng(action_seed)

    def chase(obs, live):
        view = env.view()
        out = {}
        for a in live:
            u = rng.uniform(-1.0, 1.0, 2)
            if view.is_pursuer(a):
                opp = view.opponents(a)
                if len(opp):
                    me = view.positions[view.index(a)]
                    tgt = opp[np.argmin(np.linalg.norm(opp - me, axis=1))]
                    u = 0.2 * u + 3.0 * (tgt - me) / max(np.linalg.norm(tgt - me), 1e-12)
            out[a] = u
        return out

    play(env, seed, chase)


@reliable(60)
@given(
    cfg=env_configs(),
    seed=st.integers(0, 2**31 - 1),
    action_seed=st.integers(0, 2**32 - 1),
    shaping=st.sampled_from([0.0, 0.7, 5.0]),
)
def test_rewards_sum_to_zero_every_step(cfg, seed, action_seed, shaping):
    """Zero-sum with and without distance shaping (checked inside check_step), and the
    evaders' rewards are what the README says they are."""
    cfg = dict(cfg, distance_shaping=shaping)
    env = make_env(cfg)
    rng = np.random.default_rng(action_seed)
    reset_or_reject(env, seed)
    n_p = env.sim.n_pursuers
    d_before = None
    while env.agents:
        live = list(env.agents)
        before = snapshot(env)
        d_before = np.where(before["active"][:n_p, None], env.sim.distances(), np.inf).min(axis=0)
        out = env.step(draw_actions(rng, live, 1.5, "uniform"))
        check_step(env, before, live, out)
        rew = out[1]
        d_after = np.where(env.sim.active[:n_p, None], env.sim.distances(), np.inf).min(axis=0)
        newly = env.sim.captured & ~before["captured"]
        for j in range(env.sim.n_evaders):
            a = env.possible_agents[n_p + j]
            if a not in rew:
                continue
            alive = before["active"][n_p + j] and not before["captured"][j]
            want = cfg["reward_alive"] * cfg["dt"] * alive - cfg["capture_penalty"] * newly[j]
            if shaping and alive and np.isfinite(d_before[j]) and np.isfinite(d_after[j]):
                want += shaping * (d_after[j] - d_before[j])
            assert rew[a] == pytest.approx(want, abs=1e-9), (a, rew[a], want)


SCRIPTED_PURSUERS = [
    "WavePursuer",
    "HarmonicPursuer",
    "DiffusionPursuer",
    "ShortestPathPursuer",
    "WavePursuer:information=observed",
    "DiffusionPursuer:information=observed",
]
SCRIPTED_EVADERS = ["HarmonicEvader", "RandomEvader", "StraightFlee", "HarmonicEvader:information=observed"]  # fmt: skip


@reliable(25)
@given(
    cfg=env_configs(),
    seed=st.integers(0, 2**31 - 1),
    pursuer=st.sampled_from(SCRIPTED_PURSUERS),
    evader=st.sampled_from(SCRIPTED_EVADERS),
)
def test_scripted_policies_keep_every_invariant(cfg, seed, pursuer, evader):
    """The paper's planners on random maps: finite actions of norm <= 1, all invariants."""
    cfg = dict(cfg, max_cycles=min(cfg["max_cycles"], 25))
    env = make_env(cfg)
    obs, _ = reset_or_reject(env, seed)
    policies = {}
    for k, a in enumerate(env.possible_agents):
        policies[a] = agents.from_spec(pursuer if a.startswith("pursuer") else evader)
        policies[a].reset(env, a, rng=np.random.default_rng([seed, k]))

    def act(obs, live):
        out = {a: policies[a].act(obs[a]) for a in live}
        for a, u in out.items():
            assert u.shape == (2,) and np.isfinite(u).all(), (a, u)
            assert np.hypot(*u) <= 1.0 + 1e-6, (a, u)
        return out

    steps = 0
    while env.agents:
        live = list(env.agents)
        before = snapshot(env)
        out = env.step(act(obs, live))
        check_step(env, before, live, out)
        obs = out[0]
        steps += 1
    assert steps <= cfg["max_cycles"]


# ------------------------------------------------------------------ field properties


@st.composite
def field_setups(draw):
    ws = draw(maps)
    kind = draw(st.sampled_from(["wave", "diffusion", "harmonic"]))
    boundary = draw(st.sampled_from(["dirichlet", "neumann"]))
    radius = draw(st.floats(0.5, 2.0)) * ws.cell_size * draw(st.sampled_from([1.0, 1.0, 3.0]))
    kw: dict = dict(boundary=boundary, target_radius=radius)
    if kind == "wave":
        kw.update(
            wave_speed=draw(st.floats(0.5, 40.0)),
            damping=draw(st.sampled_from([0.0, 0.5, 2.0, 12.0, 50.0])),
            cfl=draw(st.floats(0.1, 1.0)),
        )
        cls = WaveField
    elif kind == "diffusion":
        kw.update(diffusivity=draw(st.floats(0.05, 20.0)), cfl=draw(st.floats(0.1, 1.0)))
        cls = DiffusionField
    else:
        if draw(st.booleans()):
            kw["screening_length"] = draw(st.floats(0.5, 8.0))
        cls = HarmonicField
    return ws, cls, kw


@reliable(80)
@given(
    setup=field_setups(),
    path_seed=st.integers(0, 2**32 - 1),
    dt=st.floats(0.02, 0.5),
    n_targets=st.integers(1, 3),
    target_speed=st.floats(0.0, 4.0),
    n_steps=st.integers(1, 25),
)
def test_fields_stay_finite_along_random_target_paths(
    setup, path_seed, dt, n_targets, target_speed, n_steps
):
    ws, cls, kw = setup
    rng = np.random.default_rng(path_seed)
    main = int(np.argmax(np.bincount(ws.components.ravel())[1:])) + 1
    targets = ws.random_free_points(rng, n_targets, component=main)
    start = ws.random_free_points(rng, 1)[0] if kw["boundary"] == "neumann" else None
    field = cls(ws, **kw).reset(targets, start=start)
    probes = ws.random_free_points(rng, 8)
    heading = rng.normal(size=(n_targets, 2))
    for _ in range(n_steps):
        heading += rng.normal(scale=0.5, size=heading.shape)
        unit = heading / np.maximum(np.linalg.norm(heading, axis=1, keepdims=True), 1e-12)
        targets = ws.clip_motion(targets, target_speed * dt * unit)
        field.step(dt, targets)
        u = field.u
        assert u.shape == ws.shape
        assert np.isfinite(u).all(), (cls.__name__, kw)
        assert (u[ws.occupancy] == 0.0).all()  # Gamma stays at V = C
        if cls is WaveField:
            assert np.abs(u).max() <= 100.0 * field.C, np.abs(u).max()
        else:  # maximum principle of the parabolic and elliptic fields
            assert u.min() >= -1e-9 and u.max() <= field.C * (1 + 1e-9), (u.min(), u.max())
        pts = np.vstack([probes, targets])
        sample = field.probe(pts)
        for name in ("value", "gradient", "time_derivative", "time_derivative_gradient"):
            assert np.isfinite(getattr(sample, name)).all(), name
        assert np.isfinite(field.potential).all()
        assert field.reachable(pts).dtype == bool


# =============================================================================
# Map pictures at every bit depth, and random starts that cannot be placed. A separate
# block: its helpers are its own.
# =============================================================================


@reliable(25)
@given(
    data=st.data(),
    ny=st.integers(3, 9),
    nx=st.integers(3, 9),
    threshold=st.floats(0.01, 1.0),
)
def test_pictures_read_alike_at_8_and_16_bits(data, ny, nx, threshold):
    """Random grey levels saved as 8-bit grey, 16-bit grey (level x 257), RGB and RGBA
    (random alpha) give one map: the cells whose level / 255 is below the threshold."""
    import tempfile
    from pathlib import Path

    from PIL import Image

    levels = np.array(
        data.draw(st.lists(st.integers(0, 255), min_size=ny * nx, max_size=ny * nx)),
        dtype=np.uint8,
    ).reshape(ny, nx)
    alpha = np.array(
        data.draw(st.lists(st.integers(0, 255), min_size=ny * nx, max_size=ny * nx)),
        dtype=np.uint8,
    ).reshape(ny, nx)
    assume((levels[1:-1, 1:-1] / 255.0 >= threshold).any())  # a free cell inside the wall
    expected = Workspace.from_array(levels[::-1] / 255.0 < threshold).occupancy
    rgb = np.repeat(levels[:, :, None], 3, axis=2)
    pictures = {
        "L": Image.fromarray(levels),
        "I;16": Image.fromarray(levels.astype(np.uint16) * 257),
        "RGB": Image.fromarray(rgb),
        "RGBA": Image.fromarray(np.dstack([rgb, alpha])),
    }
    with tempfile.TemporaryDirectory() as tmp:
        for kind, im in pictures.items():
            path = Path(tmp) / f"{kind.replace(';', '')}.png"
            im.save(path)
            got = Workspace.from_image(str(path), threshold=threshold).occupancy
            np.testing.assert_array_equal(got, expected, err_msg=kind)


def _starts_by_draws(sim, rng, fixed):
    """The start draws without any early check: one agent at a time, 10,000 draws at most.

    Returns the positions, or None when the draws run out.
    """
    ws, ids, n_p = sim.workspace, sim.agent_ids, sim.n_pursuers
    cfg = sim.config
    n = len(ids)
    pos = np.full((n, 2), np.nan)
    for k, xy in fixed.items():
        pos[ids.index(k)] = xy
    tries = 0
    for i, aid in enumerate(ids):
        if aid in fixed:
            continue
        opp = slice(n_p, n) if i < n_p else slice(0, n_p)
        mates = slice(0, n_p) if i < n_p else slice(n_p, n)
        while True:
            tries += 1
            if tries > 10_000:
                return None
            p = ws.random_free_points(rng, 1, component=sim.main_component)[0]
            d_opp = np.linalg.norm(pos[opp] - p, axis=1)
            d_mate = np.linalg.norm(pos[mates] - p, axis=1)
            if (
                not (d_opp < cfg.min_start_distance).any()
                and not (d_mate < 2 * cfg.capture_radius).any()
            ):
                pos[i] = p
                break
    return pos


@reliable(30)
@given(
    map_seed=st.integers(0, 2**16),
    shape=st.tuples(st.integers(4, 16), st.integers(4, 16)),
    density=st.floats(0.0, 0.5),
    n_pursuers=st.integers(1, 3),
    n_evaders=st.integers(1, 2),
    min_start_distance=st.floats(0.0, 10.0),
    capture_radius=st.floats(0.1, 1.5),
    fix_first=st.booleans(),
    seed=st.integers(0, 2**16),
)
def test_start_checks_never_change_a_layout_the_draws_find(
    map_seed,
    shape,
    density,
    n_pursuers,
    n_evaders,
    min_start_distance,
    capture_radius,
    fix_first,
    seed,
):
    """The early refusals of impossible starts are exact in effect: where the plain draws
    find a layout, sample_starts returns it bit for bit and leaves the generator in the
    same state; where it refuses (at once or after the draws), the plain draws fail too."""
    from pursuit_env.config import EnvConfig
    from pursuit_env.sim import PursuitSim

    blocked = np.random.default_rng(map_seed).random(shape) < density
    try:
        ws = Workspace.from_array(blocked, cell_size=0.5)
    except ValueError:
        assume(False)  # no free cell
    cfg = EnvConfig(
        map=ws,
        n_pursuers=n_pursuers,
        n_evaders=n_evaders,
        min_start_distance=min_start_distance,
        capture_radius=capture_radius,
    )
    sim = PursuitSim(cfg, ws)
    fixed = {}
    if fix_first:
        fixed["pursuer_0"] = tuple(ws.random_free_points(np.random.default_rng(seed + 1), 1)[0])
    ref_rng, rng = np.random.default_rng(seed), np.random.default_rng(seed)
    ref = _starts_by_draws(sim, ref_rng, fixed)
    try:
        got = sim.sample_starts(rng, fixed)
    except ValueError as exc:
        event("refused at once" if "10,000" not in str(exc) else "refused after the draws")
        assert ref is None, str(exc)
        return
    event("placed")
    assert ref is not None
    np.testing.assert_array_equal(got, ref)
    assert rng.bit_generator.state == ref_rng.bit_generator.state
