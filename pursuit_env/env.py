"""PettingZoo ``ParallelEnv`` adapter over :class:`~pursuit_env.sim.PursuitSim`."""

from __future__ import annotations

import warnings
from collections import OrderedDict
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from . import motion
from .config import MAP_CACHE, EnvConfig, check_starts
from .maps import make_map
from .observations import (
    FieldFeatures,
    RayCaster,
    box,
    observation_size,
    observations,
    state,
    state_size,
)
from .sim import PursuitSim, SimView, build_workspace, sink_radius
from .step import advance, agent_infos, check_actions, summaries
from .workspace import Workspace

__all__ = ["PursuitEvasionEnv"]


class PursuitEvasionEnv(ParallelEnv):
    """Pursuit-evasion among static clutter in a continuous 2-D workspace.

    Pursuers (``pursuer_0``, ...) chase evaders (``evader_0``, ...) at bounded speeds
    through a cluttered rectangle. The scripted planners of :mod:`agents` (the paper's
    wave, harmonic and diffusion potential pursuers, harmonic and random evaders) read
    the true state through :meth:`view`; learned agents read their observations.

    Action Space
        ``Box(-1, 1, (2,), float32)`` per agent: the desired velocity as a fraction of
        the agent's top speed. Norms above 1 are scaled back to 1 (documented
        behaviour, not an error); NaN, inf, a wrong shape or a non-numeric dtype raise
        ``ValueError``. Motion is clipped to free space: agents slide along walls.

    Observation Space
        ``Box(-1, 1, (6 + 5 N + K [+ 3] [+ 3 N],), float32)``, the same layout for both
        teams; see :mod:`pursuit_env.observations` for the field-by-field table (own
        position and velocity, team flag, time remaining, every agent's relative
        position and velocity with a present flag, ``K`` obstacle ranges, with
        ``observe_field`` the descent direction of the opponents' harmonic field and a
        reachable flag, and with ``observe_last_seen`` the memory of sightings).

        Partial observability (:mod:`pursuit_env.sensing`): with
        ``visibility="line_of_sight"`` another agent is seen only when the segment
        between the two is clear of clutter, with ``sensing_radius`` only within that
        many metres (the two combine). An agent not seen has a slot of zeros; its
        present flag (entry ``10 + 5 j``) means "seen now". ``observe_last_seen=True``
        appends ``3 N`` entries: per agent, where it was last seen relative to the
        observer / map diagonal (2) and the time since / ``(max_cycles dt)`` (1; ``0, 0,
        1`` when never seen). :meth:`state` stays the full global state, for centralised
        critics; :meth:`view` the true state, with who sees whom in ``visible``.

    Rewards
        Zero-sum: an evader earns ``reward_alive`` per second uncaptured and pays
        ``capture_penalty`` when captured; each pursuer gets minus the evaders' total
        divided by the number of pursuers. ``distance_shaping`` adds a zero-sum term
        proportional to the change of each evader's distance to its nearest pursuer.

    Episode End
        An evader is captured when its distance to a pursuer comes within
        ``capture_radius`` at any moment of a step (closest approach of the two
        segments). With ``terminate_on_capture`` (default) it terminates and leaves
        ``env.agents``; when every evader is captured all agents terminate. Otherwise it
        keeps playing, with its first capture time recorded. All agents truncate after
        ``max_cycles`` steps.

    Arguments
        The keys of :class:`~pursuit_env.config.EnvConfig`; an unknown key raises
        ``TypeError``. ``reset(seed, options={"starts": {agent: (x, y)}})`` overrides
        the starts of an episode; other option keys are ignored with a warning.

    Infos
        ``position`` (metres, ``(2,)`` array), ``captured`` (bool),
        ``distance_to_nearest_opponent`` (metres; inf when no opponent is left),
        ``no_path`` (no active opponent in the agent's free component). On a capture
        step the captured evader and its captor get the capture distance and ``no_path``
        False (:func:`pursuit_env.step.with_captures`).

    Version History
        * v0: initial release.
        * v0, package 0.6.0: the capture step's infos give the captured evader and its
          captor the capture distance and ``no_path`` False (they said inf and True);
          trajectories, observations and rewards unchanged.
    """

    metadata = {
        "name": "pursuit_evasion_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 20,
        "is_parallelizable": True,
    }

    def __init__(self, **cfg: Any) -> None:
        self.config = EnvConfig.from_kwargs(**cfg)
        self.render_mode = self.config.render_mode
        self._maps: OrderedDict[int, Workspace] = OrderedDict()  # map_seeds: built maps, LRU
        #: The layout seed of the map being played (``map_seeds``), else None.
        self.map_seed: int | None = None
        if self.config.map_seeds is None:
            self.workspace = build_workspace(self.config)
        else:
            self.map_seed = self.config.map_seeds[0]
            self.workspace = self._map(self.map_seed)
        self.sim = PursuitSim(self.config, self.workspace)
        self.possible_agents = list(self.config.agent_ids)
        self.agents: list[str] = []
        self._row = {a: i for i, a in enumerate(self.possible_agents)}
        n = len(self.possible_agents)
        cfg = self.config
        size = observation_size(n, cfg.n_rays, cfg.observe_field, cfg.observe_last_seen)
        self._obs_space = box(size)
        self._act_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.state_space = box(state_size(n))
        self._rays = RayCaster(self.sim, self.config.n_rays, self.config.ray_range)
        self._field_features = FieldFeatures(self.sim) if self.config.observe_field else None
        self._v_ref = float(max(self.config.speeds))
        self._horizon = self.config.max_cycles * self.config.dt
        self._rng: np.random.Generator | None = None
        self._view: SimView | None = None
        self._renderer = None
        self._window = None
        self._render_field = None

    # ---------------------------------------------------------------- spaces

    def observation_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return self._act_space

    def _check_agent(self, agent: str) -> None:
        if agent not in self.possible_agents:
            raise KeyError(f"unknown agent {agent!r}; agents: {self.possible_agents}")

    # ---------------------------------------------------------------- episode

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None or self._rng is None:
            self._rng = np.random.default_rng(seed)
        options = dict(options or {})
        starts = dict(self.config.starts or {})
        if "starts" in options:
            starts.update(check_starts(options.pop("starts"), self.possible_agents))
        if options:  # PettingZoo's API test passes arbitrary options: tolerated, but said
            warnings.warn(
                f"reset() ignores unknown option(s) {sorted(options)}; known: ['starts']",
                stacklevel=2,
            )
        if self.config.map_seeds is not None:
            seeds = self.config.map_seeds
            self._play_on(seeds[int(self._rng.integers(len(seeds)))])
        self.sim.reset(self.sim.sample_starts(self._rng, starts))
        self._view = None
        self.agents = list(self.possible_agents)
        self._d_nearest = summaries(self.sim)[0][0, self.sim.n_pursuers :]
        if self.render_mode is not None:  # trails are recorded from the first step
            from .render import FrameRenderer

            if self._renderer is None:
                self._renderer = FrameRenderer(self.workspace)
            self._renderer.reset()
            self._renderer.record(self.view())
        obs = self._observations()
        infos = agent_infos(self.sim, (0,))[0]
        return dict(zip(self.possible_agents, obs, strict=True)), dict(
            zip(self.possible_agents, infos, strict=True)
        )

    def _map(self, seed: int) -> Workspace:
        """The map of layout ``seed`` (``map_seeds``): built on first use, then kept for
        the :data:`~pursuit_env.config.MAP_CACHE` most recently used seeds."""
        ws = self._maps.pop(seed, None)
        if ws is None:
            ws = make_map(self.config.map, seed=seed, **self.config.map_options)
        self._maps[seed] = ws
        while len(self._maps) > MAP_CACHE:
            self._maps.popitem(last=False)
        return ws

    def _play_on(self, seed: int) -> None:
        """Switch to the map of layout ``seed``: the simulator and what reads the map."""
        ws = self._map(seed)
        self.map_seed = seed
        if ws is self.workspace:
            return
        self.workspace = ws
        self.sim = PursuitSim(self.config, ws)
        self._rays = RayCaster(self.sim, self.config.n_rays, self.config.ray_range)
        self._field_features = FieldFeatures(self.sim) if self.config.observe_field else None
        self._renderer = None
        self._render_field = None

    def _validate_actions(self, actions: Mapping[str, Any]) -> np.ndarray:
        """The ``(N, 2)`` float64 actions of a step, scaled onto the unit disc (0 for agents
        that left); raises ValueError on bad input (see :meth:`_checked_actions`).

        The common case, a dict of finite float ``(2,)`` arrays for every live agent, keyed
        by known agents, takes a fast path; anything else (or any doubt) goes through every
        check in order, so the errors are the same either way.
        """
        if isinstance(actions, dict):
            row = self._row
            for k in actions:
                if k not in row:
                    return self._checked_actions(actions)
            out = np.zeros((len(row), 2))
            for a in self.agents:
                u = actions.get(a)
                if type(u) is not np.ndarray or u.dtype.char not in "efd" or u.shape != (2,):
                    return self._checked_actions(actions)
                out[row[a]] = u
            if motion.limit_actions(out[None]):
                return out
        return self._checked_actions(actions)

    def _checked_actions(self, actions: Mapping[str, Any]) -> np.ndarray:
        """Every check of :meth:`_validate_actions`, in order, with its message."""
        if not isinstance(actions, Mapping):
            raise ValueError(
                f"actions must be a dict agent -> action, got {type(actions).__name__}"
            )
        unknown = [k for k in actions if k not in self.possible_agents]
        if unknown:
            raise ValueError(
                f"actions for unknown agent(s) {unknown}; agents: {self.possible_agents}"
            )
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"missing action(s) for live agent(s) {missing}")
        out = np.zeros((len(self.possible_agents), 2))
        for i, a in enumerate(self.possible_agents):
            if a in self.agents:  # actions for agents that already left are ignored
                out[i] = check_actions(f"action of {a}", actions[a], (2,))
        motion.limit_actions(out[None])
        return out

    def step(self, actions: Mapping[str, Any]):
        if not self.agents:
            raise RuntimeError("step() called with no live agents: call reset() first")
        u = self._validate_actions(actions)
        sim = self.sim
        self._view = None
        rew, d_after, after = advance(sim, u[None], self._d_nearest[None])
        self._d_nearest = d_after[0]
        truncated = sim.step_count >= self.config.max_cycles
        obs = self._observations()
        infos = agent_infos(sim, (0,), after)[0]
        live = self.agents
        row = self._row
        rew, active = rew[0].tolist(), sim.active.tolist()
        rewards, terminations, truncations, live_obs, live_infos = {}, {}, {}, {}, {}
        for a in live:
            i = row[a]
            rewards[a] = rew[i]
            terminations[a] = not active[i]
            truncations[a] = truncated
            live_obs[a] = obs[i]
            live_infos[a] = infos[i]
        self.agents = [a for a in live if not (terminations[a] or truncated)]
        if self._renderer is not None:
            self._renderer.record(self.view())
        if self.render_mode == "human":
            self.render()
        return live_obs, rewards, terminations, truncations, live_infos

    def _observations(self) -> np.ndarray:
        """Every agent's observation, ``(N, obs)`` float32, rows in ``possible_agents`` order."""
        return observations(self.sim, self._rays, self._v_ref, self._horizon, self._field_features)

    # ---------------------------------------------------------------- views

    def view(self) -> SimView:
        """Read-only snapshot of the true state (for scripted policies: full information).

        Taken once per step (the state cannot change in between) and shared by every caller.
        """
        if self._view is None:
            self._view = self.sim.view()
        return self._view

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_view"] = None  # unpickled arrays lose their read-only flag: take a new one
        return state

    def state(self) -> np.ndarray:
        return state(self.sim, self._v_ref, self._horizon)

    # ---------------------------------------------------------------- rendering

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn(
                "render() called without render_mode; pass render_mode='rgb_array'"
            )
            return None
        from .fields import HarmonicField
        from .render import FrameRenderer, HumanWindow

        if self._renderer is None:
            self._renderer = FrameRenderer(self.workspace)
            self._renderer.record(self.view())
        view = self.view()
        targets = view.positions[view.evader_rows][view.active[view.evader_rows]]
        u = None
        if len(targets):
            # Display only: the harmonic potential the pursuers would descend (eq. 36).
            if self._render_field is None:
                radius = sink_radius(self.config.capture_radius, self.workspace.cell_size)
                self._render_field = HarmonicField(self.workspace, target_radius=radius)
                self._render_field.reset(targets)
            else:
                self._render_field.step(self.config.dt, targets)
            u = self._render_field.u
        frame = self._renderer.frame(view, u)
        if self.render_mode == "human":
            if self._window is None:
                self._window = HumanWindow(self.metadata["render_fps"])
            self._window.show(frame)
            return None
        return frame

    def close(self) -> None:
        if self._window is not None:
            self._window.close()
            self._window = None
        self._renderer = None
        self._render_field = None
