"""A policy trained with stable-baselines3 (PPO or SAC), behind the package's policy interface.

``LearnedPolicy(path="models/evader_ppo.zip")`` (or ``LearnedPolicy.load(path)``, or
``agents.make_policy("LearnedPolicy", path=...)``, or the benchmark spec
``LearnedPolicy:path=models/evader_ppo.zip``) plays either team: it maps the agent's own
observation to an action, so it works in the parallel and AEC envs, in
:func:`pursuit_env.rollout.run_episode` and as an opponent inside the single-agent
Gymnasium envs. It reads no privileged state; ``env.view()`` is used only for the step
count that keeps ``act`` idempotent within one env step.

The algorithm comes from the JSON written next to the model by
``scripts/train_evader.py`` (``model.zip`` -> ``model.json``, key ``"algo"``); without one,
PPO and then SAC are tried. stable-baselines3 (and so torch) is imported only when a model
is loaded, so ``import agents`` stays light.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from pursuit_env.sim import SimView

from .base import Policy

__all__ = ["LearnedPolicy", "load_model"]

ALGOS = ("ppo", "sac")

#: Loaded models by (resolved path, mtime, size, algo): a benchmark builds one policy per
#: episode, and inference never changes a model.
_CACHE: dict[tuple, tuple[Any, str]] = {}


def _import_sb3():
    try:
        import stable_baselines3
    except ImportError as e:  # pragma: no cover - the train extra is installed in CI
        raise ImportError(
            "LearnedPolicy needs stable-baselines3 (the 'train' extra): "
            "pip install torch==2.13.0 && pip install -e '.[train]' "
            "(torch first, so pip does not pull a CUDA build)"
        ) from e
    return stable_baselines3


def _model_path(path: str | Path) -> Path:
    p = Path(path).expanduser()
    if p.suffix != ".zip" and not p.exists() and p.with_name(p.name + ".zip").exists():
        p = p.with_name(p.name + ".zip")  # SB3 saves "name" as "name.zip"
    if not p.is_file():
        raise FileNotFoundError(f"no trained model at {str(path)!r} (expected an SB3 .zip file)")
    return p


def config_path(model_path: str | Path) -> Path:
    """The JSON written next to a model by ``scripts/train_evader.py``."""
    return Path(model_path).with_suffix(".json")


def read_config(model_path: str | Path) -> dict:
    """The model's saved training config, or ``{}`` when there is none."""
    cp = config_path(model_path)
    if not cp.is_file():
        return {}
    try:
        return json.loads(cp.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"the model config {cp} is not valid JSON: {e}") from None


def load_model(path: str | Path, algo: str | None = None, device: str = "cpu") -> tuple[Any, str]:
    """``(model, algo)`` from an SB3 zip: ``algo`` given, else from the config JSON, else tried."""
    p = _model_path(path)
    if algo is None:
        algo = read_config(p).get("algo")
    if algo is not None:
        algo = str(algo).lower()
        if algo not in ALGOS:
            raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    st = p.stat()
    key = (str(p.resolve()), st.st_mtime_ns, st.st_size, algo, device)
    if key in _CACHE:
        return _CACHE[key]
    sb3 = _import_sb3()
    classes = {"ppo": sb3.PPO, "sac": sb3.SAC}
    errors = []
    for name in [algo] if algo else list(ALGOS):
        try:
            model = classes[name].load(str(p), device=device)
        except Exception as e:  # try the other algorithm; report both
            errors.append(f"{name.upper()}: {type(e).__name__}: {e}")
            continue
        _CACHE[key] = (model, name)
        return model, name
    raise ValueError(f"could not load {p} as an SB3 model ({'; '.join(errors)})")


class LearnedPolicy(Policy):
    """A stable-baselines3 model (PPO or SAC) trained on this package's observations.

    Parameters
    ----------
    path : str or Path
        The model's ``.zip`` (the ``.zip`` may be left off, as SB3 allows).
    algo : {"ppo", "sac"}, optional
        Overrides the algorithm of the config JSON next to the model.
    deterministic : bool
        The distribution's mode (default) or a sample from it. Samples are drawn with the
        policy's ``rng`` (seeded per episode by the runners), so stochastic play repeats.
    device : str
        Torch device for inference.
    """

    team = "any"

    def __init__(
        self,
        path: str | Path,
        *,
        algo: str | None = None,
        deterministic: bool = True,
        device: str = "cpu",
    ) -> None:
        self.path = _model_path(path)
        self.config = read_config(self.path)
        self.model, self.algo = load_model(self.path, algo=algo, device=device)
        self.deterministic = bool(deterministic)
        space = self.model.observation_space
        self.observation_shape = tuple(space.shape)
        act_shape = tuple(self.model.action_space.shape)
        if act_shape != (2,):
            raise ValueError(f"{self.path}: the model's action shape is {act_shape}, not (2,)")
        self.params = {"path": str(path), "algo": self.algo}
        if not self.deterministic:
            self.params["deterministic"] = False
        #: The agent id the model was trained as (from the config), e.g. "evader_0".
        self.trained_as = self.config.get("learner")

    @classmethod
    def load(cls, path: str | Path, **kwargs: Any) -> LearnedPolicy:
        """``LearnedPolicy(path, **kwargs)``."""
        return cls(path, **kwargs)

    def _reset(self, view: SimView) -> None:
        space = getattr(self.env, "observation_space", None)
        if callable(space):  # the PettingZoo env: observation_space(agent)
            shape = tuple(space(self.agent_id).shape)
            self._check_shape(shape, "the env's observation space")
        if self.trained_as is not None:
            trained_p = str(self.trained_as).startswith("pursuer")
            if trained_p != view.is_pursuer(self.agent_id):
                warnings.warn(
                    f"{self.path.name} was trained as {self.trained_as} and now plays "
                    f"{self.agent_id} (the other team)",
                    stacklevel=3,
                )

    def _check_shape(self, shape: tuple, what: str) -> None:
        if tuple(shape) != self.observation_shape:
            raise ValueError(
                f"{what} has shape {tuple(shape)} but {self.path.name} was trained on "
                f"observations of shape {self.observation_shape}; the env needs the same "
                "number of agents and n_rays as in training"
            )

    def predict(
        self, observation: np.ndarray, rng: np.random.Generator | None = None
    ) -> np.ndarray:
        """The model's action for one observation (no env, no caching): float32 ``(2,)``."""
        obs = np.asarray(observation, dtype=np.float32)
        self._check_shape(obs.shape, "the observation")
        if not np.all(np.isfinite(obs)):
            raise ValueError(f"the observation is not finite: {obs}")
        if self.deterministic:
            action, _ = self.model.predict(obs, deterministic=True)
        else:
            action = self._sample(obs, rng if rng is not None else np.random.default_rng())
        return np.clip(np.asarray(action, dtype=np.float32).reshape(2), -1.0, 1.0)

    def _sample(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        import torch as th

        policy = self.model.policy
        obs_t, _ = policy.obs_to_tensor(obs)
        with th.no_grad():
            if self.algo == "sac":
                mean, log_std, _ = policy.actor.get_action_dist_params(obs_t)
                mean, std = mean.numpy()[0], log_std.exp().numpy()[0]
                return np.tanh(mean + std * rng.standard_normal(mean.shape))
            if getattr(policy, "use_sde", False):  # pragma: no cover - not trained here
                action, _ = self.model.predict(obs, deterministic=False)
                return action
            dist = policy.get_distribution(obs_t).distribution
            mean, std = dist.mean.numpy()[0], dist.stddev.numpy()[0]
            return mean + std * rng.standard_normal(mean.shape)

    def _act(self, view: SimView, observation: np.ndarray | None) -> np.ndarray:
        if observation is None:
            raise ValueError("LearnedPolicy acts on the agent's observation; got None")
        return self.predict(observation, self.rng)

    def __repr__(self) -> str:
        return f"LearnedPolicy(path={str(self.path)!r}, algo={self.algo!r})"
