"""What training with stable-baselines3 needs besides SB3: envs, callbacks and saving.

``pursuit-env train`` is the method (its arguments, the algorithm, ``learn``); this
module holds the parts it is built from, for any script that trains on the package's
Gymnasium ids (``PursuitEnv/Evade-v0``, ...):

- the envs: :func:`make_env` (a thunk for SB3's vec envs), :func:`make_venv` (single envs
  in subprocesses, or the batched copies of :class:`agents.envs.BatchedPursuitEnv`),
  :func:`wrap_venv` (``VecNormalize`` and ``VecFrameStack`` over either),
  :func:`close_quietly`; and :func:`json_kwargs` (the keywords for ``gymnasium.make`` of a
  command line's JSON arguments);
- the algorithm: :func:`make_model` (PPO, SAC or sb3-contrib's ``RecurrentPPO``) and
  :func:`init_from` (a warm start from a saved model's weights and statistics);
- the callbacks: :class:`TimeBudget` (a wall-clock budget; counts episodes and captures,
  see :func:`agents.model_config.capture_rule`), :class:`SeededEval` (evaluation on the same episodes every
  time), :class:`Checkpoints` and :class:`SaveBest` (each model saved with its JSON);
- saving: :func:`deferred_interrupt` (Ctrl-C held while a file is written), and from
  :mod:`agents.model_config`: :func:`save_model` (never half a zip; the ``VecNormalize``
  statistics beside it) and :class:`RunRecord`, which writes the JSON beside every
  saved model;
- the run folder: :func:`check_run_dir`, :func:`make_callbacks` (budget, evaluation with
  its learning curve, checkpoints) and :func:`tensorboard_dir`.

Needs the ``train`` extra (stable-baselines3, torch); ``import agents`` does not import it.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import gymnasium
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback
from stable_baselines3.common.vec_env import (
    DummyVecEnv,
    SubprocVecEnv,
    VecEnv,
    VecFrameStack,
    VecMonitor,
    VecNormalize,
)

from pursuit_env.registration import GYM_IDS

from .learned import algo_class
from .model_config import RunRecord, capture_rule, describe_env, json_type_name, save_model
from .pool import safe_start_method

__all__ = [
    "Checkpoints",
    "check_run_dir",
    "make_callbacks",
    "tensorboard_dir",
    "RunRecord",
    "SaveBest",
    "SeededEval",
    "TimeBudget",
    "capture_rule",
    "close_quietly",
    "deferred_interrupt",
    "describe_env",
    "first_opponent",
    "init_from",
    "json_kwargs",
    "make_env",
    "make_model",
    "make_venv",
    "save_model",
    "wrap_venv",
]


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


class Checkpoints(BaseCallback):
    """Every ``save_freq`` calls: ``<prefix>_<steps>_steps.zip`` and its JSON in ``folder``.

    As SB3's ``CheckpointCallback`` (same names, same steps), plus the JSON, and each file
    written whole (a Ctrl-C while saving is held until the pair is written).
    """

    def __init__(self, save_freq: int, folder: Path, prefix: str, record: RunRecord):
        super().__init__()
        self.save_freq = save_freq
        self.folder = folder
        self.prefix = prefix
        self.record = record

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
    """EvalCallback on the same evaluation episodes every time (re-seeded before each).

    With ``curve`` (an :class:`agents.curves.Curve`), each evaluation's episodes, as
    ``(captured, length)``, are added to it: ``pursuer`` says what a capture is, as in
    :class:`TimeBudget`.
    """

    def __init__(
        self, *args: Any, eval_seed: int, curve: Any = None, pursuer: bool = False, **kwargs: Any
    ):
        super().__init__(*args, **kwargs)
        self.eval_seed, self.curve, self.pursuer = eval_seed, curve, pursuer
        self.episodes: list[tuple[bool, int]] = []

    def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
        super()._log_success_callback(locals_, globals_)
        info = locals_["info"]
        if locals_["done"] and "episode" in info:  # an episode evaluate_policy counts
            caught = (
                not info.get("TimeLimit.truncated", False) if self.pursuer else info.get("captured")
            )
            self.episodes.append((bool(caught), int(info["episode"]["l"])))

    def _on_step(self) -> bool:
        if not (self.eval_freq > 0 and self.n_calls % self.eval_freq == 0):
            return super()._on_step()
        self.eval_env.seed(self.eval_seed)
        self.episodes = []
        keep_going = super()._on_step()
        if self.curve is not None and self.episodes:
            self.curve.add(self.num_timesteps, self.episodes)
        return keep_going


def make_env(env_id: str, kwargs: dict[str, Any], seed: int | None = None):
    """A thunk building one monitored-by-VecMonitor env (seeding is done by the VecEnv).

    Run in a ``SubprocVecEnv`` worker, the thunk makes that worker ignore SIGINT: Ctrl-C in
    a terminal reaches the whole process group, and it is the parent's to handle (it saves
    the model, then closes the workers), not a traceback in each worker.
    """

    def thunk():
        import multiprocessing

        import pursuit_env  # noqa: F401 - registers the ids in a fresh worker process

        if multiprocessing.parent_process() is not None:
            signal.signal(signal.SIGINT, signal.SIG_IGN)

        env = gymnasium.make(env_id, **kwargs)
        if seed is not None:
            env.action_space.seed(seed)
        return env

    return thunk


def make_venv(
    env_id: str,
    kwargs: dict[str, Any],
    n_envs: int,
    seed: int,
    batched: bool = False,
    groups: int | None = None,
    rotate_every: int = 0,
) -> VecEnv:
    """The training envs, under a ``VecMonitor``.

    Parameters
    ----------
    env_id : str
        A registered id of the package.
    kwargs : dict
        Its keywords (env configuration, ``learner``, ``opponents``, ...).
    n_envs : int
        How many envs: subprocesses when > 1 (``SubprocVecEnv``, started by forkserver or
        spawn, never fork: :func:`agents.pool.safe_start_method`), else a ``DummyVecEnv``;
        the env of copy ``i`` draws its random actions from ``seed + i``.
    batched : bool
        Instead, ``n_envs`` copies in one :class:`agents.envs.BatchedPursuitEnv` (the same
        episodes, stepped together).
    groups : int, optional
        Instead, :class:`agents.envs.GroupedPursuitEnv`: ``groups`` groups of
        ``n_envs // groups`` copies (``n_envs`` must be a multiple), on the layouts of
        ``kwargs["map_seeds"]`` (the pool; without it every group plays ``kwargs``' map),
        moved every ``rotate_every`` vector steps, against ``kwargs["opponents"]`` (a list:
        one entry per group, cycled); the layout order is seeded by ``seed``.

    Raises
    ------
    TypeError, ValueError
        A setting the batched env refuses.
    """
    if groups is not None:
        from agents.envs import GroupedPursuitEnv

        if n_envs % groups:
            raise ValueError(f"n_envs ({n_envs}) must be a multiple of groups ({groups})")
        kw = {**GYM_IDS[env_id], **kwargs}
        pool = kw.pop("map_seeds", None)
        return VecMonitor(
            GroupedPursuitEnv(
                groups, n_envs // groups, map_seeds=pool, rotate_every=rotate_every,
                layout_seed=seed, **kw,
            )
        )  # fmt: skip
    if batched:
        from agents.envs import BatchedPursuitEnv

        return VecMonitor(BatchedPursuitEnv(n_envs, **{**GYM_IDS[env_id], **kwargs}))
    fns = [make_env(env_id, kwargs, seed + i) for i in range(n_envs)]
    if n_envs == 1:
        return VecMonitor(DummyVecEnv(fns))
    return VecMonitor(SubprocVecEnv(fns, start_method=safe_start_method()))  # never fork


def first_opponent(kwargs: dict[str, Any]) -> dict[str, Any]:
    """``kwargs`` with a list of opponents (the grouped env's mixture) replaced by its first
    entry, and a list of ``opponent_kwargs`` by its first: the single env of the
    evaluation, of the run's checks and of behaviour cloning."""
    out = dict(kwargs)
    for key in ("opponents", "opponent_kwargs"):
        if isinstance(out.get(key), list):
            out[key] = out[key][0]
    return out


def close_quietly(venv: VecEnv, graceful: bool = True) -> None:
    """Close a vec env whose workers may be gone already (Ctrl-C reaches them too).

    ``graceful=False`` (after an interrupt) stops the subprocess workers without talking
    to them: a ``KeyboardInterrupt`` raised while a step's results were being read may
    leave half a message in a pipe, and the graceful close, which reads every pending
    result first, would then wait for ever.
    """
    inner = venv
    while hasattr(inner, "venv"):  # VecNormalize, VecFrameStack, VecMonitor, ...
        inner = inner.venv
    if graceful:
        try:
            venv.close()
            return
        except (EOFError, OSError):  # a pipe to a worker that exited on the SIGINT
            pass
    elif not getattr(inner, "processes", None):
        venv.close()  # no workers to stop
        return
    for proc in getattr(inner, "processes", []):
        if graceful:
            proc.join(timeout=5)
        if proc.is_alive():
            proc.terminate()
            proc.join(timeout=5)
    for remote in getattr(inner, "remotes", []):
        remote.close()
    inner.closed = True


def wrap_venv(
    venv: VecEnv,
    *,
    normalize: bool = False,
    frame_stack: int = 1,
    gamma: float = 0.99,
    training: bool = True,
) -> VecEnv:
    """``venv`` (monitored) under ``VecNormalize`` (``normalize``), then ``VecFrameStack``
    of the last ``frame_stack`` observations (1: none), as :class:`agents.LearnedPolicy`
    replays them.

    The training envs (``training``) normalise observations and rewards (``gamma``: the
    return estimate's discount) and update the statistics; an evaluation env normalises
    observations only, with the statistics the evaluation callback copies from the
    training env before each evaluation.
    """
    if normalize:
        venv = VecNormalize(
            venv, training=training, norm_obs=True, norm_reward=training, gamma=gamma
        )
    if frame_stack > 1:
        venv = VecFrameStack(venv, frame_stack)
    return venv


def make_model(
    algo: str,
    venv: VecEnv,
    *,
    net_arch: list[int],
    hyper: dict[str, Any],
    lstm_hidden_size: int = 64,
    **common: Any,
) -> Any:
    """A new SB3 model of ``algo`` on ``venv``.

    Parameters
    ----------
    algo : {"ppo", "sac", "recurrent_ppo"}
        PPO (``MlpPolicy``), SAC (``MlpPolicy``) or sb3-contrib's ``RecurrentPPO``
        (``MlpLstmPolicy``: one LSTM of ``lstm_hidden_size`` for the policy, one for the
        value, then the ``net_arch`` layers).
    venv : VecEnv
        The training envs.
    net_arch : list of int
        Hidden layers of the policy and value (or Q) networks.
    hyper : dict
        Hyperparameters by SB3 keyword; those the algorithm does not take are left out
        (``learning_rate``, ``gamma``, ``batch_size`` for all; ``n_steps``, ``n_epochs``,
        ``gae_lambda``, ``clip_range``, ``ent_coef`` and the policy's ``log_std_init`` for
        the PPOs; ``buffer_size``,
        ``learning_starts`` for SAC).
    lstm_hidden_size : int
        ``RecurrentPPO``'s LSTM size.
    **common
        Passed as they are (``seed``, ``device``, ``tensorboard_log``, ``verbose``).
    """
    shared = ("learning_rate", "gamma", "batch_size")
    ppo = (*shared, "n_steps", "n_epochs", "gae_lambda", "clip_range", "ent_coef")
    sac = (*shared, "buffer_size", "learning_starts")
    pick = {k: v for k, v in hyper.items() if k in (sac if algo == "sac" else ppo)}
    cls = algo_class(algo)  # a ValueError for another name, ImportError without sb3-contrib
    kw: dict[str, Any] = dict(net_arch=dict(pi=list(net_arch), vf=list(net_arch)))
    if algo == "sac":
        kw = dict(net_arch=list(net_arch))
    elif algo == "recurrent_ppo":
        kw["lstm_hidden_size"] = lstm_hidden_size
    if algo != "sac" and hyper.get("log_std_init") is not None:
        kw["log_std_init"] = float(hyper["log_std_init"])
    policy = "MlpLstmPolicy" if algo == "recurrent_ppo" else "MlpPolicy"
    return cls(policy, venv, **pick, policy_kwargs=kw, **common)


def init_from(model: Any, path: str | Path) -> dict[str, Any]:
    """Start ``model`` from a saved model's weights (a warm start: a previous generation of
    co-training, a checkpoint), and from its ``VecNormalize`` statistics when both runs
    normalise.

    Parameters
    ----------
    model : SB3 model
        The new run's model, built on its training envs.
    path : str or Path
        A saved ``.zip`` of the same algorithm, network and observation layout.

    Returns
    -------
    dict
        What the run's JSON records: ``from`` (the path) and ``normalization`` (whether the
        statistics were carried over).

    Raises
    ------
    ValueError
        Another algorithm, or a network that does not fit (another layer size or
        observation shape), naming the path.
    """
    import pickle

    import torch as th

    from .learned import load_model
    from .model_config import _vec_normalize, read_config

    old, algo = load_model(path)
    if type(old) is not type(model):
        raise ValueError(
            f"--init-from {path}: a {type(old).__name__} model, not the run's {type(model).__name__}"
        )
    try:
        with th.no_grad():
            model.policy.load_state_dict(old.policy.state_dict())
    except RuntimeError as e:
        first = str(e).strip().splitlines()
        raise ValueError(
            f"--init-from {path}: its network does not fit this run's ({first[-1].strip()}); "
            "give the same --net-arch and observation settings"
        ) from None
    carried = False
    vn, name = _vec_normalize(model), read_config(path).get("vecnormalize")
    if vn is not None and name:
        with open(Path(path).parent / str(name), "rb") as fh:
            saved = pickle.load(fh)  # noqa: S301 - written by a training run, as the zip
        vn.obs_rms, vn.ret_rms = saved.obs_rms, saved.ret_rms
        carried = True
    return {"from": str(path), "normalization": carried}


def check_run_dir(run_dir: Path) -> None:
    """ValueError (naming ``--out-dir``) unless ``run_dir`` is a folder or can be made;
    nothing is made."""
    p = run_dir.absolute()
    if p.exists() and not p.is_dir():
        raise ValueError(f"--out-dir/--run-name: {run_dir} exists and is not a folder")
    parent = p
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"--out-dir: cannot make {run_dir}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"--out-dir: cannot make {run_dir}: {parent} is not writable")


def tensorboard_dir(path: str | None) -> str | None:
    """``path`` if tensorboard is installed; else None, with a note on stderr."""
    if path is None:
        return None
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        import sys

        print(
            "--tensorboard-log ignored: tensorboard is not installed (pip install tensorboard)",
            file=sys.stderr,
        )
        return None
    return path


def make_callbacks(
    run_dir: Path,
    record: RunRecord,
    budget: TimeBudget,
    eval_env: VecEnv,
    *,
    algo: str,
    n_envs: int,
    eval_freq: int,
    n_eval_episodes: int,
    eval_seed: int,
    checkpoint_freq: int,
    curve: Any = None,
    verbose: int = 0,
) -> CallbackList:
    """A run's callbacks: ``budget``, then the evaluation, then the checkpoints.

    The evaluation (every ``eval_freq`` env steps, 0: never) plays ``n_eval_episodes`` on
    ``eval_env`` re-seeded ``eval_seed``, keeps ``eval/best_model.zip`` and adds a row to
    ``curve``; a checkpoint (every ``checkpoint_freq`` env steps, 0: never) goes to
    ``checkpoints/<algo>_<steps>_steps.zip``. The frequencies count all ``n_envs``
    together; each model is saved with its JSON (``record``).
    """
    callbacks: list[BaseCallback] = [budget]
    if eval_freq > 0:
        callbacks.append(
            SeededEval(
                eval_env,
                n_eval_episodes=n_eval_episodes,
                eval_freq=max(eval_freq // n_envs, 1),
                log_path=str(run_dir / "eval"),
                best_model_save_path=None,  # SaveBest writes it, with its JSON
                callback_on_new_best=SaveBest(run_dir / "eval", record),
                deterministic=True,
                verbose=verbose,
                eval_seed=eval_seed,
                curve=curve,
                pursuer=budget.pursuer,
            )
        )
    if checkpoint_freq > 0:
        freq = max(checkpoint_freq // n_envs, 1)
        callbacks.append(Checkpoints(freq, run_dir / "checkpoints", algo, record))
    return CallbackList(callbacks)


def _json_object(text: str, flag: str, what: str) -> dict[str, Any]:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"{flag} is not valid JSON ({e}): {text!r}") from None
    if not isinstance(value, dict):
        kind = json_type_name(value)
        raise ValueError(f"{flag} must be a JSON object of {what}, got {kind}: {text!r}")
    return value


def _json_list(text: str, flag: str) -> list[str]:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"{flag} is not valid JSON ({e}): {text!r}") from None
    if not value or not all(isinstance(v, str) for v in value):
        raise ValueError(f"{flag} as a JSON list must hold policy names or specs, got {text!r}")
    return value


def json_kwargs(
    env_kwargs: str, learner: str | None, opponents: str | None, opponent_kwargs: str
) -> dict[str, Any]:
    """Keywords for ``gymnasium.make(env_id, ...)`` from the command line's texts.

    ``env_kwargs`` and ``opponent_kwargs`` are JSON objects; ``opponents`` a policy name or
    spec, a JSON object (agent id -> name), or a JSON list of names or specs (the grouped
    env's mixture, one per group). A ValueError names the flag (``--env-kwargs``,
    ``--opponents``, ``--opponent-kwargs``) that is not JSON or not an object.
    """
    kwargs = _json_object(env_kwargs, "--env-kwargs", "env configuration keys")
    if learner is not None:
        kwargs["learner"] = learner
    if opponents is not None:
        kwargs["opponents"] = (
            _json_object(opponents, "--opponents", "agent ids to policy names")
            if opponents.lstrip().startswith("{")
            else _json_list(opponents, "--opponents")
            if opponents.lstrip().startswith("[")
            else opponents
        )
    opp_kwargs = _json_object(opponent_kwargs, "--opponent-kwargs", "policy parameters")
    if opp_kwargs:
        kwargs["opponent_kwargs"] = opp_kwargs
    return kwargs
