"""Adversarial co-training: alternating best responses between learned evaders and pursuers,
from the paper's planners, then the cross-play table and the exploitability curve.

Generation 0 is scripted (``WavePursuer``, ``HarmonicEvader``). Generation ``k`` trains an
evader ``Ek`` against ``P(k-1)``, then a pursuer ``Pk`` against ``Ek`` (``--opponents
all``: against every earlier generation of the other team at once, fictitious play),
each for ``--budget-s`` seconds of ``pursuit-env train`` on the grouped env across
the training layouts (cluttered 100..163), warm-started by behaviour cloning of the
scripted planner in generation 1 and from the previous generation after that. The learned
opponent plays all copies with one forward pass (``LearnedPolicy(batch=True)``).

Then every pursuer (``WavePursuer``, ``HarmonicPursuer``, ``P1..``) plays every evader
(``HarmonicEvader``, ``RandomEvader``, ``E1..``) on held-out layouts and seeds
(``--eval-maps``, ``--eval-episodes``, ``--eval-seed-offset``: by default the protocol of
``docs/adversaries.md``) through ``pursuit-env benchmark``.

Outputs in ``--out-dir``: ``league.json`` (the plan and each finished response), one
training run per response (``E1/``, ``P1/``, ...: ``model.zip``, ``model.json``, the
learning curve), ``crossplay/`` (the benchmark's episodes and tables), ``crossplay.md`` (the
table: capture rate with its Wilson 95% interval per cell), ``gains.json`` and
``exploitability.png``/``.pdf`` (what each best response gains on the generation it answers,
with Newcombe's 95% interval; :mod:`agents.league`).

Rerunning the same command resumes: finished responses are kept, an unfinished one is
trained again, and the cross-play episodes already played are not replayed. A folder
holding another plan is refused.

``--backend ray`` runs each response as a Ray task, and the cross-play through the
benchmark's Ray backend, on a local instance or the cluster at ``--address``; every node
must see ``--out-dir`` and this checkout at the same paths (a shared file system).

Exit status: 0 done; 1 a response or the evaluation failed (what finished is kept); 2 a
bad argument; 130 interrupted.

Run:  pursuit-env cotrain --out-dir results/cotrain --generations 3 --budget-s 600
      pursuit-env cotrain --backend ray --address auto ...   # on a Ray cluster
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from agents.benchmark import map_config, read_episodes
from agents.league import League, Plan, cross_play, cross_play_markdown, gains, plot_gains
from pursuit_env.cli import ArgsParser, arg, one_line
from pursuit_env.jsonio import write_json
from pursuit_env.maps import make_map

EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 1, 2, 130


@dataclass(frozen=True)
class Args:
    out_dir: str = arg("results/cotrain", help="the run's folder (resumed when it exists)")
    generations: int = arg(3, help="learned generations, each an evader then a pursuer (>= 1)")
    budget_s: float = arg(600.0, help="wall-clock seconds of training per best response")
    opponents: str = arg(
        "last",
        help="last: each response plays the other team's latest generation; all: every one",
        choices=["last", "all"],
    )
    n_envs: int = arg(64, help="copies of the grouped training env")
    groups: int = arg(8, help="groups (layouts at a time) of the grouped env")
    rotate_every: int = arg(512, help="vector steps between layout moves of one group")
    seed: int = arg(10, help="the first response's seed (response i: seed + i)")
    bc_steps: int = arg(30_000, help="steps of the scripted planner generation 1 clones")
    max_cycles: int = arg(300, help="steps of 0.1 s per episode, in training and evaluation")
    eval_episodes: int = arg(50, help="held-out episodes per cross-play cell (0: no evaluation)")
    eval_maps: str = arg("cluttered:seed=5000..5099", help="the benchmark's map spec")
    eval_seed_offset: int = arg(20000, help="the held-out episodes' first seed")
    processes: int = arg(2, help="the evaluation's worker processes (or Ray CPUs)")
    backend: str = arg("local", help="local or ray", choices=["local", "ray"])
    address: str | None = arg(None, help="--backend ray: a running cluster (default: local)")


def check(args: Args) -> Plan:
    """The plan of ``args``; a ValueError names a bad argument."""
    for name in ("n_envs", "groups", "processes"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if args.n_envs % args.groups:
        raise ValueError(f"--n-envs ({args.n_envs}) must be a multiple of --groups ({args.groups})")
    for name in ("rotate_every", "eval_episodes", "eval_seed_offset", "seed"):
        if getattr(args, name) < 0:
            raise ValueError(f"--{name.replace('_', '-')} must be >= 0, got {getattr(args, name)}")
    if args.address and args.backend != "ray":
        raise ValueError("--address goes with --backend ray")
    try:  # the cross-play's maps, before hours of training
        cfg = map_config(args.eval_maps, args.eval_seed_offset)
        if isinstance(cfg["map"], str):
            make_map(cfg["map"], **cfg.get("map_options", {}))
    except (TypeError, ValueError) as e:
        raise ValueError(f"--eval-maps: {one_line(e)}") from None
    return Plan(
        generations=args.generations, budget_s=args.budget_s, opponents=args.opponents,
        n_envs=args.n_envs, groups=args.groups, rotate_every=args.rotate_every, seed=args.seed,
        bc_steps=args.bc_steps, max_cycles=args.max_cycles,
    )  # fmt: skip


def run(command: list[str], args: Args) -> int:
    """``command`` in a child process, here or as a Ray task; its exit status."""
    if args.backend == "local":
        return subprocess.call(command)
    from agents.rllib import init_ray

    ray, _ = init_ray(args.address, args.processes, rllib=False)

    @ray.remote(num_cpus=min(args.processes, 2))
    def task(cmd: list[str], cwd: str) -> int:
        return subprocess.call(cmd, cwd=cwd)

    return int(ray.get(task.remote(command, str(Path.cwd()))))


def train_responses(league: League, args: Args, prog: str) -> int:
    for team, k in league.steps():
        name = f"{team[0].upper()}{k}"
        if league.finished(team, k):
            print(f"{name}: finished earlier, kept", flush=True)
            continue
        league.start(team, k)
        print(f"{name}: training the {team} for {args.budget_s:g} s", flush=True)
        t0 = time.perf_counter()
        status = run(
            [sys.executable, "-m", "agents.commands", "train", *league.argv(team, k)], args
        )
        if status != 0 or not league.finished(team, k):
            print(f"{prog}: {name}'s training exited with status {status}", file=sys.stderr)
            return EXIT_INTERRUPTED if status == EXIT_INTERRUPTED else EXIT_FAILED
        league.record(team, k, time.perf_counter() - t0)
        print(f"{name}: {league.responses[name]}", flush=True)
    return 0


def evaluate(league: League, args: Args, prog: str) -> int:
    pursuers, evaders = league.members("pursuer"), league.members("evader")
    out = league.root / "crossplay"
    command = [
        sys.executable, "-m", "agents.commands", "benchmark",
        "--pursuers", *[s for _, s in pursuers], "--evaders", *[s for _, s in evaders],
        "--maps", args.eval_maps, "--seeds", str(args.eval_episodes),
        "--seed-offset", str(args.eval_seed_offset), "--max-cycles", str(league.plan.max_cycles),
        "--observe-field", "--processes", str(args.processes), "--out-dir", str(out),
    ]  # fmt: skip
    if (out / "episodes.csv").exists():
        command.append("--resume")
    if args.backend == "ray":
        command += ["--backend", "ray"] + (["--address", args.address] if args.address else [])
    print(f"cross-play: {len(pursuers)} pursuers x {len(evaders)} evaders", flush=True)
    status = subprocess.call(command)
    if status != 0:
        print(f"{prog}: the cross-play benchmark exited with status {status}", file=sys.stderr)
        return status if status == EXIT_INTERRUPTED else EXIT_FAILED
    labels = {spec: label for label, spec in pursuers + evaders}
    table = cross_play(read_episodes(out / "episodes.csv"), labels)
    md = cross_play_markdown(table, [p for p, _ in pursuers], [e for e, _ in evaders])
    rows = gains(table, league.plan.generations)
    (league.root / "crossplay.md").write_text(
        f"Capture rate (Wilson 95% interval), {args.eval_episodes} episodes per cell on "
        f"{args.eval_maps}, seeds {args.eval_seed_offset}.., "
        f"{league.plan.max_cycles / 10:g} s, equal speeds.\n\n{md}\n"
    )
    write_json(league.root / "gains.json", rows)
    try:
        plot_gains(rows, league.root / "exploitability.png")
    except ImportError:
        print("exploitability.png not drawn: matplotlib is not installed (viz extra)")
    print(md, flush=True)
    print(json.dumps(rows, indent=1), flush=True)
    return 0


def main(argv: Sequence[str] | None = None, prog: str = "pursuit-env cotrain") -> int:
    args = ArgsParser(Args, prog=prog, description=__doc__).parse(argv)
    try:
        plan = check(args)
        league = League(Path(args.out_dir), plan)
    except (ValueError, OSError) as e:
        print(f"{prog}: error: {one_line(e)}", file=sys.stderr)
        return EXIT_USAGE
    try:
        status = train_responses(league, args, prog)
        if status == 0 and args.eval_episodes > 0:
            status = evaluate(league, args, prog)
        return status
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; rerun the same command to resume", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
