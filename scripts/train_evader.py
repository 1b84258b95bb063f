"""Train an evader (or a pursuer) with stable-baselines3 PPO or SAC against scripted policies.

One file, top to bottom: the arguments, the env thunk, vectorised envs, callbacks (time
budget, periodic evaluation on separate seeds, checkpoints), training, and the final model
saved as ``<out-dir>/<run-name>/model.zip`` with ``model.json`` next to it (the arguments,
the env configuration and what the run did). ``agents.LearnedPolicy`` loads the pair.

Examples (docs/training.md has the commands behind the shipped model):

  python scripts/train_evader.py --time-budget-s 600 --env-kwargs '{"max_cycles": 300}'
  python scripts/train_evader.py --env-id PursuitEnv/Pursue-v0 --opponents RandomEvader
  python scripts/train_evader.py --learner pursuer_0 --opponents LearnedPolicy \\
      --opponent-kwargs '{"path": "models/evader_ppo.zip"}'
  python scripts/train_evader.py --algo sac --n-envs 1 --total-timesteps 20000
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import json
import os
import platform
import shlex
import sys
import time
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cloudpickle
import gymnasium
import numpy as np
import stable_baselines3 as sb3
import torch
from stable_baselines3.common.callbacks import (
    BaseCallback,
    CallbackList,
    CheckpointCallback,
    EvalCallback,
)
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

import pursuit_env


@dataclass
class Args:
    env_id: str = "PursuitEnv/Evade-v0"
    """registered Gymnasium id: PursuitEnv/Evade-v0, PursuitEnv/EvadeHarmonic-v0 or PursuitEnv/Pursue-v0"""
    learner: str | None = None
    """the learning agent (e.g. pursuer_0); default: the id's learner"""
    opponents: str | None = None
    """opponent policy name from agents.POLICIES, or a JSON mapping agent id -> name; default: the id's"""
    opponent_kwargs: str = "{}"
    """JSON dict of parameters for opponents given by name, e.g. '{"path": "models/evader_ppo.zip"}'"""
    env_kwargs: str = "{}"
    """JSON dict of env configuration keys, e.g. '{"map": "cluttered", "max_cycles": 300}'"""
    algo: str = "ppo"
    """ppo or sac"""
    total_timesteps: int = 1_000_000
    """env steps to train for (all envs together); --time-budget-s may stop earlier"""
    time_budget_s: float | None = None
    """stop training once this many wall-clock seconds of model.learn have passed"""
    n_envs: int = 2
    """parallel envs: SubprocVecEnv when > 1, else DummyVecEnv (or the copies of --vec-env batched)"""
    vec_env: str = "subproc"
    """subproc (SubprocVecEnv / DummyVecEnv over single envs) or batched (pursuit_env.vector.BatchedPursuitEnv: the same episodes, stepped together)"""
    seed: int = 0
    """seeds SB3 (python, numpy, torch) and the training envs (seed + i); keep seeds below 10000"""
    eval_seed_offset: int = 1000
    """the evaluation env is seeded seed + eval_seed_offset, re-seeded before every evaluation"""
    net_arch: list[int] = field(default_factory=lambda: [64, 64])
    """hidden layers of the policy and value (or Q) networks"""
    learning_rate: float = 3e-4
    """Adam learning rate"""
    gamma: float = 0.99
    """discount factor"""
    batch_size: int = 64
    """minibatch size (PPO) or replay batch size (SAC)"""
    n_steps: int = 1024
    """PPO: steps per env per rollout"""
    n_epochs: int = 10
    """PPO: epochs per rollout"""
    gae_lambda: float = 0.95
    """PPO: GAE lambda"""
    clip_range: float = 0.2
    """PPO: clipping parameter"""
    ent_coef: float = 0.0
    """PPO: entropy coefficient (SAC tunes its own)"""
    buffer_size: int = 100_000
    """SAC: replay buffer size"""
    learning_starts: int = 1000
    """SAC: random steps before learning"""
    eval_freq: int = 20_000
    """evaluate every this many env steps (all envs together); 0 = never"""
    n_eval_episodes: int = 10
    """episodes per evaluation"""
    checkpoint_freq: int = 100_000
    """save a checkpoint every this many env steps; 0 = never"""
    out_dir: str = "runs"
    """runs go to <out_dir>/<run_name>/"""
    run_name: str | None = None
    """default: <algo>_<env id>_<learner>_s<seed>_<time>"""
    tensorboard_log: str | None = None
    """TensorBoard log directory (only if tensorboard is installed)"""
    progress_bar: bool = True
    """show SB3's progress bar (tqdm + rich)"""
    torch_threads: int = 1
    """torch threads in the learner process (the env workers take the other cores)"""
    device: str = "cpu"
    """torch device"""
    verbose: int = 0
    """SB3 verbosity (0, 1, 2)"""


def field_docs(cls: type) -> dict[str, str]:
    """The string literal under each field of a dataclass, read from this file's source."""
    tree = ast.parse(Path(__file__).read_text())
    node = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == cls.__name__)
    docs = {}
    for a, b in zip(node.body, node.body[1:], strict=False):
        if (
            isinstance(a, ast.AnnAssign)
            and isinstance(b, ast.Expr)
            and isinstance(b.value, ast.Constant)
        ):
            docs[a.target.id] = b.value.value
    return docs


def parse_args(argv: list[str] | None = None) -> Args:
    """argparse generated from the fields of :class:`Args` (their docstrings are the help)."""
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    docs = field_docs(Args)
    hints = typing.get_type_hints(Args)
    for f in dataclasses.fields(Args):
        tp, default = hints[f.name], f.default
        if default is dataclasses.MISSING:
            default = f.default_factory()
        kw: dict[str, Any] = {
            "default": default,
            "help": f"{docs.get(f.name, '')} (default: %(default)s)",
        }
        flag = "--" + f.name.replace("_", "-")
        optional = isinstance(tp, types.UnionType) and type(None) in typing.get_args(tp)
        if optional:
            tp = next(t for t in typing.get_args(tp) if t is not type(None))
        if tp is bool:
            kw["action"] = argparse.BooleanOptionalAction
        elif typing.get_origin(tp) is list:
            kw.update(nargs="+", type=typing.get_args(tp)[0])
        else:
            kw["type"] = tp
        if f.name == "algo":
            kw["choices"] = ["ppo", "sac"]
        if f.name == "vec_env":
            kw["choices"] = ["subproc", "batched"]
        ap.add_argument(flag, **kw)
    return Args(**vars(ap.parse_args(argv)))


def json_arg(text: str, name: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise SystemExit(f"--{name.replace('_', '-')} is not valid JSON ({e}): {text!r}") from None


def gym_kwargs(args: Args) -> dict[str, Any]:
    """Keywords for ``gymnasium.make(args.env_id, ...)``: env config, learner, opponents."""
    kwargs = dict(json_arg(args.env_kwargs, "env_kwargs"))
    if args.learner is not None:
        kwargs["learner"] = args.learner
    if args.opponents is not None:
        opp = args.opponents
        kwargs["opponents"] = json_arg(opp, "opponents") if opp.lstrip().startswith("{") else opp
    opp_kwargs = json_arg(args.opponent_kwargs, "opponent_kwargs")
    if opp_kwargs:
        kwargs["opponent_kwargs"] = opp_kwargs
    return kwargs


class TimeBudget(BaseCallback):
    """Stops learn() once the wall-clock budget is spent; counts episodes and captures."""

    def __init__(self, budget_s: float | None):
        super().__init__()
        self.budget_s = budget_s
        self.t0 = time.perf_counter()
        self.stopped = False
        self.episodes = 0
        self.captures = 0

    def _on_training_start(self) -> None:
        self.t0 = time.perf_counter()

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
            if done:
                self.episodes += 1
                self.captures += bool(info.get("captured", False))
        if self.budget_s is not None and time.perf_counter() - self.t0 > self.budget_s:
            self.stopped = True
            return False
        return True


class SeededEval(EvalCallback):
    """EvalCallback on the same evaluation episodes every time (re-seeded before each)."""

    def __init__(self, *args: Any, eval_seed: int, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self.eval_seed = eval_seed

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            self.eval_env.seed(self.eval_seed)
        return super()._on_step()


def make_env(env_id: str, kwargs: dict[str, Any], seed: int | None = None):
    """A thunk building one monitored-by-VecMonitor env (seeding is done by the VecEnv)."""

    def thunk():
        import gymnasium

        import pursuit_env  # noqa: F401 - registers the ids in a fresh worker process

        env = gymnasium.make(env_id, **kwargs)
        if seed is not None:
            env.action_space.seed(seed)
        return env

    return thunk


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    t_start = time.perf_counter()
    load_start = os.getloadavg()[0]

    if __name__ != "__main__":  # loaded as a module (tests): workers must get the thunk by value
        cloudpickle.register_pickle_by_value(sys.modules[__name__])
    torch.set_num_threads(args.torch_threads)

    # --- the env: resolve its configuration once, so the JSON records what was trained ----
    kwargs = gym_kwargs(args)
    if args.env_id not in gymnasium.registry:
        raise SystemExit(
            f"unknown env id {args.env_id!r}; registered: {sorted(pursuit_env.single_agent.GYM_IDS)}"
        )
    probe = gymnasium.make(args.env_id, **kwargs).unwrapped
    learner = probe.learner
    env_config = {
        k: (v if not hasattr(v, "occupancy") else v.name)
        for k, v in vars(probe.penv.config).items()
    }
    opponents = {a: repr(p) for a, p in probe.policies.items()}
    obs_shape = list(probe.observation_space.shape)
    probe.close()

    run_name = args.run_name or (
        f"{args.algo}_{args.env_id.split('/')[-1]}_{learner}_s{args.seed}_{time.strftime('%Y%m%d-%H%M%S')}"
    )
    run_dir = Path(args.out_dir) / run_name
    run_dir.mkdir(parents=True, exist_ok=True)

    # --- vectorised envs --------------------------------------------------------------------
    if args.vec_env == "batched":
        from pursuit_env.vector import BatchedPursuitEnv

        defaults = pursuit_env.single_agent.GYM_IDS[args.env_id]
        venv = VecMonitor(BatchedPursuitEnv(args.n_envs, **{**defaults, **kwargs}))
    else:
        fns = [make_env(args.env_id, kwargs, args.seed + i) for i in range(args.n_envs)]
        venv = VecMonitor(SubprocVecEnv(fns) if args.n_envs > 1 else DummyVecEnv(fns))
    eval_seed = args.seed + args.eval_seed_offset
    eval_env = VecMonitor(DummyVecEnv([make_env(args.env_id, kwargs, eval_seed)]))

    # --- callbacks --------------------------------------------------------------------------
    budget = TimeBudget(args.time_budget_s)
    callbacks: list[BaseCallback] = [budget]
    if args.eval_freq > 0:
        callbacks.append(
            SeededEval(
                eval_env,
                n_eval_episodes=args.n_eval_episodes,
                eval_freq=max(args.eval_freq // args.n_envs, 1),
                log_path=str(run_dir / "eval"),
                best_model_save_path=str(run_dir / "eval"),
                deterministic=True,
                verbose=args.verbose,
                eval_seed=eval_seed,
            )
        )
    if args.checkpoint_freq > 0:
        callbacks.append(
            CheckpointCallback(
                max(args.checkpoint_freq // args.n_envs, 1),
                str(run_dir / "checkpoints"),
                name_prefix=args.algo,
            )
        )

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

    # --- train ------------------------------------------------------------------------------
    t0 = time.perf_counter()
    model.learn(
        total_timesteps=args.total_timesteps,
        callback=CallbackList(callbacks),
        progress_bar=args.progress_bar,
        tb_log_name=run_name,
    )
    train_s = time.perf_counter() - t0
    venv.close()
    eval_env.close()

    # --- save the model and its config ------------------------------------------------------
    model_path = run_dir / "model.zip"
    model.save(model_path)
    steps = int(model.num_timesteps)
    config = {
        "algo": args.algo,
        "env_id": args.env_id,
        "learner": learner,
        "opponents": opponents,
        "gym_kwargs": kwargs,
        "env_config": env_config,
        "observation_shape": obs_shape,
        "args": dataclasses.asdict(args),
        "command": "python scripts/train_evader.py "
        + " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:])),
        "training": {
            "timesteps": steps,
            "wall_clock_s": round(train_s, 1),
            "steps_per_s": round(steps / train_s, 1) if train_s > 0 else None,
            "episodes": budget.episodes,
            "captures": budget.captures,
            "stopped_by": "time_budget" if budget.stopped else "total_timesteps",
            "script_wall_clock_s": round(time.perf_counter() - t_start, 1),
            "learner_process_cpu_s": round(time.process_time(), 1),
            "load_average_1min_start_end": [round(load_start, 2), round(os.getloadavg()[0], 2)],
        },
        "versions": {
            "python": platform.python_version(),
            "stable_baselines3": sb3.__version__,
            "torch": torch.__version__,
            "gymnasium": gymnasium.__version__,
            "numpy": np.__version__,
            "pursuit_env": pursuit_env.__version__,
        },
    }
    model_path.with_suffix(".json").write_text(json.dumps(config, indent=2) + "\n")
    tr = config["training"]
    print(
        f"{args.algo.upper()} {args.env_id} ({learner}): {steps} steps in {tr['wall_clock_s']} s "
        f"({tr['steps_per_s']} steps/s), {tr['episodes']} episodes, {tr['captures']} captures, "
        f"stopped by {tr['stopped_by']}; saved {model_path}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
