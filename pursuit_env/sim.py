"""The pursuit simulator: state, kinematics, capture. Pure numpy; knows nothing of PettingZoo.

Agents are points with single-integrator kinematics (the paper's eqs. 39-40): an action
``u`` with ``|u| <= 1`` moves agent ``i`` by ``dt * v_max[i] * u``, clipped to free space
(agents slide along walls and never enter clutter). An evader is captured when, during a
step, its distance to a pursuer comes within ``capture_radius`` (the closest approach of
the two straight segments, not only the end-of-step positions).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels
from .config import EnvConfig
from .kernels import move_and_capture
from .workspace import WALL_MARGIN, Workspace

__all__ = ["PursuitSim", "SimView", "closest_approach"]


def closest_approach(p0: np.ndarray, p1: np.ndarray, e0: np.ndarray, e1: np.ndarray) -> np.ndarray:
    """Smallest distance between every pursuer and evader while both move linearly.

    ``p0, p1``: pursuers' start and end ``(n_p, 2)``; ``e0, e1``: evaders' ``(n_e, 2)``.
    Returns ``(n_p, n_e)`` (the kernel the step uses, :func:`pursuit_env.kernels.closest_approach`).
    """
    args = (np.ascontiguousarray(a, dtype=float).reshape(-1, 2) for a in (p0, p1, e0, e1))
    return kernels.closest_approach(*args)


@dataclass(frozen=True)
class SimView:
    """Read-only snapshot of the true state, for scripted policies (full information).

    Arrays are copies marked read-only; rows follow ``agent_ids`` (pursuers first).
    """

    agent_ids: tuple[str, ...]
    n_pursuers: int
    workspace: Workspace
    dt: float
    capture_radius: float
    step_count: int
    time: float
    positions: np.ndarray
    velocities: np.ndarray
    speeds: np.ndarray
    active: np.ndarray
    captured: np.ndarray

    def index(self, agent_id: str) -> int:
        """Row of ``agent_id``."""
        try:
            return self.agent_ids.index(agent_id)
        except ValueError:
            raise KeyError(f"unknown agent {agent_id!r}; agents: {list(self.agent_ids)}") from None

    @property
    def pursuer_rows(self) -> slice:
        return slice(0, self.n_pursuers)

    @property
    def evader_rows(self) -> slice:
        return slice(self.n_pursuers, len(self.agent_ids))

    def is_pursuer(self, agent_id: str) -> bool:
        return self.index(agent_id) < self.n_pursuers

    def opponents(self, agent_id: str, active_only: bool = True) -> np.ndarray:
        """Positions ``(k, 2)`` of the agent's opponents (the active ones by default)."""
        rows = self.evader_rows if self.is_pursuer(agent_id) else self.pursuer_rows
        pos = self.positions[rows]
        return pos[self.active[rows]] if active_only else pos


class PursuitSim:
    """State and dynamics of one pursuit-evasion episode.

    Parameters
    ----------
    config : EnvConfig
    workspace : Workspace
    """

    def __init__(self, config: EnvConfig, workspace: Workspace) -> None:
        self.config = config
        self.workspace = workspace
        self.agent_ids = config.agent_ids
        self.n_pursuers = config.n_pursuers
        self.n_evaders = config.n_evaders
        self.speeds = np.array(config.speeds, dtype=float)
        self.speeds.setflags(write=False)
        n = len(self.agent_ids)
        self.positions = np.zeros((n, 2))
        self.velocities = np.zeros((n, 2))
        self.active = np.zeros(n, dtype=bool)
        self.captured = np.zeros(self.n_evaders, dtype=bool)
        self.capture_times = np.full(self.n_evaders, np.nan)
        self.step_count = 0
        # free component with the most cells: where random starts go
        counts = np.bincount(workspace.components.ravel())
        counts[0] = 0
        self.main_component = int(np.argmax(counts))

    # ---------------------------------------------------------------- reset

    def sample_starts(
        self, rng: np.random.Generator, fixed: dict[str, tuple[float, float]] | None = None
    ) -> np.ndarray:
        """Start positions: ``fixed`` ones as given (validated), the others random.

        Random starts are free, in the largest free component, each evader at least
        ``min_start_distance`` from every pursuer and teammates at least two capture radii
        apart. Raises ValueError when no such layout is found in 10,000 draws.
        """
        cfg = self.config
        fixed = fixed or {}
        ws = self.workspace
        n = len(self.agent_ids)
        pos = np.full((n, 2), np.nan)
        for k, xy in fixed.items():
            pos[self.agent_ids.index(k)] = ws.check_points(f"starts[{k!r}]", np.array(xy, float))
        tries = 0
        for i, aid in enumerate(self.agent_ids):
            if aid in fixed:
                continue
            is_p = i < self.n_pursuers
            opp = slice(self.n_pursuers, n) if is_p else slice(0, self.n_pursuers)
            mates = slice(0, self.n_pursuers) if is_p else slice(self.n_pursuers, n)
            while True:
                tries += 1
                if tries > 10_000:
                    raise ValueError(
                        f"could not place {aid} at least min_start_distance={cfg.min_start_distance} m "
                        f"from its opponents in map {ws.name!r}; lower min_start_distance or give starts"
                    )
                p = ws.random_free_points(rng, 1, component=self.main_component)[0]
                d_opp = np.linalg.norm(pos[opp] - p, axis=1)
                d_mate = np.linalg.norm(pos[mates] - p, axis=1)
                if np.all(~(d_opp < cfg.min_start_distance)) and np.all(
                    ~(d_mate < 2 * cfg.capture_radius)
                ):
                    pos[i] = p
                    break
        return pos

    def reset(self, positions: np.ndarray) -> None:
        """Start an episode at ``positions`` ``(N, 2)`` (free points), everyone at rest."""
        self.positions = self.workspace.check_points("start", np.array(positions, dtype=float))
        self.velocities = np.zeros_like(self.positions)
        self.active[:] = True
        self.captured[:] = False
        self.capture_times[:] = np.nan
        self.step_count = 0

    # ---------------------------------------------------------------- step

    def step(self, actions: np.ndarray) -> np.ndarray:
        """Move every active agent by its action ``(N, 2)`` (norms <= 1); return new captures.

        Returns the ``(n_evaders,)`` bool array of evaders captured during this step (for the
        first time). With ``terminate_on_capture`` they become inactive.
        """
        cfg = self.config
        self.step_count += 1
        pos = self.positions.copy()[None]
        vel = np.empty_like(pos)
        newly = np.empty((1, self.n_evaders), dtype=bool)
        move_and_capture(
            pos, np.ascontiguousarray(actions, dtype=float)[None], self.speeds,
            self.active[None], self.captured[None], self.capture_times[None],
            np.array([self.step_count]), self.n_pursuers, cfg.dt, cfg.capture_radius,
            cfg.terminate_on_capture, self.workspace.occupancy, self.workspace.cell_size,
            WALL_MARGIN * self.workspace.cell_size, vel, newly,
        )  # fmt: skip
        self.positions, self.velocities = pos[0], vel[0]
        return newly[0]

    # ---------------------------------------------------------------- queries

    @property
    def time(self) -> float:
        return self.step_count * self.config.dt

    def distances(self) -> np.ndarray:
        """Pursuer-evader distances ``(n_pursuers, n_evaders)`` in metres."""
        p = self.positions[: self.n_pursuers]
        e = self.positions[self.n_pursuers :]
        return np.linalg.norm(e[None] - p[:, None], axis=-1)

    def view(self) -> SimView:
        """A read-only snapshot of the state."""

        def ro(a: np.ndarray) -> np.ndarray:
            a = a.copy()
            a.setflags(write=False)
            return a

        return SimView(
            agent_ids=self.agent_ids,
            n_pursuers=self.n_pursuers,
            workspace=self.workspace,
            dt=self.config.dt,
            capture_radius=self.config.capture_radius,
            step_count=self.step_count,
            time=self.time,
            positions=ro(self.positions),
            velocities=ro(self.velocities),
            speeds=self.speeds,
            active=ro(self.active),
            captured=ro(self.captured),
        )
