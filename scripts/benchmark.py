"""Benchmark: a matrix of pursuers x evaders x speed ratios x maps x seeds.

Every cell plays ``--seeds`` episodes (seeds ``offset .. offset + N - 1``) and reports the
capture rate (with a Wilson 95% interval), the median time to capture, the mean and
minimum relative distance and the mean survival time of the evader. Episodes run in
parallel processes; every episode is seeded on its own, so the tables are the same
whatever the number of processes.

A policy is given as ``Name`` or ``Name:key=value,key=value`` (a class of
``agents.POLICIES``; values parse as numbers where they can), e.g.
``WavePursuer:ode=paper`` or ``LinearTarget:speed=0.4,heading=2.0``.

Outputs in ``--out-dir``: ``episodes.csv`` (one row per episode), ``summary.csv``,
``summary.md`` and ``capture_rate.png`` (a heat map per map and speed ratio).

``--backend ray`` runs every episode as a Ray task instead (the ``ray`` extra): on a new
local Ray instance with ``--processes`` CPUs, or on the running cluster at ``--address``.
The episodes, their seeds and the order of the rows are the same, so the outputs are
identical to the process pool's. Relative ``path=`` values in policy specs are resolved
against the directory the script runs in, so workers find the same files; on a cluster
every node must see them at that path.

Run:  python scripts/benchmark.py --pursuers WavePursuer HarmonicPursuer
          --evaders HarmonicEvader RandomEvader --maps cluttered --speed-ratios 1.0 --seeds 10
      python scripts/benchmark.py --backend ray --address auto ...   # on a Ray cluster
"""

from __future__ import annotations

import argparse
import csv
import itertools
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

import agents
from pursuit_env import pursuit_evasion_v0
from pursuit_env.analysis import wilson_interval
from pursuit_env.rollout import run_episode

parse_spec = agents.parse_spec
make = agents.from_spec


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


def build(spec: str, root: str | None = None):
    """The policy of ``spec``; with ``root``, a relative ``path=`` is taken from ``root``."""
    if root is None:
        return make(spec)
    name, kwargs = parse_spec(spec)
    if "path" in kwargs:
        kwargs["path"] = str(Path(root) / Path(kwargs["path"]).expanduser())
    return agents.make_policy(name, **kwargs)


def play(job: Job, root: str | None = None) -> Result:
    """Play one episode of ``job`` (policy paths relative to ``root``, default the cwd)."""
    env = pursuit_evasion_v0.parallel_env(
        map=job.map,
        max_cycles=job.max_cycles,
        pursuer_speed=1.0,
        evader_speed=job.speed_ratio,
        terminate_on_capture=job.terminate_on_capture,
    )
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


def play_task(job: dict, root: str) -> dict:
    """A Ray task's body: :func:`play` on plain data (dicts pickle the same everywhere)."""
    return asdict(play(Job(**job), root))


def run_ray(
    jobs: list[Job], num_cpus: int, address: str | None = None, ship_code: bool = False
) -> tuple[list[Result], int]:
    """Play ``jobs`` as Ray tasks (one CPU each); results in job order, and the CPUs used.

    Connects to ``address`` (a running cluster) or starts a local instance with
    ``num_cpus`` CPUs, and shuts down what it started.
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

        for ref in progress(completed(), len(refs)):
            results[index[ref]] = Result(**ray.get(ref))
        cpus = int(ray.cluster_resources().get("CPU", 0))
    finally:
        if started:
            ray.shutdown()
    return results, cpus


def progress(iterable, total: int):
    try:
        from tqdm import tqdm

        return tqdm(iterable, total=total, desc="episodes", file=sys.stderr)
    except ImportError:  # pragma: no cover - tqdm comes with the train extra
        return iterable


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--pursuers", nargs="+", default=["WavePursuer", "HarmonicPursuer"])
    ap.add_argument("--evaders", nargs="+", default=["HarmonicEvader", "RandomEvader"])
    ap.add_argument("--maps", nargs="+", default=["cluttered"])
    ap.add_argument(
        "--speed-ratios",
        nargs="+",
        type=float,
        default=[1.0],
        help="evader speed / pursuer speed (1 m/s)",
    )
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--seed-offset", type=int, default=0)
    ap.add_argument("--max-cycles", type=int, default=500, help="steps of 0.1 s")
    ap.add_argument(
        "--no-terminate", action="store_true", help="terminate_on_capture=False (lock experiments)"
    )
    ap.add_argument(
        "--processes",
        type=int,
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
    ap.add_argument("--no-plot", action="store_true")
    args = ap.parse_args(argv)
    if args.backend != "ray" and (args.address or args.ship_code):
        ap.error("--address and --ship-code go with --backend ray")
    for spec in args.pursuers + args.evaders:
        make(spec)  # fail fast on a bad spec
    jobs = [
        Job(p, e, m, r, args.seed_offset + s, args.max_cycles, not args.no_terminate)
        for p, e, m, r in itertools.product(
            args.pursuers, args.evaders, args.maps, args.speed_ratios
        )
        for s in range(args.seeds)
    ]
    t0 = time.perf_counter()
    if args.backend == "ray":
        try:
            results, ray_cpus = run_ray(jobs, args.processes, args.address, args.ship_code)
        except ImportError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
    elif args.processes > 1:
        with ProcessPoolExecutor(args.processes) as ex:
            results = list(progress(ex.map(play, jobs, chunksize=1), len(jobs)))
    else:
        results = [play(j) for j in progress(jobs, len(jobs))]
    elapsed = time.perf_counter() - t0
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "episodes.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(asdict(results[0])))
        w.writeheader()
        w.writerows(asdict(r) for r in results)
    rows = summarise(results)
    with open(out / "summary.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    table = markdown(rows)
    (out / "summary.md").write_text(table + "\n")
    if not args.no_plot:
        heatmap(rows, out / "capture_rate.png")
    print(table)
    if args.backend == "ray":
        where = f"the cluster at {args.address}" if args.address else "a local instance"
        print(
            f"\n{len(jobs)} episodes in {elapsed:.0f} s as Ray tasks on {where} "
            f"({ray_cpus} CPUs); files in {out}/"
        )
    else:
        print(
            f"\n{len(jobs)} episodes in {elapsed:.0f} s with {args.processes} process(es); files in {out}/"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
