"""Train an evader (or a pursuer) with stable-baselines3 PPO or SAC against scripted policies.

Top to bottom: the arguments and their checks, the envs, the callbacks (time budget,
periodic evaluation on separate seeds, checkpoints), the algorithm, training, and the
final model saved as ``<out-dir>/<run-name>/model.zip`` with ``model.json`` next to it (the arguments,
the env configuration and what the run did). ``agents.LearnedPolicy`` loads the pair and
checks team and observation layout against the JSON; every checkpoint
(``checkpoints/<algo>_<steps>_steps.zip``) and the best model of the evaluations
(``eval/best_model.zip``) get their JSON too. Every JSON is standard JSON
(:func:`pursuit_env.jsonio.write_json`: a non-finite number is ``null`` with a
``<key>_reason`` beside it). The parts the script is built from live in the package:
the envs, callbacks and saving in :mod:`agents.training`, the JSON's format, writer and
reader in :mod:`agents.model_config`.

Every argument is checked before anything is made: a bad one is one line on stderr and
exit status 2, with no run folder left behind. Ctrl-C (``KeyboardInterrupt``) stops the
training, saves ``model.zip`` and its ``model.json`` (``training.interrupted``, the steps
reached) and exits with status 130.

Examples (docs/training.md has the commands behind the shipped model):

  python scripts/train_evader.py --time-budget-s 600 --env-kwargs '{"max_cycles": 300}'
  python scripts/train_evader.py --env-id PursuitEnv/Pursue-v0 --opponents RandomEvader
  python scripts/train_evader.py --learner pursuer_0 --opponents LearnedPolicy \\
      --opponent-kwargs '{"path": "models/evader_ppo.zip"}'
  python scripts/train_evader.py --algo sac --n-envs 1 --total-timesteps 20000
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shlex
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium
import stable_baselines3 as sb3
import torch
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecMonitor

from agents.model_config import json_type_name
from agents.training import (
    Checkpoints,
    RunRecord,
    SaveBest,
    SeededEval,
    TimeBudget,
    capture_rule,
    close_quietly,
    deferred_interrupt,
    describe_env,
    make_env,
    make_venv,
    save_model,
)
from pursuit_env.cli import ArgsParser, arg, one_line
from pursuit_env.registration import GYM_IDS  # importing pursuit_env registers the ids

#: Exit status of a bad argument (as argparse's) and of a run stopped by Ctrl-C (128 + SIGINT).
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130
#: The largest seed: SB3 seeds numpy's legacy generator, which takes 32 bits.
MAX_SEED = 2**32 - 1


class UsageError(ValueError):
    """A bad command-line argument: reported as one line on stderr, exit status 2."""


@dataclass(frozen=True)
class Args:
    env_id: str = arg(
        "PursuitEnv/Evade-v0",
        help="registered Gymnasium id: PursuitEnv/Evade-v0, PursuitEnv/EvadeHarmonic-v0 or PursuitEnv/Pursue-v0",
    )
    learner: str | None = arg(
        None, help="the learning agent (e.g. pursuer_0); default: the id's learner"
    )
    opponents: str | None = arg(
        None,
        help="opponent policy name from agents.POLICIES, or a JSON mapping agent id -> name; default: the id's",
    )
    opponent_kwargs: str = arg(
        "{}",
        help='JSON dict of parameters for opponents given by name, e.g. \'{"path": "models/evader_ppo.zip"}\'',
    )
    env_kwargs: str = arg(
        "{}",
        help='JSON dict of env configuration keys, e.g. \'{"map": "cluttered", "max_cycles": 300}\'',
    )
    algo: str = arg("ppo", help="ppo or sac", choices=["ppo", "sac"])
    total_timesteps: int = arg(
        1_000_000,
        help="env steps to train for (all envs together); --time-budget-s may stop earlier",
    )
    time_budget_s: float | None = arg(
        None,
        help="stop training once this many wall-clock seconds of model.learn have passed (>= 0; inf: none)",
    )
    n_envs: int = arg(
        2,
        help="parallel envs: SubprocVecEnv when > 1, else DummyVecEnv (or the copies of --vec-env batched)",
    )
    vec_env: str = arg(
        "subproc",
        help="subproc (SubprocVecEnv / DummyVecEnv over single envs) or batched (agents.envs.BatchedPursuitEnv: the same episodes, stepped together)",
        choices=["subproc", "batched"],
    )
    seed: int = arg(
        0,
        help="seeds SB3 (python, numpy, torch) and the training envs (seed + i), in [0, 2**32 - 1]; keep seeds below 10000",
    )
    eval_seed_offset: int = arg(
        1000,
        help="the evaluation env is seeded seed + eval_seed_offset, re-seeded before every evaluation",
    )
    net_arch: list[int] = arg(
        [64, 64], help="hidden layers of the policy and value (or Q) networks"
    )
    learning_rate: float = arg(3e-4, help="Adam learning rate")
    gamma: float = arg(0.99, help="discount factor")
    batch_size: int = arg(64, help="minibatch size (PPO) or replay batch size (SAC)")
    n_steps: int = arg(1024, help="PPO: steps per env per rollout")
    n_epochs: int = arg(10, help="PPO: epochs per rollout")
    gae_lambda: float = arg(0.95, help="PPO: GAE lambda")
    clip_range: float = arg(0.2, help="PPO: clipping parameter")
    ent_coef: float = arg(0.0, help="PPO: entropy coefficient (SAC tunes its own)")
    buffer_size: int = arg(100_000, help="SAC: replay buffer size")
    learning_starts: int = arg(1000, help="SAC: random steps before learning")
    eval_freq: int = arg(
        20_000, help="evaluate every this many env steps (all envs together); 0 = never"
    )
    n_eval_episodes: int = arg(10, help="episodes per evaluation")
    checkpoint_freq: int = arg(
        100_000, help="save a checkpoint every this many env steps; 0 = never"
    )
    out_dir: str = arg("runs", help="runs go to <out_dir>/<run_name>/")
    run_name: str | None = arg(None, help="default: <algo>_<env id>_<learner>_s<seed>_<time>")
    tensorboard_log: str | None = arg(
        None, help="TensorBoard log directory (only if tensorboard is installed)"
    )
    progress_bar: bool = arg(True, help="show SB3's progress bar (tqdm + rich)")
    torch_threads: int = arg(
        1, help="torch threads in the learner process (the env workers take the other cores)"
    )
    device: str = arg("cpu", help="torch device")
    verbose: int = arg(0, help="SB3 verbosity (0, 1, 2)")


# --- the arguments' checks --------------------------------------------------------------


def flag(name: str) -> str:
    """The command-line flag of an :class:`Args` field: ``n_envs`` -> ``--n-envs``."""
    return "--" + name.replace("_", "-")


def json_arg(text: str, name: str, what: str) -> dict[str, Any]:
    """The JSON object of argument ``name``; :class:`UsageError` if not JSON or not an object.

    Parameters
    ----------
    text : str
        The argument's text.
    name : str
        The :class:`Args` field, for the message.
    what : str
        What the object maps, for the message (e.g. ``"env configuration keys"``).
    """
    try:
        value = json.loads(text)
    except json.JSONDecodeError as e:
        raise UsageError(f"{flag(name)} is not valid JSON ({e}): {text!r}") from None
    if not isinstance(value, dict):
        raise UsageError(
            f"{flag(name)} must be a JSON object of {what}, got {json_type_name(value)}: {text!r}"
        )
    return value


def gym_kwargs(args: Args) -> dict[str, Any]:
    """Keywords for ``gymnasium.make(args.env_id, ...)``: env config, learner, opponents.

    Raises
    ------
    UsageError
        If ``--env-kwargs``, ``--opponents`` (given as JSON) or ``--opponent-kwargs`` is not
        a JSON object.
    """
    kwargs = json_arg(args.env_kwargs, "env_kwargs", "env configuration keys")
    if args.learner is not None:
        kwargs["learner"] = args.learner
    if args.opponents is not None:
        opp = args.opponents
        if opp.lstrip().startswith("{"):
            kwargs["opponents"] = json_arg(opp, "opponents", "agent ids to policy names")
        else:
            kwargs["opponents"] = opp
    opp_kwargs = json_arg(args.opponent_kwargs, "opponent_kwargs", "policy parameters")
    if opp_kwargs:
        kwargs["opponent_kwargs"] = opp_kwargs
    return kwargs


def _int_at_least(args: Args, name: str, lo: int) -> None:
    value = getattr(args, name)
    if value < lo:
        raise UsageError(f"{flag(name)} must be an integer >= {lo}, got {value}")


def _number_in(args: Args, name: str, lo: float, hi: float | None = None) -> None:
    """``lo <= value <= hi`` and finite (``hi`` None: no upper bound)."""
    value = getattr(args, name)
    if not (math.isfinite(value) and lo <= value and (hi is None or value <= hi)):
        where = f">= {lo:g}" if hi is None else f"in [{lo:g}, {hi:g}]"
        raise UsageError(f"{flag(name)} must be a finite number {where}, got {value}")


def _positive(args: Args, name: str) -> None:
    value = getattr(args, name)
    if not (math.isfinite(value) and value > 0):
        raise UsageError(f"{flag(name)} must be a finite number > 0, got {value}")


def check_args(args: Args) -> None:
    """Check every argument that the env does not check itself (that is :func:`prepare`).

    Raises
    ------
    UsageError
        Naming the first bad argument and what is allowed.
    """
    for name in ("total_timesteps", "n_envs", "batch_size", "n_steps", "n_epochs", "buffer_size"):
        _int_at_least(args, name, 1)
    for name in ("n_eval_episodes", "torch_threads"):
        _int_at_least(args, name, 1)
    for name in ("learning_starts", "eval_freq", "checkpoint_freq"):
        _int_at_least(args, name, 0)
    if not 0 <= args.seed <= MAX_SEED:
        raise UsageError(f"{flag('seed')} must be an integer in [0, {MAX_SEED}], got {args.seed}")
    eval_seed = args.seed + args.eval_seed_offset
    if not 0 <= eval_seed <= MAX_SEED:
        raise UsageError(
            f"{flag('eval_seed_offset')}: the evaluation seed --seed + --eval-seed-offset must "
            f"be in [0, {MAX_SEED}], got {args.seed} + {args.eval_seed_offset} = {eval_seed}"
        )
    budget = args.time_budget_s
    if budget is not None and not budget >= 0:  # NaN fails too
        raise UsageError(
            f"{flag('time_budget_s')} must be a number >= 0 (inf: no budget), got {budget}"
        )
    if any(n < 1 for n in args.net_arch):
        raise UsageError(f"{flag('net_arch')} must be layer sizes >= 1, got {args.net_arch}")
    _positive(args, "learning_rate")
    _number_in(args, "gamma", 0, 1)
    _number_in(args, "gae_lambda", 0, 1)
    _positive(args, "clip_range")
    _number_in(args, "ent_coef", 0)
    if args.algo == "ppo" and args.n_steps * args.n_envs <= 1:
        raise UsageError(
            "--n-steps x --n-envs must be > 1 for PPO (SB3 normalises the advantages over "
            f"a rollout), got {args.n_steps} x {args.n_envs}"
        )
    if args.verbose not in (0, 1, 2):
        raise UsageError(f"{flag('verbose')} must be 0, 1 or 2, got {args.verbose}")
    try:
        torch.device(args.device)
    except RuntimeError as e:
        raise UsageError(f"{flag('device')} is not a torch device ({e}): {args.device!r}") from None
    if args.env_id not in gymnasium.registry:
        raise UsageError(
            f"{flag('env_id')}: unknown env id {args.env_id!r}; registered: {sorted(GYM_IDS)}"
        )
    if args.run_name is not None and not args.run_name.strip():
        raise UsageError(f"{flag('run_name')} must not be empty")


def check_run_dir(run_dir: Path) -> None:
    """:class:`UsageError` unless ``run_dir`` is a folder or can be made (nothing is made)."""
    p = run_dir.absolute()
    if p.exists() and not p.is_dir():
        raise UsageError(f"--out-dir/--run-name: {run_dir} exists and is not a folder")
    parent = p
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise UsageError(f"--out-dir: cannot make {run_dir}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"--out-dir: cannot make {run_dir}: {parent} is not writable")


# --- the run ----------------------------------------------------------------------------


@dataclass
class Setup:
    """A checked run: its arguments, the env's resolved settings and where it goes."""

    args: Args
    argv: list[str] | None
    kwargs: dict[str, Any]
    probe: dict[str, Any]
    run_dir: Path
    run_name: str
    t_start: float
    load_start: float


def prepare(args: Args, argv: list[str] | None) -> Setup:
    """Check every argument and the env they make (built and reset once), and name the run;
    nothing is created.

    Raises
    ------
    UsageError
        Naming the first bad argument.
    """
    t_start, load_start = time.perf_counter(), os.getloadavg()[0]
    check_args(args)
    kwargs = gym_kwargs(args)
    try:
        env = gymnasium.make(args.env_id, **kwargs).unwrapped
    except (TypeError, ValueError, KeyError, OSError) as e:
        raise UsageError(
            f"--env-kwargs/--learner/--opponents/--opponent-kwargs: {one_line(e)}"
        ) from None
    try:
        env.reset(seed=args.seed)  # the opponents check the env (a learned one its layout)
    except (TypeError, ValueError, OSError) as e:
        raise UsageError(f"--opponents/--opponent-kwargs: {one_line(e)}") from None
    finally:
        env.close()
    probe = describe_env(env)
    run_name = args.run_name or (
        f"{args.algo}_{args.env_id.split('/')[-1]}_{probe['learner']}_s{args.seed}_"
        f"{time.strftime('%Y%m%d-%H%M%S')}"
    )
    run_dir = Path(args.out_dir) / run_name
    check_run_dir(run_dir)
    return Setup(args, argv, kwargs, probe, run_dir, run_name, t_start, load_start)


def main(argv: list[str] | None = None) -> int:
    """Train and save; the exit status: 0, 2 (a bad argument) or 130 (Ctrl-C).

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 when training ended (steps or time budget), 2 for a bad argument (one line on
        stderr, nothing created), 130 for Ctrl-C (once training has started, after the
        model and its JSON are saved).
    """
    args = ArgsParser(Args, prog="train_evader.py", description=__doc__).parse(argv)
    try:
        try:
            setup = prepare(args, argv)
        except UsageError as e:
            print(f"train_evader.py: error: {e}", file=sys.stderr)
            return EXIT_USAGE
        torch.set_num_threads(args.torch_threads)
        batched = args.vec_env == "batched"
        try:
            venv = make_venv(args.env_id, setup.kwargs, args.n_envs, args.seed, batched)
        except (TypeError, ValueError) as e:
            if not batched:
                raise
            print(f"train_evader.py: error: --vec-env batched: {one_line(e)}", file=sys.stderr)
            return EXIT_USAGE
        try:
            eval_seed = args.seed + args.eval_seed_offset
            eval_env = VecMonitor(DummyVecEnv([make_env(args.env_id, setup.kwargs, eval_seed)]))
            try:
                return train(setup, venv, eval_env)
            finally:
                close_quietly(eval_env)
        finally:
            close_quietly(venv)
    except KeyboardInterrupt:  # before training started: there is no model to save
        print(
            "train_evader.py: interrupted before training started; nothing saved", file=sys.stderr
        )
        return EXIT_INTERRUPTED


def train(setup: Setup, venv: VecEnv, eval_env: VecEnv) -> int:
    """The model, the callbacks, ``learn`` and the final save (see :func:`main`).

    Ctrl-C (``KeyboardInterrupt``) inside ``learn`` stops it; the model and its JSON are
    saved all the same (a second Ctrl-C while saving is dropped), and 130 is returned.
    """
    args, kwargs, probe = setup.args, setup.kwargs, setup.probe
    run_dir, run_name, argv = setup.run_dir, setup.run_name, setup.argv
    learner = probe["learner"]
    captures_are = capture_rule(learner, probe["env_config"]["terminate_on_capture"])
    budget = TimeBudget(args.time_budget_s, pursuer=learner.startswith("pursuer"))
    record = RunRecord(
        settings={
            "algo": args.algo,
            "env_id": args.env_id,
            "learner": learner,
            "opponents": probe["opponents"],
            "gym_kwargs": kwargs,
            "env_config": probe["env_config"],
            "observation_shape": probe["observation_shape"],
            "args": dataclasses.asdict(args),
            "command": "python scripts/train_evader.py "
            + " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:])),
        },
        stats=budget,
        captures_are=captures_are,
    )

    # --- callbacks --------------------------------------------------------------------------
    callbacks: list[BaseCallback] = [budget]
    if args.eval_freq > 0:
        callbacks.append(
            SeededEval(
                eval_env,
                n_eval_episodes=args.n_eval_episodes,
                eval_freq=max(args.eval_freq // args.n_envs, 1),
                log_path=str(run_dir / "eval"),
                best_model_save_path=None,  # SaveBest writes it, with its JSON
                callback_on_new_best=SaveBest(run_dir / "eval", record),
                deterministic=True,
                verbose=args.verbose,
                eval_seed=args.seed + args.eval_seed_offset,
            )
        )
    if args.checkpoint_freq > 0:
        freq = max(args.checkpoint_freq // args.n_envs, 1)
        callbacks.append(Checkpoints(freq, run_dir / "checkpoints", args.algo, record))

    # --- the algorithm ----------------------------------------------------------------------
    tb = args.tensorboard_log
    if tb is not None:
        try:
            import tensorboard  # noqa: F401
        except ImportError:
            print(
                "--tensorboard-log ignored: tensorboard is not installed (pip install tensorboard)",
                file=sys.stderr,
            )
            tb = None
    common = dict(
        policy="MlpPolicy",
        env=venv,
        learning_rate=args.learning_rate,
        gamma=args.gamma,
        batch_size=args.batch_size,
        seed=args.seed,
        device=args.device,
        tensorboard_log=tb,
        verbose=args.verbose,
    )
    if args.algo == "ppo":
        model = sb3.PPO(
            **common,
            n_steps=args.n_steps,
            n_epochs=args.n_epochs,
            gae_lambda=args.gae_lambda,
            clip_range=args.clip_range,
            ent_coef=args.ent_coef,
            policy_kwargs=dict(net_arch=dict(pi=list(args.net_arch), vf=list(args.net_arch))),
        )
    else:
        model = sb3.SAC(
            **common,
            buffer_size=args.buffer_size,
            learning_starts=args.learning_starts,
            policy_kwargs=dict(net_arch=list(args.net_arch)),
        )

    # --- train: Ctrl-C stops it, and the model is saved all the same --------------------------
    run_dir.mkdir(parents=True, exist_ok=True)
    print(
        f"training {args.algo.upper()} on {args.env_id} as {learner} in {run_dir} "
        "(Ctrl-C stops and saves the model)",
        flush=True,
    )
    interrupted = False
    try:
        model.learn(
            total_timesteps=args.total_timesteps,
            callback=CallbackList(callbacks),
            progress_bar=args.progress_bar,
            tb_log_name=run_name,
        )
    except KeyboardInterrupt:
        interrupted = True

    # --- save the model and its config (a second Ctrl-C is not let through) -----------------
    model_path = run_dir / "model.zip"
    stopped_by = (
        "interrupt" if interrupted else "time_budget" if budget.stopped else "total_timesteps"
    )
    with deferred_interrupt(reraise=False):
        save_model(model, model_path)
        tr = record.training(model)
        record.write(
            model_path,
            model,
            "final",
            stopped_by=stopped_by,
            interrupted=interrupted,
            script_wall_clock_s=round(time.perf_counter() - setup.t_start, 1),
            learner_process_cpu_s=round(time.process_time(), 1),
            load_average_1min_start_end=[
                round(setup.load_start, 2),
                round(os.getloadavg()[0], 2),
            ],
        )
    captures = f"{tr['captures']} captures" if captures_are else "captures not counted"
    end = f"interrupted at {tr['timesteps']} steps" if interrupted else f"stopped by {stopped_by}"
    print(
        f"{args.algo.upper()} {args.env_id} ({learner}): {tr['timesteps']} steps in "
        f"{tr['wall_clock_s']} s ({tr['steps_per_s']} steps/s), {tr['episodes']} episodes, "
        f"{captures}, {end}; saved {model_path}",
        flush=True,
    )
    return EXIT_INTERRUPTED if interrupted else 0


if __name__ == "__main__":
    sys.exit(main())
