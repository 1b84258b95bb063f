"""Run one episode with a policy per agent and keep what happened, in metres and seconds."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Episode", "policy_rng", "run_episode"]


@dataclass(frozen=True)
class Episode:
    """What one episode did.

    Attributes
    ----------
    agent_ids : tuple of str
        Rows of ``positions`` (pursuers first).
    dt : float
    times : (T + 1,) array
        Seconds, from 0.
    positions : (T + 1, N, 2) array
        Metres; NaN after the step in which an agent left the episode.
    distances : (T + 1, n_pursuers, n_evaders) array
        Pursuer-evader distances, NaN after either has left.
    capture_times : dict
        Evader id -> seconds of its (first) capture, or None.
    capture_time : float or None
        When the last evader was caught (None unless all were).
    entered_clutter : bool
        Whether any recorded position lies outside free space, by the geometric
        ``Workspace.is_free`` (independent of the clipping code).
    no_path : bool
        Whether any agent started with no opponent reachable.
    seed : int or None
    config : dict
        The env configuration (the map as its name; with ``map_seeds``, ``map_seed`` is
        the layout this episode drew).
    """

    agent_ids: tuple[str, ...]
    dt: float
    times: np.ndarray
    positions: np.ndarray
    distances: np.ndarray
    capture_times: dict[str, float | None]
    capture_time: float | None
    entered_clutter: bool
    no_path: bool
    seed: int | None
    config: dict[str, Any]

    @property
    def n_pursuers(self) -> int:
        return sum(a.startswith("pursuer") for a in self.agent_ids)

    @property
    def min_distance(self) -> np.ndarray:
        """Per step, the smallest pursuer-evader distance ``(T + 1,)``."""
        d = self.distances.reshape(len(self.times), -1)
        out = np.full(len(self.times), np.nan)
        seen = np.isfinite(d).any(axis=1)
        out[seen] = np.nanmin(d[seen], axis=1)
        return out


def policy_rng(seed: int | None, index: int) -> np.random.Generator:
    """Generator of the ``index``-th policy of an episode seeded ``seed`` (independent streams)."""
    if seed is None:
        return np.random.default_rng()
    return np.random.default_rng(np.random.SeedSequence([int(seed), 1 + index]))


def _core(env: Any) -> Any:
    return env.unwrapped if hasattr(env, "unwrapped") else env


def run_episode(
    env: Any,
    policies: Mapping[str, Any],
    seed: int | None = None,
    *,
    options: dict | None = None,
    max_steps: int | None = None,
    on_step: Callable[[Any], None] | None = None,
) -> Episode:
    """Play one episode of a parallel env with one policy per agent.

    Parameters
    ----------
    env
        A ``pursuit_evasion_v0.parallel_env``.
    policies
        Agent id -> policy (anything with ``reset(env, agent_id, rng=...)`` and
        ``act(obs)``). Every agent needs one.
    seed
        Seeds the env's reset and, through independent streams, every policy.
    options
        Passed to ``env.reset`` (e.g. ``{"starts": {...}}``).
    max_steps
        Stop earlier than the env's truncation.
    on_step
        Called with the env after the reset and after every step (to draw frames, log).
    """
    core = _core(env)
    missing = [a for a in core.possible_agents if a not in policies]
    if missing:
        raise ValueError(f"no policy for agent(s) {missing}")
    obs, infos = env.reset(seed=seed, options=options)
    for k, aid in enumerate(core.possible_agents):
        policies[aid].reset(env, aid, rng=policy_rng(seed, k))
    ids = tuple(core.possible_agents)
    n_p = core.config.n_pursuers
    positions = [core.sim.positions.copy()]
    distances = [core.sim.distances().copy()]
    no_path = any(info["no_path"] for info in infos.values())
    if on_step is not None:
        on_step(env)
    steps = 0
    while env.agents and (max_steps is None or steps < max_steps):
        acting = set(env.agents)
        actions = {a: policies[a].act(obs[a]) for a in env.agents}
        obs, _, _, _, infos = env.step(actions)
        steps += 1
        live = np.array([a in acting for a in ids])  # an agent's last step is still recorded
        pos = core.sim.positions.copy()
        pos[~live] = np.nan
        positions.append(pos)
        d = core.sim.distances().copy()
        d[~live[:n_p], :] = np.nan
        d[:, ~live[n_p:]] = np.nan
        distances.append(d)
        if on_step is not None:
            on_step(env)
    positions_arr = np.array(positions)
    seen = np.isfinite(positions_arr).all(axis=-1)
    entered = bool((~core.workspace.is_free(positions_arr[seen])).any())
    ct = core.sim.capture_times
    capture_times = {ids[n_p + j]: (None if np.isnan(t) else float(t)) for j, t in enumerate(ct)}
    cfg = {k: (v if not hasattr(v, "occupancy") else v.name) for k, v in vars(core.config).items()}
    if getattr(core, "map_seed", None) is not None:  # the layout drawn from map_seeds
        cfg["map_seed"] = core.map_seed
    return Episode(
        agent_ids=ids,
        dt=core.config.dt,
        times=np.arange(len(positions)) * core.config.dt,
        positions=positions_arr,
        distances=np.array(distances),
        capture_times=capture_times,
        capture_time=float(np.max(ct)) if np.all(np.isfinite(ct)) else None,
        entered_clutter=entered,
        no_path=no_path,
        seed=seed,
        config=cfg,
    )
