"""pursuit_env.batch.BatchedCopies (policy-free): copy e seeded s is parallel_env seeded s."""

from __future__ import annotations

import numpy as np
import pytest

from pursuit_env import pursuit_evasion_v0
from pursuit_env.batch import BatchedCopies
from pursuit_env.step import check_actions

CFG = dict(map="open", n_pursuers=2, n_evaders=2, max_cycles=60, pursuer_speed=1.5)


@pytest.mark.parametrize("observe_field", [False, True], ids=["rays", "field"])
def test_each_copy_equals_the_parallel_env_with_the_same_actions(observe_field):
    B, seeds = 3, (4, 5, 6)
    cfg = dict(CFG, observe_field=observe_field)
    core = BatchedCopies(B, **cfg)
    envs = [pursuit_evasion_v0.parallel_env(**cfg) for _ in range(B)]
    assert core.observation_space == envs[0].observation_space("pursuer_0")
    obs = [env.reset(seed=s)[0] for env, s in zip(envs, seeds, strict=True)]
    for e, s in enumerate(seeds):
        core.reset_copy(e, s)
    batch_obs = core.observe()
    ids = core.possible_agents
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(80):
        u = rng.uniform(-1.2, 1.2, (B, len(ids), 2))
        live = core.live()
        for e, env in enumerate(envs):
            if env.agents:
                assert [ids[i] for i in np.flatnonzero(live[e])] == env.agents
                for a in env.agents:
                    np.testing.assert_array_equal(obs[e][a], batch_obs[e, ids.index(a)])
        run = np.array([bool(env.agents) for env in envs])
        rewards, terminated, truncated, after = core.step(u.copy(), run)
        infos = core.infos(after=after)
        batch_obs = core.observe()
        for e, env in enumerate(envs):
            if not run[e]:
                assert not rewards[e].any() and not terminated[e].any() and not truncated[e]
                continue
            out = env.step({a: u[e, ids.index(a)] for a in env.agents})
            obs[e] = out[0]
            for a in out[0]:
                i = ids.index(a)
                assert out[1][a] == rewards[e, i]
                assert out[2][a] == terminated[e, i] and out[3][a] == truncated[e]
                for key, value in out[4][a].items():
                    np.testing.assert_array_equal(value, infos[e][i][key])
            ended += not env.agents
    assert ended >= 1  # a copy finished and stood still while the others ran
    if observe_field:  # the features were compared, and they are not all zero
        assert np.abs(batch_obs[..., -3:-1]).max() > 0.5


def test_refusals():
    with pytest.raises(ValueError, match="num_envs"):
        BatchedCopies(0)
    with pytest.raises(ValueError, match="render"):
        BatchedCopies(2, render_mode="rgb_array")
    with pytest.raises(ValueError, match="map_seeds"):
        BatchedCopies(2, map="cluttered", map_seeds=[1, 2])
    with pytest.raises(TypeError, match="mapp"):
        BatchedCopies(2, mapp="open")


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.zeros((3, 2)), r"shape \(2, 2\), got \(3, 2\)"),
        (np.array([[True, False]] * 2), "real number array, got dtype bool"),
        (np.array([[0.0, np.nan], [0.0, 0.0]]), r"finite, got \[0.0, nan\] in row 0"),
        ([[0, 1], [2]], "not an array"),
    ],
)
def test_check_actions_names_what_is_wrong(bad, match):
    with pytest.raises(ValueError, match=match):
        check_actions("actions", bad, (2, 2))
    assert check_actions("a", [[1, 2], [3, 4]], (2, 2)).dtype == np.float64


@pytest.mark.parametrize(
    "kw",
    [dict(), dict(boundary="neumann", screening_length=4.0), dict(screening_length=2.0)],
    ids=["dirichlet", "reflecting", "screened"],
)
def test_harmonic_copies_equal_the_field_solved_copy_by_copy(kw):
    from pursuit_env.batch import harmonic_copies
    from pursuit_env.fields import HarmonicField
    from pursuit_env.maps import make_map

    ws = make_map("cluttered")
    rng = np.random.default_rng(3)
    sinks = np.array([1, 3, 2, 1, 1])
    reads = np.array([1, 2, 14, 1, 3])  # 14 points = 280 cells: the field's own path
    centres = ws.random_free_points(rng, int(sinks.sum()))
    points = ws.random_free_points(rng, int(reads.sum()))
    points[0] = centres[0] + 0.2  # on the rim of a sink: the steepest part
    value, gradient = harmonic_copies(
        HarmonicField(ws, target_radius=0.5, **kw), centres, sinks, points, reads
    )
    ref = HarmonicField(ws, target_radius=0.5, **kw)
    c, p = np.cumsum(np.r_[0, sinks]), np.cumsum(np.r_[0, reads])
    for k in range(sinks.size):
        ref.reset(centres[c[k] : c[k + 1]])
        np.testing.assert_array_equal(value[p[k] : p[k + 1]], ref.value(points[p[k] : p[k + 1]]))
        np.testing.assert_array_equal(
            gradient[p[k] : p[k + 1]], ref.gradient(points[p[k] : p[k + 1]])
        )
    assert np.abs(gradient).max() > 0.1 and (value < 1).all()
    pinned = HarmonicField(ws, boundary="neumann").reset(centres[:1], start=points[1])
    with pytest.raises(ValueError, match="pinned start"):
        harmonic_copies(pinned, centres[:1], sinks[:1], points[:1], reads[:1])
