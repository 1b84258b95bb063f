"""Train an evader (or a pursuer) with stable-baselines3 PPO, SAC or RecurrentPPO against scripted policies.

Top to bottom: the arguments and their checks, the envs, the callbacks (time budget,
periodic evaluation on held-out seeds, checkpoints), the algorithm, an optional warm
start, training, and the final model saved as ``<out-dir>/<run-name>/model.zip`` with
``model.json`` next to it (the arguments, the env configuration and what the run did),
which ``agents.LearnedPolicy`` loads, checking team and observation layout. Every
checkpoint (``checkpoints/<algo>_<steps>_steps.zip``) and ``eval/best_model.zip`` get
their JSON too, and with ``--normalize`` their ``VecNormalize`` statistics
(``vecnormalize.pkl`` beside ``model.zip``, named in the JSON). Each evaluation adds a
row to the learning curve ``curve.csv`` (capture rate, Wilson 95% CI; mean survival,
bootstrap 95% CI), drawn to ``curve.png``/``curve.pdf`` (:mod:`agents.curves`). Memory:
``--frame-stack N`` or ``--algo recurrent_ppo`` (sb3-contrib); a warm start:
``--bc-from NAME --bc-steps N`` clones a scripted policy first (:mod:`agents.bc`). JSON
is standard (a non-finite number is ``null`` with a ``<key>_reason``). The parts live in
:mod:`agents.training` and :mod:`agents.model_config` (the JSON's format and writer).

Every argument is checked before anything is made: a bad one is one line on stderr and
exit status 2, with no run folder left behind. Ctrl-C (``KeyboardInterrupt``) stops the
training, saves ``model.zip`` and its ``model.json`` (``training.interrupted``, the steps
reached) and exits with status 130.

Examples (docs/training.md has the commands behind the shipped model):

  pursuit-env train --time-budget-s 600 --env-kwargs '{"max_cycles": 300}'
  pursuit-env train --env-id PursuitEnv/Pursue-v0 --opponents RandomEvader
  pursuit-env train --learner pursuer_0 --opponents LearnedPolicy \\
      --opponent-kwargs '{"model": "evader"}'
  pursuit-env train --algo sac --n-envs 1 --total-timesteps 20000
  pursuit-env train --normalize --frame-stack 4 --vec-env batched --n-envs 32
  pursuit-env train --env-id PursuitEnv/Pursue-v0 --bc-from WavePursuer
  pursuit-env train --vec-env grouped --n-envs 32 --groups 8 --rotate-every 2048 \\
      --env-kwargs '{"map": "cluttered", "map_seeds": [100, 101, 102, 103, 104, 105, 106, 107, 108]}' \\
      --opponents '["WavePursuer", "HarmonicPursuer"]'
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium
import torch
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecMonitor

from agents.bc import check_teacher, warm_start
from agents.commands import command_line
from agents.curves import Curve
from agents.learned import algo_class
from agents.training import (
    RunRecord,
    TimeBudget,
    capture_rule,
    check_run_dir,
    close_quietly,
    deferred_interrupt,
    describe_env,
    first_opponent,
    init_from,
    json_kwargs,
    make_callbacks,
    make_env,
    make_model,
    make_venv,
    save_model,
    tensorboard_dir,
    wrap_venv,
)
from pursuit_env.cli import ArgsParser, arg, one_line
from pursuit_env.registration import GYM_IDS  # importing pursuit_env registers the ids

#: Exit status of a bad argument (as argparse's) and of a run stopped by Ctrl-C (128 + SIGINT).
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130
#: The arguments that are SB3 hyperparameters (make_model keeps the algorithm's).
HYPERPARAMETERS = ("learning_rate", "gamma", "batch_size", "n_steps", "n_epochs", "gae_lambda")
HYPERPARAMETERS += ("clip_range", "ent_coef", "buffer_size", "learning_starts", "log_std_init")
#: The smallest value of each integer argument (of those with a lower bound only).
AT_LEAST = dict.fromkeys(("total_timesteps", "n_envs", "batch_size", "n_steps", "n_epochs"), 1)
AT_LEAST |= dict.fromkeys(("buffer_size", "n_eval_episodes", "torch_threads", "frame_stack"), 1)
AT_LEAST |= {"lstm_hidden_size": 1, "bc_steps": 2, "bc_epochs": 1, "learning_starts": 0}
AT_LEAST |= {"eval_freq": 0, "checkpoint_freq": 0, "groups": 1, "rotate_every": 0}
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
        help="opponent policy name or spec from agents.POLICIES, a JSON mapping agent id -> name, or (--vec-env grouped) a JSON list of names or specs, one per group, cycled (the evaluation plays the first); default: the id's",
    )
    opponent_kwargs: str = arg(
        "{}",
        help='JSON dict of parameters for opponents given by name, e.g. \'{"model": "evader"}\'',
    )
    env_kwargs: str = arg(
        "{}",
        help='JSON dict of env configuration keys, e.g. \'{"map": "cluttered", "max_cycles": 300}\'',
    )
    algo: str = arg(
        "ppo",
        help="ppo, sac or recurrent_ppo (sb3-contrib's RecurrentPPO, MlpLstmPolicy; needs sb3-contrib)",
        choices=["ppo", "sac", "recurrent_ppo"],
    )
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
        help="subproc (SubprocVecEnv / DummyVecEnv over single envs), batched (agents.envs.BatchedPursuitEnv: the same episodes, stepped together) or grouped (agents.envs.GroupedPursuitEnv: --groups batches, each on a layout of map_seeds and against an entry of --opponents)",
        choices=["subproc", "batched", "grouped"],
    )
    groups: int = arg(
        8,
        help="--vec-env grouped: groups of --n-envs / --groups copies (--n-envs a multiple); each plays one layout of env_kwargs' map_seeds at a time",
    )
    rotate_every: int = arg(
        0,
        help="--vec-env grouped: vector steps between moves of one group to the next layout of the pool (0: never)",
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
    log_std_init: float = arg(0.0, help="PPO: initial log std of the Gaussian policy, in [-5, 1]")
    lstm_hidden_size: int = arg(64, help="recurrent_ppo: LSTM size (one for policy, one for value)")
    normalize: bool = arg(
        False,
        help="VecNormalize the training envs (observations and rewards; the evaluation env's observations with the same statistics); saved beside every model",
    )
    frame_stack: int = arg(
        1, help="stack the last N observations (VecFrameStack) as the model's input; 1: none"
    )
    bc_from: str | None = arg(
        None,
        help="behaviour-clone this scripted policy spec NAME[:k=v,...] of agents (e.g. WavePursuer, HarmonicEvader) in the learner's seat before RL (ppo, sac)",
    )
    init_from: str | None = arg(
        None,
        help="start from a saved model's weights (and VecNormalize statistics): the same --algo, --net-arch and observation layout (a previous generation, a checkpoint)",
    )
    bc_steps: int = arg(20_000, help="--bc-from: env steps of the scripted policy to clone")
    bc_epochs: int = arg(10, help="--bc-from: epochs of the supervised loop")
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
    for name, lo in AT_LEAST.items():
        _int_at_least(args, name, lo)
    try:
        algo_class(args.algo)  # recurrent_ppo: sb3-contrib installed?
    except ImportError as e:
        raise UsageError(f"--algo {e}") from None
    if args.init_from is not None and args.bc_from is not None:
        raise UsageError("--init-from and --bc-from are two warm starts; give one")
    if args.init_from is not None and not Path(args.init_from).is_file():
        raise UsageError(f"--init-from: no saved model at {args.init_from!r}")
    if args.bc_from is not None and args.algo not in ("ppo", "sac"):
        raise UsageError(f"--bc-from clones into a ppo or sac policy, not --algo {args.algo}")
    if args.algo == "sac" and args.normalize and args.frame_stack > 1:  # SB3 would fail later
        raise UsageError("--normalize with --frame-stack > 1 needs a ppo: SAC stores raw frames")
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
    _number_in(args, "log_std_init", -5, 1)
    if args.algo != "sac" and args.n_steps * args.n_envs <= 1:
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
    if args.vec_env == "grouped" and args.n_envs % args.groups:
        raise UsageError(
            f"--n-envs ({args.n_envs}) must be a multiple of --groups ({args.groups}) with "
            "--vec-env grouped"
        )
    if args.rotate_every and args.vec_env != "grouped":
        raise UsageError("--rotate-every goes with --vec-env grouped")
    if args.run_name is not None and not args.run_name.strip():
        raise UsageError(f"{flag('run_name')} must not be empty")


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
    try:
        kwargs = json_kwargs(args.env_kwargs, args.learner, args.opponents, args.opponent_kwargs)
    except ValueError as e:
        raise UsageError(str(e)) from None
    if isinstance(kwargs.get("opponents"), list) and args.vec_env != "grouped":
        raise UsageError("--opponents as a JSON list (one per group) needs --vec-env grouped")
    if args.rotate_every and not kwargs.get("map_seeds"):
        raise UsageError(
            "--rotate-every moves groups between layouts: give map_seeds in --env-kwargs"
        )
    try:
        env = gymnasium.make(args.env_id, **first_opponent(kwargs)).unwrapped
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
    try:
        if args.bc_from is not None:
            check_teacher(args.bc_from, probe["learner"])
    except ValueError as e:
        raise UsageError(f"--bc-from: {one_line(e)}") from None
    run_name = args.run_name or (
        f"{args.algo}_{args.env_id.split('/')[-1]}_{probe['learner']}_s{args.seed}_"
        f"{time.strftime('%Y%m%d-%H%M%S')}"
    )
    run_dir = Path(args.out_dir) / run_name
    try:
        check_run_dir(run_dir)
    except ValueError as e:
        raise UsageError(str(e)) from None
    return Setup(args, argv, kwargs, probe, run_dir, run_name, t_start, load_start)


def main(argv: Sequence[str] | None = None, prog: str = "pursuit-env train") -> int:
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
    args = ArgsParser(Args, prog=prog, description=__doc__).parse(argv)
    try:
        try:
            setup = prepare(args, argv)
        except UsageError as e:
            print(f"{prog}: error: {e}", file=sys.stderr)
            return EXIT_USAGE
        torch.set_num_threads(args.torch_threads)
        batched = args.vec_env == "batched"
        groups = args.groups if args.vec_env == "grouped" else None
        wrap = dict(normalize=args.normalize, frame_stack=args.frame_stack, gamma=args.gamma)
        try:
            venv = make_venv(
                args.env_id, setup.kwargs, args.n_envs, args.seed, batched, groups,
                args.rotate_every,
            )  # fmt: skip
            venv = wrap_venv(venv, **wrap)
        except (TypeError, ValueError) as e:
            if args.vec_env == "subproc":
                raise
            print(f"{prog}: error: --vec-env {args.vec_env}: {one_line(e)}", file=sys.stderr)
            return EXIT_USAGE
        graceful = False  # after an interrupt or an error, the workers are stopped
        try:
            eval_seed = args.seed + args.eval_seed_offset
            one = first_opponent(setup.kwargs)
            eval_env = VecMonitor(DummyVecEnv([make_env(args.env_id, one, eval_seed)]))
            eval_env = wrap_venv(eval_env, **wrap, training=False)
            try:
                status = train(setup, venv, eval_env, prog)
                graceful = status != EXIT_INTERRUPTED
                return status
            finally:
                close_quietly(eval_env)
        finally:
            close_quietly(venv, graceful=graceful)
    except KeyboardInterrupt:  # before training started: there is no model to save
        print(f"{prog}: interrupted before training started; nothing saved", file=sys.stderr)
        return EXIT_INTERRUPTED


def train(setup: Setup, venv: VecEnv, eval_env: VecEnv, prog: str = "pursuit-env train") -> int:
    """The model, the callbacks, ``learn`` and the final save (see :func:`main`).

    Ctrl-C (``KeyboardInterrupt``) inside ``learn`` stops it; the model and its JSON are
    saved all the same (a second Ctrl-C while saving is dropped), and 130 is returned.
    """
    args, kwargs, probe = setup.args, setup.kwargs, setup.probe
    run_dir, run_name, argv = setup.run_dir, setup.run_name, setup.argv
    learner = probe["learner"]
    pursuer = learner.startswith("pursuer")
    captures_are = capture_rule(learner, probe["env_config"]["terminate_on_capture"])
    budget = TimeBudget(args.time_budget_s, pursuer=pursuer)
    record = RunRecord(
        settings={
            "algo": args.algo,
            "env_id": args.env_id,
            "learner": learner,
            "opponents": probe["opponents"],
            "opponent_mixture": kwargs["opponents"]
            if isinstance(kwargs.get("opponents"), list)
            else None,
            "gym_kwargs": kwargs,
            "env_config": probe["env_config"],
            "observation_shape": probe["observation_shape"],
            "frame_stack": args.frame_stack,
            "bc": None,
            "init_from": None,
            "args": dataclasses.asdict(args),
            "command": command_line(prog, argv if argv is not None else sys.argv[1:]),
        },
        stats=budget,
        captures_are=captures_are,
    )

    curve = Curve(run_dir / "curve.csv", dt=probe["env_config"]["dt"])
    keys = ("algo", "n_envs", "eval_freq", "n_eval_episodes", "checkpoint_freq", "verbose")
    callbacks = make_callbacks(
        run_dir, record, budget, eval_env, **{k: getattr(args, k) for k in keys},
        eval_seed=args.seed + args.eval_seed_offset, curve=curve,
    )  # fmt: skip

    hyper = {k: getattr(args, k) for k in HYPERPARAMETERS}
    model = make_model(
        args.algo, venv, net_arch=list(args.net_arch), hyper=hyper,
        lstm_hidden_size=args.lstm_hidden_size, seed=args.seed, device=args.device,
        tensorboard_log=tensorboard_dir(args.tensorboard_log), verbose=args.verbose,
    )  # fmt: skip
    if args.init_from is not None:
        try:
            record.settings["init_from"] = init_from(model, args.init_from)
        except ValueError as e:
            print(f"{prog}: error: {one_line(e)}", file=sys.stderr)
            return EXIT_USAGE
    if args.bc_from is not None:  # the training env's settings and seeds, not the evaluation's
        print(f"cloning {args.bc_from} for {args.bc_steps} steps", flush=True)
        bc = warm_start(
            model, args.env_id, first_opponent(kwargs), args.bc_from, args.bc_steps, seed=args.seed,
            frame_stack=args.frame_stack, epochs=args.bc_epochs,
        )  # fmt: skip
        record.settings["bc"] = bc
        print(
            f"cloned {args.bc_from}: final loss {bc['final_loss']:.4f}, held-out agreement "
            f"(mean cosine) {bc['agreement_before']:.3f} -> {bc['agreement']:.3f}", flush=True
        )  # fmt: skip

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
            callback=callbacks,
            progress_bar=args.progress_bar,
            tb_log_name=run_name,
        )
    except KeyboardInterrupt:
        interrupted = True

    # --- save the model, its config and the curve (a second Ctrl-C is not let through) -------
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
        try:
            curve.plot(title=f"{learner} ({args.algo}) on {args.env_id}")
        except ImportError:
            print("curve.png not drawn: matplotlib is not installed (viz extra)", file=sys.stderr)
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
