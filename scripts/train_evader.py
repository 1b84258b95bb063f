"""Train an evader (or a pursuer) with stable-baselines3 PPO or SAC against scripted policies.

One file, top to bottom: the arguments, the env thunk, vectorised envs, callbacks (time
budget, periodic evaluation on separate seeds, checkpoints), training, and the final model
saved as ``<out-dir>/<run-name>/model.zip`` with ``model.json`` next to it (the arguments,
the env configuration and what the run did). ``agents.LearnedPolicy`` loads the pair and
checks team and observation layout against the JSON; every checkpoint
(``checkpoints/<algo>_<steps>_steps.zip``) and the best model of the evaluations
(``eval/best_model.zip``) get their JSON too. Every JSON is standard JSON
(:func:`pursuit_env.jsonio.write_json`: a non-finite number is ``null`` with a
``<key>_reason`` beside it).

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

import argparse
import ast
import contextlib
import dataclasses
import json
import math
import os
import platform
import shlex
import signal
import sys
import threading
import time
import types
import typing
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cloudpickle
import gymnasium
import numpy as np
import stable_baselines3 as sb3
import torch
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecMonitor

import pursuit_env
from pursuit_env.jsonio import write_json

#: Exit status of a bad argument (as argparse's) and of a run stopped by Ctrl-C (128 + SIGINT).
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130
#: The largest seed: SB3 seeds numpy's legacy generator, which takes 32 bits.
MAX_SEED = 2**32 - 1
#: Why a non-finite value of the JSON became null (keys as in :class:`Args`).
JSON_REASONS = {"time_budget_s": "no time budget (inf)"}


class UsageError(ValueError):
    """A bad command-line argument: reported as one line on stderr, exit status 2."""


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
    """stop training once this many wall-clock seconds of model.learn have passed (>= 0; inf: none)"""
    n_envs: int = 2
    """parallel envs: SubprocVecEnv when > 1, else DummyVecEnv (or the copies of --vec-env batched)"""
    vec_env: str = "subproc"
    """subproc (SubprocVecEnv / DummyVecEnv over single envs) or batched (agents.envs.BatchedPursuitEnv: the same episodes, stepped together)"""
    seed: int = 0
    """seeds SB3 (python, numpy, torch) and the training envs (seed + i), in [0, 2**32 - 1]; keep seeds below 10000"""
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


def flag(name: str) -> str:
    """The command-line flag of an :class:`Args` field: ``n_envs`` -> ``--n-envs``."""
    return "--" + name.replace("_", "-")


def _kind(x: Any) -> str:
    """How JSON calls ``x``'s type, for messages."""
    if x is None:
        return "null"
    if isinstance(x, bool):
        return "a boolean"
    if isinstance(x, int | float):
        return "a number"
    return {str: "a string", list: "a list"}.get(type(x), type(x).__name__)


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
            f"{flag(name)} must be a JSON object of {what}, got {_kind(value)}: {text!r}"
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
    """Check every argument that the env does not check itself (that is :func:`probe_env`).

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
            f"{flag('env_id')}: unknown env id {args.env_id!r}; registered: "
            f"{sorted(pursuit_env.registration.GYM_IDS)}"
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


def one_line(e: BaseException) -> str:
    """An exception's message on one line."""
    return " ".join(str(e).split()) or type(e).__name__


def capture_rule(learner: str, terminate_on_capture: bool) -> str | None:
    """What an episode counted as a capture is, for the learner's team (None: not countable).

    An evader's info says whether it was captured. A pursuer's info always says False
    (it is never captured); its episode terminates, rather than truncates, exactly when
    every evader has been captured, which needs ``terminate_on_capture`` (without it
    the episode runs to ``max_cycles`` whatever happens, and nothing tells).
    """
    if not learner.startswith("pursuer"):
        return f"episodes in which {learner} was captured"
    if terminate_on_capture:
        return "episodes that ended with every evader captured"
    return None


class TimeBudget(BaseCallback):
    """Stops learn() once the wall-clock budget is spent; counts episodes and captures.

    Parameters
    ----------
    budget_s : float or None
        Wall-clock seconds of ``learn`` (None or inf: no budget).
    pursuer : bool
        The learner is a pursuer: an episode is a capture when it terminated (see
        :func:`capture_rule`); an evader's is one when its info says ``captured``.
    """

    def __init__(self, budget_s: float | None, pursuer: bool = False):
        super().__init__()
        self.budget_s = budget_s
        self.pursuer = pursuer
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
                if self.pursuer:  # terminated (not truncated): every evader caught
                    self.captures += not info.get("TimeLimit.truncated", False)
                else:
                    self.captures += bool(info.get("captured", False))
        if self.budget_s is not None and time.perf_counter() - self.t0 > self.budget_s:
            self.stopped = True
            return False
        return True

    def elapsed(self) -> float:
        """Wall-clock seconds since ``learn`` started."""
        return time.perf_counter() - self.t0


@contextlib.contextmanager
def deferred_interrupt(reraise: bool = True) -> Iterator[None]:
    """Hold Ctrl-C while a file is written; then raise it (``reraise``) or drop it.

    Only the main thread receives signals; elsewhere this does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []
    old = signal.signal(signal.SIGINT, lambda signum, frame: got.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
    if got and reraise and old is not signal.SIG_IGN:
        if callable(old):
            old(signal.SIGINT, None)
        else:
            raise KeyboardInterrupt


def save_model(model: Any, path: Path) -> Path:
    """``model.save(path)`` through a temporary sibling renamed into place (never half a zip)."""
    tmp = path.with_name(f".{path.stem}.tmp.zip")
    try:
        model.save(tmp)
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


@dataclass
class RunRecord:
    """What every JSON beside a saved model says: the run's settings and its progress.

    Parameters
    ----------
    settings : dict
        The run's constant part (algorithm, env id, learner, opponents, env config,
        observation shape, arguments, command).
    stats : TimeBudget
        The callback that counts steps' episodes and captures.
    captures_are : str or None
        What a capture is for this learner (:func:`capture_rule`); None: not counted.
    """

    settings: dict[str, Any]
    stats: TimeBudget
    captures_are: str | None

    def training(self, model: Any) -> dict[str, Any]:
        """The progress so far: steps, wall-clock, episodes, captures."""
        steps = int(model.num_timesteps)
        train_s = self.stats.elapsed()
        out: dict[str, Any] = {
            "timesteps": steps,
            "wall_clock_s": round(train_s, 1),
            "steps_per_s": round(steps / train_s, 1) if train_s > 0 else None,
            "episodes": self.stats.episodes,
            "captures": self.stats.captures if self.captures_are else None,
            "captures_are": self.captures_are,
        }
        if not self.captures_are:
            out["captures_reason"] = (
                "not counted: with terminate_on_capture=False a pursuer's episode runs to "
                "max_cycles whatever happens, and its info does not say whether evaders "
                "were caught"
            )
        return out

    def write(
        self,
        model_path: Path,
        model: Any,
        kind: str,
        saved: dict[str, Any] | None = None,
        **training: Any,
    ) -> Path:
        """Write the JSON beside ``model_path`` (``x.zip`` -> ``x.json``), standard JSON.

        Parameters
        ----------
        model_path : Path
            The saved model.
        model : BaseAlgorithm
            The model (for its step count).
        kind : str
            What was saved: ``"checkpoint"``, ``"best_model"`` or ``"final"``.
        saved : dict, optional
            More about the save (the ``mean_reward`` of a best model).
        **training
            More entries of ``"training"`` (how the run ended, for the final model).
        """
        config = {
            **self.settings,
            "saved": {"as": kind, "timesteps": int(model.num_timesteps), **(saved or {})},
            "training": {**self.training(model), **training},
            "versions": versions(),
        }
        return write_json(model_path.with_suffix(".json"), config, reasons=JSON_REASONS)


def versions() -> dict[str, str]:
    """The versions of what the run used."""
    return {
        "python": platform.python_version(),
        "stable_baselines3": sb3.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "numpy": np.__version__,
        "pursuit_env": pursuit_env.__version__,
    }


class Checkpoints(BaseCallback):
    """Every ``save_freq`` calls: ``<prefix>_<steps>_steps.zip`` and its JSON in ``folder``.

    As SB3's ``CheckpointCallback`` (same names, same steps), plus the JSON, and each file
    written whole (a Ctrl-C while saving is held until the pair is written).
    """

    def __init__(self, save_freq: int, folder: Path, prefix: str, record: RunRecord):
        super().__init__()
        self.save_freq, self.folder, self.prefix, self.record = (
            save_freq,
            folder,
            prefix,
            record,
        )

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            self.folder.mkdir(parents=True, exist_ok=True)
            path = self.folder / f"{self.prefix}_{self.num_timesteps}_steps.zip"
            with deferred_interrupt():
                save_model(self.model, path)
                self.record.write(path, self.model, "checkpoint")
        return True


class SaveBest(BaseCallback):
    """``callback_on_new_best`` of the evaluation: ``best_model.zip`` and its JSON."""

    def __init__(self, folder: Path, record: RunRecord):
        super().__init__()
        self.folder, self.record = folder, record

    def _on_step(self) -> bool:
        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.folder / "best_model.zip"
        mean = float(self.parent.best_mean_reward)
        with deferred_interrupt():
            save_model(self.model, path)
            self.record.write(path, self.model, "best_model", {"mean_reward": mean})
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


def probe_env(args: Args, kwargs: dict[str, Any]) -> dict[str, Any]:
    """Build and reset one env: what the run records, or :class:`UsageError` on a bad setting.

    Returns
    -------
    dict
        ``learner``, ``env_config`` (the resolved configuration), ``opponents`` (their
        reprs), ``observation_shape``.
    """
    try:
        probe = gymnasium.make(args.env_id, **kwargs).unwrapped
    except (TypeError, ValueError, KeyError, OSError) as e:
        raise UsageError(
            f"--env-kwargs/--learner/--opponents/--opponent-kwargs: {one_line(e)}"
        ) from None
    try:
        probe.reset(seed=args.seed)  # the opponents check the env (a learned one its layout)
    except (TypeError, ValueError, OSError) as e:
        raise UsageError(f"--opponents/--opponent-kwargs: {one_line(e)}") from None
    finally:
        probe.close()
    return {
        "learner": probe.learner,
        "env_config": {
            k: (v if not hasattr(v, "occupancy") else v.name)
            for k, v in vars(probe.penv.config).items()
        },
        "opponents": {a: repr(p) for a, p in probe.policies.items()},
        "observation_shape": list(probe.observation_space.shape),
    }


def make_venv(args: Args, kwargs: dict[str, Any]) -> VecEnv:
    """The training envs: ``--n-envs`` single envs (subprocesses when > 1) or one batched env."""
    if args.vec_env == "batched":
        from agents.envs import BatchedPursuitEnv

        defaults = pursuit_env.registration.GYM_IDS[args.env_id]
        try:
            return VecMonitor(BatchedPursuitEnv(args.n_envs, **{**defaults, **kwargs}))
        except (TypeError, ValueError) as e:
            raise UsageError(f"--vec-env batched: {one_line(e)}") from None
    fns = [make_env(args.env_id, kwargs, args.seed + i) for i in range(args.n_envs)]
    return VecMonitor(SubprocVecEnv(fns) if args.n_envs > 1 else DummyVecEnv(fns))


def close_quietly(venv: VecEnv) -> None:
    """Close a vec env whose workers may be gone already (Ctrl-C reaches them too)."""
    try:
        venv.close()
    except (EOFError, OSError):  # a pipe to a worker that exited on the SIGINT
        inner = getattr(venv, "venv", venv)
        for proc in getattr(inner, "processes", []):
            proc.join(timeout=5)
            if proc.is_alive():
                proc.terminate()
                proc.join(timeout=5)
        for remote in getattr(inner, "remotes", []):
            remote.close()
        inner.closed = True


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
    """Check every argument and the env they make, and name the run; nothing is created.

    Raises
    ------
    UsageError
        Naming the first bad argument.
    """
    t_start, load_start = time.perf_counter(), os.getloadavg()[0]
    check_args(args)
    kwargs = gym_kwargs(args)
    probe = probe_env(args, kwargs)
    run_name = args.run_name or (
        f"{args.algo}_{args.env_id.split('/')[-1]}_{probe['learner']}_s{args.seed}_"
        f"{time.strftime('%Y%m%d-%H%M%S')}"
    )
    run_dir = Path(args.out_dir) / run_name
    check_run_dir(run_dir)
    return Setup(args, argv, kwargs, probe, run_dir, run_name, t_start, load_start)


def main(argv: list[str] | None = None, *, callbacks: Sequence[BaseCallback] = ()) -> int:
    """Train and save; the exit status: 0, 2 (a bad argument) or 130 (Ctrl-C).

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``).
    callbacks : sequence of BaseCallback
        Further SB3 callbacks, run after the script's own at every step.

    Returns
    -------
    int
        0 when training ended (steps or time budget), 2 for a bad argument (one line on
        stderr, nothing created), 130 for Ctrl-C (once training has started, after the
        model and its JSON are saved).
    """
    args = parse_args(argv)
    try:
        try:
            setup = prepare(args, argv)
        except UsageError as e:
            print(f"train_evader.py: error: {e}", file=sys.stderr)
            return EXIT_USAGE
        if __name__ != "__main__":  # loaded as a module (tests): workers get the thunk by value
            cloudpickle.register_pickle_by_value(sys.modules[__name__])
        torch.set_num_threads(args.torch_threads)
        try:
            venv = make_venv(args, setup.kwargs)
        except UsageError as e:
            print(f"train_evader.py: error: {e}", file=sys.stderr)
            return EXIT_USAGE
        try:
            eval_seed = args.seed + args.eval_seed_offset
            eval_env = VecMonitor(DummyVecEnv([make_env(args.env_id, setup.kwargs, eval_seed)]))
            try:
                return train(setup, venv, eval_env, callbacks)
            finally:
                close_quietly(eval_env)
        finally:
            close_quietly(venv)
    except KeyboardInterrupt:  # before training started: there is no model to save
        print(
            "train_evader.py: interrupted before training started; nothing saved", file=sys.stderr
        )
        return EXIT_INTERRUPTED


def train(
    setup: Setup,
    venv: VecEnv,
    eval_env: VecEnv,
    extra_callbacks: Sequence[BaseCallback] = (),
) -> int:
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
    callbacks += list(extra_callbacks)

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
