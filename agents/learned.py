"""A policy trained with stable-baselines3 (PPO, SAC or sb3-contrib's RecurrentPPO), behind the package's policy interface.

``LearnedPolicy(path="models/evader_ppo.zip")`` (or ``LearnedPolicy.load(path)``, or
``agents.make_policy("LearnedPolicy", path=...)``, or the benchmark spec
``LearnedPolicy:path=models/evader_ppo.zip``; a shipped model by name:
``LearnedPolicy.shipped("evader")``, ``LearnedPolicy:model=evader``) plays either team: it maps the agent's own
observation to an action, so it works in the parallel and AEC envs, in
:func:`pursuit_env.rollout.run_episode` and as an opponent inside the single-agent
Gymnasium envs. It reads no privileged state; ``env.view()`` is used only for the step
count that keeps ``act`` idempotent within one env step.

The algorithm comes from the JSON written next to the model by
``pursuit-env train`` (``model.zip`` -> ``model.json``, key ``"algo"``; the format,
its writer and this reader are :mod:`agents.model_config`); without one,
PPO and then SAC are tried. stable-baselines3 (and so torch) is imported only when a model
is loaded, so ``import agents`` stays light.

**It acts as in training.** The JSON also says what else the model needs: the
``VecNormalize`` statistics saved beside it (``"vecnormalize"``; applied frozen to every
observation), the frame stack (``"frame_stack"``; the episode's last observations, zeros
before its start) and, for ``recurrent_ppo``, the LSTM state with ``episode_start``.
Memory is per episode: ``reset`` (or :meth:`LearnedPolicy.reset_memory`) clears it.

**The observation layout is checked at every reset.** Two envs can give observations of
the same shape whose entries mean other things: the 8-ray 1v1 model's 24 entries are also
the shape of ``n_rays=5, observe_field=True`` (the last three rays become field entries)
and of ``n_pursuers=2, n_rays=3``. So ``reset`` compares the env's :data:`LAYOUT_KEYS`
with the ``env_config`` the model's JSON records and raises a ``ValueError`` naming each
key that differs, with both values. ``check_layout=False`` (also
``LearnedPolicy:path=...,check_layout=false`` in a spec) plays anyway, with only the
shape checked. What the JSON does not record cannot be checked: a model without a JSON,
or whose JSON has no ``env_config``, is checked by shape alone, as before; a key missing
from ``env_config`` is left unchecked and listed in ``unchecked_layout_keys``, except
``observe_field``, which follows from the recorded ``observation_shape`` and the other
keys (JSON written before the setting existed, such as the shipped model's).
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np

from pursuit_env.config import EnvConfig
from pursuit_env.sim import PursuitSim, SimView

from ._paths import install_hint, shipped_models
from .base import Policy, as_action
from .model_config import LAYOUT_KEYS, read_config, recorded_layout

__all__ = ["LearnedCopies", "ALGOS", "LAYOUT_KEYS", "LearnedPolicy", "algo_class", "load_model"]

#: The algorithms a model may be trained with (``recurrent_ppo``: sb3-contrib's
#: ``RecurrentPPO``, which needs the sb3-contrib package).
ALGOS = ("ppo", "sac", "recurrent_ppo")

#: Loaded models by (resolved path, mtime, size, algo): a benchmark builds one policy per
#: episode, and inference never changes a model.
_CACHE: dict[tuple, tuple[Any, str]] = {}


def _import_sb3():
    try:
        import stable_baselines3
    except ImportError as e:  # pragma: no cover - the train extra is installed in CI
        raise ImportError(
            f"LearnedPolicy needs stable-baselines3 (the 'train' extra): {install_hint('train')}"
        ) from e
    return stable_baselines3


def algo_class(algo: str) -> type:
    """The SB3 class of ``algo`` (:data:`ALGOS`); an ImportError names a missing package."""
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    if algo != "recurrent_ppo":
        return getattr(_import_sb3(), algo.upper())
    try:
        from sb3_contrib import RecurrentPPO
    except ImportError:
        raise ImportError(
            "recurrent_ppo needs the sb3-contrib package, which is not installed "
            "(pip install sb3-contrib)"
        ) from None
    return RecurrentPPO


def _model_path(path: str | Path) -> Path:
    p = Path(path).expanduser()
    if p.suffix != ".zip" and not p.exists() and p.with_name(p.name + ".zip").exists():
        p = p.with_name(p.name + ".zip")  # SB3 saves "name" as "name.zip"
    if not p.is_file():
        raise FileNotFoundError(f"no trained model at {str(path)!r} (expected an SB3 .zip file)")
    return p


def _shipped_path(name: Any) -> Path:
    """The ``.zip`` of the shipped model ``name``; a ``ValueError`` lists the shipped ones."""
    models = shipped_models()
    if not isinstance(name, str) or name not in models:
        raise ValueError(
            f"unknown shipped model {name!r}; shipped: {', '.join(models) or 'none installed'}"
        )
    return models[name]


def _find_config(env: Any) -> EnvConfig | None:
    """The :class:`EnvConfig` behind ``env`` (a parallel, AEC, single-agent or batched env)."""
    todo, seen = [env], set()
    while todo:
        obj = todo.pop(0)
        if obj is None or id(obj) in seen or len(seen) > 32:
            continue
        seen.add(id(obj))
        cfg = getattr(obj, "config", None)
        if isinstance(cfg, EnvConfig):
            return cfg
        todo += [getattr(obj, a, None) for a in ("penv", "sim", "env", "par_env", "unwrapped")]
    return None


def env_layout(env: Any, view: SimView) -> dict[str, Any]:
    """The env's values of :data:`LAYOUT_KEYS` (team sizes from ``view`` if no config is found)."""
    cfg = _find_config(env)
    if cfg is not None:
        return {k: getattr(cfg, k) for k in LAYOUT_KEYS}
    return {"n_pursuers": view.n_pursuers, "n_evaders": len(view.agent_ids) - view.n_pursuers}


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
    errors = []
    for name in [algo] if algo else ["ppo", "sac"]:
        cls = algo_class(name)  # an ImportError without sb3-contrib is not a wrong guess
        try:
            model = cls.load(str(p), device=device)
        except Exception as e:  # try the other algorithm; report both
            errors.append(f"{name.upper()}: {type(e).__name__}: {e}")
            continue
        _CACHE[key] = (model, name)
        return model, name
    raise ValueError(f"could not load {p} as an SB3 model ({'; '.join(errors)})")


#: Loaded normalisation statistics, keyed as :data:`_CACHE`.
_NORM_CACHE: dict[tuple, tuple] = {}


def _load_normalizer(model_path: Path, name: Any) -> tuple | None:
    """The frozen ``(mean, var, epsilon, clip_obs)`` of the ``VecNormalize`` saved beside
    ``model_path`` as ``name`` (the JSON's ``"vecnormalize"``; None: not normalised)."""
    if name is None:
        return None
    p = model_path.parent / str(name)
    if not p.is_file():
        raise FileNotFoundError(
            f"{model_path.name} was trained with VecNormalize, but its statistics {p} are "
            "missing (they are saved beside the model; copy them with it)"
        )
    st = p.stat()
    key = (str(p.resolve()), st.st_mtime_ns, st.st_size)
    if key not in _NORM_CACHE:
        import pickle

        _import_sb3()
        with open(p, "rb") as fh:
            vn = pickle.load(fh)  # noqa: S301 - written by the training, as the model's zip
        rms = vn.obs_rms
        _NORM_CACHE[key] = (
            np.asarray(rms.mean),
            np.asarray(rms.var),
            float(vn.epsilon),
            float(vn.clip_obs),
        )
    return _NORM_CACHE[key]


class LearnedPolicy(Policy):
    """A stable-baselines3 model (PPO, SAC or RecurrentPPO) trained on this package's observations.

    It acts as the model did in training, from what the JSON beside it records: each
    observation normalised with the ``VecNormalize`` statistics saved with the model
    (``"vecnormalize"``, frozen), then stacked with the previous ``"frame_stack" - 1``
    ones of the episode (zeros before its start), and a recurrent model given its LSTM
    state and ``episode_start``. The stack and the LSTM state start afresh at every
    ``reset`` (or :meth:`reset_memory`), and advance once per env step (``predict``
    without an env advances them at every call).

    Parameters
    ----------
    path : str or Path, optional
        The model's ``.zip`` (the ``.zip`` may be left off, as SB3 allows).
    model : str, optional
        A shipped model by name instead of ``path`` (:meth:`shipped`, e.g. ``"evader"``;
        the spec ``LearnedPolicy:model=evader``). Exactly one of ``path`` and ``model``.
    algo : {"ppo", "sac", "recurrent_ppo"}, optional
        Overrides the algorithm of the config JSON next to the model.
    deterministic : bool
        The distribution's mode (default) or a sample from it. Samples are drawn with the
        policy's ``rng`` (seeded per episode by the runners), so stochastic play repeats.
    device : str
        Torch device for inference.
    check_layout : bool
        At every ``reset``, refuse (``ValueError``) an env whose :data:`LAYOUT_KEYS`
        differ from those the model's JSON records (default). ``False`` plays anyway: the
        observation's shape is still checked, but its entries may mean other things than
        in training.
    batch : bool
        In an env of copies (the batched and grouped training envs), play every copy with
        one forward pass (:meth:`batch_player`), for a model without memory
        (``frame_stack`` 1, not recurrent). Off by default: torch rounds a pass over many
        rows differently from one row, so the copies are then not bit-identical to
        ``SingleAgentEnv`` (actions agree to float32 rounding). For training against a
        learned opponent (co-training), where speed matters and bit-identity does not.

    Attributes
    ----------
    frame_stack : int
        Observations per model input (1: no stacking).
    normalizer : tuple of arrays or None
        The frozen ``(mean, var, epsilon, clip_obs)`` of ``VecNormalize``, or None.
    layout : dict
        The layout keys the model's JSON records (``observe_field`` possibly inferred).
    unchecked_layout_keys : tuple of str
        The :data:`LAYOUT_KEYS` the JSON does not record, which ``reset`` cannot check.
    """

    team = "any"

    def __init__(
        self,
        path: str | Path | None = None,
        *,
        model: str | None = None,
        algo: str | None = None,
        deterministic: bool = True,
        device: str = "cpu",
        check_layout: bool = True,
        batch: bool = False,
    ) -> None:
        if not isinstance(check_layout, bool | np.bool_):
            raise ValueError(f"check_layout must be True or False, got {check_layout!r}")
        if not isinstance(batch, bool | np.bool_):
            raise ValueError(f"batch must be True or False, got {batch!r}")
        self.batch = bool(batch)
        self.check_layout = bool(check_layout)
        self.shipped_name = model
        if (path is None) == (model is None):
            raise ValueError(
                "LearnedPolicy takes path= (a model .zip) or model= (a shipped model: "
                f"{', '.join(shipped_models()) or 'none installed'}), exactly one; "
                f"got path={path!r}, model={model!r}"
            )
        if model is not None:
            path = _shipped_path(model)
        self.path = _model_path(path)
        self.config = read_config(self.path)
        self.layout = recorded_layout(self.config)
        self.unchecked_layout_keys = tuple(k for k in LAYOUT_KEYS if k not in self.layout)
        self.model, self.algo = load_model(self.path, algo=algo, device=device)
        self.deterministic = bool(deterministic)
        self.frame_stack = int(self.config.get("frame_stack") or 1)
        space = self.model.observation_space
        *lead, stacked = space.shape
        if stacked % self.frame_stack:
            raise ValueError(
                f"{self.path}: the model's observation shape {tuple(space.shape)} is not "
                f"{self.frame_stack} stacked frames (frame_stack in its JSON)"
            )
        self.observation_shape = (*lead, stacked // self.frame_stack)
        self.normalizer = _load_normalizer(self.path, self.config.get("vecnormalize"))
        self.reset_memory()
        act_shape = tuple(self.model.action_space.shape)
        if act_shape != (2,):
            raise ValueError(f"{self.path}: the model's action shape is {act_shape}, not (2,)")
        self.params = ({"path": str(path)} if model is None else {"model": model}) | {
            "algo": self.algo
        }
        if not self.deterministic:
            self.params["deterministic"] = False
        if not self.check_layout:
            self.params["check_layout"] = False
        if self.batch:
            self.params["batch"] = True
        #: The agent id the model was trained as (from the config), e.g. "evader_0".
        self.trained_as = self.config.get("learner")

    @classmethod
    def load(cls, path: str | Path, **kwargs: Any) -> LearnedPolicy:
        """``LearnedPolicy(path, **kwargs)``."""
        return cls(path, **kwargs)

    @classmethod
    def shipped(cls, name: str, **kwargs: Any) -> LearnedPolicy:
        """A model shipped with the package, by name: ``LearnedPolicy.shipped("evader")``.

        The names are the ``.zip`` files of the repository's ``models/`` (installed with
        the package, so this works outside a checkout too): ``"evader"`` and
        ``"pursuer"`` (the learned adversaries; ``models/README.md`` has their cards)
        and ``"evader_ppo"`` (the first evader, kept for comparison). ``kwargs`` are
        those of :class:`LearnedPolicy`. An unknown name raises a ``ValueError`` listing
        the shipped ones.
        """
        return cls(model=name, **kwargs)

    def reset_memory(self) -> None:
        """Start a new episode's memory: an empty frame stack, a fresh LSTM state."""
        self._stack = np.zeros(
            (*self.observation_shape[:-1], self.observation_shape[-1] * self.frame_stack),
            dtype=np.float32,
        )
        self._lstm_state: Any = None
        self._episode_start = True

    def _model_input(self, obs: np.ndarray) -> np.ndarray:
        """``obs`` normalised (frozen statistics) and pushed onto the frame stack."""
        if self.normalizer is not None:
            mean, var, eps, clip = self.normalizer
            obs = np.clip((obs - mean) / np.sqrt(var + eps), -clip, clip).astype(np.float32)
        if self.frame_stack == 1:
            return obs
        k = obs.shape[-1]
        self._stack = np.roll(self._stack, -k, axis=-1)  # as VecFrameStack
        self._stack[..., -k:] = obs
        return self._stack.copy()

    def _reset(self, view: SimView) -> None:
        self.reset_memory()
        space = getattr(self.env, "observation_space", None)
        shape = None
        if callable(space):  # the PettingZoo env: observation_space(agent)
            shape = tuple(space(self.agent_id).shape)
        if self.check_layout:
            self._check_layout(env_layout(self.env, view), shape)
        if shape is not None:
            self._check_shape(shape, "the env's observation space")
        if self.trained_as is not None:
            trained_p = str(self.trained_as).startswith("pursuer")
            if trained_p != view.is_pursuer(self.agent_id):
                warnings.warn(
                    f"{self.path.name} was trained as {self.trained_as} and now plays "
                    f"{self.agent_id} (the other team)",
                    stacklevel=3,
                )

    def _check_layout(
        self, here: dict[str, Any], shape: tuple | None, agent_id: str | None = None
    ) -> None:
        """Raise if a layout key of the env differs from the model's training."""
        differ = [
            f"{k} {self.layout[k]!r} in training, {here[k]!r} here"
            for k in LAYOUT_KEYS
            if k in self.layout and k in here and self.layout[k] != here[k]
        ]
        if not differ:
            return
        shapes = ""
        if shape is not None and tuple(shape) != self.observation_shape:
            shapes = (
                f" (observation shape {tuple(shape)} here, {self.observation_shape} in training)"
            )
        raise ValueError(
            f"{agent_id or self.agent_id} of this env has another observation layout than "
            f"{self.path.name} was trained on{shapes}: {'; '.join(differ)}. Play it with the "
            "training's settings, or pass check_layout=False to play anyway (its "
            "observation entries then mean other things than in training)"
        )

    def _check_shape(self, shape: tuple, what: str) -> None:
        if tuple(shape) != self.observation_shape:
            raise ValueError(
                f"{what} has shape {tuple(shape)} but {self.path.name} was trained on "
                f"observations of shape {self.observation_shape}; the env needs the same "
                "number of agents, n_rays and observe_field as in training"
            )

    def predict(
        self, observation: np.ndarray, rng: np.random.Generator | None = None
    ) -> np.ndarray:
        """The model's action for one observation (no env, no caching): float32 ``(2,)``.

        A model with memory (frame stack, LSTM) takes the observation as the next of the
        episode since the last ``reset`` or :meth:`reset_memory`.
        """
        obs = np.asarray(observation, dtype=np.float32)
        self._check_shape(obs.shape, "the observation")
        if not np.all(np.isfinite(obs)):
            raise ValueError(f"the observation is not finite: {obs}")
        x = self._model_input(obs)
        if self.algo == "recurrent_ppo":
            action = self._recurrent(x, rng)
        elif self.deterministic:
            action, _ = self.model.predict(x, deterministic=True)
        else:
            action = self._sample(x, rng if rng is not None else np.random.default_rng())
        return np.clip(np.asarray(action, dtype=np.float32).reshape(2), -1.0, 1.0)

    def _recurrent(self, x: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
        """RecurrentPPO's action; the LSTM state is kept for the next step."""
        start = np.array([self._episode_start])
        self._episode_start = False
        if self.deterministic:
            action, self._lstm_state = self.model.predict(
                x, state=self._lstm_state, episode_start=start, deterministic=True
            )
            return action
        import torch as th

        policy = self.model.policy
        if self._lstm_state is None:
            zeros = np.zeros(policy.lstm_hidden_state_shape, dtype=np.float32)
            self._lstm_state = (zeros, zeros)
        obs_t, _ = policy.obs_to_tensor(x)
        with th.no_grad():
            states = tuple(th.as_tensor(s, device=policy.device) for s in self._lstm_state)
            starts = th.as_tensor(start, dtype=th.float32, device=policy.device)
            dist, states = policy.get_distribution(obs_t, states, starts)
        self._lstm_state = tuple(s.cpu().numpy() for s in states)
        mean, std = dist.distribution.mean.numpy()[0], dist.distribution.stddev.numpy()[0]
        rng = rng if rng is not None else np.random.default_rng()
        return mean + std * rng.standard_normal(mean.shape)

    def _sample(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        if self.algo != "sac" and getattr(self.model.policy, "use_sde", False):  # pragma: no cover
            action, _ = self.model.predict(obs, deterministic=False)
            return action
        mean, std = self._gaussian(obs)
        a = mean[0] + std[0] * rng.standard_normal(mean.shape[1:])
        return np.tanh(a) if self.algo == "sac" else a

    def _gaussian(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The mean and standard deviation ``(n, 2)`` of the policy's Gaussian for model
        inputs ``x`` (one, or a batch ``(n, k)``); before SAC's tanh."""
        import torch as th

        policy = self.model.policy
        obs_t, _ = policy.obs_to_tensor(x)
        with th.no_grad():
            if self.algo == "sac":
                mean, log_std, _ = policy.actor.get_action_dist_params(obs_t)
                return mean.numpy(), log_std.exp().numpy()
            dist = policy.get_distribution(obs_t).distribution
            return dist.mean.numpy(), dist.stddev.numpy()

    def _act(self, view: SimView, observation: np.ndarray | None) -> np.ndarray:
        if observation is None:
            raise ValueError("LearnedPolicy acts on the agent's observation; got None")
        return self.predict(observation, self.rng)

    def batch_player(
        self, sim: PursuitSim, agent_id: str, *, threads: int = 1
    ) -> LearnedCopies | None:
        """With ``batch=True`` and a model without memory, one forward pass for every copy
        (:class:`LearnedCopies`); else None (one policy object per copy, bit-identical to
        the single env). The layout and team are checked once, against ``sim``'s config."""
        if not self.batch or self.frame_stack > 1 or self.algo == "recurrent_ppo":
            return None
        if self.check_layout:
            self._check_layout({k: getattr(sim.config, k) for k in LAYOUT_KEYS}, None, agent_id)
        return LearnedCopies(self, sim, agent_id)

    def __repr__(self) -> str:
        extra = "" if self.check_layout else ", check_layout=False"
        extra += ", batch=True" if self.batch else ""
        where = (
            f"path={str(self.path)!r}"
            if self.shipped_name is None
            else f"model={self.shipped_name!r}"
        )
        return f"LearnedPolicy({where}, algo={self.algo!r}{extra})"


class LearnedCopies:
    """A :class:`LearnedPolicy` (no memory) playing one agent in every copy of a batch with
    one forward pass per step (``LearnedPolicy(..., batch=True)``).

    The same normalisation, clipping and output check as :meth:`LearnedPolicy.predict`;
    a stochastic policy draws each copy's noise from the generator ``reset_copy`` gives
    that copy. Not bit-identical to one pass per copy (torch's batched rounding).
    """

    def __init__(self, policy: LearnedPolicy, sim: PursuitSim, agent_id: str) -> None:
        self.policy, self.sim, self.agent_id = policy, sim, agent_id
        self.rngs: list[np.random.Generator | None] = [None] * sim.batch

    def reset_copy(self, e: int, rng: np.random.Generator) -> None:
        self.rngs[e] = rng

    def act(self, observations: np.ndarray, live: np.ndarray) -> np.ndarray:
        pol = self.policy
        out = np.zeros((len(live), 2), dtype=np.float32)
        rows = np.flatnonzero(live)
        if not len(rows):
            return out
        x = np.asarray(observations[rows], dtype=np.float32)
        if not np.all(np.isfinite(x)):
            raise ValueError(f"{self.agent_id}: an observation is not finite")
        mean, std = pol._gaussian(pol._model_input(x))  # normalised (no frame stack here)
        a = mean.astype(float)
        if not pol.deterministic:
            noise = np.stack([self.rngs[e].standard_normal(2) for e in rows])
            a = a + std * noise
        if pol.algo == "sac":
            a = np.tanh(a)
        a = np.clip(a, -1.0, 1.0)
        out[rows] = as_action(pol, a)
        return out
