"""Speed of the field solvers, side by side with the naive way, as ratios.

Harmonic per-step update (a target moving at 1 m/s, dt = 0.05 s, on the cluttered map at
64^2, 128^2 and 256^2 cells): ours (factor once, cached Green's-function columns,
capacitance solve) against the naive way (assemble the matrix with the target rows and
call ``scipy.sparse.linalg.spsolve`` every step), with the largest difference between
the two. Then the column solve of the factorisation (cholespy against SciPy's SuperLU),
and one substep of the wave and diffusion fields.

Run:  python scripts/bench_speed.py [--quick] [--sizes 64 128 256]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable

import numpy as np
import scipy.sparse.linalg as spla

from pursuit_env.fields import DiffusionField, HarmonicField, WaveField, harmonic_direct
from pursuit_env.fields.harmonic import build_operator
from pursuit_env.fields.operators import factorize
from pursuit_env.maps import make_map

CELL = 0.25


def median_time(fn: Callable[[], object], repeat: int) -> float:
    """Median wall time of ``fn()`` in seconds over ``repeat`` calls (after one warm-up)."""
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def target_path(ws, n: int, seed: int = 0) -> np.ndarray:
    """A target wandering at 1 m/s for ``n`` steps of 0.05 s (clipped to free space)."""
    rng = np.random.default_rng(seed)
    p = ws.random_free_points(rng, 1)
    heading = rng.uniform(0, 2 * np.pi)
    out = []
    for _ in range(n):
        heading += rng.normal(0, 0.2)
        p = ws.clip_motion(p, 0.05 * np.array([[np.cos(heading), np.sin(heading)]]))
        out.append(p[0].copy())
    return np.array(out)


def bench_harmonic(size: int, steps: int) -> dict[str, float]:
    ws = make_map("cluttered", size=size * CELL, n_obstacles=max(4, int(18 * (size / 128) ** 2)))
    path = target_path(ws, steps)
    t0 = time.perf_counter()
    field = HarmonicField(ws)  # factorises A for this map
    field.reset(path[0])
    reset_s = time.perf_counter() - t0
    ours = []
    for p in path[1:]:
        t0 = time.perf_counter()
        field.step(0.05, p)
        field.u  # noqa: B018 - the full grid, as a renderer or an observation would read it
        ours.append(time.perf_counter() - t0)
    n_naive = min(steps, 15 if size >= 256 else 40)
    naive = []
    for p in path[1 : n_naive + 1]:
        t0 = time.perf_counter()
        ref = harmonic_direct(ws, p)
        naive.append(time.perf_counter() - t0)
    err = float(np.abs(HarmonicField(ws).reset(path[n_naive]).u - ref).max())
    cache = field.operator.cache
    return {
        "size": size,
        "ours_ms": 1e3 * statistics.median(ours),
        "ours_mean_ms": 1e3 * statistics.fmean(ours),
        "naive_ms": 1e3 * statistics.median(naive),
        "max_abs_diff": err,
        "reset_ms": 1e3 * reset_s,
        "cache_mb": cache.nbytes / 2**20,
        "new_columns_per_step": cache.misses / max(len(path), 1),
    }


def bench_column_solve(size: int, repeat: int) -> dict[str, float]:
    ws = make_map("cluttered", size=size * CELL, n_obstacles=max(4, int(18 * (size / 128) ** 2)))
    A, cells, _, _ = build_operator(ws, "dirichlet", None, 0.0)
    b = np.zeros(cells.n)
    b[cells.n // 2] = 1.0
    chol = factorize(A)
    lu = spla.splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A")
    return {
        "size": size,
        "cholespy_ms": 1e3 * median_time(lambda: chol.solve(b), repeat),
        "superlu_ms": 1e3 * median_time(lambda: lu.solve(b), repeat),
    }


def bench_substeps(size: int, repeat: int) -> dict[str, float]:
    ws = make_map("cluttered", size=size * CELL, n_obstacles=max(4, int(18 * (size / 128) ** 2)))
    p = ws.random_free_points(np.random.default_rng(0), 1)[0]
    wave = WaveField(ws).reset(p)
    diff = DiffusionField(ws).reset(p)
    return {
        "size": size,
        "wave_substep_us": 1e6 * median_time(lambda: wave._substep(wave.max_substep), repeat),
        "diffusion_substep_us": 1e6 * median_time(lambda: diff._substep(diff.max_substep), repeat),
        "wave_env_step_ms": 1e3 * median_time(lambda: wave.step(0.05, p), max(repeat // 10, 5)),
        "wave_substeps_per_step": wave.substeps_for(0.05),
        "diffusion_env_step_ms": 1e3
        * median_time(lambda: diff.step(0.05, p), max(repeat // 10, 5)),
        "diffusion_substeps_per_step": diff.substeps_for(0.05),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--sizes", type=int, nargs="+", default=[64, 128, 256], help="grid sizes (cells per side)"
    )
    ap.add_argument("--steps", type=int, default=400, help="moving-target steps per size")
    ap.add_argument(
        "--quick", action="store_true", help="a short run (sizes 64 and 128, fewer steps)"
    )
    args = ap.parse_args(argv)
    sizes, steps, repeat = args.sizes, args.steps, 200
    if args.quick:
        sizes, steps, repeat = [s for s in sizes if s <= 128] or [64], 60, 30

    print(f"# Field solver speed (cell {CELL} m, target at 1 m/s, dt 0.05 s; medians)\n")
    print("## Harmonic potential, per step with a moving target\n")
    print(
        "| grid | naive: assemble + spsolve | ours: cached Green's columns | speed-up | max abs diff | factor + first solve | new columns / step | column cache |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for s in sizes:
        r = bench_harmonic(s, steps)
        print(
            f"| {s}^2 | {r['naive_ms']:.2f} ms | {r['ours_ms']:.3f} ms (mean {r['ours_mean_ms']:.3f}) | "
            f"{r['naive_ms'] / r['ours_ms']:.0f}x | {r['max_abs_diff']:.1e} | {r['reset_ms']:.0f} ms | "
            f"{r['new_columns_per_step']:.2f} | {r['cache_mb']:.0f} MB |"
        )
    print("\n## One Green's-function column (forward + back substitution)\n")
    print("| grid | SciPy SuperLU (MMD) | cholespy | ratio |")
    print("|---|---|---|---|")
    for s in sizes:
        r = bench_column_solve(s, repeat)
        print(
            f"| {s}^2 | {r['superlu_ms']:.3f} ms | {r['cholespy_ms']:.3f} ms | {r['superlu_ms'] / r['cholespy_ms']:.1f}x |"
        )
    print("\n## Time-stepped fields (numpy slicing), default parameters\n")
    print(
        "| grid | wave substep | wave env step (substeps) | diffusion substep | diffusion env step (substeps) |"
    )
    print("|---|---|---|---|---|")
    for s in sizes:
        r = bench_substeps(s, repeat)
        print(
            f"| {s}^2 | {r['wave_substep_us']:.0f} us | {r['wave_env_step_ms']:.2f} ms ({r['wave_substeps_per_step']}) | "
            f"{r['diffusion_substep_us']:.0f} us | {r['diffusion_env_step_ms']:.2f} ms ({r['diffusion_substeps_per_step']}) |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
