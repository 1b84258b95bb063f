"""The compiled fast paths of the step equal the numpy expressions they replace, bit for bit."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from agents.controllers import NORM_GUARD, normalise
from pursuit_env import pursuit_evasion_v0, reference
from pursuit_env.config import EnvConfig
from pursuit_env.fields import HarmonicField
from pursuit_env.fields.harmonic import rim_of_disc
from pursuit_env.fields.operators import disc_weights
from pursuit_env.maps import make_map
from pursuit_env.motion import finish_action, finish_actions, min_hypot
from pursuit_env.observations import batch_observations
from pursuit_env.regions import agent_summaries, batch_reachable, free_space
from pursuit_env.rewards import step_rewards

# The C library's hypot (the compiled kernels', np.hypot's) is not CPython's math.hypot,
# which the kernels call when numba's JIT is off: their bit-for-bit checks need the JIT.
jit_only = pytest.mark.skipif(
    numba.config.DISABLE_JIT, reason="bit-for-bit against np.hypot needs the compiled kernels"
)


def _numpy_normalise(g: np.ndarray) -> np.ndarray:
    n = np.hypot(g[..., 0], g[..., 1])[..., None]
    return np.divide(g, n, out=np.zeros_like(g), where=n > NORM_GUARD)


@jit_only
def test_normalise_equals_the_numpy_formula_bit_for_bit():
    rng = np.random.default_rng(0)
    g = rng.standard_normal((20_000, 2)) * np.exp(rng.uniform(-700, 700, (20_000, 2)))
    g[:5] = [[0.0, 0.0], [np.nan, 1.0], [np.inf, 1.0], [np.inf, np.inf], [1e-310, 0.0]]
    with np.errstate(invalid="ignore"):
        want = _numpy_normalise(g)
    np.testing.assert_array_equal(normalise(g), want)
    assert normalise(g[7]).tobytes() == want[7].tobytes()
    assert normalise(g.reshape(4, -1, 2)).tobytes() == want.tobytes()


@jit_only
def test_finish_action_equals_the_numpy_formula_bit_for_bit():
    """The policies' last step: np.hypot, a / n above 1, then astype(float32)."""
    rng = np.random.default_rng(1)
    a = rng.standard_normal((20_000, 2)) * np.exp(rng.uniform(-30, 30, (20_000, 2)))
    a[:6] = [[0.0, 0.0], [0.6, 0.8], [1.0, 1e-17], [-1.0, 0.0], [1e308, 1e308], [3e-39, 0.0]]
    rim = a[6:1000]
    a[6:1000] = rim / np.hypot(rim[:, :1], rim[:, 1:])  # on the rim: |a| rounds either side of 1
    out = np.empty(2, dtype=np.float32)
    for row in a:
        n = float(np.hypot(*row.tolist()))
        want = (row / n if n > 1.0 else row).astype(np.float32)
        assert finish_action(row, out)
        assert out.tobytes() == want.tobytes()
    for bad in ([np.nan, 0.0], [np.inf, 1.0], [1.0, -np.inf], [np.inf, np.nan]):
        assert not finish_action(np.array(bad), out)


@pytest.mark.parametrize("n_e", [1, 2, 3, 6, 7, 8, 9, 15, 16, 17, 63, 64])
@pytest.mark.parametrize("shaping", [0.0, 0.5, 2.0])
def test_step_rewards_kernel_equals_numpy(n_e, shaping):
    """Every team size the config allows (1-64 evaders: numpy's sum changes its order at
    8), against the numpy formula of pursuit_env.reference."""
    cfg = EnvConfig.from_kwargs(
        n_pursuers=3, n_evaders=n_e, distance_shaping=shaping, reward_alive=0.7
    )
    rng = np.random.default_rng(n_e)
    B = 200
    unc = rng.random((B, n_e)) < 0.7
    newly = rng.random((B, n_e)) < 0.3
    d0 = rng.uniform(0, 50, (B, n_e))
    d1 = rng.uniform(0, 50, (B, n_e))
    d0[rng.random((B, n_e)) < 0.1] = np.inf
    d1[rng.random((B, n_e)) < 0.1] = np.inf
    with np.errstate(invalid="ignore"):  # inf - inf, masked out
        fast = step_rewards(cfg, unc, newly, d0, d1)
        slow = reference.step_rewards(cfg, unc, newly, d0, d1)
        one = step_rewards(cfg, unc[3], newly[3], d0[3], d1[3])  # (n_e,) inputs
        leading = step_rewards(cfg, unc.reshape(2, 100, n_e), newly.reshape(2, 100, n_e),
                               d0.reshape(2, 100, n_e), d1.reshape(2, 100, n_e))  # fmt: skip
    assert fast.tobytes() == slow.tobytes()
    assert one.tobytes() == slow[3].tobytes()
    assert leading.tobytes() == slow.reshape(2, 100, -1).tobytes()


def test_reachable_equals_the_component_formula():
    ws = make_map("cluttered", seed=0)
    rng = np.random.default_rng(1)
    f = HarmonicField(ws, target_radius=1.0).reset(ws.random_free_points(rng, 2))
    pts = rng.uniform(-2, ws.width + 2, (3000, 2))
    pts[:3] = [[np.nan, 3.0], [np.inf, 5.0], f.targets[0]]
    np.testing.assert_array_equal(f.reachable(pts), reference.reachable(ws, pts, f.targets))
    assert f.reachable(pts.reshape(3, 1000, 2)).shape == (3, 1000)


def test_check_points_fast_path_keeps_the_errors():
    ws = make_map("cluttered", seed=0)
    free = ws.random_free_points(np.random.default_rng(0), 50)
    assert ws.check_points("p", free) is not None
    wall = [0.5 * ws.cell_size, 3.0]
    for bad, where in (([np.nan, 3.0], "not finite"), ([-1.0, 3.0], "outside"), (wall, "inside")):
        pts = np.concatenate([free, [bad]])
        with pytest.raises(ValueError, match=f"p .* is {where}"):
            ws.check_points("p", pts)


def test_min_hypot_equals_numpy():
    rng = np.random.default_rng(3)
    for k in (1, 2, 5):
        pts = rng.standard_normal((k, 2)) * np.exp(rng.uniform(-30, 30, (k, 2)))
        p = rng.standard_normal(2)
        assert min_hypot(pts, p) == np.hypot(*(pts - p).T).min()


@pytest.mark.parametrize("observe_field", [False, True])
def test_float32_observations_are_the_float64_ones_rounded(observe_field):
    env = pursuit_evasion_v0.parallel_env(n_pursuers=2, n_evaders=2, observe_field=observe_field)
    obs, _ = env.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(20):
        if not env.agents:
            break
        obs, *_ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
        wide = batch_observations(env.sim, env._rays, env._v_ref, env._horizon)
        narrow = batch_observations(env.sim, env._rays, env._v_ref, env._horizon, dtype=np.float32)
        assert narrow.tobytes() == wide.astype(np.float32).tobytes()
        n_base = wide.shape[-1]
        for i, a in enumerate(env.possible_agents):
            if a in obs:
                assert obs[a][:n_base].tobytes() == narrow[0, i].tobytes()


def test_rim_of_disc_keeps_exactly_the_cells_with_a_non_full_neighbour():
    ws = make_map("cluttered", seed=0)
    rng = np.random.default_rng(5)
    nx = ws.shape[1]
    for _ in range(20):
        centres = ws.random_free_points(rng, int(rng.integers(1, 4)))
        flat, w = disc_weights(ws, centres, float(rng.uniform(0.5, 3.0)), ws.free)
        full = set(flat[w >= 1.0].tolist())
        core = [
            w[k] >= 1.0 and all(c + d in full for d in (1, -1, nx, -nx))
            for k, c in enumerate(flat.tolist())
        ]
        keep = ~np.array(core, dtype=bool)
        rim, rim_w = rim_of_disc(flat, w, nx)
        np.testing.assert_array_equal(rim, flat[keep])
        assert rim_w.tobytes() == w[keep].tobytes()


def test_finish_actions_equal_the_batched_numpy_formula_bit_for_bit():
    """The batched pursuers' last step, as the per-copy numpy code it replaced."""
    rng = np.random.default_rng(2)
    a = rng.standard_normal((5_000, 2)) * np.exp(rng.uniform(-30, 30, (5_000, 2)))
    a[:3] = [[0.0, 0.0], [0.6, 0.8], [1e308, 1e308]]
    n = np.hypot(a[:, 0], a[:, 1])
    want = np.divide(a, n[:, None], out=a.copy(), where=(n > 1.0)[:, None]).astype(np.float32)
    out = np.empty_like(want)
    assert finish_actions(a, out)
    assert out.tobytes() == want.tobytes()
    a[4000] = [np.nan, 0.0]
    assert not finish_actions(a, out)


def test_batch_reachable_equals_the_component_formula():
    ws = make_map("rooms", cell_size=0.5)
    rng = np.random.default_rng(3)
    counts = np.array([1, 0, 2, 3, 1], dtype=np.int64)
    targets = rng.uniform(0, [ws.width, ws.height], (int(counts.sum()), 2))
    pos = rng.uniform(0, [ws.width, ws.height], (counts.size, 2))
    pos[4] = targets[-1]
    out = np.empty(counts.size, dtype=bool)
    batch_reachable(pos, targets, counts, free_space(ws), out)
    parts = np.split(targets, np.cumsum(counts)[:-1])
    want = [reference.reachable(ws, pos[e : e + 1], parts[e])[0] for e in range(counts.size)]
    np.testing.assert_array_equal(out, want)
    assert not out[1]  # no targets, nothing to reach


def test_step_rewards_read_flags_as_bool():
    cfg = EnvConfig(n_pursuers=1, n_evaders=2, distance_shaping=1.0)
    before = np.array([[2, 0]])
    caught = np.zeros((1, 2), dtype=int)
    d0, d1 = np.array([[3.0, 2.0]]), np.array([[2.0, 1.0]])
    got = step_rewards(cfg, before, caught, d0, d1)
    assert got.tobytes() == step_rewards(cfg, before != 0, caught != 0, d0, d1).tobytes()
    np.testing.assert_array_equal(got[0, 1:], [cfg.dt - 1.0, 0.0])


def test_agent_summaries_equal_the_numpy_formula():
    """Nearest active opponent and no_path per agent, against pursuit_env.reference."""
    ws = make_map("rooms", cell_size=0.5)
    rng = np.random.default_rng(4)
    B, n_p, N = 30, 2, 5
    pos = rng.uniform(-1, [ws.width + 1, ws.height + 1], (B, N, 2))
    pos[0, 0] = [-0.5, 3.0]  # outside the map: no component, so no path
    active = rng.random((B, N)) < 0.8
    nearest, no_path = np.empty((B, N)), np.empty((B, N), dtype=bool)
    agent_summaries(pos, active, n_p, free_space(ws), nearest, no_path)
    want_nearest, want_no_path = reference.summaries(ws, pos, active, n_p)
    assert nearest.tobytes() == want_nearest.tobytes()
    np.testing.assert_array_equal(no_path, want_no_path)
    assert no_path.any() and not no_path.all()
