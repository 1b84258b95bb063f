"""RLlib (Ray) integration: the multi-agent env RLlib trains on, and a trained team as a policy.

Training both teams at once (``pursuit-env train-rllib``) uses one RLModule per *team*:
every ``pursuer_*`` agent maps to the module ``"pursuer"``, every ``evader_*`` agent to
``"evader"`` (:func:`policy_mapping_fn`). A team may instead be played by a scripted
policy of this package: :class:`agents.envs.ScriptedTeamEnv` plays those agents *inside*
the env, so RLlib sees only the learning team (scripted policies read the true state
through ``env.view()``, which an RLModule, acting on observation batches, does not have).
:func:`make_rllib_env` builds the whole stack, ``ParallelPettingZooEnv(ScriptedTeamEnv(
pursuit_evasion_v0.parallel_env(...)))``, from an RLlib ``env_config``.

:class:`RLlibPolicy` plays one team's RLModule from a checkpoint written by
``algo.save(path)`` behind the package's policy interface, so the benchmark takes
``RLlibPolicy:path=results/rllib/checkpoint`` like any other policy. It acts
deterministically by default (the mean of the Gaussian), clipped to the action box, as
RLlib's env runners clip what they send to the env.

Ray and torch are imported only when a module is loaded or an RLlib env is built, so
``import agents`` never needs them (they come with the ``ray`` extra:
``agents._paths.install_hint("ray")`` says how).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from pursuit_env.sim import SimView

from ._paths import install_hint
from .base import Policy
from .envs.scripted_team import ScriptedTeamEnv

__all__ = [
    "TEAMS",
    "RLlibPolicy",
    "ScriptedTeamEnv",
    "import_ray",
    "init_ray",
    "load_module",
    "make_rllib_env",
    "module_dir",
    "policy_mapping_fn",
    "team_of",
]

#: Module ids of the two teams (RLlib's ``policies``).
TEAMS = ("pursuer", "evader")

#: The path of a module inside an ``algo.save()`` checkpoint.
_MODULE_SUBDIR = ("learner_group", "learner", "rl_module")

#: Loaded modules by (resolved directory, mtime): a benchmark builds a policy per episode.
_CACHE: dict[tuple[str, int], Any] = {}


def import_ray(rllib: bool = True):
    """``ray``, or an ``ImportError`` that says how to install the ``ray`` extra.

    Parameters
    ----------
    rllib : bool
        Also require RLlib (``ray[rllib]``); the benchmark's Ray backend needs only Ray core.
    """
    try:
        import ray

        if not hasattr(ray, "init"):  # a directory called ray on sys.path, not Ray
            raise ImportError("no module named 'ray' (only a namespace package)")
        if rllib:
            import ray.rllib  # noqa: F401 - RLlib comes with ray[rllib], not with plain ray
    except ImportError as e:
        what = "Ray RLlib" if rllib else "Ray"
        raise ImportError(f"this needs {what} (the 'ray' extra): {install_hint('ray')}") from e
    return ray


def init_ray(
    address: str | None = None,
    num_cpus: int | None = None,
    *,
    ship_code: bool = False,
    rllib: bool = True,
) -> tuple[Any, bool]:
    """Connect to Ray: a new local instance by default, or the cluster at ``address``.

    Parameters
    ----------
    address : str, optional
        A running cluster to join (``"auto"``, ``"10.0.0.5:6379"``, ``"ray://..."``); its
        nodes need this package and its dependencies installed (or ``ship_code``).
    num_cpus : int, optional
        CPUs of the local instance (default ``os.cpu_count()``); ignored with ``address``.
    ship_code : bool
        Upload the ``pursuit_env`` and ``agents`` packages with the job (Ray's
        ``runtime_env={"py_modules": ...}``), for nodes that do not have them installed.
    rllib : bool
        Require RLlib as well as Ray core (see :func:`import_ray`).

    Returns
    -------
    (ray, started) : the ``ray`` module, and whether this call connected (the caller
    then owns the connection and calls ``ray.shutdown()``); False when Ray was already up.
    """
    import os

    ray = import_ray(rllib=rllib)
    if ray.is_initialized():
        return ray, False
    kwargs: dict[str, Any] = {}
    if ship_code:
        import agents
        import pursuit_env

        kwargs["runtime_env"] = {"py_modules": [pursuit_env, agents]}
    if address:
        ray.init(address=address, **kwargs)
    else:
        # "local": always a new instance, even where `ray start` left a cluster behind
        ray.init(
            address="local", num_cpus=num_cpus or os.cpu_count(), include_dashboard=False, **kwargs
        )
    return ray, True


def team_of(agent_id: str) -> str:
    """``"pursuer"`` for ``pursuer_*`` agents, ``"evader"`` for ``evader_*``."""
    if agent_id.startswith("pursuer"):
        return "pursuer"
    if agent_id.startswith("evader"):
        return "evader"
    raise ValueError(f"{agent_id!r} is neither a pursuer_* nor an evader_* agent")


def policy_mapping_fn(agent_id: str, episode: Any = None, **kwargs: Any) -> str:
    """RLlib's agent -> module mapping: one module per team (see :data:`TEAMS`)."""
    return team_of(agent_id)


def make_rllib_env(env_config: Mapping[str, Any] | None = None) -> Any:
    """The RLlib multi-agent env: ``ParallelPettingZooEnv(ScriptedTeamEnv(parallel_env))``.

    Parameters
    ----------
    env_config : mapping
        RLlib's ``env_config`` (an ``EnvContext`` is a dict): ``"env"`` holds the
        :class:`~pursuit_env.config.EnvConfig` keywords, ``"scripted"`` maps a team
        (``"pursuer"``, ``"evader"``) or an agent id to a policy spec played inside the env.
    """
    import_ray()
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    from pursuit_env import pursuit_evasion_v0

    cfg = dict(env_config or {})
    unknown = sorted(set(cfg) - {"env", "scripted"})
    if unknown:
        raise TypeError(f"unknown env_config key(s) {unknown}; known: ['env', 'scripted']")
    penv = pursuit_evasion_v0.parallel_env(**dict(cfg.get("env") or {}))
    scripted: dict[str, Any] = {}
    for who, spec in dict(cfg.get("scripted") or {}).items():
        if who in TEAMS:
            scripted.update({a: spec for a in penv.possible_agents if team_of(a) == who})
        else:
            scripted[who] = spec
    return ParallelPettingZooEnv(ScriptedTeamEnv(penv, scripted))


def module_dir(path: str | Path, module: str | None = None) -> Path:
    """The RLModule directory for ``module`` in a checkpoint.

    ``path`` may be an algorithm checkpoint (``algo.save(path)``), its MultiRLModule
    directory (``.../learner_group/learner/rl_module``) or one RLModule's directory. With
    ``module=None`` a checkpoint holding a single module gives that one.
    """
    p = Path(path).expanduser()
    if not p.is_dir():
        raise FileNotFoundError(f"no RLlib checkpoint directory at {str(path)!r}")
    root = p.joinpath(*_MODULE_SUBDIR) if p.joinpath(*_MODULE_SUBDIR).is_dir() else p
    subs = sorted(d.name for d in root.iterdir() if (d / "class_and_ctor_args.pkl").is_file())
    if not subs:  # a single RLModule's own directory
        if module is not None and root.name != module:
            raise ValueError(f"{root} is the module {root.name!r}, not {module!r}")
        if not (root / "class_and_ctor_args.pkl").is_file():
            raise FileNotFoundError(f"{p} is not an RLlib checkpoint (no RLModule in it)")
        return root
    if module is None:
        if len(subs) != 1:
            raise ValueError(f"{p} holds the modules {subs}: choose one with module=...")
        module = subs[0]
    if module not in subs:
        raise ValueError(f"{p} has no module {module!r}; it holds {subs}")
    return root / module


def load_module(path: str | Path, module: str | None = None) -> Any:
    """The RLModule ``module`` of a checkpoint (see :func:`module_dir`), cached, in eval mode."""
    d = module_dir(path, module).resolve()  # RLlib reads paths as URIs: absolute only
    key = (str(d), d.stat().st_mtime_ns)
    if key not in _CACHE:
        import_ray()
        from ray.rllib.core.rl_module.rl_module import RLModule

        m = RLModule.from_checkpoint(str(d))
        if hasattr(m, "eval"):
            m.eval()
        _CACHE[key] = m
    return _CACHE[key]


class RLlibPolicy(Policy):
    """One team's RLModule from an RLlib checkpoint, for either team.

    Parameters
    ----------
    path : str or Path
        An ``algo.save()`` checkpoint directory (or a module directory inside one).
    module : str, optional
        The module id (``"pursuer"`` or ``"evader"`` as trained by
        ``pursuit-env train-rllib``). Default: the only module in the checkpoint, else
        the team of the agent the policy plays.
    deterministic : bool
        The mean of the action distribution (default), or a sample drawn with the
        policy's ``rng`` (seeded per episode by the runners, so stochastic play repeats).

    Notes
    -----
    Actions are clipped to ``[-1, 1]`` per component, as RLlib's env runners clip the
    actions they send to the env during training; the env then scales a norm above 1
    back to 1. Ray and torch load at the first ``reset`` or :meth:`predict`.
    """

    team = "any"

    def __init__(
        self, path: str | Path, *, module: str | None = None, deterministic: bool = True
    ) -> None:
        self.path = Path(path).expanduser()
        self.module_id = module
        self.deterministic = bool(deterministic)
        try:  # fail fast on a bad path or module (no Ray import needed)
            self._dir: Path | None = module_dir(self.path, module)
        except ValueError:
            if module is not None:
                raise
            self._dir = None  # several modules: chosen by team at reset
        self.module: Any = None
        self._loaded_dir: Path | None = None
        self.observation_shape: tuple | None = None
        self.params: dict[str, Any] = {"path": str(path)}
        if module is not None:
            self.params["module"] = module
        if not self.deterministic:
            self.params["deterministic"] = False

    @classmethod
    def load(cls, path: str | Path, **kwargs: Any) -> RLlibPolicy:
        """``RLlibPolicy(path, **kwargs)``."""
        return cls(path, **kwargs)

    def _load(self, module: str | None) -> None:
        d = self._dir if self._dir is not None else module_dir(self.path, module)
        if self.module is None or self._loaded_dir != d:
            self.module = load_module(d)
            self._loaded_dir = d
            space = getattr(self.module, "observation_space", None)
            self.observation_shape = None if space is None else tuple(space.shape)

    def _reset(self, view: SimView) -> None:
        team = team_of(self.agent_id)
        self._load(self.module_id or team)
        trained = self._loaded_dir.name if self._loaded_dir is not None else None
        if trained in TEAMS and trained != team:
            warnings.warn(
                f"the module {trained!r} of {self.path} plays {self.agent_id} (the other team)",
                stacklevel=3,
            )
        space = getattr(self.env, "observation_space", None)
        if callable(space) and self.observation_shape is not None:
            self._check_shape(tuple(space(self.agent_id).shape), "the env's observation space")

    def _check_shape(self, shape: tuple, what: str) -> None:
        if self.observation_shape is not None and tuple(shape) != self.observation_shape:
            raise ValueError(
                f"{what} has shape {tuple(shape)} but the module at {self._loaded_dir} was "
                f"trained on observations of shape {self.observation_shape}; the env needs "
                "the same number of agents, n_rays and observe_field as in training"
            )

    def action_distribution_inputs(self, observations: np.ndarray) -> np.ndarray:
        """The module's ``action_dist_inputs`` for a batch ``(B, obs_dim)`` (inference pass)."""
        import torch
        from ray.rllib.core.columns import Columns

        obs = torch.as_tensor(np.asarray(observations, dtype=np.float32))
        with torch.no_grad():
            out = self.module.forward_inference({Columns.OBS: obs})
        return out[Columns.ACTION_DIST_INPUTS].numpy()

    def predict(
        self, observation: np.ndarray, rng: np.random.Generator | None = None
    ) -> np.ndarray:
        """The module's action for one observation (no env, no caching): float32 ``(2,)``."""
        if self.module is None:
            self._load(self.module_id)
        obs = np.asarray(observation, dtype=np.float32)
        self._check_shape(obs.shape, "the observation")
        if not np.all(np.isfinite(obs)):
            raise ValueError(f"the observation is not finite: {obs}")
        import torch

        logits = torch.as_tensor(self.action_distribution_inputs(obs[None]))
        dist = self.module.get_inference_action_dist_cls().from_logits(logits)
        if self.deterministic:
            action = dist.to_deterministic().sample().numpy()[0]
        else:
            inner = getattr(dist, "_dist", None)
            if not isinstance(inner, torch.distributions.Normal):
                raise NotImplementedError(
                    f"stochastic play supports Gaussian actions only, not {type(dist).__name__}"
                )
            rng = rng if rng is not None else np.random.default_rng()
            mean, std = inner.loc.numpy()[0], inner.scale.numpy()[0]
            action = mean + std * rng.standard_normal(mean.shape)
        return np.clip(np.asarray(action, dtype=np.float32).reshape(2), -1.0, 1.0)

    def _act(self, view: SimView, observation: np.ndarray | None) -> np.ndarray:
        if observation is None:
            raise ValueError("RLlibPolicy acts on the agent's observation; got None")
        return self.predict(observation, self.rng)

    def __repr__(self) -> str:
        mod = f", module={self.module_id!r}" if self.module_id else ""
        return f"RLlibPolicy(path={str(self.path)!r}{mod})"
