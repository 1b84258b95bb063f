"""What training with stable-baselines3 needs besides SB3: envs, callbacks and saving.

``scripts/train_evader.py`` is the method (its arguments, the algorithm, ``learn``); this
module holds the parts it is built from, for any script that trains on the package's
Gymnasium ids (``PursuitEnv/Evade-v0``, ...):

- the envs: :func:`make_env` (a thunk for SB3's vec envs), :func:`make_venv` (single envs
  in subprocesses, or the batched copies of :class:`agents.envs.BatchedPursuitEnv`),
  :func:`describe_env` (what a run records about its env), :func:`close_quietly`;
- the callbacks: :class:`TimeBudget` (a wall-clock budget; counts episodes and captures,
  see :func:`capture_rule`), :class:`SeededEval` (evaluation on the same episodes every
  time), :class:`Checkpoints` and :class:`SaveBest` (each model saved with its JSON);
- saving: :func:`save_model` (never half a zip), :func:`deferred_interrupt` (Ctrl-C held
  while a file is written) and :class:`RunRecord`, which writes the JSON beside every
  saved model in the format of :mod:`agents.model_config`.

Needs the ``train`` extra (stable-baselines3, torch); ``import agents`` does not import it.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecMonitor

from pursuit_env.registration import GYM_IDS

from .model_config import write_config

__all__ = [
    "Checkpoints",
    "RunRecord",
    "SaveBest",
    "SeededEval",
    "TimeBudget",
    "capture_rule",
    "close_quietly",
    "deferred_interrupt",
    "describe_env",
    "make_env",
    "make_venv",
    "save_model",
]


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
        saved_as = {"as": kind, "timesteps": int(model.num_timesteps), **(saved or {})}
        return write_config(
            model_path, self.settings, saved_as, {**self.training(model), **training}
        )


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
    """EvalCallback on the same evaluation episodes every time (re-seeded before each)."""

    def __init__(self, *args: Any, eval_seed: int, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self.eval_seed = eval_seed

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            self.eval_env.seed(self.eval_seed)
        return super()._on_step()


def make_env(env_id: str, kwargs: dict[str, Any], seed: int | None = None):
    """A thunk building one monitored-by-VecMonitor env (seeding is done by the VecEnv).

    Run in a ``SubprocVecEnv`` worker, the thunk makes that worker ignore SIGINT: Ctrl-C in
    a terminal reaches the whole process group, and it is the parent's to handle (it saves
    the model, then closes the workers), not a traceback in each worker.
    """

    def thunk():
        import multiprocessing

        import gymnasium

        import pursuit_env  # noqa: F401 - registers the ids in a fresh worker process

        if multiprocessing.parent_process() is not None:
            signal.signal(signal.SIGINT, signal.SIG_IGN)

        env = gymnasium.make(env_id, **kwargs)
        if seed is not None:
            env.action_space.seed(seed)
        return env

    return thunk


def describe_env(env: gymnasium.Env) -> dict[str, Any]:
    """What a run records about its env (a single-agent env, reset once).

    Returns
    -------
    dict
        ``learner``, ``env_config`` (the resolved configuration, the map by its name),
        ``opponents`` (agent id -> the policy's repr) and ``observation_shape``.
    """
    core = env.unwrapped
    return {
        "learner": core.learner,
        "env_config": {
            k: (v if not hasattr(v, "occupancy") else v.name)
            for k, v in vars(core.penv.config).items()
        },
        "opponents": {a: repr(p) for a, p in core.policies.items()},
        "observation_shape": list(core.observation_space.shape),
    }


def make_venv(
    env_id: str, kwargs: dict[str, Any], n_envs: int, seed: int, batched: bool = False
) -> VecEnv:
    """The training envs, under a ``VecMonitor``.

    Parameters
    ----------
    env_id : str
        A registered id of the package.
    kwargs : dict
        Its keywords (env configuration, ``learner``, ``opponents``, ...).
    n_envs : int
        How many envs: subprocesses when > 1 (``SubprocVecEnv``), else a ``DummyVecEnv``;
        the env of copy ``i`` draws its random actions from ``seed + i``.
    batched : bool
        Instead, ``n_envs`` copies in one :class:`agents.envs.BatchedPursuitEnv` (the same
        episodes, stepped together).

    Raises
    ------
    TypeError, ValueError
        A setting the batched env refuses.
    """
    if batched:
        from agents.envs import BatchedPursuitEnv

        return VecMonitor(BatchedPursuitEnv(n_envs, **{**GYM_IDS[env_id], **kwargs}))
    fns = [make_env(env_id, kwargs, seed + i) for i in range(n_envs)]
    return VecMonitor(SubprocVecEnv(fns) if n_envs > 1 else DummyVecEnv(fns))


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
