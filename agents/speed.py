"""Speed measurements of the env, the batched env, training and the fields.

``pursuit-env bench`` runs them in one process, so load on the machine hits every
side, and prints the ratios; this module holds the measurements: env steps per second
(ours and PettingZoo :data:`PEERS`, found by :func:`peers`), the batched env against a
single one, the opponents' batch hooks against one policy object per copy
(:func:`opponent_batch_speedup`), SB3 PPO frames per second (:func:`ppo_fps`, on any vec
env; :func:`single_env` builds the ``SubprocVecEnv`` side for any pairing), the harmonic
and wave field steps against the naive way, numba's cost at import and first step
(:func:`numba_cost`), and what line of sight adds to a step (:func:`line_of_sight_cost`).
"""

from __future__ import annotations

import functools
import os
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse.linalg as spla

from pursuit_env import cli
from pursuit_env.fields import HarmonicField, WaveField, harmonic_direct, operator_cache_info
from pursuit_env.fields.harmonic import build_operator
from pursuit_env.maps import make_map
from pursuit_env.workspace import Workspace

from ._paths import install_hint

__all__ = [
    "PEERS",
    "batched_steps_per_second",
    "bench_green_entry",
    "bench_harmonic",
    "bench_wave_copies",
    "bench_wave_step",
    "chase_actions",
    "line_of_sight_cost",
    "median_time",
    "numba_cost",
    "one_line",
    "opponent_batch_speedup",
    "ours_steps_per_second",
    "peer_steps_per_second",
    "peers",
    "ppo_fps",
    "single_agent_steps_per_second",
    "single_env",
    "target_path",
]

#: The checkout (or install) the package runs from: numba_cost's fresh interpreters start there.
REPO = Path(__file__).resolve().parents[1]


def median_time(fn: Callable[[], object], repeat: int) -> float:
    """Median wall time of ``fn()`` in seconds over ``repeat`` calls (after one warm-up)."""
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


# ------------------------------------------------------------------ 1. the env


def ours_steps_per_second(steps: int, warmup: int = 200) -> tuple[float, dict[str, int]]:
    """WavePursuer vs HarmonicEvader on the default env, policies and env step timed
    (after ``warmup`` untimed steps: factorisations and the first Green's paths)."""
    from agents import HarmonicEvader, WavePursuer
    from pursuit_env import pursuit_evasion_v0

    env = pursuit_evasion_v0.parallel_env()
    steps += warmup
    done, seed, elapsed = 0, 0, 0.0
    while done < steps:
        obs, _ = env.reset(seed=seed)
        pol = {"pursuer_0": WavePursuer(), "evader_0": HarmonicEvader()}
        for k, (aid, p) in enumerate(pol.items()):
            p.reset(env, aid, rng=np.random.default_rng(k))
        t0 = time.perf_counter()
        while env.agents and done < steps:
            obs, *_ = env.step({a: pol[a].act(obs[a]) for a in env.agents})
            done += 1
            if done == warmup:
                t0 = time.perf_counter()
        if done > warmup:
            elapsed += time.perf_counter() - t0
        seed += 1
    return (done - warmup) / elapsed, operator_cache_info()


def peer_steps_per_second(make: Callable[[], object], steps: int) -> float:
    """Steps per second of a PettingZoo parallel env under random actions."""
    env = make()
    env.reset(seed=0)
    for a in env.possible_agents:
        env.action_space(a).seed(0)
    done = 0
    t0 = time.perf_counter()
    while done < steps:
        if not env.agents:
            env.reset()
        env.step({a: env.action_space(a).sample() for a in env.agents})
        done += 1
    return done / (time.perf_counter() - t0)


#: The peers: (label, distribution, module, env modules newest first, kwargs). Peers rename
#: their envs on API changes (pursuit_v5 -> v6 in PettingZoo 1.28, simple_tag_v3 -> v4 in
#: mpe2 1.2); the older names stay as fallbacks for older installs.
PEERS = (
    ("mpe2 simple_tag (1 adversary, 1 good)", "mpe2", "mpe2", ("simple_tag_v4", "simple_tag_v3"),
     {"num_good": 1, "num_adversaries": 1, "continuous_actions": True}),
    ("SISL pursuit (defaults)", "pettingzoo", "pettingzoo.sisl", ("pursuit_v6", "pursuit_v5"), {}),
)  # fmt: skip


def one_line(exc: BaseException) -> str:
    """An exception in one line: its type and the first 160 characters of its message."""
    return cli.one_line(exc, with_type=True, limit=160)


def peers() -> tuple[dict[str, Callable[[], object]], list[str]]:
    """The installed peers' env factories, and one line per peer that could not be used.

    Each factory is built and reset once here, so a peer whose API changed is reported in
    one line (``notes``) instead of failing inside the timing loop.
    """
    import importlib
    from importlib.metadata import PackageNotFoundError, version

    out: dict[str, Callable[[], object]] = {}
    notes: list[str] = []
    for label, dist, package, names, kwargs in PEERS:
        try:
            ver = version(dist)
        except PackageNotFoundError:
            notes.append(f"{label}: not installed ({install_hint('bench')})")
            continue
        errors = []
        for name in names:
            try:
                with warnings.catch_warnings():  # peers' own deprecation notices on import
                    warnings.simplefilter("ignore")
                    module = importlib.import_module(f"{package}.{name}")
                    make = functools.partial(module.parallel_env, **kwargs)
                    make().reset(seed=0)  # the API we time: parallel_env(**kwargs), reset, step
            except Exception as exc:  # a peer's import or API failure, told in one line
                errors.append(f"{name}: {one_line(exc)}")
                continue
            out[f"{package}.{name} ({dist} {ver})"] = make
            break
        else:
            notes.append(f"{label} ({dist} {ver}) unusable: " + "; ".join(errors))
    return out, notes


# ------------------------------------------------------------------ 2-3. batching, training


def single_agent_steps_per_second(steps: int) -> float:
    """Steps per second of one ``SingleAgentEnv`` (evader_0 against WavePursuer), random actions."""
    from agents.envs import SingleAgentEnv

    env = SingleAgentEnv(learner="evader_0", opponents="WavePursuer")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t0)


def batched_steps_per_second(B: int, steps: int, threads: int | None) -> float:
    """Env steps per second (all copies) of a ``BatchedPursuitEnv`` of ``B`` copies."""
    from agents.envs import BatchedPursuitEnv

    venv = BatchedPursuitEnv(B, learner="evader_0", opponents="WavePursuer", threads=threads)
    venv.seed(0)
    venv.reset()
    rng = np.random.default_rng(0)
    n = max(5, steps // B)
    venv.step(rng.uniform(-1, 1, (B, 2)).astype(np.float32))
    t0 = time.perf_counter()
    for _ in range(n):
        venv.step(rng.uniform(-1, 1, (B, 2)).astype(np.float32))
    return n * B / (time.perf_counter() - t0)


def chase_actions(obs: np.ndarray, rng: np.random.Generator, slot: int) -> np.ndarray:
    """Actions ``(B, 2)`` float32 heading for the agent whose observation slot starts at
    ``slot`` (its relative position), plus uniform noise of half that size: a learner
    that closes in, as a trained pursuer does, so the opponent's near branch runs."""
    d = obs[:, slot : slot + 2].astype(float)
    unit = d / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)[:, None]
    return (unit + 0.5 * rng.uniform(-1, 1, d.shape)).astype(np.float32)


def opponent_batch_speedup(
    opponents: str, B: int, steps: int, learner: str = "pursuer_0", chase: bool = True, **cfg: Any
) -> tuple[float, float]:
    """Env steps per second (all copies) of a ``BatchedPursuitEnv`` of ``B`` copies with the
    same ``opponents`` played one object per copy (``batch_opponents=False``) and by their
    batch hooks, in this one run: ``(per_copy, batched)``.

    The learner (default the pursuer) closes in on its first opponent (:func:`chase_actions`)
    unless ``chase`` is False (uniform random actions). Both runs are seeded alike and play
    the same episodes (the hooks are bit-identical to the copies), so only the speed differs.
    """
    return (
        _timed_steps(B, steps, learner, opponents, chase, False, cfg),
        _timed_steps(B, steps, learner, opponents, chase, True, cfg),
    )


def _timed_steps(
    B: int, steps: int, learner: str, opponents: str, chase: bool, batched: bool, cfg: dict
) -> float:
    from agents.envs import BatchedPursuitEnv
    from pursuit_env.observations import SLOT_SIZE, SLOTS

    venv = BatchedPursuitEnv(
        B, learner=learner, opponents=opponents, threads=1, batch_opponents=batched, **cfg
    )
    ids = venv.copies.possible_agents
    slot = SLOTS + SLOT_SIZE * next(i for i, a in enumerate(ids) if a[0] != learner[0])
    venv.seed(0)
    obs = venv.reset()
    rng = np.random.default_rng(0)
    n = max(5, steps // B)
    t0 = 0.0
    for k in range(n + 5):  # 5 warm-up steps: factorisations, first Green's paths
        if k == 5:
            t0 = time.perf_counter()
        if chase:
            act = chase_actions(obs, rng, slot)
        else:
            act = rng.uniform(-1, 1, (B, 2)).astype(np.float32)
        obs = venv.step(act)[0]
    return n * B / (time.perf_counter() - t0)


#: The set-ups of :func:`line_of_sight_cost` (issue 20 item 6): the env's keywords and
#: whether the paper's scripted pair plays (else random actions).
LOS_SETUPS = {
    "1v1 WavePursuer vs HarmonicEvader": ({}, True),
    "2v2 random actions": ({"n_pursuers": 2, "n_evaders": 2}, False),
}


def line_of_sight_cost(setup: str, steps: int, warmup: int = 100) -> dict[str, float]:
    """What ``visibility="line_of_sight"`` costs per step, on the default cluttered map.

    The same episodes (seeds 0, 1, ...) are played with full visibility and under line of
    sight; the motion does not depend on the visibility (the scripted pair plays with full
    information, random actions are drawn from one seed), so both runs visit the same
    states. Each run times its steps (the env's step and the policies' actions), after
    ``warmup`` untimed steps; the line-of-sight run also times the sensing kernel
    (:func:`pursuit_env.sensing.sense`, every pair's line of sight and the memory) once
    more on each state it visits, alone.

    Parameters
    ----------
    setup : str
        A key of :data:`LOS_SETUPS`.
    steps : int
        Timed steps per run.

    Returns
    -------
    dict
        ``full_us`` and ``los_us`` (a step, microseconds), ``sense_us`` (the kernel alone
        per step) and the pairs tested per step, ``pairs``.
    """
    from agents import HarmonicEvader, WavePursuer
    from pursuit_env import pursuit_evasion_v0

    cfg, scripted = LOS_SETUPS[setup]
    out: dict[str, float] = {}
    for visibility in ("full", "line_of_sight"):
        env = pursuit_evasion_v0.parallel_env(visibility=visibility, **cfg)
        every = np.ones(1, dtype=bool)
        total = steps + warmup
        done, seed, elapsed, sensing = 0, 0, 0.0, 0.0
        while done < total:
            obs, _ = env.reset(seed=seed)
            rng = np.random.default_rng(seed)
            pol = {"pursuer_0": WavePursuer(), "evader_0": HarmonicEvader()} if scripted else {}
            for k, (aid, p) in enumerate(pol.items()):
                p.reset(env, aid, rng=np.random.default_rng(k))
            while env.agents and done < total:
                t0 = time.perf_counter()
                if scripted:
                    act = {a: pol[a].act(obs[a]) for a in env.agents}
                else:
                    act = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents}
                obs, *_ = env.step(act)
                t1 = time.perf_counter()
                if visibility != "full":
                    env.sim._sense(every)  # the same state sensed again, timed alone
                t2 = time.perf_counter()
                done += 1
                if done > warmup:
                    elapsed += t1 - t0
                    sensing += t2 - t1
            seed += 1
        out["full_us" if visibility == "full" else "los_us"] = 1e6 * elapsed / steps
        if visibility != "full":
            out["sense_us"] = 1e6 * sensing / steps
            n = len(env.possible_agents)
            out["pairs"] = n * (n - 1) / 2
    return out


def single_env(
    learner: str = "evader_0", opponents: str = "WavePursuer", observe_field: bool = False
) -> Any:
    """A ``SingleAgentEnv`` (default: evader_0 against WavePursuer), for ``SubprocVecEnv``."""
    from agents.envs import SingleAgentEnv

    return SingleAgentEnv(learner=learner, opponents=opponents, observe_field=observe_field)


def ppo_fps(venv: Any, timesteps: int, n_steps: int) -> float:
    """SB3 PPO frames per second learning ``timesteps`` steps on ``venv``."""
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", venv, n_steps=n_steps, batch_size=256, n_epochs=2, seed=0,
                device="cpu", verbose=0)  # fmt: skip
    t0 = time.perf_counter()
    model.learn(timesteps)
    return model.num_timesteps / (time.perf_counter() - t0)


# ------------------------------------------------------------------ 4. fields


def target_path(ws: Workspace, n: int, dt: float, seed: int = 0) -> np.ndarray:
    """A target wandering at 1 m/s for ``n`` steps of ``dt`` (clipped to free space)."""
    rng = np.random.default_rng(seed)
    p = ws.random_free_points(rng, 1)
    heading = rng.uniform(0, 2 * np.pi)
    out = []
    for _ in range(n):
        heading += rng.normal(0, 0.2)
        p = ws.clip_motion(p, dt * np.array([[np.cos(heading), np.sin(heading)]]))
        out.append(p[0].copy())
    return np.array(out)


def bench_harmonic(size: int, steps: int) -> dict[str, float]:
    """The harmonic step (eq. 36) on a ``size``-square cluttered map with a moving target:
    cached sparse Green's paths against assembling and solving the system each step."""
    cell = 0.25
    ws = make_map("cluttered", size=size * cell, n_obstacles=max(4, int(18 * (size / 128) ** 2)))
    path = target_path(ws, steps, 0.1)
    probe = ws.random_free_points(np.random.default_rng(1), 1)
    t0 = time.perf_counter()
    field = HarmonicField(ws)  # factorises A for this map
    field.reset(path[0])
    reset_s = time.perf_counter() - t0
    ours = []
    for p in path[1:]:
        t0 = time.perf_counter()
        field.step(0.1, p)
        field.gradient(probe)  # what a policy reads
        ours.append(time.perf_counter() - t0)
    n_naive = min(steps - 1, 15 if size >= 256 else 40)
    naive = []
    for p in path[1 : n_naive + 1]:
        t0 = time.perf_counter()
        ref = harmonic_direct(ws, p)
        naive.append(time.perf_counter() - t0)
    err = float(np.abs(HarmonicField(ws).reset(path[n_naive]).u - ref).max())
    cache = field.operator.cache
    return {
        "ours_ms": 1e3 * statistics.median(ours),
        "ours_mean_ms": 1e3 * statistics.fmean(ours),
        "naive_ms": 1e3 * statistics.median(naive),
        "max_abs_diff": err,
        "reset_ms": 1e3 * reset_s,
        "new_per_step": cache.misses / max(len(path), 1),
        "cache_mb": cache.nbytes / 2**20,
    }


def bench_green_entry(repeat: int) -> dict[str, float]:
    """One Green's-function vector by its sparse root path against a dense column solve."""
    ws = make_map("cluttered")
    A, cells, _, _ = build_operator(ws, "dirichlet", None, 0.0)
    field = HarmonicField(ws).reset(ws.random_free_points(np.random.default_rng(0), 1))
    cache = field.operator.cache
    rng = np.random.default_rng(2)
    js = iter(rng.choice(cells.n, size=10 * repeat + 10, replace=False))
    lu = spla.splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A")
    b = np.zeros(cells.n)
    b[cells.n // 2] = 1.0
    return {
        "sparse_path_us": 1e6 * median_time(lambda: cache.slots(np.array([next(js)])), repeat),
        "dense_column_us": 1e6 * median_time(lambda: lu.solve(b), repeat),
        "height": cache.factor.height,
        "n": cells.n,
    }


def bench_wave_step(repeat: int) -> tuple[float, int]:
    """Microseconds of one env step of the wave field at 128^2, and its substeps."""
    ws = make_map("cluttered")
    p = ws.random_free_points(np.random.default_rng(0), 1)[0]
    wave = WaveField(ws).reset(p)
    return 1e6 * median_time(lambda: wave.step(0.1, p), repeat), wave.substeps_for(0.1)


def bench_wave_copies(B: int, repeat: int) -> float:
    """Microseconds per copy of one env step of a ``B``-copy wave field (kernel only)."""
    ws = make_map("cluttered")
    pts = ws.random_free_points(np.random.default_rng(0), B)
    wave = WaveField(ws).reset(pts[0])
    wave.make_copies(B)
    for e in range(B):
        wave.start_copy(e, pts[e][None])
    targets = [pts[e][None] for e in range(B)]
    return 1e6 * median_time(lambda: wave.step_copies(0.1, targets), repeat) / B


# ------------------------------------------------------------------ 5. numba cost


def numba_cost() -> dict[str, float]:
    """Seconds to import the package and play the first env step, in fresh interpreters:
    cold (an empty numba cache: everything compiles) and warm (the on-disk cache)."""
    code = (
        "import time; t0 = time.perf_counter(); import pursuit_env, agents; "
        "t1 = time.perf_counter(); from pursuit_env import pursuit_evasion_v0; "
        "env = pursuit_evasion_v0.parallel_env(); obs, _ = env.reset(seed=0); "
        "pol = {'pursuer_0': agents.WavePursuer(), 'evader_0': agents.HarmonicEvader()}; "
        "[p.reset(env, a) for a, p in pol.items()]; "
        "env.step({a: pol[a].act(obs[a]) for a in env.agents}); t2 = time.perf_counter(); "
        "print(t1 - t0, t2 - t1)"
    )
    out = {}
    with tempfile.TemporaryDirectory() as cold:
        for name, env in (("cold", {"NUMBA_CACHE_DIR": cold}), ("warm", {})):
            res = subprocess.run(
                [sys.executable, "-c", code], capture_output=True, text=True, check=True,
                env={**os.environ, **env}, cwd=REPO,
            )  # fmt: skip
            imp, first = map(float, res.stdout.split())
            out[f"{name}_import_s"], out[f"{name}_first_step_s"] = imp, first
    return out
