"""Behaviour cloning: a scripted policy's actions, learned by an SB3 policy network before RL.

A warm start for PPO (or SAC): :func:`collect` plays a scripted policy of :mod:`agents`
(``WavePursuer`` for a pursuer learner, ``HarmonicEvader`` for an evader, any spec
``NAME:k=v,...``) in the learner's seat of a single-agent env, with the opponents of that
env, and records the learner's observations and the scripted actions; :func:`clone` fits
the policy network to them: a plain supervised loop (mean squared error between the
network's deterministic action, the Gaussian's mean for PPO, and the scripted action;
Adam, minibatches, a few epochs), then measures how well the clone agrees with the script
on held-out steps (the mean cosine between the two actions).

The ``imitation`` package would do this too, but pins gymnasium ~0.29 and
stable-baselines3 ~2.2.1, which do not install beside this package's.

``pursuit-env train --bc-from NAME --bc-steps N`` runs both before PPO starts, on the
training env's settings, and records the result in ``model.json`` under ``"bc"``.
Needs the ``train`` extra (torch).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Demonstrations", "check_teacher", "clone", "collect", "model_inputs", "warm_start"]


@dataclass
class Demonstrations:
    """What :func:`collect` recorded, one row per env step.

    Attributes
    ----------
    observations : ndarray, float32 ``(n, k)``
        The learner's observation before the step.
    actions : ndarray, float32 ``(n, 2)``
        The scripted policy's action for it.
    episode_start : ndarray, bool ``(n,)``
        The step is the first of its episode.
    episodes : int
        Episodes begun.
    """

    observations: np.ndarray
    actions: np.ndarray
    episode_start: np.ndarray
    episodes: int


def check_teacher(spec: str, learner: str) -> Any:
    """The scripted policy of ``spec``; ValueError unless it can play ``learner``."""
    import agents

    try:
        teacher = agents.from_spec(spec)
    except TypeError as e:  # a parameter the policy does not take
        raise ValueError(str(e)) from None
    teacher.check_team(learner, learner.startswith("pursuer"))
    if isinstance(teacher, agents.LearnedPolicy):
        raise ValueError("clone a scripted policy, not a LearnedPolicy")
    return teacher


def collect(
    env_id: str, gym_kwargs: dict[str, Any], teacher: str | Any, n_steps: int, seed: int
) -> Demonstrations:
    """Play ``teacher`` in the learner's seat for ``n_steps`` env steps.

    Parameters
    ----------
    env_id : str
        A registered single-agent id (``PursuitEnv/Evade-v0``, ...).
    gym_kwargs : dict
        Its keywords (env configuration, ``learner``, ``opponents``, ...), as in training.
    teacher : str or Policy
        A policy spec of :mod:`agents` (``"WavePursuer"``, ``"HarmonicEvader:k=v"``) or a
        policy; it must play the learner's team.
    n_steps : int
        Env steps to record (episodes are played on, reset as they end).
    seed : int
        The env's first reset (later resets continue its sequence, as a training env's);
        the teacher's ``rng`` of episode ``e`` is seeded ``(seed, e)``.
    """
    import gymnasium

    import agents
    import pursuit_env  # noqa: F401 - registers the ids

    if n_steps < 1:
        raise ValueError(f"n_steps must be >= 1, got {n_steps}")
    policy = agents.from_spec(teacher) if isinstance(teacher, str) else teacher
    env = gymnasium.make(env_id, **gym_kwargs)
    core = env.unwrapped
    obs_rows, act_rows, starts = [], [], []
    episode, start = 0, True
    try:
        obs, _ = env.reset(seed=seed)
        for _ in range(n_steps):
            if start:
                policy.reset(core.penv, core.learner, rng=np.random.default_rng([seed, episode]))
            action = policy.act(obs)
            obs_rows.append(np.asarray(obs, dtype=np.float32))
            act_rows.append(np.asarray(action, dtype=np.float32))
            starts.append(start)
            obs, _, terminated, truncated, _ = env.step(action)
            start = bool(terminated or truncated)
            if start:
                episode += 1
                obs, _ = env.reset()
    finally:
        env.close()
    return Demonstrations(
        np.stack(obs_rows), np.stack(act_rows), np.asarray(starts), episode + (not start)
    )


def model_inputs(
    demos: Demonstrations,
    normalize: Callable[[np.ndarray], np.ndarray] | None = None,
    frame_stack: int = 1,
) -> np.ndarray:
    """The observations as the network sees them in training: normalised, then stacked.

    Parameters
    ----------
    demos : Demonstrations
        The recorded steps.
    normalize : callable, optional
        ``VecNormalize.normalize_obs`` (or None: as they are).
    frame_stack : int
        Stack each observation after the previous ``frame_stack - 1`` of its episode,
        zeros before the episode's start (as ``VecFrameStack``).
    """
    x = demos.observations
    if normalize is not None:
        x = np.asarray(normalize(x), dtype=np.float32)
    if frame_stack == 1:
        return x
    n, k = x.shape
    out = np.zeros((n, k * frame_stack), dtype=np.float32)
    stack = np.zeros(k * frame_stack, dtype=np.float32)
    for t in range(n):
        if demos.episode_start[t]:
            stack[:] = 0.0
        stack = np.roll(stack, -k)
        stack[-k:] = x[t]
        out[t] = stack
    return out


def _mean_action(policy: Any, obs: Any) -> Any:
    """The network's deterministic action, differentiable: SAC's squashed mean, PPO's mean."""
    actor = getattr(policy, "actor", None)
    if actor is not None:  # SAC
        return actor(obs, deterministic=True)
    return policy.get_distribution(obs).distribution.mean


def _agreement(pred: np.ndarray, target: np.ndarray) -> float:
    """Mean cosine between the clipped predictions and the scripted actions (nonzero ones)."""
    pred = np.clip(pred, -1.0, 1.0)
    norms = np.linalg.norm(pred, axis=1) * np.linalg.norm(target, axis=1)
    keep = np.linalg.norm(target, axis=1) > 1e-6
    if not keep.any():
        return float("nan")
    cos = (pred * target).sum(axis=1)[keep] / np.maximum(norms[keep], 1e-12)
    return float(cos.mean())


def clone(
    policy: Any,
    inputs: np.ndarray,
    actions: np.ndarray,
    *,
    epochs: int = 10,
    batch_size: int = 256,
    learning_rate: float = 1e-3,
    holdout: float = 0.1,
    seed: int = 0,
) -> dict[str, Any]:
    """Fit ``policy`` (an SB3 policy network) to the scripted ``actions`` of ``inputs``.

    The last ``holdout`` of the steps (at least one) is held out; the rest is shuffled into
    minibatches each epoch.

    Parameters
    ----------
    policy : ActorCriticPolicy or SACPolicy
        ``model.policy``; trained in place (Adam, its own optimiser).
    inputs : ndarray ``(n, d)``
        The observations as the network sees them (:func:`model_inputs`).
    actions : ndarray ``(n, 2)``
        The scripted actions.
    epochs, batch_size, learning_rate : int, int, float
        The loop's settings.
    holdout : float
        The fraction of steps held out, in (0, 1).
    seed : int
        Seeds the shuffling.

    Returns
    -------
    dict
        ``epochs``, ``batch_size``, ``learning_rate``, ``train_steps``, ``heldout_steps``,
        ``final_loss`` (mean MSE of the last epoch), ``heldout_loss``,
        ``agreement_before`` and ``agreement`` (mean cosine on the held-out steps,
        before and after), ``wall_clock_s``.
    """
    import torch as th

    n = len(inputs)
    if n < 2 or len(actions) != n:
        raise ValueError(f"need >= 2 steps with one action each, got {n} and {len(actions)}")
    if not 0 < holdout < 1:
        raise ValueError(f"holdout must be in (0, 1), got {holdout}")
    t0 = time.perf_counter()
    n_test = max(1, round(holdout * n))
    device = policy.device
    x = th.as_tensor(inputs, dtype=th.float32, device=device)
    y = th.as_tensor(actions, dtype=th.float32, device=device)
    x_train, y_train, x_test, y_test = x[:-n_test], y[:-n_test], x[-n_test:], y[-n_test:]

    def heldout() -> tuple[float, float]:
        policy.set_training_mode(False)
        with th.no_grad():
            pred = _mean_action(policy, x_test)
            loss = float(th.mean((pred - y_test) ** 2))
        return loss, _agreement(pred.cpu().numpy(), y_test.cpu().numpy())

    _, before = heldout()
    opt = th.optim.Adam(policy.parameters(), lr=learning_rate)
    gen = th.Generator().manual_seed(seed)
    last = float("nan")
    policy.set_training_mode(True)
    for _ in range(epochs):
        order = th.randperm(len(x_train), generator=gen).to(device)
        total = 0.0
        for i in range(0, len(order), batch_size):
            idx = order[i : i + batch_size]
            loss = th.mean((_mean_action(policy, x_train[idx]) - y_train[idx]) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        last = total / len(order)
    test_loss, agreement = heldout()
    return {
        "epochs": epochs,
        "batch_size": batch_size,
        "learning_rate": learning_rate,
        "train_steps": n - n_test,
        "heldout_steps": n_test,
        "final_loss": last,
        "heldout_loss": test_loss,
        "agreement_before": before,
        "agreement": agreement,
        "wall_clock_s": round(time.perf_counter() - t0, 2),
    }


def warm_start(
    model: Any,
    env_id: str,
    gym_kwargs: dict[str, Any],
    teacher: str,
    n_steps: int,
    *,
    seed: int,
    frame_stack: int = 1,
    epochs: int = 10,
) -> dict[str, Any]:
    """Clone ``teacher`` into ``model.policy`` before RL: :func:`collect`, then :func:`clone`.

    A model under ``VecNormalize`` first updates its observation statistics with the
    demonstrations, and clones on them normalised as training will see them.

    Returns
    -------
    dict
        What ``model.json`` records under ``"bc"``: ``from`` (the spec), ``steps``,
        ``episodes``, ``seed``, ``frame_stack``, ``normalized`` and :func:`clone`'s entries.
    """
    demos = collect(env_id, gym_kwargs, teacher, n_steps, seed)
    vn = model.get_vec_normalize_env()
    normalize = None
    if vn is not None:
        vn.obs_rms.update(demos.observations)
        normalize = vn.normalize_obs
    inputs = model_inputs(demos, normalize, frame_stack)
    stats = clone(model.policy, inputs, demos.actions, epochs=epochs, seed=seed)
    return {
        "from": teacher,
        "steps": n_steps,
        "episodes": demos.episodes,
        "seed": seed,
        "frame_stack": frame_stack,
        "normalized": vn is not None,
        **stats,
    }
