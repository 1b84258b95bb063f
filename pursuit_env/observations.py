"""Observations and the global state: pure functions of the simulator's state.

One layout, one shape for both teams (so policies can share parameters). For agent ``i``
with ``N`` agents and ``K`` rays, ``obs`` is float32 of length ``6 + 5 N + K``:

=============  =====  ==================================================================
slice          size   content (every entry within [-1, 1])
=============  =====  ==================================================================
0:2            2      own position, ``2 x / W - 1``, ``2 y / H - 1``
2:4            2      own velocity / ``v_ref`` (``v_ref`` = the largest top speed)
4              1      team: +1 pursuer, -1 evader
5              1      time remaining, ``1 - t / (max_cycles dt)``
6 + 5 j ...    5      agent ``j`` (in ``possible_agents`` order): relative position / map
                      diagonal (2), relative velocity / (2 v_ref) (2), present flag (1);
                      all zero for ``j = i`` and for agents no longer active
6 + 5 N ...    K      range to clutter along ray ``k`` (angle ``2 pi k / K`` from +x),
                      / ``ray_range``, in [0, 1]
6 + 5 N + K    3      only with ``observe_field=True``: the unit direction of steepest
                      descent of the harmonic potential (eq. 36) whose sinks are the
                      agent's active opponents, i.e. the first step of the shortest way
                      round clutter to them (2), and 1 if an opponent is reachable (1)
=============  =====  ==================================================================
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from .kernels import cast_rays, observe
from .sim import PursuitSim

__all__ = [
    "FieldFeatures",
    "RayCaster",
    "batch_observations",
    "observation_size",
    "observations",
    "state",
    "state_size",
]


def observation_size(n_agents: int, n_rays: int, field: bool = False) -> int:
    return 6 + 5 * n_agents + n_rays + (3 if field else 0)


def state_size(n_agents: int) -> int:
    return 1 + 5 * n_agents


def box(size: int) -> spaces.Box:
    return spaces.Box(-1.0, 1.0, shape=(size,), dtype=np.float32)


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

    def __call__(self, positions: np.ndarray) -> np.ndarray:
        """``(n, K)`` ranges in [0, 1] for points ``(n, 2)``."""
        return self.cast(np.ascontiguousarray(positions, dtype=float)[None])[0]

    def cast(self, positions: np.ndarray) -> np.ndarray:
        """``(B, n, K)`` ranges for the points ``(B, n, 2)`` of a batch of envs."""
        out = np.empty(positions.shape[:2] + (self.n_rays,))
        ws = self.ws
        cast_rays(
            positions, self.offsets, self.dist, self.ray_range, ws.occupancy, ws.cell_size,
            ws.width, ws.height, out,
        )  # fmt: skip
        return out


class FieldFeatures:
    """Per agent: the descent direction of the harmonic field of its opponents, and reachability.

    One quasi-stationary :class:`~pursuit_env.fields.HarmonicField` per team (sinks: the
    other team's active agents), solved when the observation is built; the fields share
    the map's factorisation with every other harmonic field on it.
    """

    def __init__(self, sim: PursuitSim) -> None:
        from .fields import HarmonicField

        radius = max(sim.config.capture_radius, 0.5 * sim.workspace.cell_size)
        self.sim = sim
        self.fields = [HarmonicField(sim.workspace, target_radius=radius) for _ in range(2)]

    def __call__(self) -> np.ndarray:
        """``(N, 3)``: unit descent direction (2) and reachable flag (1) of every agent."""
        sim = self.sim
        n_p = sim.n_pursuers
        out = np.zeros((len(sim.agent_ids), 3))
        teams = ((slice(0, n_p), slice(n_p, None)), (slice(n_p, None), slice(0, n_p)))
        for field, (rows, opp) in zip(self.fields, teams, strict=True):
            targets = sim.positions[opp][sim.active[opp]]
            if len(targets) == 0:
                continue
            field.reset(targets)
            pos = sim.positions[rows]
            g = -field.gradient(pos)
            norm = np.hypot(g[:, 0], g[:, 1])[:, None]
            out[rows, :2] = np.divide(g, norm, out=np.zeros_like(g), where=norm > 0)
            out[rows, 2] = field.reachable(pos)
        return out


def observations(
    sim: PursuitSim,
    rays: RayCaster,
    v_ref: float,
    horizon: float,
    field: FieldFeatures | None = None,
) -> np.ndarray:
    """Observations of every agent, ``(N, 6 + 5 N + K [+ 3])`` float32 (rows of inactive agents too)."""
    n = len(sim.agent_ids)
    extra = 3 if field is not None else 0
    out = batch_observations(sim, rays, v_ref, horizon, extra=extra, dtype=np.float32)[0]
    if field is not None:
        out[:, 6 + 5 * n + rays.n_rays :] = np.clip(field(), -1.0, 1.0)
    return out


def batch_observations(
    sim: PursuitSim,
    rays: RayCaster,
    v_ref: float,
    horizon: float,
    extra: int = 0,
    dtype: type = np.float64,
) -> np.ndarray:
    """Observations of every agent of every copy of a batched sim, ``(B, N, 6 + 5 N + K +
    extra)`` in [-1, 1] (the ``extra`` trailing entries left 0): float64, or float32 with
    ``dtype=np.float32`` (the float64 values rounded, as ``astype`` does)."""
    n = len(sim.agent_ids)
    out = np.empty((sim.batch, n, observation_size(n, rays.n_rays) + extra), dtype=dtype)
    ws = sim.workspace
    observe(
        sim.batch_positions, sim.batch_velocities, sim.batch_active, sim.batch_step_count,
        sim.config.dt, horizon, sim.n_pursuers, ws.width, ws.height, v_ref, rays.offsets,
        rays.dist, rays.ray_range, ws.occupancy, ws.cell_size, out,
    )  # fmt: skip
    return out


def state(sim: PursuitSim, v_ref: float, horizon: float) -> np.ndarray:
    """Global state: per agent scaled position (2), velocity (2), active flag (1); time left."""
    ws = sim.workspace
    pos = np.column_stack(
        [2 * sim.positions[:, 0] / ws.width - 1, 2 * sim.positions[:, 1] / ws.height - 1]
    )
    per = np.column_stack([pos, sim.velocities / v_ref, sim.active.astype(float)])
    out = np.concatenate([per.ravel(), [max(0.0, 1.0 - sim.time / horizon)]])
    return np.clip(out, -1.0, 1.0).astype(np.float32)
