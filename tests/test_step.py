"""The infos of a capture step (pursuit_env.step.with_captures): the captured evader and its
captor get the capture's distance and ``no_path`` False, not the inf / True of "no opponent
left"; rewards and trajectories are those of the unpatched step."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pursuit_env import pursuit_evasion_v0
from pursuit_env.batch import BatchedCopies
from pursuit_env.maps import make_map
from pursuit_env.sim import closest_approach


def play_to_capture(**kw):
    """Step pursuers at the nearest evader (evaders still) until the first capture; return
    the env, the positions before that step, and its outputs."""
    cfg = dict(map=make_map("open"), min_start_distance=0.0, max_cycles=200) | kw
    env = pursuit_evasion_v0.parallel_env(**cfg)
    env.reset(seed=0)
    for _ in range(200):
        view = env.unwrapped.view()
        before = view.positions.copy()
        actions = {}
        for a in env.agents:
            actions[a] = np.zeros(2)
            if view.is_pursuer(a):
                me = view.positions[view.index(a)]
                opp = view.opponents(a)
                tgt = opp[np.argmin(np.linalg.norm(opp - me, axis=1))]
                actions[a] = (tgt - me) / np.linalg.norm(tgt - me)
        out = env.step(actions)
        if any(info["captured"] for a, info in out[4].items() if a.startswith("evader")):
            return env, before, out
    raise AssertionError("no capture in 200 steps")


def test_1v1_capture_step_gives_both_the_capture_distance_and_a_path():
    env, before, (_, rewards, terms, _, infos) = play_to_capture(
        starts={"pursuer_0": (3.0, 5.0), "evader_0": (6.0, 5.0)}
    )
    assert terms["evader_0"] and infos["evader_0"]["captured"]
    d_e = infos["evader_0"]["distance_to_nearest_opponent"]
    d_p = infos["pursuer_0"]["distance_to_nearest_opponent"]
    assert math.isfinite(d_e) and d_e == d_p
    assert d_e <= env.unwrapped.config.capture_radius
    assert infos["evader_0"]["no_path"] is False and infos["pursuer_0"]["no_path"] is False
    # the closest approach of the two segments of the step (both move linearly)
    pos = env.unwrapped.sim.positions
    assert d_e == pytest.approx(
        float(closest_approach(before[:1], pos[:1], before[1:], pos[1:])[0, 0])
    )


def test_the_captor_is_the_pursuer_that_came_closest_and_the_others_see_the_capture():
    # pursuer_0 is next to the evader; pursuer_1 far away, in the same free space
    env, before, (_, _, _, _, infos) = play_to_capture(
        n_pursuers=2,
        starts={"pursuer_0": (3.0, 5.0), "pursuer_1": (15.0, 15.0), "evader_0": (4.0, 5.0)},
    )
    d_e = infos["evader_0"]["distance_to_nearest_opponent"]
    assert infos["pursuer_0"]["distance_to_nearest_opponent"] == d_e
    assert infos["pursuer_0"]["no_path"] is False and infos["evader_0"]["no_path"] is False
    # the episode is over for pursuer_1 too: its closest approach to the captured evader,
    # and a path to it (one free component), not inf and True
    pos = env.unwrapped.sim.positions
    far = float(closest_approach(before[1:2], pos[1:2], before[2:], pos[2:])[0, 0])
    assert infos["pursuer_1"]["distance_to_nearest_opponent"] == pytest.approx(far)
    assert far > d_e and infos["pursuer_1"]["no_path"] is False


def test_a_pursuer_walled_off_from_the_capture_keeps_no_path():
    from pursuit_env import Workspace

    rows = [
        "####################",
        "#........#.........#",
        "#........#.........#",
        "#........#.........#",
        "####################",
    ]
    ws = Workspace.from_ascii("\n".join(rows))
    assert ws.n_components == 2
    h = ws.cell_size
    env, _, (_, _, _, _, infos) = play_to_capture(
        map=ws,
        n_pursuers=2,
        starts={
            "pursuer_0": (2.5 * h, 2.5 * h),
            "evader_0": (4.5 * h, 2.5 * h),
            "pursuer_1": (15.5 * h, 2.5 * h),
        },
    )
    assert infos["pursuer_0"]["no_path"] is False
    assert infos["pursuer_1"]["no_path"] is True
    assert math.isfinite(infos["pursuer_1"]["distance_to_nearest_opponent"])


def test_a_captor_with_an_evader_left_keeps_the_nearer_distance():
    env, _, (_, _, terms, _, infos) = play_to_capture(
        n_evaders=2,
        starts={"pursuer_0": (3.0, 5.0), "evader_0": (4.0, 5.0), "evader_1": (15.0, 15.0)},
    )
    assert infos["evader_0"]["captured"] and not infos["evader_1"]["captured"]
    d_capture = infos["evader_0"]["distance_to_nearest_opponent"]
    assert infos["pursuer_0"]["distance_to_nearest_opponent"] == d_capture
    # evader_1 still sees pursuer_0 at its true distance
    pos = env.unwrapped.sim.positions
    assert infos["evader_1"]["distance_to_nearest_opponent"] == pytest.approx(
        float(np.linalg.norm(pos[2] - pos[0]))
    )
    assert not terms["pursuer_0"]


def test_rewards_do_not_change_with_the_infos():
    """The capture reward and the distance shaping of the capture step are those of the
    unpatched summaries: replaying with the info patch off gives the same rewards."""
    import pursuit_env.step as step

    kw = dict(starts={"pursuer_0": (3.0, 5.0), "evader_0": (6.0, 5.0)})
    _, _, (_, rewards, _, _, infos) = play_to_capture(**kw)
    saved = step.with_captures
    step.with_captures = lambda sim, before, newly, after: after
    try:
        _, _, (_, rewards_off, _, _, infos_off) = play_to_capture(**kw)
    finally:
        step.with_captures = saved
    assert rewards == rewards_off
    assert infos_off["evader_0"]["no_path"] is True  # what the infos said before the fix
    assert infos["evader_0"]["no_path"] is False


def test_a_batch_copy_reports_the_capture_like_the_single_env():
    kw = dict(starts={"pursuer_0": (3.0, 5.0), "evader_0": (6.0, 5.0)})
    env, _, (_, _, _, _, infos) = play_to_capture(**kw)
    steps = env.unwrapped.sim.step_count
    batch = BatchedCopies(2, map=make_map("open"), min_start_distance=0.0, max_cycles=200, **kw)
    for e in range(2):
        batch.reset_copy(e, 0)
    for _ in range(steps):
        view = batch.sim.view(0)
        u = (view.positions[1] - view.positions[0]) / np.linalg.norm(
            view.positions[1] - view.positions[0]
        )
        actions = np.zeros((2, 2, 2))
        actions[:, 0] = u
        _, _, _, after = batch.step(actions)
    got = batch.infos(after=after)
    for k in range(2):
        for i, a in enumerate(("pursuer_0", "evader_0")):
            assert got[k][i]["no_path"] == infos[a]["no_path"]
            assert (
                got[k][i]["distance_to_nearest_opponent"]
                == infos[a]["distance_to_nearest_opponent"]
            )
