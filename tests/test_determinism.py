"""Determinism across processes and vector-env workers, pickling, and ``close()``.

The same seed gives bit-identical episodes (positions, rewards, observations, the
global state; compared as SHA-256 digests of the arrays) in this process, in fresh
interpreters with other hash seeds (one of them warmed up by other episodes first, so
no cache or global state leaks into results), and inside stable-baselines3
``SubprocVecEnv`` workers. Envs survive cloudpickle fresh and mid-episode, and the
copy continues exactly as the original. ``close()`` drops what the env holds.

Run as a script (through runpy from the repository root, see digest_in_subprocess),
this file prints the digest of one episode:
``python tests/test_determinism.py <seed> <random|scripted> [warm-up seeds...]``.
"""

from __future__ import annotations

import copy
import gc
import hashlib
import os
import pickle
import subprocess
import sys
import weakref
from pathlib import Path

import cloudpickle
import gymnasium
import numpy as np
import pytest

import agents
from pursuit_env import pursuit_evasion_v0
from pursuit_env.fields import operator_cache_info

HERE = Path(__file__).resolve()
ROOT = HERE.parents[1]

#: A small cluttered map (64 x 64 cells) so the scripted fields stay cheap.
SMALL_CLUTTER = {"map": "cluttered", "map_options": {"size": 16.0, "seed": 2}}


# ------------------------------------------------------------------ digests


class Digest:
    """SHA-256 over a sequence of arrays and plain values, with their dtypes and shapes."""

    def __init__(self) -> None:
        self.h = hashlib.sha256()

    def add(self, x) -> None:
        if isinstance(x, dict):
            for k in sorted(x):
                self.h.update(repr(k).encode())
                self.add(x[k])
        elif isinstance(x, list | tuple):
            self.h.update(f"seq{len(x)}".encode())
            for v in x:
                self.add(v)
        elif isinstance(x, np.ndarray | np.generic | float | int | bool):
            a = np.ascontiguousarray(np.asarray(x))
            self.h.update(f"{a.dtype.str}{a.shape}".encode())
            self.h.update(a.tobytes())
        elif x is None:
            self.h.update(b"None")
        else:
            raise TypeError(f"cannot digest {type(x).__name__}")

    def hexdigest(self) -> str:
        return self.h.hexdigest()


def random_actions(rng: np.random.Generator, live) -> dict:
    """Actions of every live agent, some with norms far above 1."""
    scale = 1e3 if rng.random() < 0.1 else 1.5
    return {a: rng.uniform(-scale, scale, 2) for a in live}


def play_digest(env, seed: int, mode: str, digest: Digest, steps: int | None = None) -> None:
    """Reset with ``seed`` and play (random actions or WavePursuer vs HarmonicEvader)."""
    obs, infos = env.reset(seed=seed)
    digest.add([obs, {a: i["position"] for a, i in infos.items()}, env.state()])
    if mode == "scripted":
        policies = {"pursuer_0": agents.WavePursuer(), "evader_0": agents.HarmonicEvader()}
        for k, (a, pol) in enumerate(policies.items()):
            pol.reset(env, a, rng=np.random.default_rng([seed, k]))
    rng = np.random.default_rng([seed, 99])
    n = 0
    while env.agents and (steps is None or n < steps):
        if mode == "scripted":
            actions = {a: policies[a].act(obs[a]) for a in env.agents}
        else:
            actions = random_actions(rng, env.agents)
        obs, rew, term, trunc, infos = env.step(actions)
        digest.add([obs, rew, term, trunc, env.sim.positions, env.sim.velocities, env.state()])
        n += 1


def episode_digest(seed: int, mode: str, warm_up: tuple[int, ...] = ()) -> str:
    """Digest of one episode; ``warm_up`` seeds are played first in the same env."""
    env = pursuit_evasion_v0.parallel_env(
        **SMALL_CLUTTER, n_pursuers=1, n_evaders=1, max_cycles=120, min_start_distance=4.0
    )
    for s in warm_up:
        play_digest(env, s, mode, Digest())
    d = Digest()
    play_digest(env, seed, mode, d)
    return d.hexdigest()


def digest_in_subprocess(seed: int, mode: str, warm_up=(), hash_seed: str = "0") -> str:
    env = dict(os.environ, PYTHONHASHSEED=hash_seed)
    # run_path, not "python tests/...": a script's directory goes first on sys.path, and
    # tests/agents would shadow the agents package
    runner = "import runpy, sys; sys.argv = sys.argv[1:]; runpy.run_path(sys.argv[0], run_name='__main__')"
    args = [sys.executable, "-c", runner, str(HERE), str(seed), mode, *map(str, warm_up)]
    out = subprocess.run(
        args, capture_output=True, text=True, cwd=ROOT, env=env, timeout=600, check=False
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.strip().splitlines()[-1]


# ------------------------------------------------------------------ across processes


@pytest.mark.parametrize("mode", ["random", "scripted"])
def test_same_seed_same_episode_in_separate_processes(mode):
    here = episode_digest(7, mode)
    fresh = digest_in_subprocess(7, mode, hash_seed="0")
    warmed = digest_in_subprocess(7, mode, warm_up=(3, 11), hash_seed="4242")
    assert here == fresh == warmed
    assert episode_digest(8, mode) != here  # the digest does see the seed


def test_subproc_vec_env_workers_match_dummy_vec_env():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    def make_env():  # a closure: cloudpickle sends it by value to the workers
        import gymnasium

        import pursuit_env  # noqa: F401 - registers the ids in the worker

        return gymnasium.make("PursuitEnv/Evade-v0", map="open", max_cycles=50)

    def run(venv) -> tuple[str, np.ndarray, int]:
        try:
            venv.seed(123)
            obs = venv.reset()
            first = obs.copy()
            d = Digest()
            d.add(obs)
            rng = np.random.default_rng(0)
            dones = 0
            for _ in range(120):  # more than two episodes each: crosses auto-resets
                actions = rng.uniform(-1.5, 1.5, (2, 2)).astype(np.float32)
                obs, rew, done, infos = venv.step(actions)
                d.add([obs, rew.astype(np.float32), done])  # DummyVecEnv keeps float32
                for info in infos:
                    if "terminal_observation" in info:
                        d.add(info["terminal_observation"])
                dones += int(done.sum())
            return d.hexdigest(), first, dones
        finally:
            venv.close()

    sub, sub_first, sub_dones = run(SubprocVecEnv([make_env, make_env]))
    dummy, dummy_first, _ = run(DummyVecEnv([make_env, make_env]))
    assert sub == dummy
    assert sub_dones >= 4  # the episodes did end and restart
    assert not np.array_equal(sub_first[0], sub_first[1])  # seeds 123 and 124 differ
    # worker 0 is exactly the env seeded 123 in this process
    env = gymnasium.make("PursuitEnv/Evade-v0", map="open", max_cycles=50)
    obs, _ = env.reset(seed=123)
    np.testing.assert_array_equal(obs, dummy_first[0])
    env.close()


# ------------------------------------------------------------------ pickling


def continue_digest(env, actions_seed: int, steps: int) -> str:
    """Digest of the next ``steps`` steps with seeded random actions, then two unseeded
    resets (the env's own generator must have travelled with it)."""
    d = Digest()
    rng = np.random.default_rng(actions_seed)
    for _ in range(steps):
        if not env.agents:
            obs, _ = env.reset()
            d.add(obs)
        out = env.step(random_actions(rng, env.agents))
        d.add([out[0], out[1], out[2], out[3], env.sim.positions, env.state()])
    for _ in range(2):
        obs, infos = env.reset()
        d.add([obs, {a: i["position"] for a, i in infos.items()}])
    return d.hexdigest()


@pytest.mark.parametrize("dumps", [cloudpickle.dumps, pickle.dumps], ids=["cloudpickle", "pickle"])
def test_fresh_env_round_trips_through_pickle(dumps):
    env = pursuit_evasion_v0.parallel_env(**SMALL_CLUTTER, max_cycles=30)
    copy_ = cloudpickle.loads(dumps(env))
    assert copy_ is not env and copy_.possible_agents == env.possible_agents
    np.testing.assert_array_equal(copy_.workspace.occupancy, env.workspace.occupancy)
    for e in (env, copy_):
        e.reset(seed=5)
    assert continue_digest(env, 1, 70) == continue_digest(copy_, 1, 70)


def test_mid_episode_env_continues_identically_after_cloudpickle():
    env = pursuit_evasion_v0.parallel_env(
        **SMALL_CLUTTER, n_pursuers=2, n_evaders=2, max_cycles=40, min_start_distance=3.0
    )
    env.reset(seed=9)
    rng = np.random.default_rng(2)
    for _ in range(17):
        env.step(random_actions(rng, env.agents))
    blob = cloudpickle.dumps(env)
    copy_ = cloudpickle.loads(blob)
    assert copy_.sim.step_count == 17
    np.testing.assert_array_equal(copy_.sim.positions, env.sim.positions)
    assert continue_digest(copy_, 3, 90) == continue_digest(env, 3, 90)
    assert cloudpickle.loads(blob).sim.step_count == 17  # the blob is a snapshot


def test_fresh_gymnasium_env_round_trips_through_cloudpickle():
    env = gymnasium.make("PursuitEnv/Evade-v0", map="open", max_cycles=30)
    copy_ = cloudpickle.loads(cloudpickle.dumps(env))
    digests = []
    for e in (env, copy_):
        d = Digest()
        obs, _ = e.reset(seed=4)
        d.add(obs)
        for t in range(40):
            obs, rew, term, trunc, _ = e.step(np.array([np.cos(t), np.sin(t)], np.float32))
            d.add([obs, rew, term, trunc])
            if term or trunc:
                obs, _ = e.reset()
                d.add(obs)
        digests.append(d.hexdigest())
        e.close()
    assert digests[0] == digests[1]


def mid_episode_gym_env():
    env = gymnasium.make("PursuitEnv/Evade-v0", map="open", max_cycles=60)
    env.reset(seed=1)
    for _ in range(5):
        env.step(np.array([0.5, 0.5], np.float32))
    return env


def rendered_env():
    env = pursuit_evasion_v0.parallel_env(map="open", render_mode="rgb_array", max_cycles=60)
    env.reset(seed=1)
    env.step({a: np.zeros(2) for a in env.agents})
    env.render()
    return env


@pytest.mark.parametrize("make", [mid_episode_gym_env, rendered_env], ids=["gym Evade", "render"])
@pytest.mark.parametrize("how", ["cloudpickle", "deepcopy"])
def test_envs_holding_fields_pickle_and_continue_identically(make, how):
    env = make()
    copy_ = (
        cloudpickle.loads(cloudpickle.dumps(env)) if how == "cloudpickle" else copy.deepcopy(env)
    )
    if isinstance(env, gymnasium.Env):
        for t in range(30):
            a = np.array([np.cos(t), 0.3], np.float32)
            out1, out2 = env.step(a), copy_.step(a)
            np.testing.assert_array_equal(out1[0], out2[0])
            assert out1[1:4] == out2[1:4]
            if out1[2] or out1[3]:
                break
    else:
        for _ in range(5):
            env.step({a: np.ones(2) for a in env.agents})
            copy_.step({a: np.ones(2) for a in copy_.agents})
            np.testing.assert_array_equal(env.render(), copy_.render())


# ------------------------------------------------------------------ close


def test_close_drops_the_renderer_and_render_field_and_is_idempotent():
    env = rendered_env()
    renderer, field = weakref.ref(env._renderer), weakref.ref(env._render_field)
    assert renderer() is not None and field() is not None
    env.close()
    assert env._renderer is None and env._render_field is None and env._window is None
    gc.collect()
    assert renderer() is None and field() is None  # nothing else kept them alive
    env.close()  # twice is fine
    pursuit_evasion_v0.parallel_env(map="open").close()  # never reset: fine


@pytest.mark.parametrize(
    "make",
    [
        lambda: pursuit_evasion_v0.env(map="open", render_mode="rgb_array"),
        lambda: gymnasium.make("PursuitEnv/Evade-v0", map="open", render_mode="rgb_array"),
    ],
    ids=["aec", "gym"],
)
def test_close_twice_in_the_wrapped_forms(make):
    env = make()
    env.reset(seed=0)
    assert env.render() is not None
    env.close()
    env.close()
    assert env.unwrapped is not None


def test_deleted_envs_release_their_maps_and_factorisations():
    """Envs made and dropped in a loop (evaluation, vector-env restarts) leave nothing
    behind: the per-map factorisations are weakly keyed by the map."""
    gc.collect()
    before = operator_cache_info()["operators"]
    maps = []
    for k in range(3):
        env = pursuit_evasion_v0.parallel_env(
            **SMALL_CLUTTER, render_mode="rgb_array", max_cycles=15
        )
        obs, _ = env.reset(seed=k)
        policies = {"pursuer_0": agents.WavePursuer(), "evader_0": agents.HarmonicEvader()}
        for a, pol in policies.items():
            pol.reset(env, a)
        while env.agents:
            obs, *_ = env.step({a: policies[a].act(obs[a]) for a in env.agents})
        env.render()
        assert operator_cache_info()["operators"] > before
        maps.append(weakref.ref(env.workspace))
        env.close()
        del env, policies, pol, obs
    gc.collect()
    assert all(m() is None for m in maps)
    assert operator_cache_info()["operators"] <= before


if __name__ == "__main__":
    seed_arg, mode_arg, *warm = sys.argv[1:]
    print(episode_digest(int(seed_arg), mode_arg, tuple(int(w) for w in warm)))
