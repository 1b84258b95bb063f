"""Train both teams at once with RLlib PPO (new API stack) on ``pursuit_evasion_v0``.

One RLModule per team (``"pursuer"``, ``"evader"``; every agent of a team shares its
team's module), through RLlib's ``ParallelPettingZooEnv``. Either team may instead be a
scripted policy of ``agents`` (``--pursuer WavePursuer``): it is played *inside* the env
(``agents.rllib.ScriptedTeamEnv``), so RLlib sees only the learning team. Of the RLlib
teams, ``--train`` picks the ones PPO updates (``policies_to_train``); the others act with
fixed weights (their initial ones, or a checkpoint's with ``--init-from``).

Ray runs on this machine by default (``ray.init()`` with ``--num-cpus``, default all
CPUs); ``--address`` joins a running cluster instead. Every iteration prints the
timesteps and each team's mean episode return. Outputs in ``<out-dir>/<run-name>/``:
``checkpoint/`` (``algo.save()`` after the last iteration; ``RLlibPolicy:path=...`` plays
a team from it), ``checkpoint_<iteration>/`` every ``--checkpoint-every`` iterations,
``progress.csv`` (one row per iteration) and ``config.json`` (the arguments, the command,
versions and timings; standard JSON, a non-finite number written as ``null`` with a
``<key>_reason`` beside it). The parts the script is built from (the PPO config, the
progress, the records) are :mod:`agents.rllib_training`.

Examples:

  pursuit-env train-rllib --iterations 50                       # both teams learn
  pursuit-env train-rllib --evader HarmonicEvader --iterations 50   # pursuers only
  pursuit-env train-rllib --train evader --init-from results/rllib/run/checkpoint
  pursuit-env train-rllib --address auto --num-env-runners 16   # on a Ray cluster
"""

from __future__ import annotations

import csv
import dataclasses
import json
import platform
import shlex
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.rllib import TEAMS, init_ray, make_rllib_env
from agents.rllib_training import (
    RLLIB,
    build_config,
    env_config,
    init_modules,
    progress_line,
    summarise,
    team_setup,
    write_config,
)
from pursuit_env.cli import ArgsParser, arg, one_line

#: The name the env is registered under with Ray Tune.
ENV_NAME = "pursuit_evasion_v0"


@dataclass(frozen=True)
class Args:
    pursuer: str = arg(
        RLLIB,
        help=f"'{RLLIB}' (an RLModule plays the pursuers) or a scripted policy spec from "
        "agents.POLICIES, e.g. WavePursuer",
        group="teams",
    )
    evader: str = arg(
        RLLIB,
        help=f"'{RLLIB}' (an RLModule plays the evaders) or a scripted policy spec from "
        "agents.POLICIES, e.g. HarmonicEvader",
        group="teams",
    )
    train: list[str] | None = arg(
        None,
        help="teams PPO updates (policies_to_train); default every RLlib team",
        nargs="+",
        choices=TEAMS,
        group="teams",
    )
    init_from: str | None = arg(
        None,
        help="an algo.save() checkpoint whose team modules (those of the same ids) start this run",
        group="teams",
    )
    map: str = arg("cluttered", help="a map preset", group="env")
    max_cycles: int = arg(300, help="steps of dt before truncation", group="env")
    env_kwargs: str = arg(
        "{}",
        help="JSON dict of further env configuration keys, e.g. '{\"evader_speed\": 1.05}'",
        group="env",
    )
    iterations: int = arg(10, help="algo.train() calls", group="PPO")
    time_budget_s: float | None = arg(
        None, help="stop after the iteration that passes it (seconds)", group="PPO"
    )
    train_batch_size: int = arg(4000, help="env steps per iteration (per learner)", group="PPO")
    minibatch_size: int = arg(128, help="SGD minibatch size", group="PPO")
    num_epochs: int = arg(10, help="SGD epochs per iteration", group="PPO")
    lr: float = arg(3e-4, help="learning rate", group="PPO")
    gamma: float = arg(0.99, help="discount factor", group="PPO")
    hidden: list[int] = arg([64, 64], help="MLP layers", group="PPO")
    seed: int = arg(0, help="RLlib's seed", group="PPO")
    address: str | None = arg(
        None,
        help="a running Ray cluster to join (auto, 10.0.0.5:6379, ray://...); default: local",
        group="Ray",
    )
    num_cpus: int | None = arg(
        None,
        help="CPUs of the local Ray instance (default os.cpu_count()); ignored with --address",
        group="Ray",
    )
    num_env_runners: int | None = arg(
        None,
        help="remote sampling actors (0: sample in this process); default CPUs - 1",
        group="Ray",
    )
    ship_code: bool = arg(
        False,
        help="upload pursuit_env and agents to the cluster's workers (Ray runtime_env)",
        group="Ray",
    )
    out_dir: str = arg("results/rllib", help="runs go to <out_dir>/<run_name>/", group="output")
    run_name: str = arg("ppo_teams", help="the run's folder", group="output")
    checkpoint_every: int = arg(0, help="also save every N iterations (0: at end)", group="output")


def main(argv: Sequence[str] | None = None, prog: str = "pursuit-env train-rllib") -> int:
    ap = ArgsParser(Args, prog=prog, description=__doc__)
    args = ap.parse(argv)
    try:
        learned, train, scripted = team_setup(args.pursuer, args.evader, args.train)
    except (ValueError, TypeError) as e:
        ap.error(one_line(e))
    try:
        cfg = env_config(args.map, args.max_cycles, args.env_kwargs, scripted)
    except json.JSONDecodeError as e:
        ap.error(f"argument --env-kwargs: not JSON: {e}")
    except (ValueError, TypeError) as e:
        ap.error(one_line(e))
    try:
        ray, started = init_ray(args.address, args.num_cpus, ship_code=args.ship_code)
    except ImportError as e:
        ap.error(one_line(e))
    import gymnasium
    from ray.tune.registry import register_env

    run_dir = Path(args.out_dir) / args.run_name
    run_dir.mkdir(parents=True, exist_ok=True)
    try:
        cpus = int(ray.cluster_resources().get("CPU", 1))
        runners = args.num_env_runners
        if runners is None:
            runners = max(0, cpus - 1)  # one CPU for the learner in this process
        register_env(ENV_NAME, make_rllib_env)
        t0 = time.perf_counter()
        config = build_config(
            ENV_NAME,
            cfg,
            learned,
            train,
            num_env_runners=runners,
            train_batch_size=args.train_batch_size,
            minibatch_size=args.minibatch_size,
            num_epochs=args.num_epochs,
            lr=args.lr,
            gamma=args.gamma,
            hidden=args.hidden,
            seed=args.seed,
        )
        algo = config.build_algo()
        build_s = time.perf_counter() - t0
        initialised = init_modules(algo, args.init_from, learned) if args.init_from else []
        where = f"the cluster at {args.address}" if args.address else "a local instance"
        print(
            f"RLlib PPO on {where} ({cpus} CPUs, {runners} env runner(s)): RLlib plays "
            f"{learned}, trains {train}"
            + (f", scripted {scripted}" if scripted else "")
            + (f", modules {initialised} from {args.init_from}" if initialised else "")
            + f"; built in {build_s:.1f} s",
            flush=True,
        )
        rows: list[dict[str, Any]] = []
        t_train = time.perf_counter()
        for i in range(1, args.iterations + 1):
            row = summarise(algo.train(), learned)
            rows.append(row)
            print(progress_line(row, learned), flush=True)
            if args.checkpoint_every and i % args.checkpoint_every == 0 and i < args.iterations:
                algo.save(str((run_dir / f"checkpoint_{i:05d}").resolve()))
            budget = args.time_budget_s
            if budget is not None and time.perf_counter() - t_train >= budget:
                print(f"time budget of {budget:g} s reached after {i} iteration(s)")
                break
        train_s = time.perf_counter() - t_train
        ckpt = (run_dir / "checkpoint").resolve()
        algo.save(str(ckpt))
        algo.stop()
    finally:
        if started:
            ray.shutdown()
    if rows:
        with open(run_dir / "progress.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    meta = {
        "command": shlex.join([sys.executable, *sys.argv]) if argv is None else None,
        "args": dataclasses.asdict(args),
        "learned": learned,
        "trained": train,
        "scripted": scripted,
        "env_config": cfg,
        "modules": {team: f"RLlibPolicy:path={ckpt},module={team}" for team in learned},
        "iterations": len(rows),
        "timesteps": rows[-1]["timesteps"] if rows else 0,
        "build_s": build_s,
        "train_s": train_s,
        "versions": {
            "ray": ray.__version__,
            "gymnasium": gymnasium.__version__,
            "python": platform.python_version(),
        },
        "cpus": cpus,
        "num_env_runners": runners,
    }
    write_config(run_dir, meta)
    print(
        f"{len(rows)} iteration(s), {meta['timesteps']:,} env steps in {train_s:.1f} s; "
        f"checkpoint: {ckpt}"
    )
    for team in learned:
        print(f"  play the {team}s: RLlibPolicy:path={ckpt},module={team}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
