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
hangs in its first large torch operation.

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
import contextlib
import csv
import datetime
import importlib.util
import itertools
import json
import math
import multiprocessing
import os
import shlex
import signal
import sys
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

import agents
import pursuit_env
from pursuit_env import pursuit_evasion_v0
from pursuit_env.analysis import wilson_interval
from pursuit_env.jsonio import write_json
from pursuit_env.maps import make_map
from pursuit_env.rollout import run_episode

parse_spec = agents.parse_spec
make = agents.from_spec

#: Exit statuses besides 0 and argparse's 2.
EXIT_FAILED, EXIT_INTERRUPTED = 1, 130


@dataclass(frozen=True)
class Job:
    pursuer: str
    evader: str
    map: str
    speed_ratio: float
    seed: int
    max_cycles: int
    terminate_on_capture: bool


@dataclass(frozen=True)
class Result:
    pursuer: str
    evader: str
    map: str
    speed_ratio: float
    seed: int
    captured: bool
    capture_time: float
    survival_time: float
    mean_distance: float
    min_distance: float


#: The columns of ``episodes.csv``: the fields of :class:`Result`, in order.
COLUMNS = [f.name for f in fields(Result)]

EpisodeKey = tuple[str, str, str, float, int]


def episode_key(x: Job | Result) -> EpisodeKey:
    """What tells one row of ``episodes.csv`` from another (the rest is in metadata.json)."""
    return (x.pursuer, x.evader, x.map, x.speed_ratio, x.seed)


def build(spec: str, root: str | None = None):
    """The policy of ``spec``; with ``root``, a relative ``path=`` is taken from ``root``."""
    if root is None:
        return make(spec)
    name, kwargs = parse_spec(spec)
    if "path" in kwargs:
        kwargs["path"] = str(Path(root) / Path(kwargs["path"]).expanduser())
    return agents.make_policy(name, **kwargs)


def make_env(job: Job):
    """The env of ``job``'s episode (pursuer at 1 m/s, the evader at the speed ratio)."""
    return pursuit_evasion_v0.parallel_env(
        map=job.map,
        max_cycles=job.max_cycles,
        pursuer_speed=1.0,
        evader_speed=job.speed_ratio,
        terminate_on_capture=job.terminate_on_capture,
    )


def play(job: Job, root: str | None = None) -> Result:
    """Play one episode of ``job`` (policy paths relative to ``root``, default the cwd)."""
    env = make_env(job)
    ep = run_episode(
        env,
        {"pursuer_0": build(job.pursuer, root), "evader_0": build(job.evader, root)},
        seed=job.seed,
    )
    d = ep.min_distance
    cap = ep.capture_time
    return Result(
        job.pursuer,
        job.evader,
        job.map,
        job.speed_ratio,
        job.seed,
        cap is not None,
        math.nan if cap is None else cap,
        float(ep.times[-1]) if cap is None else cap,
        float(np.nanmean(d)),
        float(np.nanmin(d)),
    )


def summarise(results: list[Result]) -> list[dict]:
    keys = []
    for r in results:
        k = (r.pursuer, r.evader, r.map, r.speed_ratio)
        if k not in keys:
            keys.append(k)
    rows = []
    for k in keys:
        rs = [r for r in results if (r.pursuer, r.evader, r.map, r.speed_ratio) == k]
        caps = [r.capture_time for r in rs if r.captured]
        lo, hi = wilson_interval(len(caps), len(rs))
        rows.append(
            {
                "pursuer": k[0],
                "evader": k[1],
                "map": k[2],
                "speed_ratio": k[3],
                "episodes": len(rs),
                "capture_rate": len(caps) / len(rs),
                "capture_rate_lo": lo,
                "capture_rate_hi": hi,
                "median_capture_time": float(np.median(caps)) if caps else math.nan,
                "mean_distance": float(np.mean([r.mean_distance for r in rs])),
                "min_distance": float(np.min([r.min_distance for r in rs])),
                "mean_survival_time": float(np.mean([r.survival_time for r in rs])),
            }
        )
    return rows


def markdown(rows: list[dict]) -> str:
    out = [
        "| pursuer | evader | map | v_e / v_p | captured (95% CI) | median time to capture | mean distance | min distance | mean survival |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        med = "-" if math.isnan(r["median_capture_time"]) else f"{r['median_capture_time']:.1f} s"
        out.append(
            f"| {r['pursuer']} | {r['evader']} | {r['map']} | {r['speed_ratio']:g} | "
            f"{round(r['capture_rate'] * r['episodes'])}/{r['episodes']} "
            f"({r['capture_rate_lo']:.2f}-{r['capture_rate_hi']:.2f}) | {med} | "
            f"{r['mean_distance']:.2f} m | {r['min_distance']:.2f} m | {r['mean_survival_time']:.1f} s |"
        )
    return "\n".join(out)


def heatmap(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = sorted({(r["map"], r["speed_ratio"]) for r in rows})
    pursuers = list(dict.fromkeys(r["pursuer"] for r in rows))
    evaders = list(dict.fromkeys(r["evader"] for r in rows))
    fig, axes = plt.subplots(
        1,
        len(panels),
        figsize=(1.6 + 1.3 * len(evaders) * len(panels), 1.2 + 0.5 * len(pursuers)),
        squeeze=False,
        constrained_layout=True,
    )
    for ax, (m, ratio) in zip(axes[0], panels, strict=True):
        grid = np.full((len(pursuers), len(evaders)), np.nan)
        for r in rows:
            if (r["map"], r["speed_ratio"]) == (m, ratio):
                grid[pursuers.index(r["pursuer"]), evaders.index(r["evader"])] = r["capture_rate"]
        im = ax.imshow(grid, vmin=0, vmax=1, cmap="RdYlGn")
        for (i, j), v in np.ndenumerate(grid):
            if np.isfinite(v):
                ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=8)
        ax.set_xticks(range(len(evaders)), evaders, rotation=30, ha="right", fontsize=8)
        ax.set_yticks(range(len(pursuers)), pursuers, fontsize=8)
        ax.set_title(f"{m}, v_e/v_p = {ratio:g}", fontsize=9)
    fig.colorbar(im, ax=axes[0].tolist(), label="capture rate", shrink=0.8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ----------------------------------------------------------------------------- episodes.csv


def _parse_bool(text: str) -> bool:
    if text not in ("True", "False"):
        raise ValueError(f"expected True or False, got {text!r}")
    return text == "True"


#: How each column of ``episodes.csv`` reads back (csv writes floats with repr: exact).
_PARSE: dict[str, Callable[[str], Any]] = {
    "str": str,
    "int": int,
    "float": float,
    "bool": _parse_bool,
}


def result_of_row(row: dict[str, str]) -> Result:
    """The :class:`Result` of one ``episodes.csv`` row (ValueError naming a bad column)."""
    values = {}
    for f in fields(Result):
        try:
            values[f.name] = _PARSE[str(f.type)](row[f.name])
        except (TypeError, ValueError) as e:
            raise ValueError(f"column {f.name}: {e}") from None
    return Result(**values)


def read_episodes(path: Path) -> list[Result]:
    """The episodes recorded in ``path``.

    A last line without its newline is a row whose write was cut short (the process was
    killed mid-row): it is cut off the file, and its episode is played again.

    Raises
    ------
    ValueError
        The header is not :data:`COLUMNS`, a row does not parse, or an episode is there twice.
    """
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        keep = data.rfind(b"\n") + 1
        with open(path, "r+b") as fh:
            fh.truncate(keep)
        data = data[:keep]
        print(f"note: cut an incomplete last row off {path}", file=sys.stderr)
    lines = data.decode("utf-8").splitlines()
    if not lines:
        return []
    reader = csv.DictReader(lines)
    if reader.fieldnames != COLUMNS:
        raise ValueError(f"{path} has the columns {reader.fieldnames}, expected {COLUMNS}")
    out: list[Result] = []
    seen: set[EpisodeKey] = set()
    for line, row in enumerate(reader, start=2):
        try:
            r = result_of_row(row)
        except ValueError as e:
            raise ValueError(f"{path}, line {line}: {e}") from None
        if episode_key(r) in seen:
            raise ValueError(f"{path}, line {line}: episode {describe(r)} is there twice")
        seen.add(episode_key(r))
        out.append(r)
    return out


def write_episodes(path: Path, results: Sequence[Result]) -> None:
    """Write ``results`` to ``path`` in their order, through a temporary file (atomic)."""
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(asdict(r) for r in results)
    tmp.replace(path)


def describe(x: Job | Result) -> str:
    """One episode in words, for messages."""
    return f"{x.pursuer} vs {x.evader} on {x.map} at v_e/v_p = {x.speed_ratio:g}, seed {x.seed}"


# ----------------------------------------------------------------------------- arguments


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return value


def seed_int(text: str) -> int:
    """argparse type: an integer >= 0 (numpy seeds are non-negative)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def spec_identity(spec: str, root: str) -> tuple:
    """What makes two policy specs the same policy: the name and the parameters by value
    (``speed=1`` is ``speed=1.0``, the order does not count), a ``path`` resolved.

    A parameter spelled out at its default value is not recognised (that would need every
    policy's defaults): ``WavePursuer`` and ``WavePursuer:damping=12`` are two policies.
    """
    name, kwargs = parse_spec(spec)
    items = []
    for k, v in kwargs.items():
        if k == "path":
            v = str((Path(root) / Path(v).expanduser()).resolve())
        items.append((k, (type(v) is bool, v)))  # True == 1 in Python; not here
    return (name, frozenset(items))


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


def check_arguments(ap: argparse.ArgumentParser, args: argparse.Namespace, root: str) -> None:
    """Every check that needs no episode: maps, policies on each map, duplicates, backend.

    Each failure is ``ap.error`` (one line on stderr, exit status 2).
    """
    for option, specs in (("--pursuers", args.pursuers), ("--evaders", args.evaders)):
        for spec in specs:
            try:
                parse_spec(spec)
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
            make_map(m)
        except (TypeError, ValueError) as e:
            ap.error(f"argument --maps: {e}")
        for r in args.speed_ratios:
            job = Job("", "", m, r, args.seed_offset, args.max_cycles, not args.no_terminate)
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


def episode_settings(args: argparse.Namespace) -> dict:
    """What every episode of a run shares and ``episodes.csv`` does not say."""
    return {
        "max_cycles": args.max_cycles,
        "terminate_on_capture": not args.no_terminate,
        "pursuer_speed": 1.0,
        "pursuit_env": pursuit_env.__version__,
    }


def resume_from(
    ap: argparse.ArgumentParser, args: argparse.Namespace, out: Path, jobs: list[Job]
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
        f"{k}={settings.get(k)!r} there, {v!r} here" for k, v in now.items() if settings.get(k) != v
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


# ----------------------------------------------------------------------------- running


@contextlib.contextmanager
def _importable_in_workers() -> Iterator[None]:
    """Let fresh worker interpreters import this script by name while the pool runs.

    A worker unpickles :func:`play` and :class:`Job` by module name. Run as a script, the
    module is ``__main__`` and multiprocessing re-runs it there; loaded by path (as the
    tests do), its folder has to be on ``sys.path`` (workers copy the parent's).
    """
    here = str(Path(__file__).resolve().parent)
    if __name__ == "__main__" or here in sys.path:
        yield
        return
    sys.path.append(here)
    try:
        yield
    finally:
        sys.path.remove(here)


def worker_pool(processes: int) -> ProcessPoolExecutor:
    """Workers from a fresh interpreter (forkserver, else spawn) that ignore Ctrl-C.

    Not forks of this process: torch's OpenMP threads do not survive a fork, so a forked
    worker of a parent that has used them hangs in its first large torch operation.
    Ctrl-C is the parent's to handle: it stops the workers itself.
    """
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
    return ProcessPoolExecutor(
        processes,
        mp_context=ctx,
        initializer=signal.signal,
        initargs=(signal.SIGINT, signal.SIG_IGN),
    )


def _stop_workers(ex: ProcessPoolExecutor) -> None:
    """Cancel what has not started and end the workers now (for Ctrl-C)."""
    terminate = getattr(ex, "terminate_workers", None)  # Python >= 3.14
    if terminate is not None:
        terminate()
        return
    processes = list((getattr(ex, "_processes", None) or {}).values())
    ex.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        p.terminate()


Failures = list[tuple[Job | None, BaseException]]


def run_local(
    jobs: list[Job], processes: int, root: str, on_result: Callable[[Result], None]
) -> Failures:
    """Play ``jobs`` (in this process, or a pool of ``processes``), ``on_result`` as each ends.

    After the first failure no new episode starts; the ones under way finish and are kept.
    Returns the failed jobs with their exceptions. Ctrl-C stops the workers and raises
    ``KeyboardInterrupt``.
    """
    failures: Failures = []
    if processes == 1 or len(jobs) <= 1:
        for j in jobs:
            try:
                r = play(j, root)
            except Exception as e:
                failures.append((j, e))
                break
            on_result(r)
        return failures
    with _importable_in_workers(), worker_pool(min(processes, len(jobs))) as ex:
        futures: dict[Future, Job] = {ex.submit(play, j, root): j for j in jobs}
        try:
            for fut in as_completed(futures):
                if fut.cancelled():
                    continue
                exc = fut.exception()
                if exc is None:
                    on_result(fut.result())
                    continue
                failures.append((futures[fut], exc))
                for f in futures:
                    f.cancel()
        except BaseException:  # Ctrl-C, or on_result failing (a full disk)
            _stop_workers(ex)
            raise
    return failures


def play_task(job: dict, root: str) -> dict:
    """A Ray task's body: :func:`play` on plain data (dicts pickle the same everywhere)."""
    return asdict(play(Job(**job), root))


def run_ray(
    jobs: list[Job],
    num_cpus: int,
    address: str | None = None,
    ship_code: bool = False,
    on_result: Callable[[Result], None] | None = None,
) -> tuple[list[Result], int]:
    """Play ``jobs`` as Ray tasks (one CPU each); results in job order, and the CPUs used.

    Connects to ``address`` (a running cluster) or starts a local instance with
    ``num_cpus`` CPUs, and shuts down what it started. ``on_result`` is called as each
    episode finishes (in the order they finish).
    """
    from agents.rllib import init_ray

    ray, started = init_ray(address, num_cpus, ship_code=ship_code, rllib=False)
    try:
        module = sys.modules[__name__]
        if __name__ != "__main__":  # e.g. loaded from a path by the tests: not importable
            ray.cloudpickle.register_pickle_by_value(module)
        task = ray.remote(num_cpus=1)(play_task)
        root = os.getcwd()
        refs = [task.remote(asdict(j), root) for j in jobs]
        index = {ref: i for i, ref in enumerate(refs)}
        results: list[Result | None] = [None] * len(refs)

        def completed():  # in batches: one wait per result is quadratic in 10^4 tasks
            pending = list(refs)
            while pending:
                n = min(len(pending), 64)
                done, pending = ray.wait(pending, num_returns=n, timeout=0.5)
                yield from done

        for ref in completed():
            r = results[index[ref]] = Result(**ray.get(ref))
            if on_result is not None:
                on_result(r)
        cpus = int(ray.cluster_resources().get("CPU", 0))
    finally:
        if started:
            ray.shutdown()
    return results, cpus


def progress(total: int):
    """A progress bar on stderr with ``update()`` and ``close()`` (tqdm, when installed)."""
    try:
        from tqdm import tqdm

        return tqdm(total=total, desc="episodes", file=sys.stderr)
    except ImportError:  # pragma: no cover - tqdm comes with the train extra

        class _Silent:
            def update(self, n: int = 1) -> None:
                pass

            def close(self) -> None:
                pass

        return _Silent()


# ----------------------------------------------------------------------------- main


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="benchmark.py",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("--pursuers", nargs="+", default=["WavePursuer", "HarmonicPursuer"])
    ap.add_argument("--evaders", nargs="+", default=["HarmonicEvader", "RandomEvader"])
    ap.add_argument("--maps", nargs="+", default=["cluttered"])
    ap.add_argument(
        "--speed-ratios",
        nargs="+",
        type=positive_float,
        default=[1.0],
        help="evader speed / pursuer speed (1 m/s); each > 0",
    )
    ap.add_argument("--seeds", type=positive_int, default=10, help="episodes per cell (>= 1)")
    ap.add_argument("--seed-offset", type=seed_int, default=0, help="the first seed (>= 0)")
    ap.add_argument("--max-cycles", type=positive_int, default=500, help="steps of 0.1 s")
    ap.add_argument(
        "--no-terminate", action="store_true", help="terminate_on_capture=False (lock experiments)"
    )
    ap.add_argument(
        "--processes",
        type=positive_int,
        default=2,
        help="worker processes; with --backend ray, the CPUs of the local Ray instance",
    )
    ap.add_argument(
        "--backend",
        choices=["process", "ray"],
        default="process",
        help="a local process pool (default) or Ray tasks (the 'ray' extra); same tables",
    )
    ap.add_argument(
        "--address",
        default=None,
        help="with --backend ray: a running Ray cluster to join (e.g. auto, 10.0.0.5:6379); "
        "default: a new local instance",
    )
    ap.add_argument(
        "--ship-code",
        action="store_true",
        help="with --backend ray: upload pursuit_env and agents to the cluster's workers",
    )
    ap.add_argument("--out-dir", default="results/benchmark")
    ap.add_argument(
        "--resume",
        action="store_true",
        help="play only the episodes not yet in OUT_DIR/episodes.csv (same settings; more "
        "cells or seeds are fine), then write the tables; without it a finished run's "
        "episodes.csv is replaced and an unfinished one refused",
    )
    ap.add_argument("--no-plot", action="store_true")
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = parser()
    args = ap.parse_args(argv)
    if args.backend != "ray" and (args.address or args.ship_code):
        ap.error("--address and --ship-code go with --backend ray")
    root = os.getcwd()
    check_arguments(ap, args, root)
    jobs = [
        Job(p, e, m, r, args.seed_offset + s, args.max_cycles, not args.no_terminate)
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
