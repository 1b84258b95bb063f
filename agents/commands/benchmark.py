"""Benchmark: a matrix of pursuers x evaders x speed ratios x maps x seeds.

Every cell plays ``--seeds`` episodes (seeds ``offset .. offset + N - 1``) and reports the
capture rate (with a Wilson 95% interval), the median time to capture, the mean and
minimum relative distance and the mean survival time of the evader. Episodes run in
parallel processes; every episode is seeded on its own, so the tables are the same
whatever the number of processes and whatever order the episodes finish in. The same
from Python, without this command: ``agents.benchmark.run_benchmark``.

Policies. A spec is ``Name`` or ``Name:key=value,key=value`` (a class of
``agents.POLICIES``; values parse as numbers where they can), e.g. ``WavePursuer:ode=paper``
or ``LinearTarget:speed=0.4,heading=2.0``, or a class of your own by dotted path,
``mypackage.policies.MyEvader:gain=2`` (importable from here). One spec plays every agent
of its team; for a team of several agents, specs joined by ``+`` give one per agent in
order (``WavePursuer+PurePursuit`` with ``"n_pursuers": 2``: pursuer_0, pursuer_1).

Maps. A preset (``cluttered``, ``maze:cell_size=0.5``; ``cluttered:seed=A..B`` is a family
of layouts, the episode seeded s on layout A + s mod (B - A + 1)), or a map file ``.txt``
(``#`` blocked, ``.`` free), ``.png`` (dark blocked) or ``.npy`` (a bool array), one
character, pixel or element a cell, with ``cell_size`` its only option (metres, default 1):
``mymap.png:cell_size=0.25``.

Env settings. ``--env-kwargs '{"n_pursuers": 2, "dt": 0.05}'`` takes any key of the env's
configuration (``pursuit_env.config.EnvConfig``: team sizes, speeds, ``dt``,
``capture_radius``, ``n_rays``, ``observe_field``, ...) except those with an option here
(maps, ``--max-cycles``, ``--no-terminate``). Speeds: each ``--speed-ratios`` value plays
the evaders at that ratio times the pursuer speed (``pursuer_speed``, default 1 m/s; the
fastest pursuer's when it is one per agent). ``evader_speed`` in ``--env-kwargs`` sets the
evader speeds itself; given together with ``--speed-ratios`` it is a conflict (exit
status 2), and the ratio recorded is the fastest evader's speed over the fastest
pursuer's. A key also given by its own option (``--observe-field``, ``--visibility``,
``--sensing-radius``, ``--observe-last-seen``) is a conflict too.

Every argument is checked before the first episode: map names and files, policy specs and
their parameters (each policy is built and reset on each map), env settings, speed
ratios, seeds and the output folder. A bad one gets one line on stderr and exit status 2.
A value given twice (``--speed-ratios 1 1.0``, a map or a policy spec repeated, ``a=1,b=2``
against ``b=2,a=1``) is refused the same way: a repeated cell would count its episodes
twice.

Outputs in ``--out-dir`` (made before the first episode): ``episodes.csv`` (one row per
episode, appended and flushed as each episode finishes, so an interrupt or a late error
keeps every finished episode; rewritten in the matrix's order at the end),
``summary.csv``, ``summary.md``, ``capture_rate.png`` and ``capture_rate.pdf`` (a heat map
per map and speed ratio, each cell its rate and 95% interval) and ``metadata.json`` (the
settings every episode shares, the env configuration of each map and ratio, and each
invocation: command, status, episodes played, time, the versions of the packages and
Python, and the git commit of the code, or null with the reason; standard JSON).

``--resume`` plays only the episodes that are not in ``episodes.csv`` yet (an episode is
its pursuer, evader, map, speed ratio and seed; ``--max-cycles``, ``--no-terminate``, the
env settings and the package version must be those of ``metadata.json``), then writes the
same tables as an uninterrupted run. It may add cells or seeds to a run, not drop them.
Without ``--resume``, the episodes of a finished run are replaced; those of an unfinished
one (interrupted, failed) are refused with exit status 2, so a forgotten ``--resume``
loses nothing. The tables of an earlier run are removed when a run starts: they are
written once every episode is in.

Exit status: 0 done; 1 an episode failed (the episodes that finished are kept); 2 a bad
argument; 130 interrupted (Ctrl-C; the episodes that finished are kept).

Worker processes start from a fresh interpreter (the ``forkserver`` start method, or
``spawn`` where there is none), not as forks of this one: a fork of a process that has
run torch's thread pool (e.g. after building a ``LearnedPolicy`` to check its spec)
hangs in its first large torch operation (:mod:`agents.pool`).

``--backend ray`` runs every episode as a Ray task instead (the ``ray`` extra): on a new
local Ray instance with ``--processes`` CPUs, or on the running cluster at ``--address``.
The episodes, their seeds and the order of the rows are the same, so the outputs are
identical to the process pool's. Relative ``path=`` values in policy specs and map files
are resolved against the directory the command runs in, so workers find the same files;
on a cluster every node must see them at that path.

Run:  pursuit-env benchmark --pursuers WavePursuer HarmonicPursuer
          --evaders HarmonicEvader RandomEvader --maps cluttered --speed-ratios 1.0 --seeds 10
      pursuit-env benchmark --pursuers WavePursuer+PurePursuit --evaders HarmonicEvader
          --env-kwargs '{"n_pursuers": 2, "pursuer_speed": 1.2}' --speed-ratios 1 1.5
      pursuit-env benchmark ... --resume   # after an interrupt: play the rest
      pursuit-env benchmark --backend ray --address auto ...   # on a Ray cluster
"""

from __future__ import annotations

import argparse
import json
import sys
import traceback
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.benchmark import (
    BenchmarkArgumentError,
    BenchmarkInterrupted,
    EpisodeFailed,
    describe,
    run_benchmark,
)
from agents.commands import command_line
from pursuit_env.cli import ArgsParser, arg, int_at_least, positive_float, positive_int

#: Exit statuses besides 0 and argparse's 2.
EXIT_FAILED, EXIT_INTERRUPTED = 1, 130


def json_object(text: str) -> dict[str, Any]:
    """An argparse ``type``: a JSON object, else a one-line error saying what is wrong."""
    try:
        value = json.loads(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(
            f"not valid JSON ({e}); give an object such as '{{\"n_pursuers\": 2}}'"
        ) from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(
            f"must be a JSON object of env settings (such as '{{\"dt\": 0.05}}'), got "
            f"{type(value).__name__} {text!r}"
        )
    return value


@dataclass(frozen=True)
class Args:
    pursuers: list[str] = arg(
        ["WavePursuer", "HarmonicPursuer"],
        help="pursuer team specs, one row each: Name[:key=value,...] or "
        "package.module.Class[:key=value,...] for every pursuer, or one per pursuer "
        "joined by + (A+B)",
        metavar="SPEC",
    )
    evaders: list[str] = arg(
        ["HarmonicEvader", "RandomEvader"],
        help="evader team specs, one column each (as for --pursuers)",
        metavar="SPEC",
    )
    maps: list[str] = arg(
        ["cluttered"],
        help="map specs: a preset, or preset:key=value,... with its options (cluttered:seed=7); "
        "seed=A..B is a family of layouts, the episode seeded s on layout A + s mod (B - A + 1); "
        "or a .txt, .png or .npy file (file.png:cell_size=0.5: metres per cell, else 1)",
        metavar="MAP",
    )
    speed_ratios: list[float] | None = arg(
        None,
        help="evader speed / pursuer speed (the pursuer_speed of --env-kwargs, default 1 "
        "m/s); each > 0 (default: 1; refused with evader_speed in --env-kwargs)",
        type=positive_float,
        metavar="RATIO",
    )
    seeds: int = arg(10, help="episodes per cell (>= 1)", type=positive_int)
    seed_offset: int = arg(0, help="the first seed (>= 0)", type=int_at_least(0))
    max_cycles: int = arg(
        500,
        help="steps per episode (of dt seconds: 0.1 unless --env-kwargs sets dt)",
        type=positive_int,
    )
    no_terminate: bool = arg(False, help="terminate_on_capture=False (lock experiments)")
    env_kwargs: dict | None = arg(
        None,
        help="env settings as a JSON object: any key of pursuit_env.config.EnvConfig "
        'but map and those with an option here, e.g. \'{"n_pursuers": 2, "dt": 0.05}\' '
        "(default: none, the env's defaults)",
        type=json_object,
        metavar="JSON",
    )
    observe_field: bool = arg(
        False,
        help="observe_field=True: the observations carry the field features (for learned "
        "policies trained with them; scripted policies do not read observations)",
    )
    visibility: str | None = arg(
        None,
        help="who sees whom: full, or line_of_sight through clutter (scripted policies "
        "see everything unless given information=observed) (default: full, the env's)",
        choices=["full", "line_of_sight"],
    )
    sensing_radius: float | None = arg(
        None, help="agents farther than this many metres are not seen (default: unlimited)",
        type=positive_float, metavar="M",
    )  # fmt: skip
    observe_last_seen: bool = arg(
        False, help="observe_last_seen=True: the observations carry the last sightings"
    )
    processes: int = arg(
        2,
        help="worker processes; with --backend ray, the CPUs of the local Ray instance",
        type=positive_int,
    )
    backend: str = arg(
        "process",
        help="a local process pool or Ray tasks (the 'ray' extra); same tables",
        choices=["process", "ray"],
    )
    address: str | None = arg(
        None,
        help="with --backend ray: a running Ray cluster to join (e.g. auto, 10.0.0.5:6379); "
        "default: a new local instance",
    )
    ship_code: bool = arg(
        False, help="with --backend ray: upload pursuit_env and agents to the cluster's workers"
    )
    out_dir: str = arg("results/benchmark", help="where the tables go (made if missing)")
    resume: bool = arg(
        False,
        help="play only the episodes not yet in OUT_DIR/episodes.csv (same settings; more "
        "cells or seeds are fine), then write the tables; without it a finished run's "
        "episodes.csv is replaced and an unfinished one refused",
    )
    no_plot: bool = arg(False, help="no capture_rate.png / capture_rate.pdf")


#: The env settings that have an option of their own, with its default.
OPTION_KEYS = {
    "observe_field": ("--observe-field", False),
    "visibility": ("--visibility", None),  # None: not given (full is the env's default)
    "sensing_radius": ("--sensing-radius", None),
    "observe_last_seen": ("--observe-last-seen", False),
}


def env_settings(ap: argparse.ArgumentParser, args: Args) -> dict[str, Any]:
    """``--env-kwargs`` with the options that set env keys; ``ap.error`` on a key given twice."""
    kwargs = dict(args.env_kwargs or {})
    for key, (option, default) in OPTION_KEYS.items():
        value = getattr(args, key)
        if value == default:
            continue
        if key in kwargs:
            ap.error(f"argument --env-kwargs: {key!r} is also given by {option}; give it once")
        kwargs[key] = value
    return kwargs


def main(argv: Sequence[str] | None = None, prog: str = "pursuit-env benchmark") -> int:
    """Run ``pursuit-env benchmark`` on ``argv`` (default ``sys.argv[1:]``); the exit status."""
    ap = ArgsParser(Args, prog=prog, description=__doc__)
    args = ap.parse(argv)
    command = command_line(prog, list(sys.argv[1:] if argv is None else argv))
    out = Path(args.out_dir)
    try:
        res = run_benchmark(
            args.pursuers,
            args.evaders,
            args.maps,
            seeds=args.seeds,
            seed_offset=args.seed_offset,
            speed_ratios=args.speed_ratios,
            env_kwargs=env_settings(ap, args),
            max_cycles=args.max_cycles,
            terminate_on_capture=not args.no_terminate,
            processes=args.processes,
            backend=args.backend,
            address=args.address,
            ship_code=args.ship_code,
            out_dir=out,
            resume=args.resume,
            plot=not args.no_plot,
            progress_bar=True,
            command=command,
        )
    except BenchmarkArgumentError as e:
        option = f"argument --{e.argument.replace('_', '-')}: " if e.argument else ""
        ap.error(f"{option}{e.message}")
    except BenchmarkInterrupted as e:
        print(
            f"\ninterrupted: {e.done} of {e.total} episodes are in {out / 'episodes.csv'}; "
            "rerun with --resume to play the rest",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    except EpisodeFailed as e:
        for job, exc in e.failures:
            what = describe(job) if job is not None else "a Ray task"
            print(f"error: the episode {what} failed:", file=sys.stderr)
            traceback.print_exception(exc, file=sys.stderr)
        print(
            f"error: {e.done} of {e.total} episodes are in {out / 'episodes.csv'}; fix the "
            "cause and rerun with --resume to play the rest",
            file=sys.stderr,
        )
        return EXIT_FAILED
    except KeyboardInterrupt:  # before the first episode: nothing to keep
        print("\ninterrupted before the first episode", file=sys.stderr)
        return EXIT_INTERRUPTED
    except ImportError as e:  # Ray failing to start
        print(f"{prog}: error: {' '.join(str(e).split())}", file=sys.stderr)
        return 2
    print(res.table)
    kept = f" ({res.kept} kept from {out / 'episodes.csv'})" if res.kept else ""
    if args.backend == "ray":
        where = f"the cluster at {args.address}" if args.address else "a local instance"
        print(
            f"\n{res.played} episodes in {res.elapsed_s:.0f} s as Ray tasks on {where} "
            f"({res.ray_cpus} CPUs){kept}; files in {out}/"
        )
    else:
        print(
            f"\n{res.played} episodes in {res.elapsed_s:.0f} s with {args.processes} "
            f"process(es){kept}; files in {out}/"
        )
    return 0
