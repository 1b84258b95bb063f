"""Threads sharing one Workspace: episodes bit for bit as played one after another.

Every field on a map shares that map's factored operators and their Green's path cache
(:mod:`pursuit_env.fields.harmonic`, :mod:`pursuit_env.fields.green`), which compiled
kernels write without the GIL. Before they were guarded, two threads playing
:func:`~pursuit_env.rollout.run_episode` on one map aborted the process (``free(): invalid
next size``, in ``GreenCache.capacitance``), raised "capacitance matrix is not positive
definite", or silently played other trajectories.

A crash would kill pytest itself, so each workload runs in a child process, this file run
as a script under ``faulthandler`` (``python -X faulthandler tests/test_threads.py ...``):
the test then reports the child's exit status and its traceback instead of aborting. The
child plays the episodes over threads on one map first (its caches cold, so the threads
fill them together), then the same seeds in sequence on a fresh map of the same layout,
and compares the positions bit for bit.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import threading
import time
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest

HERE = Path(__file__).resolve()
ROOT = HERE.parents[1]

#: Policy pairs (pursuer, evader) per workload: class names in :mod:`agents` and keywords.
#: "mixed" plays every field pursuer at once, episode ``s`` taking pair ``s % 3``, so
#: threads share one operator between different kinds of field (the wave and diffusion
#: fields start from the harmonic field of the same operator).
PAIRS: dict[str, list[tuple[str, dict, str, dict]]] = {
    "harmonic": [("HarmonicPursuer", {}, "HarmonicEvader", {})],
    "wave": [("WavePursuer", {}, "RandomEvader", {})],
    "diffusion": [("DiffusionPursuer", {}, "RandomEvader", {})],
    "mixed": [
        ("HarmonicPursuer", {}, "RandomEvader", {}),
        ("WavePursuer", {}, "HarmonicEvader", {}),
        ("DiffusionPursuer", {}, "HarmonicEvader", {}),
    ],
    # BVP-2: one operator per start, more per map than are kept, so threads also evict.
    "neumann": [("HarmonicPursuer", {"boundary": "neumann"}, "HarmonicEvader", {})],
}


def play(workload: str, ws: Any, seed: int, steps: int) -> np.ndarray:
    """Positions ``(T + 1, 2, 2)`` of one episode of ``workload`` on map ``ws``."""
    import agents
    from pursuit_env import pursuit_evasion_v0
    from pursuit_env.rollout import run_episode

    pursuer, p_kw, evader, e_kw = PAIRS[workload][seed % len(PAIRS[workload])]
    policies = {
        "pursuer_0": getattr(agents, pursuer)(**p_kw),
        "evader_0": getattr(agents, evader)(**e_kw),
    }
    env = pursuit_evasion_v0.parallel_env(map=ws, max_cycles=steps)
    return run_episode(env, policies, seed=seed).positions


def compare(
    workload: str, episodes: int, threads: int, steps: int, cache_bytes: int | None
) -> list[int]:
    """Seeds whose threaded episode differs from the sequential one (shape or any bit)."""
    from pursuit_env.fields import harmonic
    from pursuit_env.maps import make_map

    if cache_bytes is not None:  # a small Green's cache: the threads evict each other's
        harmonic.COLUMN_CACHE_BYTES = cache_bytes
    shared = make_map("cluttered", seed=3)
    with ThreadPoolExecutor(threads) as pool:
        threaded = list(pool.map(lambda s: play(workload, shared, s, steps), range(episodes)))
    fresh = make_map("cluttered", seed=3)  # its own operators: nothing cached by the threads
    sequential = [play(workload, fresh, s, steps) for s in range(episodes)]
    return [
        s
        for s, (a, b) in enumerate(zip(threaded, sequential, strict=True))
        if a.shape != b.shape or not np.array_equal(a, b, equal_nan=True)
    ]


def cache_calls(cache: Any, op: Any, tasks: list[tuple[np.ndarray, ...]]) -> list[np.ndarray]:
    """Every public reading call of a Green's cache, once per task (a rim, its weights,
    and cells to read), results in order."""
    index = op.cells.index.ravel()
    out = []
    for ids, w, cells in tasks:
        y, x = cache.capacitance(ids, w, 4.0, 1.0)
        out += [y, x, cache.read_cells(cells, index, x), cache.gram(ids)]
        out += [cache.combine(ids, y), cache.read(ids, x)]
    return out


def compare_cache(tasks_per_thread: int, threads: int) -> list[int]:
    """Threads hammering one Green's cache of 64 vectors (evicting each other's at almost
    every call) against the same calls in one thread on a cache that never evicts: the
    tasks whose results differ in any bit."""
    from pursuit_env.fields.green import GreenCache
    from pursuit_env.fields.harmonic import _operator, _rim_unknowns
    from pursuit_env.fields.operators import disc_weights
    from pursuit_env.maps import make_map

    ws = make_map("cluttered", seed=3)
    op = _operator(ws, "dirichlet", None, 0.0)
    rng = np.random.default_rng(11)
    tasks = []
    for p in ws.random_free_points(rng, threads * tasks_per_thread):
        flat, w = disc_weights(ws, p[None], 0.5, op.unknown)
        ids, w = _rim_unknowns(flat, w, ws.shape[1], op.cells.index.ravel())
        tasks.append((ids, w, flat[: rng.integers(1, 60)]))
    shared = GreenCache(op.cache.factor, max_bytes=0, min_columns=64)
    chunks = [tasks[t::threads] for t in range(threads)]
    with ThreadPoolExecutor(threads) as pool:
        threaded = list(pool.map(lambda c: cache_calls(shared, op, c), chunks))
    alone = GreenCache(op.cache.factor)
    per = len(threaded[0]) // len(chunks[0])
    differ = []
    for t, chunk in enumerate(chunks):
        reference = cache_calls(alone, op, chunk)
        for k in range(len(chunk)):
            got, ref = threaded[t][k * per : (k + 1) * per], reference[k * per : (k + 1) * per]
            if not all(np.array_equal(a, b) for a, b in zip(got, ref, strict=True)):
                differ.append(k * threads + t)
    return sorted(differ)


def run_child(*args: str, timeout: float = 600.0) -> subprocess.CompletedProcess:
    """This file as a script in a fresh interpreter, under faulthandler, warnings as errors."""
    cmd = [sys.executable, "-X", "faulthandler", "-W", "error", str(HERE), *args]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout)


def check_child(proc: subprocess.CompletedProcess) -> dict:
    """The child's report; fail with its exit status and stderr tail if it did not finish."""
    if proc.returncode != 0:
        lines = [ln for ln in proc.stderr.splitlines() if not ln.startswith("Extension modules")]
        head, tail = "\n".join(lines[:3]), "\n".join(lines[-30:])
        pytest.fail(f"child exited with status {proc.returncode}:\n{head}\n...\n{tail}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("workload", ["harmonic", "wave", "diffusion", "mixed"])
def test_two_threads_on_one_map_play_the_sequential_episodes(workload):
    """8 episodes over 2 threads sharing one map, each field policy: no crash, no error,
    and every trajectory equal bit for bit to the same seed played in sequence."""
    report = check_child(proc := run_child(workload, "--episodes", "8", "--steps", "120"))
    assert report["episodes"] == 8, proc.stdout
    assert report["differ"] == [], f"seeds {report['differ']} played other trajectories"


def test_threads_sharing_one_green_cache_get_the_single_thread_values():
    """Two threads on one small Green's cache, every public call (capacitance, read_cells,
    gram, combine, read): each result bit for bit that of one thread on a cache of its own."""
    report = check_child(proc := run_child("cache", "--episodes", "400"))
    assert report["episodes"] == 400, proc.stdout
    assert report["differ"] == [], f"tasks {report['differ'][:20]} gave other values"


class _YieldingDict(OrderedDict):
    """An OrderedDict that sleeps (lets other threads run) just before a move to the end
    and between the items of ``values()``: the windows a lock must cover, made wide."""

    def move_to_end(self, key: Any, last: bool = True) -> None:
        time.sleep(1e-4)
        super().move_to_end(key, last)

    def values(self):  # type: ignore[override]
        for v in super().values():
            time.sleep(1e-4)
            yield v


def test_operator_registry_under_threads(monkeypatch):
    """Threads look up, factor, register and evict the operators of one map (more starts
    than are kept) while listing them: no KeyError, no "mutated during iteration", and
    threads asking for a new operator at once all get the one registered.

    In-process: the registry is plain Python (no compiled kernel runs here). Before the
    lock, this raised one of the two errors within a few hundred calls."""
    from pursuit_env.fields import harmonic
    from pursuit_env.maps import make_map

    monkeypatch.setattr(harmonic, "OrderedDict", _YieldingDict)
    monkeypatch.setattr(harmonic, "COLUMN_CACHE_BYTES", 0)  # cheap caches
    ws = make_map("open", cell_size=2.0)  # 10 x 10
    starts = np.flatnonzero(ws.free.ravel())

    def hammer(t: int) -> None:
        rng = np.random.default_rng(t)
        for k in rng.choice(starts[:8], 150):
            op = harmonic._operator(ws, "neumann", int(k), 0.0)
            assert not op.unknown.ravel()[k]  # the operator of that start (pinned)
            harmonic.operator_cache_info()

    threads = 4
    with ThreadPoolExecutor(threads) as pool:
        for job in [pool.submit(hammer, t) for t in range(threads)]:
            job.result()
    assert len(harmonic._OPERATORS[ws]) == harmonic._MAX_OPERATORS
    build = harmonic.build_operator

    def slow_build(*args: Any) -> Any:  # every thread misses before the first registers
        time.sleep(0.05)
        return build(*args)

    monkeypatch.setattr(harmonic, "build_operator", slow_build)
    barrier = threading.Barrier(threads)

    def first_request(_: int) -> Any:
        barrier.wait()
        return harmonic._operator(ws, "neumann", int(starts[-1]), 0.0)

    with ThreadPoolExecutor(threads) as pool:
        ops = list(pool.map(first_request, range(threads)))
    assert all(op is ops[0] for op in ops)  # one operator, so one Green's cache
    assert harmonic._OPERATORS[ws][("neumann", int(starts[-1]), 0.0)] is ops[0]


@pytest.mark.slow
@pytest.mark.parametrize("workload", sorted(PAIRS))
def test_threads_stress_small_cache(workload):
    """Heavier: 24 full episodes over 4 threads, with Green's caches of 2 MB (about 350
    vectors at 128^2, against reads of up to 256 at once), so the threads evict each
    other's vectors every few steps; BVP-2 also evicts operators."""
    args = ["--episodes", "24", "--threads", "4", "--steps", "500", "--cache-bytes", "2000000"]
    report = check_child(run_child(workload, *args, timeout=1800.0))
    assert report["episodes"] == 24
    assert report["differ"] == []


def main(argv: list[str] | None = None) -> int:
    """The child: compare a threaded run with the sequential one, print a JSON report."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("workload", choices=[*sorted(PAIRS), "cache"])
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--steps", type=int, default=120)
    ap.add_argument("--cache-bytes", type=int, default=None)
    a = ap.parse_args(argv)
    if a.workload == "cache":  # --episodes: tasks per thread
        differ = compare_cache(a.episodes, a.threads)
    else:
        differ = compare(a.workload, a.episodes, a.threads, a.steps, a.cache_bytes)
    print(json.dumps({"workload": a.workload, "episodes": a.episodes, "differ": differ}))
    return 0  # finished: the caller reads the report


if __name__ == "__main__":
    # Run as a script, this folder comes first on the path, and its tests/agents would
    # shadow the agents package.
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != HERE.parent]
    sys.exit(main())
