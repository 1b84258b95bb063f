"""Observations and the global state: pure functions of the simulator's state.

One layout, one shape for both teams (so policies can share parameters). For agent ``i``
with ``N`` agents and ``K`` rays, ``obs`` is float32 of length ``SLOTS + SLOT_SIZE N + K``
(``6 + 5 N + K``); the names are this module's constants, which the kernel, the tests and
:class:`ObservationLayout` use:

=======================  =====  =====================================================
entries                  size   content (every entry within [-1, 1])
=======================  =====  =====================================================
``POSITION``             2      own position, ``2 x / W - 1``, ``2 y / H - 1``
``VELOCITY``             2      own velocity / ``v_ref`` (``v_ref`` = the largest top
                                speed)
``TEAM``                 1      +1 pursuer, -1 evader
``TIME_LEFT``            1      time remaining, ``1 - t / (max_cycles dt)``
``SLOTS + SLOT_SIZE j``  5      agent ``j`` (in ``possible_agents`` order): relative
                                position / map diagonal (``SLOT_POSITION``, 2),
                                relative velocity / (2 v_ref) (``SLOT_VELOCITY``, 2),
                                present flag (``SLOT_PRESENT``, 1): 1 when ``j`` is
                                seen now; all zero for ``j = i``, for agents no longer
                                active and for agents not seen (``visibility``,
                                ``sensing_radius``: :mod:`pursuit_env.sensing`)
``layout.rays``          K      range to clutter along ray ``k`` (angle ``2 pi k / K``
                                from +x), / ``ray_range``, in [0, 1]
``layout.field``         3      only with ``observe_field=True``: the unit direction of
                                steepest descent of the harmonic potential (eq. 36)
                                whose sinks are the agent's active opponents, i.e. the
                                first step of the shortest way round clutter to them
                                (``FIELD_DIRECTION``, 2), and 1 if an opponent is
                                reachable (``FIELD_REACHABLE``, 1)
``layout.memory``        3 N    only with ``observe_last_seen=True``, per agent ``j``
                                (``LAST_SEEN_SIZE`` entries each): where ``j`` was when
                                last seen, relative to the observer's position now, /
                                map diagonal (``LAST_SEEN_POSITION``, 2), and the time
                                since, / ``(max_cycles dt)`` (``LAST_SEEN_AGE``, 1; 0:
                                seen now); ``0, 0, 1`` for an agent never seen or no
                                longer active, zeros for ``j = i``
=======================  =====  =====================================================

``env.state()`` (:func:`state`) is the full global state whatever the visibility, for
centralised critics.

The compiled kernels (:func:`cast_rays`, :func:`observe`) take their arrays in bundles,
unpacked by position (:class:`RayFan`, :class:`Obstacles`, :class:`ObservationScales`,
and :class:`~pursuit_env.motion.AgentStates`): a NamedTuple or the plain tuple of its
fields, the form this module passes (numba types a plain tuple in C, a NamedTuple in
Python at 1-2 us a call).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numba
import numpy as np
from gymnasium import spaces

from .motion import NORM_GUARD, unit_vectors
from .sim import sink_radius

if TYPE_CHECKING:
    from .sim import PursuitSim

__all__ = [
    "FIELD_DIRECTION",
    "FIELD_REACHABLE",
    "FIELD_SIZE",
    "LAST_SEEN_AGE",
    "LAST_SEEN_POSITION",
    "LAST_SEEN_SIZE",
    "POSITION",
    "SLOTS",
    "SLOT_POSITION",
    "SLOT_PRESENT",
    "SLOT_SIZE",
    "SLOT_VELOCITY",
    "TEAM",
    "TIME_LEFT",
    "VELOCITY",
    "FieldFeatures",
    "ObservationLayout",
    "RayCaster",
    "batch_observations",
    "cast_rays",
    "observation_size",
    "observations",
    "observe",
    "state",
    "state_size",
]

# ---------------------------------------------------------------- the layout

#: Own position (2 entries), own velocity (2), team (1), time remaining (1).
POSITION, VELOCITY, TEAM, TIME_LEFT = 0, 2, 4, 5
#: Where the agents' slots start, and the entries of one slot.
SLOTS, SLOT_SIZE = 6, 5
#: Within a slot: relative position (2), relative velocity (2), present flag (1).
SLOT_POSITION, SLOT_VELOCITY, SLOT_PRESENT = 0, 2, 4
#: Entries of the field features, and within them: descent direction (2), reachable (1).
FIELD_SIZE = 3
FIELD_DIRECTION, FIELD_REACHABLE = 0, 2
#: Entries of the memory per agent (``observe_last_seen``), and within them: last seen
#: relative position (2), time since (1).
LAST_SEEN_SIZE = 3
LAST_SEEN_POSITION, LAST_SEEN_AGE = 0, 2


@dataclass(frozen=True)
class ObservationLayout:
    """Where the entries of an observation lie, for ``n_agents`` agents and ``n_rays`` rays
    (with ``field``: the field features after the rays; with ``last_seen``: the memory
    after those); see the module's table."""

    n_agents: int
    n_rays: int
    field: bool = False
    last_seen: bool = False

    def slot(self, j: int) -> slice:
        """The ``SLOT_SIZE`` entries of agent ``j``."""
        return slice(SLOTS + SLOT_SIZE * j, SLOTS + SLOT_SIZE * (j + 1))

    @property
    def rays(self) -> slice:
        """The ``n_rays`` ray ranges."""
        start = SLOTS + SLOT_SIZE * self.n_agents
        return slice(start, start + self.n_rays)

    @property
    def field_features(self) -> slice:
        """The ``FIELD_SIZE`` field features (empty without ``field``)."""
        start = self.rays.stop
        return slice(start, start + (FIELD_SIZE if self.field else 0))

    @property
    def memory(self) -> slice:
        """The ``LAST_SEEN_SIZE n_agents`` memory entries (empty without ``last_seen``)."""
        start = self.field_features.stop
        return slice(start, start + (LAST_SEEN_SIZE * self.n_agents if self.last_seen else 0))

    def memory_of(self, j: int) -> slice:
        """The ``LAST_SEEN_SIZE`` memory entries of agent ``j`` (needs ``last_seen``)."""
        start = self.memory.start + LAST_SEEN_SIZE * j
        return slice(start, start + LAST_SEEN_SIZE)

    @property
    def size(self) -> int:
        return observation_size(self.n_agents, self.n_rays, self.field, self.last_seen)


def observation_size(
    n_agents: int, n_rays: int, field: bool = False, last_seen: bool = False
) -> int:
    """Length of one observation (:attr:`ObservationLayout.size`, without making one: the
    env asks at every step)."""
    size = SLOTS + SLOT_SIZE * n_agents + n_rays + (FIELD_SIZE if field else 0)
    return size + (LAST_SEEN_SIZE * n_agents if last_seen else 0)


def box(size: int) -> spaces.Box:
    return spaces.Box(-1.0, 1.0, shape=(size,), dtype=np.float32)


# ---------------------------------------------------------------- kernels


class RayFan(NamedTuple):
    """The rays of a :class:`RayCaster`: sample offsets, their distances, the range."""

    #: ``(K, S, 2)`` offsets in metres of the samples along each ray.
    offsets: np.ndarray
    #: ``(S,)`` distance of each sample from the agent.
    dist: np.ndarray
    ray_range: float


class Obstacles(NamedTuple):
    """The map a ray or an observation reads: occupancy ``[iy, ix]``, cell size, extent."""

    occupancy: np.ndarray
    h: float
    width: float
    height: float


class ObservationScales(NamedTuple):
    """What scales an observation's entries (see the module's table)."""

    n_pursuers: int
    #: The largest top speed (m/s).
    v_ref: float
    dt: float
    #: ``max_cycles * dt`` (seconds).
    horizon: float


@numba.njit(cache=True, nogil=True)
def cast_rays(pos, fan, grid, out):
    """Range to clutter along the rays of ``fan`` from ``pos`` ``(B, N, 2)``, scaled to
    [0, 1], written to ``out`` ``(B, N, K)``.

    A ray reports the start of the segment before its first blocked sample (half a cell
    short of it), or ``ray_range`` when every sample is free.
    """
    offsets, dist, ray_range = fan
    occ, h, width, height = grid
    ny, nx = occ.shape
    for b in range(pos.shape[0]):
        for i in range(pos.shape[1]):
            for k in range(offsets.shape[0]):
                r = ray_range
                for s in range(offsets.shape[1]):
                    x = pos[b, i, 0] + offsets[k, s, 0]
                    y = pos[b, i, 1] + offsets[k, s, 1]
                    free = x >= 0.0 and x < width and y >= 0.0 and y < height
                    if free:
                        ix = min(max(math.floor(x / h), 0), nx - 1)
                        iy = min(max(math.floor(y / h), 0), ny - 1)
                        free = not occ[iy, ix]
                    if not free:
                        r = dist[s] - 0.5 * h
                        break
                out[b, i, k] = min(max(r / ray_range, 0.0), 1.0)


@numba.njit(cache=True, nogil=True)
def observe(state, visible, scales, fan, grid, out):
    """Observations ``(B, N, >= SLOTS + SLOT_SIZE N + K)`` of every agent of every copy.

    ``state`` is an :class:`~pursuit_env.motion.AgentStates`, ``visible`` ``(B, N, N)``
    who sees whom (:mod:`pursuit_env.sensing`; all True under full visibility), the rays
    those of ``fan`` over ``grid`` (:func:`cast_rays`); the entries follow the module's table, clipped to
    [-1, 1] in float64 and then stored in ``out`` (float64, or float32: rounding after the
    clip, as ``astype`` would, since -1 and 1 are exact in both). Entries past the rays
    are left 0.
    """
    pos, vel, active, _, _, step_count = state
    n_pursuers, v_ref, dt, horizon = scales
    _, _, width, height = grid
    offsets, _, _ = fan
    B, N, K = pos.shape[0], pos.shape[1], offsets.shape[0]
    rays = np.empty((B, N, K))
    cast_rays(pos, fan, grid, rays)
    diag = math.hypot(width, height)
    first_ray = SLOTS + SLOT_SIZE * N
    o = np.empty(out.shape[2])
    for b in range(B):
        time_left = max(0.0, 1.0 - (step_count[b] * dt) / horizon)
        for i in range(N):
            o[:] = 0.0
            o[POSITION] = 2 * pos[b, i, 0] / width - 1
            o[POSITION + 1] = 2 * pos[b, i, 1] / height - 1
            o[VELOCITY] = vel[b, i, 0] / v_ref
            o[VELOCITY + 1] = vel[b, i, 1] / v_ref
            o[TEAM] = 1.0 if i < n_pursuers else -1.0
            o[TIME_LEFT] = time_left
            for j in range(N):
                if j == i or not active[b, j] or not visible[b, i, j]:
                    continue
                slot = SLOTS + SLOT_SIZE * j
                o[slot + SLOT_POSITION] = (pos[b, j, 0] - pos[b, i, 0]) / diag
                o[slot + SLOT_POSITION + 1] = (pos[b, j, 1] - pos[b, i, 1]) / diag
                o[slot + SLOT_VELOCITY] = (vel[b, j, 0] - vel[b, i, 0]) / (2 * v_ref)
                o[slot + SLOT_VELOCITY + 1] = (vel[b, j, 1] - vel[b, i, 1]) / (2 * v_ref)
                o[slot + SLOT_PRESENT] = 1.0
            for k in range(K):
                o[first_ray + k] = rays[b, i, k]
            for q in range(first_ray + K):
                o[q] = min(max(o[q], -1.0), 1.0)
            for q in range(o.size):
                out[b, i, q] = o[q]


@numba.njit(cache=True, nogil=True)
def remembered(pos, active, last_seen, seen_step, step_count, scales, diag, first, out):
    """The memory entries (``observe_last_seen``) of every agent of every copy, written to
    ``out[b, i, first:first + LAST_SEEN_SIZE N]`` (see the module's table).

    ``last_seen`` ``(B, N, N, 2)`` and ``seen_step`` ``(B, N, N)`` are the sim's memory
    (:func:`pursuit_env.sensing.sense`), ``scales`` an :class:`ObservationScales`.
    """
    _, _, dt, horizon = scales
    B, N = pos.shape[0], pos.shape[1]
    for b in range(B):
        for i in range(N):
            for j in range(N):
                q = first + LAST_SEEN_SIZE * j
                x, y, age = 0.0, 0.0, 1.0
                if j == i:
                    age = 0.0
                elif active[b, j] and seen_step[b, i, j] >= 0:
                    x = (last_seen[b, i, j, 0] - pos[b, i, 0]) / diag
                    y = (last_seen[b, i, j, 1] - pos[b, i, 1]) / diag
                    age = (step_count[b] - seen_step[b, i, j]) * dt / horizon
                out[b, i, q + LAST_SEEN_POSITION] = min(max(x, -1.0), 1.0)
                out[b, i, q + LAST_SEEN_POSITION + 1] = min(max(y, -1.0), 1.0)
                out[b, i, q + LAST_SEEN_AGE] = min(max(age, 0.0), 1.0)


# ---------------------------------------------------------------- Python side


class RayCaster:
    """Range to clutter along ``K`` fixed rays, sampled every half cell up to ``ray_range``."""

    def __init__(self, sim: PursuitSim, n_rays: int, ray_range: float) -> None:
        self.ws = sim.workspace
        self.n_rays = n_rays
        self.ray_range = ray_range
        step = 0.5 * self.ws.cell_size
        # Beyond the map's diagonal every ray has met the outer wall: sampling stops there,
        # which changes no reading and bounds the cost whatever ray_range is.
        reach = min(ray_range, float(np.hypot(self.ws.width, self.ws.height)) + step)
        self.dist = np.arange(1, int(np.ceil(reach / step)) + 1) * step
        self.dist = np.minimum(self.dist, ray_range)
        ang = 2 * np.pi * np.arange(n_rays) / max(n_rays, 1)
        self.offsets = np.ascontiguousarray(
            self.dist[None, :, None] * np.stack([np.cos(ang), np.sin(ang)], -1)[:, None, :]
        )
        ws = self.ws
        # the kernels' bundles, as plain tuples
        self.fan = tuple(RayFan(self.offsets, self.dist, self.ray_range))
        self.grid = tuple(Obstacles(ws.occupancy, ws.cell_size, ws.width, ws.height))

    def __call__(self, positions: np.ndarray) -> np.ndarray:
        """``(n, K)`` ranges in [0, 1] for points ``(n, 2)``."""
        return self.cast(np.ascontiguousarray(positions, dtype=float)[None])[0]

    def cast(self, positions: np.ndarray) -> np.ndarray:
        """``(B, n, K)`` ranges for the points ``(B, n, 2)`` of a batch of envs."""
        out = np.empty(positions.shape[:2] + (self.n_rays,))
        cast_rays(positions, self.fan, self.grid, out)
        return out


class FieldFeatures:
    """Per agent: the descent direction of the harmonic field of its opponents, and reachability.

    One quasi-stationary :class:`~pursuit_env.fields.HarmonicField` per team (sinks: the
    other team's active agents), solved when the observation is built; the fields share
    the map's factorisation with every other harmonic field on it. In a sim of ``B``
    copies the same two fields are re-solved for each copy (``self(e)`` for one copy,
    :meth:`batch` for all of them in one compiled call per team): the field is
    quasi-stationary, so a solve depends only on that copy's positions, and copy ``e``
    gets the features a sim of that copy alone would, bit for bit.
    """

    def __init__(self, sim: PursuitSim) -> None:
        from .fields import HarmonicField

        radius = sink_radius(sim.config.capture_radius, sim.workspace.cell_size)
        self.sim = sim
        self.fields = [HarmonicField(sim.workspace, target_radius=radius) for _ in range(2)]

    def __call__(self, e: int = 0) -> np.ndarray:
        """``(N, FIELD_SIZE)``: unit descent direction and reachable flag of every agent
        of copy ``e`` (default 0, the single env's)."""
        sim = self.sim
        n_p = sim.n_pursuers
        positions, active = sim.batch_positions[e], sim.batch_active[e]
        out = np.zeros((len(sim.agent_ids), FIELD_SIZE))
        teams = ((slice(0, n_p), slice(n_p, None)), (slice(n_p, None), slice(0, n_p)))
        for field, (rows, opp) in zip(self.fields, teams, strict=True):
            targets = positions[opp][active[opp]]
            if len(targets) == 0:
                continue
            field.reset(targets)
            pos = positions[rows]
            direction = np.empty((len(pos), 2))
            unit_vectors(np.ascontiguousarray(-field.gradient(pos)), NORM_GUARD, direction)
            out[rows, FIELD_DIRECTION : FIELD_DIRECTION + 2] = direction
            out[rows, FIELD_REACHABLE] = field.reachable(pos)
        return out

    def batch(self) -> np.ndarray:
        """``(B, N, FIELD_SIZE)``: :meth:`__call__` of every copy, bit for bit, with each
        team's field solved and sampled for all copies in one compiled call
        (:func:`pursuit_env.batch.harmonic_copies`)."""
        from . import regions
        from .batch import harmonic_copies

        sim = self.sim
        n_p, B = sim.n_pursuers, sim.batch
        out = np.zeros((B, len(sim.agent_ids), FIELD_SIZE))
        space = regions.free_space(sim.workspace)
        teams = ((slice(0, n_p), slice(n_p, None)), (slice(n_p, None), slice(0, n_p)))
        for field, (rows, opp) in zip(self.fields, teams, strict=True):
            on = sim.batch_active[:, opp]
            counts = on.sum(axis=1)
            ks = np.flatnonzero(counts > 0)  # copies where the team has someone to read
            if ks.size == 0:
                continue
            centres = sim.batch_positions[ks][:, opp][on[ks]]
            pos = sim.batch_positions[ks][:, rows]
            m = pos.shape[1]
            points = pos.reshape(-1, 2)
            _, gradient = harmonic_copies(
                field, centres, counts[ks], points, np.full(ks.size, m, dtype=np.int64)
            )
            direction = np.empty((points.shape[0], 2))
            unit_vectors(np.ascontiguousarray(-gradient), NORM_GUARD, direction)
            out[ks, rows, FIELD_DIRECTION : FIELD_DIRECTION + 2] = direction.reshape(-1, m, 2)
            ok = np.empty(m, dtype=bool)
            start = np.zeros((0, 2))
            first = 0
            for k, e in enumerate(ks):
                targets = centres[first : first + counts[e]]
                first += counts[e]
                regions.reachable(np.ascontiguousarray(pos[k]), targets, start, space, ok)
                out[e, rows, FIELD_REACHABLE] = ok
        return out


def observations(
    sim: PursuitSim,
    rays: RayCaster,
    v_ref: float,
    horizon: float,
    field: FieldFeatures | None = None,
) -> np.ndarray:
    """Observations of every agent, ``(N, size)`` float32 (rows of inactive agents too)."""
    return batch_observations(sim, rays, v_ref, horizon, dtype=np.float32, field=field)[0]


def batch_observations(
    sim: PursuitSim,
    rays: RayCaster,
    v_ref: float,
    horizon: float,
    extra: int = 0,
    dtype: type = np.float64,
    field: FieldFeatures | None = None,
) -> np.ndarray:
    """Observations of every agent of every copy of a batched sim.

    With ``observe_last_seen`` in the sim's config the memory entries follow (the
    sim's sightings, :func:`remembered`). Who is seen is the sim's
    :attr:`~pursuit_env.sim.PursuitSim.batch_visible`.

    Parameters
    ----------
    sim : PursuitSim
        ``B`` copies.
    rays : RayCaster
    v_ref, horizon : float
        The largest top speed and ``max_cycles * dt`` (see the module's table).
    extra : int
        Trailing entries left 0.
    dtype : type
        float64, or float32 (the float64 values rounded, as ``astype`` does).
    field : FieldFeatures, optional
        With it, the ``FIELD_SIZE`` field features after the rays, of every copy
        (``field(e)``, clipped to [-1, 1]; ``observe_field=True``).

    Returns
    -------
    (B, N, size + extra) array
        In [-1, 1]; ``size`` is :func:`observation_size` (with the field, if given, and
        the memory, if configured).
    """
    n = len(sim.agent_ids)
    memory = sim.config.observe_last_seen
    layout = ObservationLayout(n, rays.n_rays, field is not None, memory)
    out = np.empty((sim.batch, n, layout.size + extra), dtype=dtype)
    state = (
        sim.batch_positions, sim.batch_velocities, sim.batch_active, sim.batch_captured,
        sim.batch_capture_times, sim.batch_step_count,
    )  # an AgentStates, plain  # fmt: skip
    scales = (sim.n_pursuers, v_ref, sim.config.dt, horizon)  # ObservationScales, plain
    observe(state, sim.batch_visible, scales, rays.fan, rays.grid, out)
    if field is not None:
        features = layout.field_features
        if sim.batch == 1:  # the single env
            out[0, :, features] = np.clip(field(0), -1.0, 1.0)
        else:  # the same numbers, every copy's fields in one compiled call per team
            out[:, :, features] = np.clip(field.batch(), -1.0, 1.0)
    if memory:
        ws = sim.workspace
        remembered(
            sim.batch_positions, sim.batch_active, sim.batch_last_seen, sim.batch_seen_step,
            sim.batch_step_count, scales, math.hypot(ws.width, ws.height), layout.memory.start,
            out,
        )  # fmt: skip
    return out


def state_size(n_agents: int) -> int:
    return 1 + 5 * n_agents


def state(sim: PursuitSim, v_ref: float, horizon: float) -> np.ndarray:
    """Global state: per agent scaled position (2), velocity (2), active flag (1); time left."""
    ws = sim.workspace
    pos = np.column_stack(
        [2 * sim.positions[:, 0] / ws.width - 1, 2 * sim.positions[:, 1] / ws.height - 1]
    )
    per = np.column_stack([pos, sim.velocities / v_ref, sim.active.astype(float)])
    out = np.concatenate([per.ravel(), [max(0.0, 1.0 - sim.time / horizon)]])
    return np.clip(out, -1.0, 1.0).astype(np.float32)
