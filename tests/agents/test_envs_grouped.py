"""agents.envs.grouped.GroupedPursuitEnv: each group is the batched env on its own layout and
opponents (bit for bit the SingleAgentEnvs of that layout), layouts rotate through the pool,
and bad settings are refused by name."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

from agents.envs import GroupedPursuitEnv, SingleAgentEnv  # noqa: E402

SMALL = dict(map="cluttered", map_options={"size": 48}, max_cycles=40)


def test_each_group_is_single_envs_on_its_layout():
    """Group g plays its layout and opponents; copy j of it equals a SingleAgentEnv on that
    layout seeded like env g * copies + j, through episode ends."""
    opps = ["WavePursuer", "HarmonicPursuer"]
    env = GroupedPursuitEnv(2, 3, opponents=opps, map_seeds=[5, 6, 7], layout_seed=1, **SMALL)
    layouts = list(env.group_map_seeds)
    assert len(set(layouts)) == 2 and set(layouts) <= {5, 6, 7}
    refs = []
    for g in range(2):
        cfg = dict(SMALL, map_options={"size": 48, "seed": layouts[g]})
        refs += [lambda g=g, cfg=cfg: SingleAgentEnv(opponents=opps[g], **cfg) for _ in range(3)]
    ref = DummyVecEnv(refs)
    ref.seed(11)
    env.seed(11)
    np.testing.assert_array_equal(ref.reset(), env.reset())
    rng = np.random.default_rng(0)
    ended = 0
    for t in range(90):
        act = rng.uniform(-1, 1, size=(6, 2)).astype(np.float32)
        o1, r1, d1, i1 = ref.step(act)
        o2, r2, d2, i2 = env.step(act)
        np.testing.assert_array_equal(o1, o2, err_msg=f"observations at step {t}")
        np.testing.assert_array_equal(r1, r2, err_msg=f"rewards at step {t}")
        np.testing.assert_array_equal(d1, d2, err_msg=f"dones at step {t}")
        for e, (x, y) in enumerate(zip(i1, i2, strict=True)):
            assert y["map_seed"] == layouts[e // 3]
            assert x["captured"] == y["captured"]
        ended += int(d1.sum())
    assert ended >= 6  # every copy ended an episode (40-step limit) and went on


def test_rotation_visits_the_pool_and_truncates_the_moved_group():
    env = GroupedPursuitEnv(
        2, 2, opponents="WavePursuer", map_seeds=[1, 2, 3, 4], rotate_every=5, **SMALL
    )
    env.seed(0)
    env.reset()
    seen = set(env.group_map_seeds)
    moved = []
    for t in range(1, 21):
        before = list(env.group_map_seeds)
        obs, _, dones, infos = env.step(np.zeros((4, 2), dtype=np.float32))
        if t % 5 == 0:
            g = [i for i in range(2) if env.group_map_seeds[i] != before[i]]
            assert len(g) == 1, (
                f"one group moves every 5 steps, step {t}: {before} -> {env.group_map_seeds}"
            )
            moved.append(g[0])
            for e in (2 * g[0], 2 * g[0] + 1):
                assert dones[e] and infos[e]["TimeLimit.truncated"]
                assert infos[e]["terminal_observation"].shape == obs[e].shape
            assert not dones[[e for e in range(4) if e // 2 != g[0]]].any()
        else:
            assert env.group_map_seeds == before
        seen |= set(env.group_map_seeds)
    assert moved == [0, 1, 0, 1]
    assert seen == {1, 2, 3, 4}


def test_same_seeds_same_run():
    def run():
        env = GroupedPursuitEnv(
            2, 2, opponents="WavePursuer", map_seeds=[1, 2, 3], rotate_every=4, layout_seed=3,
            **SMALL,
        )  # fmt: skip
        env.seed(5)
        out = [env.reset()]
        rng = np.random.default_rng(1)
        for _ in range(12):
            out.append(env.step(rng.uniform(-1, 1, (4, 2)).astype(np.float32))[0])
        return np.stack(out), list(env.group_map_seeds)

    (a, la), (b, lb) = run(), run()
    np.testing.assert_array_equal(a, b)
    assert la == lb


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(groups=0), "groups"),
        (dict(copies=0), "copies"),
        (dict(rotate_every=3), "needs map_seeds"),
        (dict(rotate_every=-1, map_seeds=[1]), "rotate_every"),
        (dict(opponents=[]), "opponents must not be an empty list"),
        (dict(opponents=["WavePursuer"] * 2, opponent_kwargs=[{}] * 3), "opponent_kwargs"),
        (dict(map_seeds=[1], map="open"), "map_seeds"),
        (dict(map_seeds=[-1]), "map_seeds"),
    ],
)
def test_bad_settings_are_named(kwargs, match):
    kw = dict(groups=1, copies=1, map="cluttered", map_options={"size": 48}) | kwargs
    with pytest.raises(ValueError, match=match):
        GroupedPursuitEnv(**kw)
