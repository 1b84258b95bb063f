"""What training with RLlib needs besides RLlib: the PPO config, the progress, the records.

``pursuit-env train-rllib`` is the method (its arguments, the teams, the training loop);
this module holds the parts it is built from: :func:`team_setup` (which team RLlib plays,
which it trains, which a scripted policy plays), :func:`env_config`, :func:`build_config` (PPO on the new API
stack, one RLModule per team), :func:`summarise` and :func:`progress_line` (what an
iteration's result says), :func:`init_modules` (team modules from a checkpoint) and
:func:`write_config` (the run's ``config.json``, standard JSON). Ray is imported only
inside the functions that need it, so this module imports without the ``ray`` extra.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from pursuit_env.jsonio import write_json

from . import from_spec
from .rllib import TEAMS, module_dir, policy_mapping_fn

__all__ = [
    "CONFIG_REASONS",
    "RLLIB",
    "env_config",
    "team_setup",
    "build_config",
    "init_modules",
    "progress_line",
    "summarise",
    "write_config",
]


#: What ``--pursuer``/``--evader`` say for a team played by an RLModule.
RLLIB = "rllib"


def team_setup(
    pursuer: str, evader: str, train: list[str] | None = None
) -> tuple[list[str], list[str], dict[str, str]]:
    """Which teams RLlib plays and trains, and the policy specs of the scripted ones.

    Parameters
    ----------
    pursuer, evader : str
        :data:`RLLIB` (an RLModule plays the team) or a scripted policy spec of
        :func:`agents.from_spec`.
    train : list of str, optional
        The RLlib teams PPO updates (default: every RLlib team).

    Returns
    -------
    (list of str, list of str, dict)
        ``(rllib teams, teams to train, scripted team -> spec)``.

    Raises
    ------
    ValueError
        A bad spec, a spec of the other team's policy, no RLlib team, or a scripted team
        to train; the message names the option (``--pursuer``, ``--evader``, ``--train``).
    """
    scripted: dict[str, str] = {}
    learned: list[str] = []
    for side, spec in zip(TEAMS, (pursuer, evader), strict=True):
        if spec == RLLIB:
            learned.append(side)
        else:
            policy = from_spec(spec)  # fail fast on a bad spec
            if policy.team not in (side, "any"):
                raise ValueError(
                    f"--{side} {spec}: {type(policy).__name__} plays the {policy.team}s"
                )
            scripted[side] = spec
    if not learned:
        raise ValueError("both teams are scripted: give --pursuer or --evader 'rllib'")
    to_train = list(train) if train is not None else list(learned)
    wrong = [t for t in to_train if t not in learned]
    if wrong:
        raise ValueError(f"--train {wrong}: scripted, not RLlib teams (RLlib plays {learned})")
    return learned, to_train, scripted


def env_config(
    map: str, max_cycles: int, env_kwargs: str, scripted: dict[str, str]
) -> dict[str, Any]:
    """RLlib's ``env_config`` for :func:`agents.rllib.make_rllib_env`.

    Parameters
    ----------
    map : str
        The map preset.
    max_cycles : int
        Steps before truncation.
    env_kwargs : str
        A JSON object of further env configuration keys.
    scripted : dict
        Scripted team -> policy spec (:func:`team_setup`).

    Raises
    ------
    ValueError
        ``env_kwargs`` is not JSON (:class:`json.JSONDecodeError`) or not an object.
    """
    extra = json.loads(env_kwargs)
    if not isinstance(extra, dict):
        raise ValueError(f"--env-kwargs must be a JSON object, got {env_kwargs!r}")
    env = {"map": map, "max_cycles": max_cycles, **extra}
    return {"env": env, "scripted": dict(scripted)}


def build_config(
    env_name: str,
    env_config: dict[str, Any],
    learned: list[str],
    train: list[str],
    *,
    num_env_runners: int,
    train_batch_size: int,
    minibatch_size: int,
    num_epochs: int,
    lr: float,
    gamma: float,
    hidden: list[int],
    seed: int,
) -> Any:
    """The ``PPOConfig``: new API stack, one RLModule per RLlib team.

    Parameters
    ----------
    env_name : str
        The name the env is registered under with Ray Tune (its creator:
        :func:`agents.rllib.make_rllib_env`).
    env_config : dict
        Its ``env_config``: ``{"env": env keywords, "scripted": team -> policy spec}``.
    learned, train : list of str
        The teams RLlib plays (one RLModule each) and those PPO updates.
    num_env_runners : int
        Remote sampling actors (0: sample in the learner's process).
    train_batch_size, minibatch_size, num_epochs, lr, gamma
        PPO's (``train_batch_size_per_learner`` is ``train_batch_size``).
    hidden : list of int
        The MLP's hidden layers.
    seed : int
        RLlib's ``debugging(seed=...)``.
    """
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    return (
        PPOConfig()
        .environment(env_name, env_config=env_config)
        .env_runners(num_env_runners=num_env_runners)
        .learners(num_learners=0)
        .training(
            train_batch_size_per_learner=train_batch_size,
            minibatch_size=minibatch_size,
            num_epochs=num_epochs,
            lr=lr,
            gamma=gamma,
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
            model_config=DefaultModelConfig(fcnet_hiddens=list(hidden)),
        )
        .debugging(seed=seed)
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
