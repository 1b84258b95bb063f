"""The pursuit simulator: state, kinematics, capture (compiled kernels); knows nothing of PettingZoo.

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
from ._validate import positive_int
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

    def __post_init__(self) -> None:
        object.__setattr__(self, "_opponents", {})  # a memo of opponents(), not state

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
        """Positions ``(k, 2)`` of the agent's opponents (the active ones by default), read-only.

        The snapshot cannot change, so each answer is computed once per view.
        """
        key = (agent_id, active_only)
        cache = self._opponents
        out = cache.get(key)
        if out is None:
            n_p = self.n_pursuers
            rows = slice(n_p, len(self.agent_ids)) if self.index(agent_id) < n_p else slice(0, n_p)
            out = self.positions[rows]  # a view of the read-only positions: read-only too
            if active_only:
                live = self.active[rows]
                if False in live.tolist():  # someone has left: the active rows, copied
                    out = out[live]
                    out.setflags(write=False)
            cache[key] = out
        return out


class PursuitSim:
    """State and dynamics of pursuit-evasion episodes: ``batch`` copies on one map.

    Every state array has a leading env axis (``(B, N, 2)`` positions and so on) and one
    :meth:`step_batch` moves all copies with the compiled kernel
    :func:`~pursuit_env.kernels.move_and_capture`, each copy independently of the others.
    The single env is the batch of one: :attr:`positions`, :meth:`step`, :meth:`view` and
    the other single-episode names read and write copy 0, so a batch of ``B`` and ``B``
    single sims compute the same numbers by construction.

    Parameters
    ----------
    config : EnvConfig
    workspace : Workspace
    batch : int
        Number of copies ``B`` (default 1).
    """

    def __init__(self, config: EnvConfig, workspace: Workspace, batch: int = 1) -> None:
        self.config = config
        self.workspace = workspace
        self.batch = positive_int("batch", batch)
        self.agent_ids = config.agent_ids
        self.n_pursuers = config.n_pursuers
        self.n_evaders = config.n_evaders
        self.speeds = np.array(config.speeds, dtype=float)
        self.speeds.setflags(write=False)
        n, B = len(self.agent_ids), self.batch
        self.batch_positions = np.zeros((B, n, 2))
        self.batch_velocities = np.zeros((B, n, 2))
        self.batch_active = np.zeros((B, n), dtype=bool)
        self.batch_captured = np.zeros((B, self.n_evaders), dtype=bool)
        self.batch_capture_times = np.full((B, self.n_evaders), np.nan)
        self.batch_step_count = np.zeros(B, dtype=np.int64)
        self._every = np.ones(B, dtype=bool)  # run: every copy
        self._every.setflags(write=False)
        # free component with the most cells: where random starts go
        counts = np.bincount(workspace.components.ravel())
        counts[0] = 0
        self.main_component = int(np.argmax(counts))

    # The single episode: copy 0 of the batch (views, so writes go through).
    positions = property(lambda self: self.batch_positions[0])
    velocities = property(lambda self: self.batch_velocities[0])
    active = property(lambda self: self.batch_active[0])
    captured = property(lambda self: self.batch_captured[0])
    capture_times = property(lambda self: self.batch_capture_times[0])

    @property
    def step_count(self) -> int:
        return int(self.batch_step_count[0])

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

    def reset(self, positions: np.ndarray, env: int = 0) -> None:
        """Start copy ``env``'s episode at ``positions`` ``(N, 2)`` (free points), at rest."""
        self.batch_positions[env] = self.workspace.check_points(
            "start", np.array(positions, dtype=float)
        )
        self.batch_velocities[env] = 0.0
        self.batch_active[env] = True
        self.batch_captured[env] = False
        self.batch_capture_times[env] = np.nan
        self.batch_step_count[env] = 0

    # ---------------------------------------------------------------- step

    def step(self, actions: np.ndarray) -> np.ndarray:
        """Move every active agent by its action ``(N, 2)`` (norms <= 1); return new captures.

        Returns the ``(n_evaders,)`` bool array of evaders captured during this step (for the
        first time). With ``terminate_on_capture`` they become inactive. (Copy 0; see
        :meth:`step_batch`.)
        """
        if self.batch != 1:
            raise RuntimeError(
                f"step() moves a single sim; this one holds {self.batch}: step_batch()"
            )
        return self.step_batch(np.asarray(actions, dtype=float)[None])[0]

    def step_batch(self, actions: np.ndarray, run: np.ndarray | None = None) -> np.ndarray:
        """Move every copy by its actions ``(B, N, 2)``; return the new captures ``(B, n_evaders)``.

        With ``run`` ``(B,)`` bool, only those copies step; the others keep their state.
        """
        cfg = self.config
        run = self._every if run is None else np.asarray(run, dtype=bool)
        vel = self.batch_velocities.copy()
        newly = np.empty((self.batch, self.n_evaders), dtype=bool)
        move_and_capture(
            self.batch_positions, np.ascontiguousarray(actions, dtype=float), self.speeds,
            self.batch_active, self.batch_captured, self.batch_capture_times,
            self.batch_step_count, self.n_pursuers, cfg.dt, cfg.capture_radius,
            cfg.terminate_on_capture, self.workspace.occupancy, self.workspace.cell_size,
            WALL_MARGIN * self.workspace.cell_size, vel, newly, run,
        )  # fmt: skip
        self.batch_velocities = vel
        return newly

    # ---------------------------------------------------------------- queries

    @property
    def time(self) -> float:
        return self.step_count * self.config.dt

    def distances(self) -> np.ndarray:
        """Pursuer-evader distances ``(n_pursuers, n_evaders)`` in metres (copy 0)."""
        return self.batch_distances()[0]

    def batch_distances(self) -> np.ndarray:
        """Pursuer-evader distances ``(B, n_pursuers, n_evaders)`` in metres."""
        p = self.batch_positions[:, : self.n_pursuers]
        e = self.batch_positions[:, self.n_pursuers :]
        return np.linalg.norm(e[:, None] - p[:, :, None], axis=-1)

    def view(self, env: int = 0) -> SimView:
        """A read-only snapshot of copy ``env``'s state."""

        def ro(a: np.ndarray) -> np.ndarray:
            a = a.copy()
            a.setflags(write=False)
            return a

        steps = int(self.batch_step_count[env])
        cfg = self.config
        # SimView(...) field by field, as its __init__ and __post_init__ would set them
        # (a frozen dataclass's __init__ costs a setattr call per field)
        view = object.__new__(SimView)
        view.__dict__.update(
            agent_ids=self.agent_ids,
            n_pursuers=self.n_pursuers,
            workspace=self.workspace,
            dt=cfg.dt,
            capture_radius=cfg.capture_radius,
            step_count=steps,
            time=steps * cfg.dt,
            positions=ro(self.batch_positions[env]),
            velocities=ro(self.batch_velocities[env]),
            speeds=self.speeds,
            active=ro(self.batch_active[env]),
            captured=ro(self.batch_captured[env]),
            _opponents={},
        )
        return view
