"""The JSON beside a trained model (``model.zip`` -> ``model.json``): its format, writer and reader.

``pursuit-env train`` writes one beside the final model, every checkpoint and the
best model of the evaluations (:class:`RunRecord`, over :func:`write_config`; the model
itself and its ``VecNormalize`` statistics by :func:`save_model`);
:class:`agents.LearnedPolicy` reads it (:func:`read_config`) for the algorithm, the team
it was trained as, the observation layout it must be played in
(:func:`recorded_layout`) and what it needs to act as in training (normalisation
statistics, frame stack). It is one JSON object,
standard JSON (:func:`pursuit_env.jsonio.write_json`: a non-finite number is ``null``
with a ``"<key>_reason"`` beside it):

=====================  ===============================================================
``algo``               ``"ppo"``, ``"sac"`` or ``"recurrent_ppo"`` (sb3-contrib)
``env_id``             the Gymnasium id trained on, e.g. ``"PursuitEnv/Evade-v0"``
``learner``            the agent id trained as, e.g. ``"evader_0"``
``opponents``          agent id -> the opponent policy's repr
``gym_kwargs``         the keywords given to ``gymnasium.make``
``env_config``         the env's resolved configuration (the map by its name); its
                       :data:`LAYOUT_KEYS` fix what each observation entry means
``observation_shape``  the learner's observation shape, e.g. ``[24]`` (one frame)
``frame_stack``        observations stacked per model input (``VecFrameStack``; 1: none)
``vecnormalize``       the file of the ``VecNormalize`` statistics beside the model
                       (:func:`normalization_path`), or null: not normalised
``bc``                 the behaviour-cloning warm start (:func:`agents.bc.warm_start`:
                       ``from``, ``steps``, ``epochs``, ``final_loss``, ``agreement``,
                       ...), or null
``args``               the training script's arguments
``command``            the command line that trained it
``saved``              ``as`` (``"final"``, ``"checkpoint"`` or ``"best_model"``),
                       ``timesteps``, and ``mean_reward`` for a best model
``training``           ``timesteps``, ``wall_clock_s``, ``steps_per_s``, ``episodes``,
                       ``captures`` (null with ``captures_reason`` where not countable)
                       and ``captures_are``; for the final model also ``stopped_by``,
                       ``interrupted``, ``script_wall_clock_s``,
                       ``learner_process_cpu_s``, ``load_average_1min_start_end``
``versions``           python, stable_baselines3, torch, gymnasium, numpy, pursuit_env
=====================  ===============================================================

What the reader needs is ``algo``, ``learner``, ``env_config``, ``observation_shape``,
``frame_stack`` and ``vecnormalize``; a model without the JSON (or with keys missing) is
still played, checked by shape alone (and as unstacked, unnormalised). This module also
holds what the JSON's writer uses: :func:`capture_rule` (what ``captures`` counts) and
:func:`describe_env` (what a run records about its env).
"""

from __future__ import annotations

import json
import platform
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pursuit_env.jsonio import write_json
from pursuit_env.observations import observation_size

__all__ = [
    "LAYOUT_DEFAULTS",
    "LAYOUT_KEYS",
    "REASONS",
    "config_path",
    "describe_env",
    "RunRecord",
    "capture_rule",
    "json_type_name",
    "normalization_path",
    "read_config",
    "recorded_layout",
    "save_model",
    "versions",
    "write_config",
]

#: The env settings that fix what each observation entry means (see
#: :mod:`pursuit_env.observations`): the team sizes (which rows are agents, and of which
#: team), ``n_rays`` and ``observe_field`` (which entries are rays, which field features),
#: ``ray_range`` (the metres a ray entry of 1 stands for) and ``max_cycles`` (the time
#: remaining entry is ``1 - step / max_cycles``). Not in the list, on purpose: the map and
#: the speeds, which scale positions (by the map's size) and velocities (by the largest
#: top speed) but are what evaluation varies (other maps, speed-ratio sweeps), and ``dt``,
#: which cancels out of the time entry. ``visibility``, ``sensing_radius`` and
#: ``observe_last_seen`` (issue 20) decide which slots are zeros and whether the memory
#: entries are there; a JSON written before they existed was trained with their defaults
#: (:data:`LAYOUT_DEFAULTS`), which :func:`recorded_layout` reads it as.
LAYOUT_KEYS = (
    "n_pursuers",
    "n_evaders",
    "n_rays",
    "ray_range",
    "observe_field",
    "max_cycles",
    "visibility",
    "sensing_radius",
    "observe_last_seen",
)
#: The layout keys a model's JSON may lack because they did not exist when it was
#: written, and the value every such model was trained with (the env's default).
LAYOUT_DEFAULTS = {"visibility": "full", "sensing_radius": None, "observe_last_seen": False}

#: Why a non-finite value became null, by key (the training script's arguments, the
#: behaviour cloning's agreement).
_NO_DIRECTION = "every held-out scripted action is zero: a cosine needs a direction"
REASONS = {
    "time_budget_s": "no time budget (inf)",
    "agreement": _NO_DIRECTION,
    "agreement_before": _NO_DIRECTION,
}


def config_path(model_path: str | Path) -> Path:
    """The JSON beside a model: ``x.zip`` -> ``x.json``."""
    return Path(model_path).with_suffix(".json")


def normalization_path(model_path: str | Path) -> Path:
    """Where a model's ``VecNormalize`` statistics go: ``model.zip`` -> ``vecnormalize.pkl``,
    any other ``x.zip`` (a checkpoint, ``best_model.zip``) -> ``x_vecnormalize.pkl``."""
    p = Path(model_path)
    name = "vecnormalize.pkl" if p.stem == "model" else f"{p.stem}_vecnormalize.pkl"
    return p.with_name(name)


def json_type_name(x: Any) -> str:
    """How JSON calls ``x``'s type, for messages: ``"a list"``, ``"null"``, ..."""
    if x is None:
        return "null"
    if isinstance(x, bool):
        return "a boolean"
    if isinstance(x, int | float):
        return "a number"
    return {str: "a string", list: "a list", dict: "an object"}.get(type(x), type(x).__name__)


def versions() -> dict[str, str]:
    """The versions of what a training run used (imports stable-baselines3 and torch)."""
    import gymnasium
    import stable_baselines3
    import torch

    import pursuit_env

    return {
        "python": platform.python_version(),
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "numpy": np.__version__,
        "pursuit_env": pursuit_env.__version__,
    }


def write_config(
    model_path: str | Path,
    settings: Mapping[str, Any],
    saved: Mapping[str, Any],
    training: Mapping[str, Any],
    *,
    reasons: Mapping[str, str] = REASONS,
) -> Path:
    """Write the JSON beside ``model_path``; return its path.

    Parameters
    ----------
    model_path : str or Path
        The saved model (``x.zip``; the JSON is ``x.json``).
    settings : mapping
        The run's constant part: ``algo`` to ``command`` in the module docstring's table.
    saved, training : mapping
        The entries ``saved`` and ``training``.
    reasons : mapping
        Why a non-finite value is null, by key (default :data:`REASONS`).
    """
    config = {**settings, "saved": dict(saved), "training": dict(training), "versions": versions()}
    return write_json(config_path(model_path), config, reasons=reasons)


def read_config(model_path: str | Path) -> dict:
    """The model's saved training config, or ``{}`` when there is none.

    Parameters
    ----------
    model_path : str or Path
        The model's ``.zip``; the config is the ``.json`` beside it.

    Returns
    -------
    dict
        The parsed JSON object.

    Raises
    ------
    ValueError
        If the file is not JSON, does not hold a JSON object, or its ``env_config`` is
        not an object; the message names the file.
    """
    cp = config_path(model_path)
    if not cp.is_file():
        return {}
    try:
        cfg = json.loads(cp.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"the model config {cp} is not valid JSON: {e}") from None
    if not isinstance(cfg, dict):
        raise ValueError(
            f"the model config {cp} must hold a JSON object (the training's settings, as "
            f"pursuit-env train writes them), got {json_type_name(cfg)}"
        )
    env_config = cfg.get("env_config")
    if env_config is not None and not isinstance(env_config, dict):
        raise ValueError(
            f"the model config {cp}: 'env_config' must be a JSON object (the env's "
            f"settings), got {json_type_name(env_config)}"
        )
    return cfg


def recorded_layout(config: Mapping[str, Any]) -> dict[str, Any]:
    """The :data:`LAYOUT_KEYS` a model's config records.

    ``observe_field``, when missing (JSON written before the setting existed), is inferred
    from ``observation_shape``: with the team sizes and ``n_rays`` known, the shape leaves
    0 (off) or 3 (on) entries for it. The partial-observability keys, when missing from
    a JSON that has an ``env_config``, are their defaults (:data:`LAYOUT_DEFAULTS`): such
    a model was trained before they existed, with full visibility and no memory, so an
    env with other settings is refused rather than left unchecked.
    """
    env_config = config.get("env_config") or {}
    layout = {k: env_config[k] for k in LAYOUT_KEYS if k in env_config}
    if env_config:
        for k, default in LAYOUT_DEFAULTS.items():
            layout.setdefault(k, default)
    shape = config.get("observation_shape")
    if "observe_field" not in layout and isinstance(shape, list) and len(shape) == 1:
        try:
            n = int(layout["n_pursuers"]) + int(layout["n_evaders"])
            base = observation_size(n, int(layout["n_rays"]))
        except (KeyError, TypeError, ValueError):
            return layout
        if shape[0] in (base, base + 3):
            layout["observe_field"] = shape[0] == base + 3
    return layout


def _vec_normalize(model: Any) -> Any:
    get = getattr(model, "get_vec_normalize_env", None)
    return get() if get is not None else None


def save_model(model: Any, path: Path) -> Path:
    """``model.save(path)`` through a temporary sibling renamed into place (never half a zip).

    A model trained under ``VecNormalize`` also gets the statistics of that moment beside
    it (:func:`agents.model_config.normalization_path`: ``model.zip`` ->
    ``vecnormalize.pkl``), written the same way.
    """
    vn = _vec_normalize(model)
    pairs = [(path, model.save)]
    if vn is not None:
        pairs.append((normalization_path(path), vn.save))
    for target, save in pairs:
        tmp = target.with_name(f".{target.stem}.tmp{target.suffix}")
        try:
            save(tmp)
            tmp.replace(target)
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
    stats : agents.training.TimeBudget
        The callback that counts steps' episodes and captures (its ``elapsed()``,
        ``episodes`` and ``captures``).
    captures_are : str or None
        What a capture is for this learner (:func:`capture_rule`); None: not counted.
    """

    settings: dict[str, Any]
    stats: Any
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
        vn = _vec_normalize(model)
        settings = {
            **self.settings,
            "vecnormalize": None if vn is None else normalization_path(model_path).name,
        }
        return write_config(model_path, settings, saved_as, {**self.training(model), **training})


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


def describe_env(env: Any) -> dict[str, Any]:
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
