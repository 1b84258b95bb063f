"""The episodes of the paper's experiments: one :class:`Run` per episode, played in workers.

A :class:`Run` is plain values (policy names and parameters, the map's name, the speeds,
the seed), so it pickles to worker processes; :func:`play` builds the env and the two
policies from it there. Scenario A's map is :func:`ring_room` (the lever of the target on
the pursuer's saddle, :func:`saddle_lever`, is 1 there); the earlier
:func:`corridor_room` is kept for comparison (its lever is about 0.27). Every episode is seeded on its own, so the results do not depend
on the number of processes.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

import agents
from agents.pool import fresh_worker_pool
from pursuit_env import pursuit_evasion_v0
from pursuit_env.rollout import Episode, run_episode
from pursuit_env.workspace import Rectangle, Workspace

from .saturated import SATURATED

__all__ = [
    "CORRIDOR",
    "RING_CORRIDOR",
    "Run",
    "corridor_room",
    "corridor_starts",
    "kw",
    "play",
    "play_all",
    "ring_room",
    "ring_starts",
    "saddle_lever",
    "warm_up",
]

#: The old scenario A corridor as ``(x0, x1, y0, y1)``: 20 m long, 3 m wide, open at both
#: ends (:func:`corridor_room`).
CORRIDOR = (5.0, 25.0, 4.0, 7.0)
#: Scenario A's corridor of the pursuer in :func:`ring_room`, ``(x0, x1, y0, y1)``: the
#: bottom side of the ring, 16 m long and 4 m wide, open to the ring at both ends.
RING_CORRIDOR = (4.0, 20.0, 0.0, 4.0)


def kw(**params: Any) -> tuple:
    """Policy parameters as a sorted tuple of pairs (hashable, and pickles as plain data)."""
    return tuple(sorted(params.items()))


@dataclass(frozen=True)
class Run:
    """One episode to play; everything is a plain value, so it pickles to workers.

    Attributes
    ----------
    pursuer, target : str
        Policy names of :data:`agents.POLICIES` (or of
        :data:`agents.paper.saturated.SATURATED`) for ``pursuer_0`` and ``evader_0``.
    pursuer_kw, target_kw : tuple
        Their parameters (:func:`kw`).
    map : str
        A preset of :func:`pursuit_env.maps.make_map` (a seeded one as ``"name:seed"``,
        e.g. ``"cluttered:1"``), ``"ring_room"`` (:func:`ring_room`) or ``"corridor_room"``
        (:func:`corridor_room`).
    evader_speed : float
        m/s; the pursuer runs at 1 m/s.
    max_cycles : int
        Steps of 0.1 s.
    terminate : bool
        ``terminate_on_capture``.
    seed : int
    starts : {"ring", "corridor", "random"}
        Scenario A's jittered fixed starts (:func:`ring_starts`; :func:`corridor_starts`
        for the old map), or random starts at least 8 m apart.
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


def ring_room() -> Workspace:
    """Scenario A's map, 24 x 14 m: a block from (4, 4) to (20, 10) inside the room, so
    free space is a ring of 4 m wide corridors around it. The pursuer starts in the
    bottom corridor, the target in the top one: either way round leads to it, and the
    saddle of the pursuer's field sits opposite the target (lever 1, :func:`saddle_lever`).
    """
    return Workspace(24.0, 14.0, 0.25, (Rectangle(4.0, 4.0, 20.0, 10.0),), name="ring_room")


def ring_starts(seed: int) -> dict[str, tuple[float, float]]:
    """Scenario A's starts on :func:`ring_room`: the pursuer near (12, 2), the target near
    (13, 12), each jittered by ``seed`` (+-0.5 m in x, +-0.3 m in y)."""
    rng = np.random.default_rng([seed, 11])
    return {
        "pursuer_0": (12.0 + rng.uniform(-0.5, 0.5), 2.0 + rng.uniform(-0.3, 0.3)),
        "evader_0": (13.0 + rng.uniform(-0.5, 0.5), 12.0 + rng.uniform(-0.3, 0.3)),
    }


def saddle_lever(
    ws: Workspace,
    line_y: float,
    x_range: tuple[float, float],
    target_y: float,
    target_xs: tuple[float, float],
) -> tuple[float, list[float]]:
    """How far the saddle of the harmonic field moves per metre the target moves.

    The saddle is where ``dV/dx`` changes sign on the horizontal line ``y = line_y``
    between ``x_range`` (the pursuer's corridor); the target sits at ``(x, target_y)``
    for each ``x`` of ``target_xs``.

    Returns
    -------
    (float, list of float)
        ``|saddle shift| / |target shift|`` between the two target positions, and the two
        saddle positions (x, metres).
    """
    from pursuit_env.fields import HarmonicField

    xs = np.linspace(x_range[0], x_range[1], 2001)
    line = np.column_stack([xs, np.full_like(xs, line_y)])
    saddles = []
    for xt in target_xs:
        f = HarmonicField(ws, target_radius=0.5).reset(np.array([[xt, target_y]]))
        gx = f.gradient(line)[:, 0]
        flips = np.flatnonzero(np.diff(np.sign(gx)) != 0)
        if flips.size != 1:
            raise ValueError(f"expected one saddle on y = {line_y}, found {flips.size}")
        i = flips[0]  # interpolate the zero of dV/dx between the two samples
        saddles.append(float(xs[i] - gx[i] * (xs[i + 1] - xs[i]) / (gx[i + 1] - gx[i])))
    lever = abs(saddles[1] - saddles[0]) / abs(target_xs[1] - target_xs[0])
    return lever, saddles


def _workspace(name: str) -> Workspace | str:
    if name == "ring_room":
        return ring_room()
    if name == "corridor_room":
        return corridor_room()
    return name


def _policy(name: str, params: tuple) -> agents.Policy:
    cls = SATURATED.get(name)
    return cls(**dict(params)) if cls is not None else agents.make_policy(name, **dict(params))


def play(run: Run) -> Episode:
    """Play ``run``'s episode."""
    name, _, map_seed = run.map.partition(":")
    env = pursuit_evasion_v0.parallel_env(
        map=_workspace(name),
        map_options={"seed": int(map_seed)} if map_seed else {},
        max_cycles=run.max_cycles,
        evader_speed=run.evader_speed,
        terminate_on_capture=run.terminate,
        min_start_distance=8.0 if run.starts == "random" else 0.0,
    )
    starts = {"ring": ring_starts, "corridor": corridor_starts}.get(run.starts)
    options = {"starts": starts(run.seed)} if starts is not None else None
    policies = {
        "pursuer_0": _policy(run.pursuer, run.pursuer_kw),
        "evader_0": _policy(run.target, run.target_kw),
    }
    return run_episode(env, policies, seed=run.seed, options=options)


def warm_up(runs: list[Run], steps: int = 3) -> int:
    """Play ``steps`` steps of each distinct policy pairing of ``runs`` here, and discard them.

    Every compiled kernel those episodes reach is then in numba's on-disk cache before a
    pool starts, so the workers load it instead of compiling it side by side: two
    processes that compile different specialisations of one kernel at once can write the
    same cache entry, after which a load returns the wrong machine code (seen as
    ``NRT_adapt_ndarray_to_python: 'descr' is NULL``). Returns the pairings played.
    """
    seen = set()
    for r in runs:
        key = (r.pursuer, r.pursuer_kw, r.target, r.target_kw, r.map, r.starts, r.terminate)
        if key not in seen:
            seen.add(key)
            play(replace(r, max_cycles=min(r.max_cycles, steps)))
    return len(seen)


def play_all(runs: list[Run], processes: int) -> list[Episode]:
    """The episodes of ``runs``, in order (``processes`` > 1: in a fresh worker pool,
    after a :func:`warm_up` here)."""
    if processes > 1:
        warm_up(runs)
        with fresh_worker_pool(processes) as ex:
            return list(ex.map(play, runs, chunksize=1))
    return [play(r) for r in runs]
