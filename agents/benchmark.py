"""The benchmark's matrix: its episodes, their results, the tables, and the runners.

``scripts/benchmark.py`` is the command line (its arguments and checks, ``--resume``,
``metadata.json``); this module holds what it is built from:

- :class:`Job` (one episode: policy specs, map, speed ratio, seed) and :func:`play`, which
  builds its env and policies and plays it into a :class:`Result`;
- the tables: :func:`summarise` (per cell, with the Wilson interval of the capture
  rate), :func:`markdown` and :func:`heatmap`;
- ``episodes.csv``: :data:`COLUMNS`, :func:`read_episodes` and :func:`write_episodes`
  (floats written with ``repr``, so they read back exactly);
- the runners: :func:`run_local` (this process or a pool of fresh workers,
  :mod:`agents.pool`) and :func:`run_ray` (Ray tasks), which give the same results.

Every episode is seeded on its own, so the tables do not depend on the number of
processes or the order the episodes finish in.
"""

from __future__ import annotations

import csv
import math
import os
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import Future, as_completed
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

import agents
from pursuit_env import pursuit_evasion_v0
from pursuit_env.analysis import wilson_interval
from pursuit_env.rollout import run_episode

from .base import Policy
from .pool import fresh_worker_pool, stop_workers

__all__ = [
    "COLUMNS",
    "Job",
    "Result",
    "describe",
    "episode_key",
    "heatmap",
    "map_layout",
    "markdown",
    "play",
    "read_episodes",
    "run_local",
    "run_ray",
    "spec_identity",
    "summarise",
    "write_episodes",
]


@dataclass(frozen=True)
class Job:
    """One episode of the matrix: policy specs, map, evader speed (the pursuer runs 1 m/s),
    seed, steps of 0.1 s, ``terminate_on_capture``, ``observe_field``, and what the agents
    see (``visibility``, ``sensing_radius``, ``observe_last_seen``: issue 20)."""

    pursuer: str
    evader: str
    map: str
    speed_ratio: float
    seed: int
    max_cycles: int
    terminate_on_capture: bool
    #: The observations carry the field features (for learned policies trained with them).
    observe_field: bool = False
    visibility: str = "full"
    sensing_radius: float | None = None
    observe_last_seen: bool = False


@dataclass(frozen=True)
class Result:
    """What one episode did: a row of ``episodes.csv`` (times in s, distances in m; the
    capture time is NaN without a capture, the survival time then the episode's length)."""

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


def build(spec: str, root: str | None = None) -> Policy:
    """The policy of ``spec``; with ``root``, a relative ``path=`` is taken from ``root``."""
    if root is None:
        return agents.from_spec(spec)
    name, kwargs = agents.parse_spec(spec)
    if "path" in kwargs:
        kwargs["path"] = str(Path(root) / Path(kwargs["path"]).expanduser())
    return agents.make_policy(name, **kwargs)


def map_layout(spec: str, seed: int) -> tuple[str, dict[str, Any]]:
    """The preset and its options that the map spec ``spec`` gives the episode seeded ``seed``.

    A spec is ``NAME`` or ``NAME:key=value,...`` with the preset's options, e.g.
    ``cluttered:seed=7`` (one layout) or ``maze:cell_size=0.5``. ``seed=A..B`` is a
    family of layouts, for evaluation on maps a policy never trained on: the episode
    seeded ``s`` plays layout ``A + s mod (B - A + 1)``, so ``B - A + 1`` consecutive
    seeds play every layout once.

    Raises
    ------
    ValueError
        A malformed spec or range (the preset and its options are checked when the map
        is built).
    """
    name, _, rest = spec.partition(":")
    options: dict[str, Any] = {}
    for item in filter(None, rest.split(",")):
        key, eq, val = item.partition("=")
        if not eq or not key:
            raise ValueError(f"bad option {item!r} in map spec {spec!r}; use key=value")
        if key == "seed" and ".." in val:
            lo, _, hi = val.partition("..")
            try:
                a, b = int(lo), int(hi)
            except ValueError:
                raise ValueError(
                    f"map spec {spec!r}: seed range {val!r} must be A..B with integers A <= B"
                ) from None
            if not 0 <= a <= b:
                raise ValueError(f"map spec {spec!r}: seed range {val!r} needs 0 <= A <= B")
            options[key] = a + seed % (b - a + 1)
            continue
        options[key] = agents.parse_spec(f"x:{key}={val}")[1][key]
    return name, options


def make_env(job: Job) -> Any:
    """The env of ``job``'s episode (pursuer at 1 m/s, the evader at the speed ratio) on
    the layout its map spec gives its seed (:func:`map_layout`)."""
    name, options = map_layout(job.map, job.seed)
    return pursuit_evasion_v0.parallel_env(
        map=name,
        map_options=options,
        max_cycles=job.max_cycles,
        pursuer_speed=1.0,
        evader_speed=job.speed_ratio,
        terminate_on_capture=job.terminate_on_capture,
        observe_field=job.observe_field,
        visibility=job.visibility,
        sensing_radius=job.sensing_radius,
        observe_last_seen=job.observe_last_seen,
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
    """One row per cell (pursuer, evader, map, speed ratio), in the order of ``results``:
    the capture rate with its Wilson 95% interval, the median capture time, the mean and
    smallest distance and the mean survival time."""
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
    """The :func:`summarise` rows as a Markdown table (``summary.md``)."""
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
    """``capture_rate.png``: a heat map of the capture rate per map and speed ratio."""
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


# --- episodes.csv ---------------------------------------------------------------------------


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


def spec_identity(spec: str, root: str) -> tuple:
    """What makes two policy specs the same policy: the name and the parameters by value
    (``speed=1`` is ``speed=1.0``, the order does not count), a ``path`` resolved.

    A parameter spelled out at its default value is not recognised (that would need every
    policy's defaults): ``WavePursuer`` and ``WavePursuer:damping=12`` are two policies.
    """
    name, kwargs = agents.parse_spec(spec)
    items = []
    for k, v in kwargs.items():
        if k == "path":
            v = str((Path(root) / Path(v).expanduser()).resolve())
        items.append((k, (type(v) is bool, v)))  # True == 1 in Python; not here
    return (name, frozenset(items))


# --- running --------------------------------------------------------------------------------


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
    with fresh_worker_pool(min(processes, len(jobs)), ignore_interrupts=True) as ex:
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
            stop_workers(ex)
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


def progress(total: int) -> Any:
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
