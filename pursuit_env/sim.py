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

from . import motion, regions
from ._validate import positive_int
from .config import EnvConfig
from .maps import make_map
from .motion import move_and_capture
from .sensing import no_sightings, sense
from .workspace import WALL_MARGIN, Workspace

__all__ = ["PursuitSim", "SimView", "build_workspace", "closest_approach", "sink_radius"]


def build_workspace(cfg: EnvConfig) -> Workspace:
    """The configured map: the given Workspace, or the preset built with ``map_options``."""
    if isinstance(cfg.map, Workspace):
        return cfg.map
    opts = dict(cfg.map_options)
    seed = opts.pop("seed", None)
    return make_map(cfg.map, seed=seed, **opts)


def sink_radius(capture_radius: float, cell_size: float) -> float:
    """Radius in metres of a field's target discs when none is given: the capture radius,
    at least half a cell (the smallest disc a field takes, see
    :class:`~pursuit_env.fields.base.PotentialField`).

    The sinks of a pursuer's field are the evaders it may catch, so the disc on which
    ``V = 0`` is the set of points from which a capture happens.
    """
    return max(capture_radius, 0.5 * cell_size)


def closest_approach(p0: np.ndarray, p1: np.ndarray, e0: np.ndarray, e1: np.ndarray) -> np.ndarray:
    """Smallest distance between every pursuer and evader while both move linearly.

    ``p0, p1``: pursuers' start and end ``(n_p, 2)``; ``e0, e1``: evaders' ``(n_e, 2)``.
    Returns ``(n_p, n_e)`` (the kernel the step uses, :func:`pursuit_env.motion.closest_approach`).
    """
    args = (np.ascontiguousarray(a, dtype=float).reshape(-1, 2) for a in (p0, p1, e0, e1))
    return motion.closest_approach(*args)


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
    #: ``(N, N)`` bool, ``visible[i, j]``: ``i`` sees ``j`` now (:mod:`pursuit_env.sensing`);
    #: None when everyone sees everyone (the defaults).
    visible: np.ndarray | None = None
    #: ``(N, N, 2)``: where ``i`` last saw ``j`` (NaN: never), and ``(N, N)`` the step of
    #: that sighting (-1: never); None when no memory is kept (full visibility, no
    #: ``observe_last_seen``: every active agent is where it is seen).
    last_seen: np.ndarray | None = None
    last_seen_step: np.ndarray | None = None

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

    def sees(self, agent_id: str) -> np.ndarray:
        """``(N,)`` bool: the agents ``agent_id`` sees now (active, not itself, visible)."""
        i = self.index(agent_id)
        out = self.active.copy() if self.visible is None else self.visible[i] & self.active
        out[i] = False
        return out

    def known_opponents(self, agent_id: str) -> np.ndarray:
        """Where ``agent_id`` last saw each of its active opponents ``(k, 2)``, read-only: the
        opponents it has seen at least once, in row order (all of them, where they are now,
        when no memory is kept: full information)."""
        if self.last_seen is None:
            return self.opponents(agent_id)
        key = (agent_id, "known")
        out = self._opponents.get(key)
        if out is None:
            i, n_p = self.index(agent_id), self.n_pursuers
            rows = np.arange(n_p, len(self.agent_ids)) if i < n_p else np.arange(n_p)
            rows = rows[self.active[rows] & (self.last_seen_step[i, rows] >= 0)]
            out = self.last_seen[i, rows].copy()
            out.setflags(write=False)
            self._opponents[key] = out
        return out


class PursuitSim:
    """State and dynamics of pursuit-evasion episodes: ``batch`` copies on one map.

    Every state array has a leading env axis (``(B, N, 2)`` positions and so on) and one
    :meth:`step_batch` moves all copies with the compiled kernel
    :func:`~pursuit_env.motion.move_and_capture`, each copy independently of the others.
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
        # Sensing (pursuit_env.sensing): kept only when some agent may not see another,
        # or the observation asks for the memory; otherwise everyone sees everyone.
        self.senses = config.partial or config.observe_last_seen
        self.batch_visible = np.ones((B, n, n), dtype=bool)
        self.batch_last_seen, self.batch_seen_step = no_sightings(n, B)
        self._sensing = (
            regions.free_space(workspace),
            np.inf if config.sensing_radius is None else float(config.sensing_radius),
            config.visibility == "line_of_sight",
        )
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
        apart. They are drawn one agent at a time (in ``agent_ids`` order), each agent
        redrawn until it fits the agents already placed; an agent is never moved again.

        Raises
        ------
        ValueError
            At once, before any draw, when the layout is impossible: no two points of the
            start component are ``min_start_distance`` apart (or two capture radii, for
            two random teammates), or none is that far from a fixed start. At once, too,
            when an agent already placed at random leaves no point far enough for the
            next one. Otherwise when no layout is found in 10,000 draws. Each message
            names the setting, the largest distance possible and what to change. The
            draws made for a layout that succeeds are not affected by these checks.
        """
        cfg = self.config
        fixed = fixed or {}
        ws = self.workspace
        n = len(self.agent_ids)
        pos = np.full((n, 2), np.nan)
        for k, xy in fixed.items():
            pos[self.agent_ids.index(k)] = ws.check_points(f"starts[{k!r}]", np.array(xy, float))
        self._check_starts_possible(pos, fixed)
        tries = 0
        for i, aid in enumerate(self.agent_ids):
            if aid in fixed:
                continue
            is_p = i < self.n_pursuers
            opp = slice(self.n_pursuers, n) if is_p else slice(0, self.n_pursuers)
            mates = slice(0, self.n_pursuers) if is_p else slice(self.n_pursuers, n)
            self._check_room_left(i, pos, fixed)
            while True:
                tries += 1
                if tries > 10_000:
                    diameter = ws.component_diameter(self.main_component)
                    raise ValueError(
                        f"could not place {aid} at least min_start_distance="
                        f"{cfg.min_start_distance} m from its opponents (and teammates "
                        f"2 capture_radius = {2 * cfg.capture_radius} m apart) in 10,000 "
                        f"draws in map {ws.name!r}, whose start component is "
                        f"{diameter:.2f} m across at most; lower min_start_distance or give "
                        f"starts"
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

    # The checks below are necessary conditions only (a layout they pass may still fail
    # in the draws), so they never refuse a layout the draws could find: points drawn in
    # a cell keep a margin inside it, so they are always closer together than the hull of
    # the component's cell squares allows. They draw nothing from the generator.

    def _need(self, i: int, j: int) -> tuple[float, str, str]:
        """Distance agent ``i`` must keep from agent ``j``, how to say it, and its setting."""
        cfg = self.config
        if (i < self.n_pursuers) != (j < self.n_pursuers):
            d = cfg.min_start_distance
            return d, f"min_start_distance={d} m", "min_start_distance"
        d = 2 * cfg.capture_radius
        return d, f"2 capture_radius = {d} m", "capture_radius"

    def _farthest(self, point: np.ndarray) -> float:
        """Largest distance from ``point`` to a point of the start component."""
        v = self.workspace.component_hull(self.main_component)
        return float(np.sqrt(((v - point) ** 2).sum(axis=1)).max())

    def _span(self) -> float:
        """The start component's larger bounding-box side: its diameter is at least this."""
        x0, y0, x1, y1 = self.workspace.component_bounds(self.main_component)
        return max(x1 - x0, y1 - y0)

    def _check_starts_possible(self, pos: np.ndarray, fixed: dict) -> None:
        """Refuse, before any draw, a random layout that no draw can complete."""
        ws = self.workspace
        ids, n_p = self.agent_ids, self.n_pursuers
        rand = [i for i, aid in enumerate(ids) if aid not in fixed]
        if not rand:
            return
        span = self._span()
        rand_p = [i for i in rand if i < n_p]
        rand_e = [i for i in rand if i >= n_p]
        pairs = [(rand_p[0], rand_e[0])] if rand_p and rand_e else []
        pairs += [(team[0], team[1]) for team in (rand_p, rand_e) if len(team) >= 2]
        for i, j in pairs:  # two agents both drawn at random
            need, what, setting = self._need(i, j)
            if need <= span:  # some two points are at least span apart
                continue
            diameter = ws.component_diameter(self.main_component)
            if diameter > need:
                continue
            if setting == "min_start_distance":
                raise ValueError(
                    f"{what} cannot be met in map {ws.name!r}: no two free points of its "
                    f"start component (the largest free region, where random starts go) are "
                    f"that far apart, the largest distance possible is {diameter:.2f} m; "
                    f"lower min_start_distance to less than {diameter:.2f} m, give fixed "
                    f"starts, or use a larger map"
                )
            kind = "pursuer" if i < n_p else "evader"
            raise ValueError(
                f"random {kind}s must start {what} apart, but no two free points of the "
                f"start component of map {ws.name!r} are that far apart, the largest "
                f"distance possible is {diameter:.2f} m; lower capture_radius, use fewer "
                f"{kind}s, give fixed starts, or use a larger map"
            )
        for i in rand:  # a random agent and a fixed one
            for j, aid in enumerate(ids):
                if aid in fixed:
                    self._check_from(i, j, pos[j], span, f"{aid}'s fixed start")

    def _check_room_left(self, i: int, pos: np.ndarray, fixed: dict) -> None:
        """Refuse, before drawing agent ``i``, when an agent placed at random leaves no room."""
        span = self._span()
        for j in range(i):
            if self.agent_ids[j] not in fixed:
                self._check_from(i, j, pos[j], span, f"{self.agent_ids[j]}, placed at random")

    def _check_from(self, i: int, j: int, point: np.ndarray, span: float, who: str) -> None:
        """Refuse when no point of the start component is far enough from agent ``j``."""
        need, what, setting = self._need(i, j)
        if need <= 0.5 * span:  # the farthest point is at least half the diameter away
            return
        far = self._farthest(point)
        if far > need:
            return
        ws = self.workspace
        x, y = (float(v) for v in point)
        where = f"{who} at ({x:.2f}, {y:.2f})"
        if who.endswith("placed at random"):
            diameter = ws.component_diameter(self.main_component)
            raise ValueError(
                f"could not place {self.agent_ids[i]} at least {what} from {where}: the "
                f"farthest free point of the start component is {far:.2f} m from there. "
                f"Random starts are drawn one agent at a time and never moved, so this "
                f"seed's layout cannot be finished; the largest distance possible in map "
                f"{ws.name!r} is {diameter:.2f} m: lower {setting} well below it, or give "
                f"starts"
            )
        raise ValueError(
            f"cannot place {self.agent_ids[i]} at least {what} from {where} in map "
            f"{ws.name!r}: the farthest free point of the start component is {far:.2f} m "
            f"from it; lower {setting}, move that start, or give {self.agent_ids[i]} a start "
            f"too"
        )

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
        if self.senses:
            self.batch_last_seen[env] = np.nan
            self.batch_seen_step[env] = -1
            only = np.zeros(self.batch, dtype=bool)
            only[env] = True
            self._sense(only)

    def _sense(self, run: np.ndarray) -> None:
        """Who sees whom in the copies with ``run``, and their memory (:func:`sense`)."""
        space, radius, los = self._sensing
        sense(
            self.batch_positions, self.batch_active, self.batch_step_count, run, space,
            radius, los, self.batch_visible, self.batch_last_seen, self.batch_seen_step,
        )  # fmt: skip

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
        ws = self.workspace
        # AgentStates, CaptureRules and Walls of pursuit_env.motion, as plain tuples
        state = (
            self.batch_positions, vel, self.batch_active, self.batch_captured,
            self.batch_capture_times, self.batch_step_count,
        )  # fmt: skip
        rules = (self.speeds, self.n_pursuers, cfg.dt, cfg.capture_radius, cfg.terminate_on_capture)
        walls = (ws.occupancy, ws.cell_size, WALL_MARGIN * ws.cell_size)
        actions = np.ascontiguousarray(actions, dtype=float)
        move_and_capture(state, actions, run, rules, walls, newly)
        self.batch_velocities = vel
        if self.senses:
            self._sense(run)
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
            visible=ro(self.batch_visible[env]) if self.config.partial else None,
            last_seen=ro(self.batch_last_seen[env]) if self.senses else None,
            last_seen_step=ro(self.batch_seen_step[env]) if self.senses else None,
            _opponents={},
        )
        return view
