"""Speed and memory, side by side with the naive way and with peer envs, as ratios.

Sections (each measured in this one run, so load on the machine hits both sides):

1. The env: ``pursuit_evasion_v0`` on the cluttered 128 x 128 map at the defaults
   (dt 0.1 s, wave speed 10 m/s, damping 12/s), WavePursuer against HarmonicEvader, both
   scripted, every field they read updated every step and observations built; against
   PettingZoo peers with no PDE under random actions: mpe2 ``simple_tag_v4`` (1 adversary,
   1 good agent; ``_v3`` before mpe2 1.2) and SISL ``pursuit_v6`` (defaults; ``_v5`` before
   PettingZoo 1.28), each labelled with its installed version. Peers need
   ``pip install -e '.[bench]'``; one that is missing or whose API changed gets one line.
2. The batched env: ``BatchedPursuitEnv`` (learner evader_0 against WavePursuer) at
   B = 1, 8, 64 against one ``SingleAgentEnv``, in env steps per second.
3. Training: stable-baselines3 PPO frames per second on the batched env against
   ``SubprocVecEnv`` over the same number of ``SingleAgentEnv`` processes.
4. Fields: the harmonic step (cached sparse Green's paths) against the naive way
   (assemble the matrix with the target rows, ``spsolve``), one Green's entry by sparse
   path against a dense column solve, and the substep kernel.
5. Memory (peak resident set, the Green's caches) and numba's cost at import and first
   call (cold: compiled into an empty cache; warm: loaded from the on-disk cache).

Run:  python scripts/bench_speed.py [--quick] [--no-train]
"""

from __future__ import annotations

import argparse
import functools
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable

import numpy as np
import scipy.sparse.linalg as spla

from pursuit_env.fields import HarmonicField, WaveField, harmonic_direct, operator_cache_info
from pursuit_env.fields.harmonic import build_operator
from pursuit_env.maps import make_map

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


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


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text[:160]}"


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
            notes.append(f"{label}: not installed (pip install -e '.[bench]')")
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
                errors.append(f"{name}: {_one_line(exc)}")
                continue
            out[f"{package}.{name} ({dist} {ver})"] = make
            break
        else:
            notes.append(f"{label} ({dist} {ver}) unusable: " + "; ".join(errors))
    return out, notes


# ------------------------------------------------------------------ 2-3. batching, training


def single_agent_steps_per_second(steps: int) -> float:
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


def _single_env():
    from agents.envs import SingleAgentEnv

    return SingleAgentEnv(learner="evader_0", opponents="WavePursuer")


def ppo_fps(venv, timesteps: int, n_steps: int) -> float:
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", venv, n_steps=n_steps, batch_size=256, n_epochs=2, seed=0,
                device="cpu", verbose=0)  # fmt: skip
    t0 = time.perf_counter()
    model.learn(timesteps)
    return model.num_timesteps / (time.perf_counter() - t0)


# ------------------------------------------------------------------ 4. fields


def target_path(ws, n: int, dt: float, seed: int = 0) -> np.ndarray:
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


def bench_wave_step(repeat: int) -> float:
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
                env={**os.environ, **env}, cwd=ROOT,
            )  # fmt: skip
            imp, first = map(float, res.stdout.split())
            out[f"{name}_import_s"], out[f"{name}_first_step_s"] = imp, first
    return out


# ------------------------------------------------------------------ report


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true", help="a short run (for the tests)")
    ap.add_argument("--no-train", action="store_true", help="skip the PPO section")
    args = ap.parse_args(argv)
    q = args.quick
    steps = 300 if q else 3000
    rows: list[str] = []

    def emit(line: str = "") -> None:
        print(line, flush=True)
        rows.append(line)

    emit("# pursuit-env speed (medians; one run, so peers see the same machine load)\n")
    emit("## 1. The env: WavePursuer vs HarmonicEvader, cluttered 128^2, defaults\n")
    from pursuit_env import pursuit_evasion_v0

    found, peer_notes = peers()
    rounds = 1 if q else 3
    emit(f"Medians of {rounds} rounds; each round runs every env once, in turn, so a change in "
         "the machine's load falls on all of them.\n")  # fmt: skip
    runs: dict[str, list[float]] = {}
    info: dict[str, int] = {}
    for _ in range(rounds):
        sps, info = ours_steps_per_second(steps)
        runs.setdefault("ours", []).append(sps)
        runs.setdefault("random", []).append(
            peer_steps_per_second(pursuit_evasion_v0.parallel_env, steps)
        )
        for name, make in list(found.items()):
            n = steps if "tag" in name else max(steps // 10, 50)
            try:
                sps_peer = peer_steps_per_second(make, n)
            except Exception as exc:  # a peer's API changed mid-run: one line, not a traceback
                peer_notes.append(f"{name} failed while stepping: {_one_line(exc)}")
                del found[name]
                runs.pop(name, None)
                continue
            runs.setdefault(name, []).append(sps_peer)
    med = {k: statistics.median(v) for k, v in runs.items()}
    ours = med["ours"]

    def spread(k: str) -> str:
        return f"{min(runs[k]):,.0f}-{max(runs[k]):,.0f}"

    emit("| env | steps/s | range | ours / env |")
    emit("|---|---|---|---|")
    emit(
        f"| pursuit_evasion_v0 (2 PDE fields per step, scripted) | {ours:,.0f} | {spread('ours')} | 1.00 |"
    )
    emit(f"| pursuit_evasion_v0, random actions (no planner, no field) | {med['random']:,.0f} | "
         f"{spread('random')} | {ours / med['random']:.2f} |")  # fmt: skip
    for name in found:
        emit(
            f"| {name}, random actions | {med[name]:,.0f} | {spread(name)} | {ours / med[name]:.2f} |"
        )
    for note in peer_notes:
        emit(f"\nPeer not measured: {note}")

    emit("\n## 2. Batched env (learner evader_0 vs WavePursuer), env steps/s\n")
    single = single_agent_steps_per_second(steps)
    emit("| env | threads | env steps/s | / SingleAgentEnv |")
    emit("|---|---|---|---|")
    emit(f"| SingleAgentEnv | 1 | {single:,.0f} | 1.0x |")
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
    for B in (1, 8) if q else (1, 8, 64):
        for threads in sorted({1, cpus}):
            if B == 1 and threads > 1:
                continue
            sps = batched_steps_per_second(B, steps * (4 if B > 1 else 1), threads)
            emit(f"| BatchedPursuitEnv B={B} | {threads} | {sps:,.0f} | {sps / single:.1f}x |")
    B = 8 if q else 64
    per_copy = bench_wave_copies(B, 3 if q else 10)
    emit(f"\nThe floor: the wave field alone (6 substeps of the 128^2 grid, compiled kernel, "
         f"1 thread) takes {per_copy:.0f} us per copy per step at B={B}, against "
         f"{1e6 / single:.0f} us for a whole SingleAgentEnv step: a batch cannot exceed "
         f"{1e6 / single / per_copy:.1f}x per thread.")  # fmt: skip

    if not args.no_train:
        from stable_baselines3.common.vec_env import SubprocVecEnv

        from agents.envs import BatchedPursuitEnv

        B = 4 if q else 8
        ts, n_steps = (512, 64) if q else (16384, 256)
        emit(f"\n## 3. Training: SB3 PPO, {B} envs, {ts:,} steps\n")
        emit("| vec env | frames/s | ratio |")
        emit("|---|---|---|")
        sub = SubprocVecEnv([_single_env for _ in range(B)])
        sub_fps = ppo_fps(sub, ts, n_steps)
        sub.close()
        bat_fps = ppo_fps(
            BatchedPursuitEnv(B, learner="evader_0", opponents="WavePursuer"), ts, n_steps
        )
        emit(f"| SubprocVecEnv x {B} SingleAgentEnv | {sub_fps:,.0f} | 1.0x |")
        emit(f"| BatchedPursuitEnv B={B} | {bat_fps:,.0f} | {bat_fps / sub_fps:.1f}x |")

    emit("\n## 4. Fields\n")
    emit(
        "| harmonic step, moving target (1 m/s, dt 0.1 s) | naive: assemble + spsolve | ours: sparse Green's paths | speed-up | max abs diff | factor + first solve | new paths / step | cache |"
    )
    emit("|---|---|---|---|---|---|---|---|")
    for s in (64, 128) if q else (64, 128, 256):
        r = bench_harmonic(s, 40 if q else 300)
        emit(
            f"| {s}^2 | {r['naive_ms']:.2f} ms | {r['ours_ms']:.3f} ms (mean {r['ours_mean_ms']:.3f}) | "
            f"{r['naive_ms'] / r['ours_ms']:.0f}x | {r['max_abs_diff']:.1e} | {r['reset_ms']:.0f} ms | "
            f"{r['new_per_step']:.2f} | {r['cache_mb']:.0f} MB |"
        )
    g = bench_green_entry(30 if q else 300)
    emit(f"\nOne Green's-function vector at 128^2 ({g['n']:,} unknowns): sparse root path "
         f"(at most {g['height']} entries) {g['sparse_path_us']:.0f} us against a dense column "
         f"(SuperLU solve) {g['dense_column_us']:.0f} us: "
         f"{g['dense_column_us'] / g['sparse_path_us']:.1f}x.")  # fmt: skip
    w, n = bench_wave_step(30 if q else 300)
    emit(f"Wave field env step at 128^2 ({n} substeps, compiled kernel): {w:.0f} us.")

    emit("\n## 5. Memory and compilation\n")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    emit(f"Peak resident set of this run: {peak:,.0f} MB. Green's caches of section 1's env: "
         f"{info['operators']} factorised operators, {info['column_cache_bytes'] / 2**20:.0f} MB "
         f"(bounded: 32 MB per operator, at most 4 operators per map), "
         f"{info['columns_solved']:,} paths solved, {info['columns_reused']:,} reused.")  # fmt: skip
    if not q:
        c = numba_cost()
        emit(f"numba: import {c['warm_import_s']:.2f} s and first env step "
             f"{c['warm_first_step_s']:.2f} s from the on-disk cache; with an empty cache "
             f"(first use after install) import {c['cold_import_s']:.2f} s and first step "
             f"{c['cold_first_step_s']:.2f} s (compiling every kernel).")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
