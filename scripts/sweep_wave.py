"""Sensitivity of the wave pursuer to its ODE form, wave speed and damping.

Plays WavePursuer against chosen evaders on a map over seeds, for every combination of
the given ``--odes``, ``--wave-speeds`` and ``--dampings``, and prints a Markdown table of
capture rate, median capture time and mean distance. Episodes run in parallel
processes; the table does not depend on the number of processes.

Run:  python scripts/sweep_wave.py [--evaders StraightFlee HarmonicEvader] [--seeds 8]
      [--odes gradient] [--wave-speeds 5 10 20 40] [--dampings 0.5 2 8] [--map cluttered]
"""

from __future__ import annotations

import argparse
import itertools
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

import agents as A
from pursuit_env import pursuit_evasion_v0
from pursuit_env.rollout import run_episode


def play(job: tuple) -> tuple[float | None, float]:
    ode, a, g, evader, seed, map_name, max_cycles, evader_speed = job
    env = pursuit_evasion_v0.parallel_env(
        map=map_name, max_cycles=max_cycles, evader_speed=evader_speed
    )
    pursuer = A.WavePursuer(ode=ode, wave_speed=a, damping=g)
    ep = run_episode(env, {"pursuer_0": pursuer, "evader_0": A.make_policy(evader)}, seed=seed)
    return ep.capture_time, float(np.nanmean(ep.min_distance))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--evaders", nargs="+", default=["StraightFlee", "HarmonicEvader"])
    ap.add_argument(
        "--odes", nargs="+", default=["gradient"], choices=["gradient", "paper", "lead"]
    )
    ap.add_argument("--wave-speeds", nargs="+", type=float, default=[5.0, 10.0, 20.0, 40.0])
    ap.add_argument("--dampings", nargs="+", type=float, default=[0.5, 2.0, 8.0])
    ap.add_argument("--seeds", type=int, default=8, help="seeds 0..N-1 per cell")
    ap.add_argument("--map", default="cluttered")
    ap.add_argument("--max-cycles", type=int, default=600)
    ap.add_argument("--evader-speed", type=float, default=1.0)
    ap.add_argument("--processes", type=int, default=2)
    args = ap.parse_args(argv)
    cells = list(itertools.product(args.evaders, args.odes, args.wave_speeds, args.dampings))
    jobs = [
        (ode, a, g, e, s, args.map, args.max_cycles, args.evader_speed)
        for e, ode, a, g in cells
        for s in range(args.seeds)
    ]
    if args.processes > 1:
        with ProcessPoolExecutor(args.processes) as ex:
            results = list(ex.map(play, jobs, chunksize=1))
    else:
        results = [play(j) for j in jobs]
    print(
        f"Wave pursuer vs evaders on {args.map!r}, evader speed {args.evader_speed} m/s, pursuer 1 m/s, "
        f"{args.max_cycles} steps, seeds 0..{args.seeds - 1}\n"
    )
    print(
        "| evader | ode | wave_speed | damping | captured | median capture time | mean distance |"
    )
    print("|---|---|---|---|---|---|---|")
    for k, (e, ode, a, g) in enumerate(cells):
        res = results[k * args.seeds : (k + 1) * args.seeds]
        caps = [c for c, _ in res if c is not None]
        med = f"{np.median(caps):.1f} s" if caps else "-"
        print(
            f"| {e} | {ode} | {a:g} | {g:g} | {len(caps)}/{args.seeds} | {med} | {np.mean([d for _, d in res]):.2f} m |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
