"""The episodes of the paper's experiments: one :class:`Run` per episode, played in workers.

A :class:`Run` is plain values (policy names and parameters, the map's name, the speeds,
the seed), so it pickles to worker processes; :func:`play` builds the env and the two
policies from it there. Every episode is seeded on its own, so the results do not depend
on the number of processes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

import agents
from agents.pool import fresh_worker_pool
from pursuit_env import pursuit_evasion_v0
from pursuit_env.rollout import Episode, run_episode
from pursuit_env.workspace import Rectangle, Workspace

__all__ = ["CORRIDOR", "Run", "corridor_room", "corridor_starts", "kw", "play", "play_all"]

#: Scenario A's corridor as ``(x0, x1, y0, y1)``: 20 m long, 3 m wide, open at both ends.
CORRIDOR = (5.0, 25.0, 4.0, 7.0)


def kw(**params: Any) -> tuple:
    """Policy parameters as a sorted tuple of pairs (hashable, and pickles as plain data)."""
    return tuple(sorted(params.items()))


@dataclass(frozen=True)
class Run:
    """One episode to play; everything is a plain value, so it pickles to workers.

    Attributes
    ----------
    pursuer, target : str
        Policy names of :data:`agents.POLICIES` for ``pursuer_0`` and ``evader_0``.
    pursuer_kw, target_kw : tuple
        Their parameters (:func:`kw`).
    map : str
        A preset of :func:`pursuit_env.maps.make_map`, or ``"corridor_room"``
        (:func:`corridor_room`).
    evader_speed : float
        m/s; the pursuer runs at 1 m/s.
    max_cycles : int
        Steps of 0.1 s.
    terminate : bool
        ``terminate_on_capture``.
    seed : int
    starts : {"corridor", "random"}
        Scenario A's jittered fixed starts (:func:`corridor_starts`), or random starts at
        least 8 m apart.
    """

    pursuer: str
    pursuer_kw: tuple
    target: str
    target_kw: tuple
    map: str
    evader_speed: float
    max_cycles: int
    terminate: bool
    seed: int
    starts: str


def corridor_room() -> Workspace:
    """Scenario A's map, 30 x 20 m: a 3 m x 20 m corridor open at both ends, the target's
    side above its roof, so either exit leads to the target."""
    walls = (Rectangle(5.0, 3.0, 25.0, 4.0), Rectangle(5.0, 7.0, 25.0, 8.0))
    return Workspace(30.0, 20.0, 0.25, walls, name="corridor_room")


def corridor_starts(seed: int) -> dict[str, tuple[float, float]]:
    """Scenario A's starts: the pursuer in the corridor near (15, 5.5), the target above
    the roof near (16, 14), each jittered by ``seed``."""
    rng = np.random.default_rng([seed, 11])
    return {
        "pursuer_0": (15.0 + rng.uniform(-0.5, 0.5), 5.5 + rng.uniform(-0.3, 0.3)),
        "evader_0": (16.0 + rng.uniform(-0.5, 0.5), 14.0 + rng.uniform(-0.5, 0.5)),
    }


def play(run: Run) -> Episode:
    """Play ``run``'s episode."""
    env = pursuit_evasion_v0.parallel_env(
        map=corridor_room() if run.map == "corridor_room" else run.map,
        max_cycles=run.max_cycles,
        evader_speed=run.evader_speed,
        terminate_on_capture=run.terminate,
        min_start_distance=8.0 if run.starts == "random" else 0.0,
    )
    options = {"starts": corridor_starts(run.seed)} if run.starts == "corridor" else None
    policies = {
        "pursuer_0": agents.make_policy(run.pursuer, **dict(run.pursuer_kw)),
        "evader_0": agents.make_policy(run.target, **dict(run.target_kw)),
    }
    return run_episode(env, policies, seed=run.seed, options=options)


def play_all(runs: list[Run], processes: int) -> list[Episode]:
    """The episodes of ``runs``, in order (``processes`` > 1: in a fresh worker pool)."""
    if processes > 1:
        with fresh_worker_pool(processes) as ex:
            return list(ex.map(play, runs, chunksize=1))
    return [play(r) for r in runs]
