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
``<key>_reason`` beside it).

Examples:

  python scripts/train_rllib.py --iterations 50                       # both teams learn
  python scripts/train_rllib.py --evader HarmonicEvader --iterations 50   # pursuers only
  python scripts/train_rllib.py --train evader --init-from results/rllib/run/checkpoint
  python scripts/train_rllib.py --address auto --num-env-runners 16   # on a Ray cluster
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import platform
import shlex
import sys
import time
from pathlib import Path
from typing import Any

import agents
from agents.rllib import TEAMS, init_ray, make_rllib_env, policy_mapping_fn
from pursuit_env.jsonio import write_json

#: The name the env is registered under with Ray Tune.
ENV_NAME = "pursuit_evasion_v0"
RLLIB = "rllib"


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line (see the module docstring)."""
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    team = ap.add_argument_group("teams")
    for side, default in (("pursuer", RLLIB), ("evader", RLLIB)):
        team.add_argument(
            f"--{side}",
            default=default,
            help=f"'{RLLIB}' (an RLModule plays the {side}s) or a scripted policy spec from "
            f"agents.POLICIES, e.g. {'WavePursuer' if side == 'pursuer' else 'HarmonicEvader'}"
            f" (default {default})",
        )
    team.add_argument(
        "--train",
        nargs="+",
        choices=TEAMS,
        default=None,
        help="teams PPO updates (policies_to_train); default every RLlib team",
    )
    team.add_argument(
        "--init-from",
        default=None,
        help="an algo.save() checkpoint whose team modules (those of the same ids) start this run",
    )
    env = ap.add_argument_group("env")
    env.add_argument("--map", default="cluttered")
    env.add_argument("--max-cycles", type=int, default=300, help="steps of dt before truncation")
    env.add_argument(
        "--env-kwargs",
        default="{}",
        help="JSON dict of further env configuration keys, e.g. '{\"evader_speed\": 1.05}'",
    )
    ppo = ap.add_argument_group("PPO")
    ppo.add_argument("--iterations", type=int, default=10, help="algo.train() calls")
    ppo.add_argument(
        "--time-budget-s", type=float, default=None, help="stop after the iteration that passes it"
    )
    ppo.add_argument(
        "--train-batch-size", type=int, default=4000, help="env steps per iteration (per learner)"
    )
    ppo.add_argument("--minibatch-size", type=int, default=128)
    ppo.add_argument("--num-epochs", type=int, default=10)
    ppo.add_argument("--lr", type=float, default=3e-4)
    ppo.add_argument("--gamma", type=float, default=0.99)
    ppo.add_argument("--hidden", type=int, nargs="+", default=[64, 64], help="MLP layers")
    ppo.add_argument("--seed", type=int, default=0)
    ray_ = ap.add_argument_group("Ray")
    ray_.add_argument(
        "--address",
        default=None,
        help="a running Ray cluster to join (auto, 10.0.0.5:6379, ray://...); default: local",
    )
    ray_.add_argument(
        "--num-cpus",
        type=int,
        default=None,
        help="CPUs of the local Ray instance (default os.cpu_count()); ignored with --address",
    )
    ray_.add_argument(
        "--num-env-runners",
        type=int,
        default=None,
        help="remote sampling actors (0: sample in this process); default CPUs - 1",
    )
    ray_.add_argument(
        "--ship-code",
        action="store_true",
        help="upload pursuit_env and agents to the cluster's workers (Ray runtime_env)",
    )
    out = ap.add_argument_group("output")
    out.add_argument("--out-dir", default="results/rllib")
    out.add_argument("--run-name", default="ppo_teams")
    out.add_argument(
        "--checkpoint-every", type=int, default=0, help="also save every N iterations (0: at end)"
    )
    return ap.parse_args(argv)


def team_setup(args: argparse.Namespace) -> tuple[list[str], list[str], dict[str, str]]:
    """``(rllib teams, teams to train, scripted team -> spec)``; raises ``ValueError``."""
    scripted: dict[str, str] = {}
    learned: list[str] = []
    for side in TEAMS:
        spec = getattr(args, side)
        if spec == RLLIB:
            learned.append(side)
        else:
            policy = agents.from_spec(spec)  # fail fast on a bad spec
            if policy.team not in (side, "any"):
                raise ValueError(
                    f"--{side} {spec}: {type(policy).__name__} plays the {policy.team}s"
                )
            scripted[side] = spec
    if not learned:
        raise ValueError("both teams are scripted: give --pursuer or --evader 'rllib'")
    train = list(args.train) if args.train is not None else list(learned)
    wrong = [t for t in train if t not in learned]
    if wrong:
        raise ValueError(f"--train {wrong}: scripted, not RLlib teams (RLlib plays {learned})")
    return learned, train, scripted


def env_config(args: argparse.Namespace, scripted: dict[str, str]) -> dict[str, Any]:
    """RLlib's ``env_config`` for :func:`agents.rllib.make_rllib_env`."""
    extra = json.loads(args.env_kwargs)
    if not isinstance(extra, dict):
        raise ValueError(f"--env-kwargs must be a JSON object, got {args.env_kwargs!r}")
    env = {"map": args.map, "max_cycles": args.max_cycles, **extra}
    return {"env": env, "scripted": dict(scripted)}


def build_config(
    args: argparse.Namespace,
    learned: list[str],
    train: list[str],
    cfg: dict[str, Any],
    num_env_runners: int,
):
    """The ``PPOConfig``: new API stack, one RLModule per RLlib team."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    return (
        PPOConfig()
        .environment(ENV_NAME, env_config=cfg)
        .env_runners(num_env_runners=num_env_runners)
        .learners(num_learners=0)
        .training(
            train_batch_size_per_learner=args.train_batch_size,
            minibatch_size=args.minibatch_size,
            num_epochs=args.num_epochs,
            lr=args.lr,
            gamma=args.gamma,
        )
        .multi_agent(
            policies=set(learned),
            policy_mapping_fn=policy_mapping_fn,
            policies_to_train=list(train),
        )
        .rl_module(
            rl_module_spec=MultiRLModuleSpec(
                rl_module_specs={team: RLModuleSpec() for team in learned}
            ),
            model_config=DefaultModelConfig(fcnet_hiddens=list(args.hidden)),
        )
        .debugging(seed=args.seed)
    )


def _num(x: Any) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def summarise(result: dict, learned: list[str]) -> dict[str, Any]:
    """The numbers of one ``algo.train()`` result that the progress line and CSV keep."""
    runners = result.get("env_runners", {})
    returns = runners.get("module_episode_returns_mean", {}) or {}
    row: dict[str, Any] = {
        "iteration": int(result.get("training_iteration", 0)),
        "timesteps": int(
            _num(
                result.get(
                    "num_env_steps_sampled_lifetime",
                    runners.get("num_env_steps_sampled_lifetime", 0),
                )
            )
        ),
        "iteration_timesteps": int(_num(runners.get("num_env_steps_sampled", 0))),
        "episodes": int(_num(runners.get("num_episodes", 0))),
        "episode_len_mean": _num(runners.get("episode_len_mean")),
        "time_this_iter_s": _num(result.get("time_this_iter_s")),
    }
    for team in learned:
        row[f"{team}_return_mean"] = _num(returns.get(team))
    return row


def progress_line(row: dict[str, Any], learned: list[str]) -> str:
    """``iter 3: 12,000 env steps (+4,000, 40 episodes), pursuer -12.30, evader 12.30, 9.1 s``."""
    teams = ", ".join(f"{t} return {row[f'{t}_return_mean']:.2f}" for t in learned)
    return (
        f"iter {row['iteration']}: {row['timesteps']:,} env steps "
        f"(+{row['iteration_timesteps']:,}, {row['episodes']} episodes), {teams}, "
        f"{row['time_this_iter_s']:.1f} s"
    )


#: Why a non-finite value of config.json became null (keys as in the arguments).
CONFIG_REASONS = {"time_budget_s": "no time budget (inf)"}


def write_config(run_dir: str | Path, meta: dict[str, Any]) -> Path:
    """Write ``meta`` as ``<run_dir>/config.json``, standard JSON; return the path.

    Parameters
    ----------
    run_dir : str or Path
        The run's folder (it exists).
    meta : dict
        The run's record. A value JSON has no type for is written as its ``str`` (as
        before); a non-finite number becomes ``null`` with a ``<key>_reason`` beside it
        (:func:`pursuit_env.jsonio.write_json`).
    """
    plain = json.loads(json.dumps(meta, default=str))  # NaN and inf survive as floats
    return write_json(Path(run_dir) / "config.json", plain, reasons=CONFIG_REASONS)


def init_modules(algo: Any, path: str | Path, learned: list[str]) -> list[str]:
    """Load the team modules of checkpoint ``path`` into ``algo``; the teams loaded."""
    from ray.rllib.core import COMPONENT_LEARNER, COMPONENT_LEARNER_GROUP, COMPONENT_RL_MODULE

    from agents.rllib import module_dir

    loaded = []
    for team in learned:
        try:
            d = module_dir(path, team)
        except ValueError:
            continue
        component = f"{COMPONENT_LEARNER_GROUP}/{COMPONENT_LEARNER}/{COMPONENT_RL_MODULE}/{team}"
        algo.restore_from_path(str(d.resolve()), component=component)
        loaded.append(team)
    if not loaded:
        raise ValueError(f"{path} holds none of the modules {learned}")
    return loaded


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        learned, train, scripted = team_setup(args)
        cfg = env_config(args, scripted)
    except (ValueError, TypeError, json.JSONDecodeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        ray, started = init_ray(args.address, args.num_cpus, ship_code=args.ship_code)
    except ImportError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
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
        algo = build_config(args, learned, train, cfg, runners).build_algo()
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
        "args": vars(args),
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
