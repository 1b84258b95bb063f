"""The batched envs (agents.envs.BatchedPursuitEnv, BatchedPursuitVectorEnv): identical to B
separate SingleAgentEnvs in a DummyVecEnv / SyncVectorEnv, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

import agents as A  # noqa: E402
from agents.envs import BatchedPursuitEnv, BatchedPursuitVectorEnv, SingleAgentEnv  # noqa: E402
from agents.envs.opponents import PerCopy  # noqa: E402
from pursuit_env.observations import SLOT_SIZE, SLOTS  # noqa: E402


def assert_same_run(
    B: int, steps: int, seed: int = 7, threads: int = 1, chase: bool = False, watch=None, **kw
) -> int:
    """Step a DummyVecEnv of SingleAgentEnvs and a batch with the same random actions
    (with ``chase``, the learner heads for its first opponent, plus noise); every output
    must be equal. ``watch(bat)`` is called after each step. Returns the number of
    episodes that ended."""
    ref = DummyVecEnv([lambda: SingleAgentEnv(**kw) for _ in range(B)])
    bat = BatchedPursuitEnv(B, threads=threads, **kw)
    ref.seed(seed)
    bat.seed(seed)
    o1 = ref.reset()
    np.testing.assert_array_equal(o1, bat.reset())
    for a, b in zip(ref.reset_infos, bat.reset_infos, strict=True):
        assert a.keys() == b.keys()
    rng = np.random.default_rng(seed)
    ids = bat.copies.possible_agents
    first = next(i for i, a in enumerate(ids) if a != bat.learner and a[0] != bat.learner[0])
    slot = SLOTS + SLOT_SIZE * first
    ended = 0
    for t in range(steps):
        act = rng.uniform(-1.3, 1.3, size=(B, 2))
        if chase:
            d = o1[:, slot : slot + 2].astype(float)
            act = 0.4 * act + d / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)[:, None]
        act = act.astype(np.float32)
        o1, r1, d1, i1 = ref.step(act)
        o2, r2, d2, i2 = bat.step(act)
        np.testing.assert_array_equal(o1, o2, err_msg=f"observations differ at step {t}")
        np.testing.assert_array_equal(r1, r2, err_msg=f"rewards differ at step {t}")
        np.testing.assert_array_equal(d1, d2, err_msg=f"dones differ at step {t}")
        assert r1.dtype == r2.dtype and o1.dtype == o2.dtype
        for x, y in zip(i1, i2, strict=True):
            assert x.keys() == y.keys()
            for key in x:
                np.testing.assert_array_equal(x[key], y[key], err_msg=f"{key} at step {t}")
        ended += int(d1.sum())
        if watch is not None:
            watch(bat)
    return ended


def test_wave_pursuer_batch_equals_separate_envs_across_resets():
    ended = assert_same_run(4, 150, learner="evader_0", opponents="WavePursuer", max_cycles=40)
    assert ended >= 8  # several auto-resets (truncations every 40 steps) were compared


def assert_lockstep(a, b, steps: int, seed: int, action_seed: int) -> None:
    """Two batched envs seeded alike, stepped with the same random actions: equal
    observations, rewards and dones at every step."""
    a.seed(seed)
    b.seed(seed)
    np.testing.assert_array_equal(a.reset(), b.reset())
    rng = np.random.default_rng(action_seed)
    for _ in range(steps):
        act = rng.uniform(-1, 1, size=(a.num_envs, 2)).astype(np.float32)
        for x, y in zip(a.step(act)[:3], b.step(act)[:3], strict=True):
            np.testing.assert_array_equal(x, y)


def test_threads_change_nothing():
    kw = dict(learner="evader_0", opponents="WavePursuer", max_cycles=30, map="open")
    a = BatchedPursuitEnv(5, threads=1, **kw)
    b = BatchedPursuitEnv(5, threads=2, **kw)
    assert_lockstep(a, b, 70, seed=3, action_seed=0)
    ws = a.copies.core.workspace  # every copy's field, sampled on a grid of points
    xy = np.stack(np.meshgrid(np.linspace(0.5, ws.width - 0.5, 9), [1.0, ws.height / 2]), -1)
    points = np.broadcast_to(xy.reshape(1, -1, 2), (5, xy.size // 2, 2))
    for x, y in zip(
        a.opponents["pursuer_0"].field.sample_copies(points),
        b.opponents["pursuer_0"].field.sample_copies(points),
        strict=True,
    ):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize(
    "kw",
    [
        dict(opponents="DiffusionPursuer", map="corridor"),
        dict(opponents="WavePursuer", opponent_kwargs={"ode": "paper"}, map="open"),
        dict(opponents="WavePursuer", opponent_kwargs={"ode": "lead"}),
        dict(opponents="WavePursuer", opponent_kwargs={"boundary": "neumann"}, map="rooms"),
        dict(opponents="WavePursuer", pursuer_speed=1.3, capture_radius=1.0),  # captures
    ],
    ids=["diffusion", "paper-ode", "lead-ode", "neumann", "fast-pursuer"],
)
def test_batched_field_pursuers_equal_separate_envs(kw):
    assert_same_run(3, 60, learner="evader_0", max_cycles=45, **kw)


def test_captures_terminate_and_reset_copies_identically():
    kw = dict(
        learner="evader_0", opponents="WavePursuer", pursuer_speed=2.0, evader_speed=0.3, map="open"
    )
    ended = assert_same_run(3, 120, max_cycles=200, **kw)
    assert ended >= 3  # a fast pursuer catches a slow evader: terminations, not truncations


def test_per_copy_opponents_equal_separate_envs():
    # pure pursuit: no batch hook, one policy object per copy; learner is the evader
    kw = dict(learner="evader_0", opponents="PurePursuit", max_cycles=50)
    assert isinstance(BatchedPursuitEnv(2, **kw).opponents["pursuer_0"], PerCopy)
    assert_same_run(3, 60, **kw)


def test_batch_opponents_false_plays_per_copy_with_the_same_results():
    kw = dict(learner="pursuer_0", opponents="HarmonicEvader", max_cycles=30, map="open")
    hooks, copies = BatchedPursuitEnv(3, **kw), BatchedPursuitEnv(3, batch_opponents=False, **kw)
    assert not isinstance(hooks.opponents["evader_0"], PerCopy)
    assert isinstance(copies.opponents["evader_0"], PerCopy)
    assert_lockstep(hooks, copies, 40, seed=1, action_seed=1)
    with pytest.raises(ValueError, match="batch_opponents"):
        BatchedPursuitVectorEnv(2, batch_opponents="no")


class _Moves:
    """Counts the steps in which the opponent ``row`` moved in some copy of the batch."""

    def __init__(self, row: int) -> None:
        self.row, self.steps = row, 0

    def __call__(self, bat) -> None:
        v = bat.copies.sim.batch_velocities[:, self.row]
        self.steps += int(np.hypot(v[:, 0], v[:, 1]).max() > 0)


@pytest.mark.parametrize(
    "opponents, player",
    [
        ("HarmonicEvader", "HarmonicEvaderCopies"),
        ("HarmonicEvader:walls=absorbing", "HarmonicEvaderCopies"),
        ("RandomEvader", "RandomEvaderCopies"),
        ("RandomEvader:walls=absorbing,hold_time=0.5", "RandomEvaderCopies"),
        ("StationaryTarget", "PassiveTargetCopies"),
        ("LinearTarget:heading=1.0,speed=0.4", "PassiveTargetCopies"),
        ("SinusoidalTarget:heading=2.0,amplitude=1.5,frequency=0.5", "PassiveTargetCopies"),
    ],
)
def test_batched_evaders_and_targets_equal_separate_envs(opponents, player):
    """Each batched evader and target plays copy i exactly as SingleAgentEnv seeded s + i,
    against a pursuer that closes in (the harmonic evader's escape branch runs) and
    captures (copies reset and draw new episodes)."""
    kw = dict(learner="pursuer_0", opponents=opponents, pursuer_speed=1.3, max_cycles=60)
    assert type(BatchedPursuitEnv(2, **kw).opponents["evader_0"]).__name__ == player
    moved = _Moves(1)
    ended = assert_same_run(4, 130, chase=True, watch=moved, **kw)
    assert ended >= 4
    if opponents != "StationaryTarget":
        assert moved.steps >= 10  # the evader acted (escaped, drew headings, moved)


def test_batched_harmonic_pursuer_equals_separate_envs():
    """HarmonicPursuer (Dirichlet) plays batched, over two evaders of which the learner
    may be caught first (the ragged-targets path); BVP-2 stays one object per copy."""
    from agents.pursuers import HarmonicPursuerCopies

    kw = dict(learner="evader_0", n_evaders=2, opponents={"pursuer_0": "HarmonicPursuer",
              "evader_1": "StationaryTarget"}, pursuer_speed=1.5, max_cycles=80)  # fmt: skip
    assert isinstance(BatchedPursuitEnv(2, **kw).opponents["pursuer_0"], HarmonicPursuerCopies)
    ended = assert_same_run(3, 150, **kw)
    assert ended >= 3
    neumann = dict(learner="evader_0", opponents="HarmonicPursuer:boundary=neumann")
    assert isinstance(BatchedPursuitEnv(2, **neumann).opponents["pursuer_0"], PerCopy)
    assert_same_run(2, 40, max_cycles=30, **neumann)


class _OwnEscape(A.HarmonicEvader):
    """A subclass that replaces the scalar decision: played one object per copy."""

    def _decide(self, view):
        return 0.5 * super()._decide(view)


class _OwnRisk(A.RandomEvader):
    def risk(self, view, headings):
        return 0.5 * super().risk(view, headings)


class _OwnMotion(A.LinearTarget):
    """Overrides velocity only: keeps the batch hook."""

    def velocity(self, time, top_speed):
        return 0.5 * super().velocity(time, top_speed)


def test_evader_and_target_subclasses_batch_only_when_they_keep_the_steps():
    kw = dict(learner="pursuer_0", map="open")
    for cls, batched in ((_OwnEscape, False), (_OwnRisk, False), (_OwnMotion, True)):
        player = BatchedPursuitEnv(2, opponents=cls(), **kw).opponents["evader_0"]
        assert isinstance(player, PerCopy) != batched, cls.__name__
    assert_same_run(2, 40, chase=True, opponents=_OwnMotion(), max_cycles=30, **kw)
    with pytest.raises(ValueError, match="evader team"):
        BatchedPursuitEnv(2, learner="evader_0", opponents="HarmonicEvader")


@pytest.mark.parametrize(
    "kw",
    [
        dict(learner="evader_0", opponents="WavePursuer"),
        dict(learner="pursuer_0", opponents="HarmonicEvader", pursuer_speed=1.5),
        dict(
            learner="evader_1",
            n_evaders=2,
            n_pursuers=2,
            opponents={
                "pursuer_0": "WavePursuer",
                "pursuer_1": "HarmonicPursuer",
                "evader_0": "RandomEvader",
            },
            pursuer_speed=1.4,
            capture_radius=1.0,
        ),
    ],
    ids=["evader", "pursuer", "two-teams"],
)
def test_observe_field_batch_equals_separate_envs(kw):
    ended = assert_same_run(3, 70, max_cycles=30, observe_field=True, **kw)
    assert ended >= 3
    v = BatchedPursuitEnv(2, observe_field=True, **kw)
    assert v.observation_space == SingleAgentEnv(observe_field=True, **kw).observation_space


def test_two_pursuers_one_learner():
    kw = dict(n_pursuers=2, learner="evader_0", opponents="WavePursuer", map="open")
    assert_same_run(2, 50, max_cycles=30, **kw)


def test_unseeded_batches_differ_between_copies():
    v = BatchedPursuitEnv(3, map="open")
    obs = v.reset()
    assert not np.array_equal(obs[0], obs[1])


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="num_envs"):
        BatchedPursuitEnv(0)
    with pytest.raises(ValueError, match="threads"):
        BatchedPursuitEnv(2, threads=0)
    with pytest.raises(ValueError, match="map_seeds"):
        BatchedPursuitEnv(2, map="cluttered", map_seeds=[3, 4])
    with pytest.raises(ValueError, match="map_seeds"):
        BatchedPursuitVectorEnv(2, map="cluttered", map_seeds=[3, 4])
    with pytest.raises(ValueError, match="render"):
        BatchedPursuitEnv(2, render_mode="rgb_array")
    with pytest.raises(ValueError, match="learner"):
        BatchedPursuitEnv(2, learner="evader_7")
    v = BatchedPursuitEnv(2, map="open")
    v.reset()
    with pytest.raises(ValueError, match=r"\(2, 2\)"):
        v.step(np.zeros((3, 2), np.float32))
    with pytest.raises(ValueError, match="finite"):
        v.step(np.array([[np.nan, 0.0], [0.0, 0.0]], np.float32))


def test_sb3_ppo_trains_on_the_batch():
    from stable_baselines3 import PPO

    v = BatchedPursuitEnv(4, map="open", max_cycles=20)
    model = PPO("MlpPolicy", v, n_steps=16, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(64)
    assert model.num_timesteps >= 64
    action, _ = model.predict(v.reset(), deterministic=True)
    assert action.shape == (4, 2)


def _same_vector_infos(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        if key in ("final_obs", "final_info"):
            for x, y in zip(a[key], b[key], strict=True):
                if isinstance(x, dict):
                    assert x.keys() == y.keys()
                    for k in x:
                        np.testing.assert_array_equal(x[k], y[k])
                elif x is None:
                    assert y is None
                else:
                    np.testing.assert_array_equal(x, y)
        else:
            np.testing.assert_array_equal(a[key], b[key])
            assert a[key].dtype == b[key].dtype


@pytest.mark.parametrize("mode", ["NEXT_STEP", "SAME_STEP"])
def test_gymnasium_vector_env_equals_sync_vector_env(mode):
    import gymnasium

    field = mode == "SAME_STEP"  # observe_field on in one of the two modes
    mode = getattr(gymnasium.vector.AutoresetMode, mode)
    kw = dict(
        learner="evader_0", opponents="WavePursuer", max_cycles=30, map="open", observe_field=field
    )
    ref = gymnasium.vector.SyncVectorEnv(
        [lambda: SingleAgentEnv(**kw) for _ in range(3)], autoreset_mode=mode
    )
    bat = BatchedPursuitVectorEnv(3, autoreset_mode=mode, **kw)
    assert bat.observation_space == ref.observation_space
    assert bat.single_action_space == ref.single_action_space
    o1, i1 = ref.reset(seed=5)
    o2, i2 = bat.reset(seed=5)
    np.testing.assert_array_equal(o1, o2)
    _same_vector_infos(i1, i2)
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(100):
        act = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
        r1, r2 = ref.step(act), bat.step(act)
        for x, y in zip(r1[:4], r2[:4], strict=True):
            np.testing.assert_array_equal(x, y)
            assert x.dtype == y.dtype
        _same_vector_infos(r1[4], r2[4])
        ended += int((r1[2] | r1[3]).sum())
    assert ended >= 6  # truncations every 30 steps: the autoreset path was compared


def test_gymnasium_vector_env_refuses_bad_arguments():
    import gymnasium

    with pytest.raises(ValueError, match="autoreset_mode"):
        BatchedPursuitVectorEnv(2, autoreset_mode=gymnasium.vector.AutoresetMode.DISABLED)
    v = BatchedPursuitVectorEnv(2, map="open")
    with pytest.raises(ValueError, match="seed"):
        v.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match="options"):
        v.reset(options={"starts": {}})


class _SlowerWave(A.WavePursuer):
    """A subclass with its own ODE (a heading turned by 30 degrees): it keeps the batch hook."""

    def direction(self, sample):
        g = super().direction(sample)
        c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)
        return np.stack([c * g[..., 0] - s * g[..., 1], s * g[..., 0] + c * g[..., 1]], -1)


class _OwnDecision(A.WavePursuer):
    """A subclass that replaces the scalar decision: it is played one object per copy."""

    def _decide(self, view):
        return 0.5 * super()._decide(view)


def test_subclasses_keep_batching_and_equal_separate_envs():
    from agents.envs.opponents import PerCopy
    from agents.pursuers import FieldPursuerCopies

    kw = dict(learner="evader_0", max_cycles=30, map="open")
    venv = BatchedPursuitEnv(2, opponents=_SlowerWave(), **kw)
    assert isinstance(venv.opponents["pursuer_0"], FieldPursuerCopies)
    assert isinstance(
        BatchedPursuitEnv(2, opponents=_OwnDecision(), **kw).opponents["pursuer_0"], PerCopy
    )
    for cls in (_SlowerWave, _OwnDecision):
        ref = DummyVecEnv([lambda cls=cls: SingleAgentEnv(opponents=cls(), **kw) for _ in range(3)])
        bat = BatchedPursuitEnv(3, threads=1, opponents=cls(), **kw)
        ref.seed(4)
        bat.seed(4)
        np.testing.assert_array_equal(ref.reset(), bat.reset())
        rng = np.random.default_rng(1)
        for _ in range(40):
            act = rng.uniform(-1, 1, size=(3, 2)).astype(np.float32)
            for x, y in zip(ref.step(act)[:3], bat.step(act)[:3], strict=True):
                np.testing.assert_array_equal(x, y)


def test_opponents_by_mapping_with_specs_and_instances():
    kw = dict(learner="evader_0", n_evaders=2, n_pursuers=2, max_cycles=20, map="open")

    def opp():
        return {
            "pursuer_0": "WavePursuer:ode=paper",
            "pursuer_1": A.PurePursuit(),
            "evader_1": "RandomEvader",
        }

    ref = DummyVecEnv([lambda: SingleAgentEnv(opponents=opp(), **kw) for _ in range(2)])
    given = opp()
    bat = BatchedPursuitEnv(2, threads=1, opponents=given, **kw)
    assert bat.opponents["pursuer_0"].policy.ode == "paper"
    assert bat.opponents["pursuer_1"].policies[0] is not given["pursuer_1"]  # deep copies
    ref.seed(2)
    bat.seed(2)
    np.testing.assert_array_equal(ref.reset(), bat.reset())
    rng = np.random.default_rng(2)
    for _ in range(30):
        act = rng.uniform(-1, 1, size=(2, 2)).astype(np.float32)
        for x, y in zip(ref.step(act)[:3], bat.step(act)[:3], strict=True):
            np.testing.assert_array_equal(x, y)


def test_a_learned_opponent_runs_per_copy_says_so_once_and_equals_separate_envs(caplog):
    import logging
    from pathlib import Path

    shipped = Path(__file__).resolve().parents[2] / "models" / "evader_ppo.zip"
    if not shipped.exists():
        pytest.skip("no shipped model")
    kw = dict(learner="pursuer_0", opponents="LearnedPolicy", max_cycles=30, map="open",
              opponent_kwargs={"path": str(shipped), "check_layout": False})  # fmt: skip
    with caplog.at_level(logging.INFO, logger="agents.envs.batched"):
        venv = BatchedPursuitEnv(3, **kw)
    said = [r for r in caplog.records if r.name == "agents.envs.batched"]
    assert len(said) == 1 and said[0].levelno == logging.WARNING
    assert "evader_0" in said[0].getMessage() and "LearnedPolicy" in said[0].getMessage()
    assert isinstance(venv.opponents["evader_0"], PerCopy)
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="agents.envs.batched"):
        BatchedPursuitEnv(2, learner="pursuer_0", opponents="HarmonicEvader")
    assert not caplog.records  # every opponent batched: nothing to say
    assert_same_run(3, 40, chase=True, **kw)
