"""Tuning of the wave pursuer: its ODE form, wave speed and damping, on the tuning set.

Plays WavePursuer against chosen evaders over the **tuning seeds** (1000..1007 by
default) on the **tuning map** (``cluttered`` seed 1), for every combination of the given
``--odes``, ``--wave-speeds`` and ``--dampings``, and prints a Markdown table of capture
rate, median capture time and mean distance. The tuning set is disjoint from the
reproduction's verdict seeds (0..19) and maps (``cluttered`` seed 0, ``ring_room``), see
``docs/paper/protocol.md`` and ``docs/tuning.md``; seeds that meet the verdict seeds
are refused. Episodes run in parallel processes; the table does not depend on the number
of processes.

Run:  pursuit-env sweep-wave [--evaders StraightFlee HarmonicEvader] [--seeds 8]
      [--seed-start 1000] [--odes gradient] [--wave-speeds 5 10 20 40] [--dampings 0.5 2 8]
      [--map cluttered] [--map-seed 1]
"""

from __future__ import annotations

import itertools
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

import agents as A
from agents.commands import checked_policy
from pursuit_env import pursuit_evasion_v0
from pursuit_env.cli import ArgsParser, arg, int_at_least, one_line, positive_float, positive_int
from pursuit_env.rollout import run_episode

#: The tuning set (docs/paper/protocol.md, section 1): seeds and map seed, disjoint from
#: the reproduction's verdict seeds 0..VERDICT_SEEDS_END-1 and its map (cluttered seed 0).
TUNING_SEED_START = 1000
TUNING_MAP_SEED = 1
VERDICT_SEEDS_END = 1000
#: The presets whose layout a seed draws (pursuit_env.maps.make_map).
SEEDED_MAPS = ("cluttered", "maze")


@dataclass(frozen=True)
class Args:
    evaders: list[str] = arg(["StraightFlee", "HarmonicEvader"], help="evader policy names")
    odes: list[str] = arg(
        ["gradient"], help="the wave pursuer's ODE forms", choices=["gradient", "paper", "lead"]
    )
    wave_speeds: list[float] = arg([5.0, 10.0, 20.0, 40.0], help="wave speeds a (m/s)")
    dampings: list[float] = arg([0.5, 2.0, 8.0], help="dampings gamma (1/s)")
    seeds: int = arg(8, help="seeds per cell, from --seed-start", type=positive_int)
    seed_start: int = arg(
        TUNING_SEED_START,
        help=f"the first tuning seed (>= {VERDICT_SEEDS_END}: disjoint from the verdict seeds)",
        type=int_at_least(VERDICT_SEEDS_END),
    )
    map: str = arg("cluttered", help="the map preset")
    map_seed: int = arg(
        TUNING_MAP_SEED,
        help="the map's layout seed for seeded presets (the tuning map; the verdicts use 0)",
        type=int_at_least(1),
    )
    max_cycles: int = arg(600, help="steps of 0.1 s", type=positive_int)
    evader_speed: float = arg(1.0, help="m/s (the pursuer runs 1 m/s)", type=positive_float)
    processes: int = arg(2, help="worker processes", type=positive_int)


def play(job: tuple) -> tuple[float | None, float]:
    ode, a, g, evader, seed, map_name, map_seed, max_cycles, evader_speed = job
    env = pursuit_evasion_v0.parallel_env(
        map=map_name,
        map_options={"seed": map_seed} if map_name in SEEDED_MAPS else {},
        max_cycles=max_cycles,
        evader_speed=evader_speed,
    )
    pursuer = A.WavePursuer(ode=ode, wave_speed=a, damping=g)
    ep = run_episode(env, {"pursuer_0": pursuer, "evader_0": A.make_policy(evader)}, seed=seed)
    return ep.capture_time, float(np.nanmean(ep.min_distance))


def main(argv: Sequence[str] | None = None, prog: str = "pursuit-env sweep-wave") -> int:
    ap = ArgsParser(Args, prog=prog, description=__doc__)
    args = ap.parse(argv)
    try:
        env = pursuit_evasion_v0.parallel_env(
            map=args.map,
            map_options={"seed": args.map_seed} if args.map in SEEDED_MAPS else {},
            evader_speed=args.evader_speed,
        )
    except (TypeError, ValueError) as e:
        ap.error(f"argument --map: {one_line(e)}")
    for spec in args.evaders:
        checked_policy(ap, "--evaders", spec, env, "evader_0")
    cells = list(itertools.product(args.evaders, args.odes, args.wave_speeds, args.dampings))
    seeds = list(range(args.seed_start, args.seed_start + args.seeds))
    jobs = [
        (ode, a, g, e, s, args.map, args.map_seed, args.max_cycles, args.evader_speed)
        for e, ode, a, g in cells
        for s in seeds
    ]
    if args.processes > 1:
        with ProcessPoolExecutor(args.processes) as ex:
            results = list(ex.map(play, jobs, chunksize=1))
    else:
        results = [play(j) for j in jobs]
    layout = f" (layout seed {args.map_seed})" if args.map in SEEDED_MAPS else ""
    print(
        f"Wave pursuer vs evaders on {args.map!r}{layout}, evader speed {args.evader_speed} m/s, "
        f"pursuer 1 m/s, {args.max_cycles} steps, tuning seeds {seeds[0]}..{seeds[-1]}\n"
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
