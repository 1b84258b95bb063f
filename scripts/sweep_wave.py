"""Sensitivity of the wave pursuer to its ODE form, wave speed and damping.

Plays WavePursuer against chosen evaders on a map over seeds, for every combination of
the given ``--odes``, ``--wave-speeds`` and ``--dampings``, and prints a Markdown table of
capture rate, median capture time and mean distance. Episodes run in parallel
processes; the table does not depend on the number of processes.

Run:  python scripts/sweep_wave.py [--evaders StraightFlee HarmonicEvader] [--seeds 8]
      [--odes gradient] [--wave-speeds 5 10 20 40] [--dampings 0.5 2 8] [--map cluttered]
"""

from __future__ import annotations

import itertools
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

import agents as A
from pursuit_env import pursuit_evasion_v0
from pursuit_env.cli import ArgsParser, arg
from pursuit_env.rollout import run_episode


@dataclass(frozen=True)
class Args:
    evaders: list[str] = arg(["StraightFlee", "HarmonicEvader"], help="evader policy names")
    odes: list[str] = arg(
        ["gradient"], help="the wave pursuer's ODE forms", choices=["gradient", "paper", "lead"]
    )
    wave_speeds: list[float] = arg([5.0, 10.0, 20.0, 40.0], help="wave speeds a (m/s)")
    dampings: list[float] = arg([0.5, 2.0, 8.0], help="dampings gamma (1/s)")
    seeds: int = arg(8, help="seeds 0..N-1 per cell")
    map: str = arg("cluttered", help="the map preset")
    max_cycles: int = arg(600, help="steps of 0.1 s")
    evader_speed: float = arg(1.0, help="m/s (the pursuer runs 1 m/s)")
    processes: int = arg(2, help="worker processes")


def play(job: tuple) -> tuple[float | None, float]:
    ode, a, g, evader, seed, map_name, max_cycles, evader_speed = job
    env = pursuit_evasion_v0.parallel_env(
        map=map_name, max_cycles=max_cycles, evader_speed=evader_speed
    )
    pursuer = A.WavePursuer(ode=ode, wave_speed=a, damping=g)
    ep = run_episode(env, {"pursuer_0": pursuer, "evader_0": A.make_policy(evader)}, seed=seed)
    return ep.capture_time, float(np.nanmean(ep.min_distance))


def main(argv: list[str] | None = None) -> int:
    args = ArgsParser(Args, prog="sweep_wave.py", description=__doc__).parse(argv)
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
