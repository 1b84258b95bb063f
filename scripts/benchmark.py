"""Benchmark: a matrix of pursuers x evaders x speed ratios x maps x seeds.

Every cell plays ``--seeds`` episodes (seeds ``offset .. offset + N - 1``) and reports the
capture rate (with a Wilson 95% interval), the median time to capture, the mean and
minimum relative distance and the mean survival time of the evader. Episodes run in
parallel processes; every episode is seeded on its own, so the tables are the same
whatever the number of processes and whatever order the episodes finish in.

A policy is given as ``Name`` or ``Name:key=value,key=value`` (a class of
``agents.POLICIES``; values parse as numbers where they can), e.g.
``WavePursuer:ode=paper`` or ``LinearTarget:speed=0.4,heading=2.0``.

Every argument is checked before the first episode: map names, policy specs and their
parameters (each policy is built and reset on each map), speed ratios, seeds and the
output folder. A bad one gets one line on stderr and exit status 2. A value given twice
(``--speed-ratios 1 1.0``, a map or a policy spec repeated, ``a=1,b=2`` against
``b=2,a=1``) is refused the same way: a repeated cell would count its episodes twice.

Outputs in ``--out-dir`` (made before the first episode): ``episodes.csv`` (one row per
episode, appended and flushed as each episode finishes, so an interrupt or a late error
keeps every finished episode; rewritten in the matrix's order at the end),
``summary.csv``, ``summary.md``, ``capture_rate.png`` (a heat map per map and speed
ratio) and ``metadata.json`` (the settings every episode shares, and each invocation:
command, status, episodes played, time; standard JSON).

``--resume`` plays only the episodes that are not in ``episodes.csv`` yet (an episode is
its pursuer, evader, map, speed ratio and seed; ``--max-cycles``, ``--no-terminate`` and
the package version must be those of ``metadata.json``), then writes the same tables as
an uninterrupted run. It may add cells or seeds to a run, not drop them. Without
``--resume``, the episodes of a finished run are replaced; those of an unfinished one
(interrupted, failed) are refused with exit status 2, so a forgotten ``--resume`` loses
nothing. The tables of an earlier run are removed when a run starts: they are written
once every episode is in.

Exit status: 0 done; 1 an episode failed (the episodes that finished are kept); 2 a bad
argument; 130 interrupted (Ctrl-C; the episodes that finished are kept).

Worker processes start from a fresh interpreter (the ``forkserver`` start method, or
``spawn`` where there is none), not as forks of this one: a fork of a process that has
run torch's thread pool (e.g. after building a ``LearnedPolicy`` to check its spec)
hangs in its first large torch operation (:mod:`agents.pool`). The episodes, tables and
runners are :mod:`agents.benchmark`.

``--backend ray`` runs every episode as a Ray task instead (the ``ray`` extra): on a new
local Ray instance with ``--processes`` CPUs, or on the running cluster at ``--address``.
The episodes, their seeds and the order of the rows are the same, so the outputs are
identical to the process pool's. Relative ``path=`` values in policy specs are resolved
against the directory the script runs in, so workers find the same files; on a cluster
every node must see them at that path.

Run:  python scripts/benchmark.py --pursuers WavePursuer HarmonicPursuer
          --evaders HarmonicEvader RandomEvader --maps cluttered --speed-ratios 1.0 --seeds 10
      python scripts/benchmark.py ... --resume   # after an interrupt: play the rest
      python scripts/benchmark.py --backend ray --address auto ...   # on a Ray cluster
"""

from __future__ import annotations

import argparse
import csv
import datetime
import importlib.util
import itertools
import json
import os
import shlex
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

import agents
import pursuit_env
from agents.benchmark import (
    COLUMNS,
    EpisodeKey,
    Failures,
    Job,
    Result,
    build,
    describe,
    episode_key,
    heatmap,
    make_env,
    map_layout,
    markdown,
    progress,
    read_episodes,
    run_local,
    run_ray,
    spec_identity,
    summarise,
    write_episodes,
)
from pursuit_env.cli import ArgsParser, arg, int_at_least, positive_float, positive_int
from pursuit_env.jsonio import write_json
from pursuit_env.maps import make_map

#: Exit statuses besides 0 and argparse's 2.
EXIT_FAILED, EXIT_INTERRUPTED = 1, 130


@dataclass(frozen=True)
class Args:
    pursuers: list[str] = arg(
        ["WavePursuer", "HarmonicPursuer"], help="pursuer policy specs (Name or Name:key=value,...)"
    )
    evaders: list[str] = arg(["HarmonicEvader", "RandomEvader"], help="evader policy specs")
    maps: list[str] = arg(
        ["cluttered"],
        help="map specs: a preset, or preset:key=value,... with its options (cluttered:seed=7); "
        "seed=A..B is a family of layouts, the episode seeded s on layout A + s mod (B - A + 1)",
    )
    speed_ratios: list[float] = arg(
        [1.0], help="evader speed / pursuer speed (1 m/s); each > 0", type=positive_float
    )
    seeds: int = arg(10, help="episodes per cell (>= 1)", type=positive_int)
    seed_offset: int = arg(0, help="the first seed (>= 0)", type=int_at_least(0))
    max_cycles: int = arg(500, help="steps of 0.1 s", type=positive_int)
    no_terminate: bool = arg(False, help="terminate_on_capture=False (lock experiments)")
    observe_field: bool = arg(
        False,
        help="observe_field=True: the observations carry the field features (for learned "
        "policies trained with them; scripted policies do not read observations)",
    )
    visibility: str = arg(
        "full",
        help="who sees whom: full, or line_of_sight through clutter (scripted policies "
        "see everything unless given information=observed)",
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
        help="a local process pool (default) or Ray tasks (the 'ray' extra); same tables",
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
    out_dir: str = arg("results/benchmark", help="where the tables go")
    resume: bool = arg(
        False,
        help="play only the episodes not yet in OUT_DIR/episodes.csv (same settings; more "
        "cells or seeds are fine), then write the tables; without it a finished run's "
        "episodes.csv is replaced and an unfinished one refused",
    )
    no_plot: bool = arg(False, help="no capture_rate.png")


# --- checks before the first episode -------------------------------------------------------


def refuse_duplicates(
    ap: argparse.ArgumentParser, option: str, values: Sequence, identity: Callable = lambda v: v
) -> None:
    """``ap.error`` when two of ``values`` have the same ``identity``."""
    first: dict = {}
    for v in values:
        k = identity(v)
        if k in first:
            a, b = (f"{x:g}" if isinstance(x, float) else repr(x) for x in (first[k], v))
            same = f"{b} is given twice" if a == b else f"{a} and {b} are the same"
            ap.error(
                f"argument {option}: {same}; give each once (a repeated value would count a "
                "cell's episodes twice)"
            )
        first[k] = v


def check_arguments(ap: argparse.ArgumentParser, args: Args, root: str) -> None:
    """Every check that needs no episode: maps, policies on each map, duplicates, backend.

    Each failure is ``ap.error`` (one line on stderr, exit status 2).
    """
    for option, specs in (("--pursuers", args.pursuers), ("--evaders", args.evaders)):
        for spec in specs:
            try:
                agents.parse_spec(spec)
            except ValueError as e:
                ap.error(f"argument {option}: {e}")
        refuse_duplicates(ap, option, specs, lambda s: spec_identity(s, root))
    refuse_duplicates(ap, "--maps", args.maps)
    refuse_duplicates(ap, "--speed-ratios", args.speed_ratios)
    if args.backend == "ray" and importlib.util.find_spec("ray") is None:
        ap.error("argument --backend: ray needs the 'ray' extra (pip install -e '.[ray]')")
    envs = {}
    for m in args.maps:
        try:
            name, options = map_layout(m, args.seed_offset)
            make_map(name, **options)
        except (TypeError, ValueError) as e:
            ap.error(f"argument --maps: {e}")
        for r in args.speed_ratios:
            job = Job(
                "", "", m, r, args.seed_offset, args.max_cycles, not args.no_terminate,
                args.observe_field, args.visibility, args.sensing_radius,
                args.observe_last_seen,
            )  # fmt: skip
            try:
                envs.setdefault(m, make_env(job))
            except (TypeError, ValueError) as e:
                ap.error(f"map {m!r} at speed ratio {r:g}: {e}")
    for option, team, specs in (
        ("--pursuers", "pursuer", args.pursuers),
        ("--evaders", "evader", args.evaders),
    ):
        for spec in specs:
            try:
                policy = build(spec, root)
            except (ImportError, OSError, TypeError, ValueError) as e:
                ap.error(f"argument {option}: {spec}: {e}")
            if policy.team not in ("any", team):
                ap.error(f"argument {option}: {spec} plays the {policy.team} team, not the {team}s")
            for m, env in envs.items():  # parameters some policies check only at reset
                env.reset(seed=args.seed_offset)
                try:
                    policy.reset(env, f"{team}_0", rng=np.random.default_rng(0))
                except (ImportError, OSError, TypeError, ValueError) as e:
                    ap.error(f"argument {option}: {spec} on map {m}: {e}")


def make_out_dir(ap: argparse.ArgumentParser, out: Path) -> None:
    """Create ``out`` (and its parents) or ``ap.error`` saying why not."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        ap.error(f"argument --out-dir: cannot create {str(out)!r}: {e.strerror or e}")
    if not os.access(out, os.W_OK | os.X_OK):
        ap.error(f"argument --out-dir: {str(out)!r} is not writable")


#: Episode settings added after runs were made, with what a run without them played.
LATER_KEYS = {
    "observe_field": False,
    "visibility": "full",
    "sensing_radius": None,
    "observe_last_seen": False,
}


def episode_settings(args: Args) -> dict:
    """What every episode of a run shares and ``episodes.csv`` does not say."""
    return {
        "max_cycles": args.max_cycles,
        "terminate_on_capture": not args.no_terminate,
        "observe_field": args.observe_field,
        "visibility": args.visibility,
        "sensing_radius": args.sensing_radius,
        "observe_last_seen": args.observe_last_seen,
        "pursuer_speed": 1.0,
        "pursuit_env": pursuit_env.__version__,
    }


def resume_from(
    ap: argparse.ArgumentParser, args: Args, out: Path, jobs: list[Job]
) -> tuple[dict[EpisodeKey, Result], list[dict]]:
    """The episodes ``--resume`` keeps, and the earlier invocations from metadata.json.

    ``ap.error`` when they cannot be kept: another episode settings in metadata.json, no
    metadata.json, or rows this run would not play.
    """
    log, meta_path = out / "episodes.csv", out / "metadata.json"
    if not log.exists():
        return {}, []
    try:
        old = read_episodes(log)
    except (OSError, UnicodeDecodeError, ValueError) as e:
        ap.error(f"argument --resume: {e}")
    if not old:
        return {}, []
    try:
        meta = json.loads(meta_path.read_text())
        settings = meta["episode_settings"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        ap.error(
            f"argument --resume: {meta_path} does not say how the episodes in {log} were "
            f"played ({type(e).__name__}: {e}); use another --out-dir"
        )
    now = episode_settings(args)
    differ = [
        f"{k}={settings.get(k, LATER_KEYS.get(k))!r} there, {v!r} here"
        for k, v in now.items()
        if settings.get(k, LATER_KEYS.get(k)) != v
    ]
    if differ:
        ap.error(
            f"argument --resume: {log} was played with other settings ({'; '.join(differ)}); "
            "resume with the same ones or use another --out-dir"
        )
    wanted = {episode_key(j) for j in jobs}
    extra = [r for r in old if episode_key(r) not in wanted]
    if extra:
        ap.error(
            f"argument --resume: {log} holds {len(extra)} episode(s) this run would not play, "
            f"e.g. {describe(extra[0])}; resume with arguments that include them"
        )
    runs = meta.get("runs", [])
    return {episode_key(r): r for r in old}, runs if isinstance(runs, list) else []


def refuse_to_replace_unfinished(ap: argparse.ArgumentParser, out: Path) -> None:
    """``ap.error`` when ``out`` holds the episodes of a run that did not finish: a run
    without ``--resume`` would replace them. (A finished run, or files without this
    script's metadata.json, are replaced as always.)"""
    log = out / "episodes.csv"
    try:
        status = json.loads((out / "metadata.json").read_text())["runs"][-1]["status"]
        n = log.read_bytes().count(b"\n") - 1
    except (OSError, ValueError, KeyError, IndexError, TypeError):
        return
    if status != "complete" and n > 0:
        ap.error(
            f"argument --out-dir: {log} holds {n} episode(s) of an unfinished run ({status}); "
            "pass --resume to play the rest, or remove it to start again"
        )


# --- the run -------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    ap = ArgsParser(Args, prog="benchmark.py", description=__doc__)
    args = ap.parse(argv)
    if args.backend != "ray" and (args.address or args.ship_code):
        ap.error("--address and --ship-code go with --backend ray")
    root = os.getcwd()
    check_arguments(ap, args, root)
    jobs = [
        Job(
            p,
            e,
            m,
            r,
            args.seed_offset + s,
            args.max_cycles,
            not args.no_terminate,
            args.observe_field,
            args.visibility,
            args.sensing_radius,
            args.observe_last_seen,
        )  # fmt: skip
        for p, e, m, r in itertools.product(
            args.pursuers, args.evaders, args.maps, args.speed_ratios
        )
        for s in range(args.seeds)
    ]
    out = Path(args.out_dir)
    make_out_dir(ap, out)
    if args.resume:
        done, runs = resume_from(ap, args, out, jobs)
    else:
        refuse_to_replace_unfinished(ap, out)
        done, runs = {}, []
    todo = [j for j in jobs if episode_key(j) not in done]
    log = out / "episodes.csv"
    for name in ("summary.csv", "summary.md", "capture_rate.png"):  # tables of another run
        (out / name).unlink(missing_ok=True)
    command = "python scripts/benchmark.py " + shlex.join(
        argv if argv is not None else sys.argv[1:]
    )
    run: dict[str, Any] = {
        "command": command.rstrip(),
        "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "episodes": len(jobs),
        "kept": len(done),
        "played": 0,
        "status": "running",
        "elapsed_s": 0.0,
    }
    runs.append(run)

    def save_metadata() -> None:
        write_json(
            out / "metadata.json", {"episode_settings": episode_settings(args), "runs": runs}
        )

    t0 = time.perf_counter()
    save_metadata()
    bar = progress(len(todo))
    ray_cpus = 0
    with open(log, "a" if done else "w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=COLUMNS)
        if not done:
            writer.writeheader()
            fh.flush()

        def record(r: Result) -> None:
            writer.writerow(asdict(r))
            fh.flush()  # an interrupt or a late error keeps it
            done[episode_key(r)] = r
            run["played"] += 1
            bar.update(1)

        failures: Failures = []
        try:
            if args.backend == "ray":
                try:
                    _, ray_cpus = run_ray(
                        todo, args.processes, args.address, args.ship_code, record
                    )
                except ImportError as e:
                    bar.close()
                    run.update(status="failed", elapsed_s=time.perf_counter() - t0)
                    save_metadata()
                    print(f"error: {e}", file=sys.stderr)
                    return 2
                except Exception as e:  # a task failed: stop, keep what finished
                    failures = [(None, e)]
            else:
                failures = run_local(todo, args.processes, root, record)
        except KeyboardInterrupt:
            bar.close()
            run.update(status="interrupted", elapsed_s=time.perf_counter() - t0)
            save_metadata()
            print(
                f"\ninterrupted: {len(done)} of {len(jobs)} episodes are in {log}; "
                "rerun with --resume to play the rest",
                file=sys.stderr,
            )
            return EXIT_INTERRUPTED
        finally:
            bar.close()
    elapsed = time.perf_counter() - t0
    if failures:
        run.update(status="failed", elapsed_s=elapsed)
        save_metadata()
        for job, exc in failures:
            what = describe(job) if job is not None else "a Ray task"
            print(f"error: the episode {what} failed:", file=sys.stderr)
            traceback.print_exception(exc, file=sys.stderr)
        print(
            f"error: {len(done)} of {len(jobs)} episodes are in {log}; fix the cause and "
            "rerun with --resume to play the rest",
            file=sys.stderr,
        )
        return EXIT_FAILED
    results = [done[episode_key(j)] for j in jobs]
    write_episodes(log, results)  # the matrix's order, whatever order they finished in
    rows = summarise(results)
    with open(out / "summary.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    table = markdown(rows)
    (out / "summary.md").write_text(table + "\n")
    if not args.no_plot:
        heatmap(rows, out / "capture_rate.png")
    run.update(status="complete", elapsed_s=elapsed)
    save_metadata()
    print(table)
    kept = f" ({len(jobs) - len(todo)} kept from {log})" if len(todo) < len(jobs) else ""
    if args.backend == "ray":
        where = f"the cluster at {args.address}" if args.address else "a local instance"
        print(
            f"\n{len(todo)} episodes in {elapsed:.0f} s as Ray tasks on {where} "
            f"({ray_cpus} CPUs){kept}; files in {out}/"
        )
    else:
        print(
            f"\n{len(todo)} episodes in {elapsed:.0f} s with {args.processes} process(es){kept}; "
            f"files in {out}/"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
