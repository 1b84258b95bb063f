"""The environment's configuration: one frozen dataclass, validated on construction."""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from ._validate import at_most, non_negative, positive
from .workspace import Workspace

__all__ = ["EnvConfig", "agent_ids"]

RENDER_MODES = ("human", "rgb_array")
#: The values of ``visibility``: everyone sees everyone (the paper's full information), or
#: only along a segment clear of clutter (:func:`pursuit_env.regions.line_of_sight`).
VISIBILITY = ("full", "line_of_sight")


def agent_ids(n_pursuers: int, n_evaders: int) -> tuple[str, ...]:
    """``("pursuer_0", ..., "evader_0", ...)``: pursuers first, then evaders."""
    return tuple(f"pursuer_{i}" for i in range(n_pursuers)) + tuple(
        f"evader_{i}" for i in range(n_evaders)
    )


#: Upper bounds of the scalar settings (a ValueError above them): they keep every step
#: finite and bounded in time and memory whatever the values within them.
MAX_DT = 10.0
MAX_SPEED = 1000.0
MAX_RANGE = 1.0e4
MAX_REWARD = 1.0e6


def _count(name: str, value: Any, lo: int = 1, hi: int = 64) -> int:
    if (
        isinstance(value, bool | np.bool_)
        or not isinstance(value, numbers.Integral)
        or not lo <= value <= hi
    ):
        raise ValueError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
    return int(value)


def _speeds(name: str, value: Any, n: int) -> tuple[float, ...]:
    if isinstance(value, np.ndarray) and value.ndim == 1:
        value = value.tolist()
    if isinstance(value, Sequence) and not isinstance(value, str):
        if len(value) != n:
            raise ValueError(
                f"{name} has {len(value)} entries; expected one number, or {n} (one per agent)"
            )
        return tuple(_speed(f"{name}[{i}]", v) for i, v in enumerate(value))
    return (_speed(name, value),) * n


def _speed(name: str, value: Any) -> float:
    return at_most(name, positive(name, value), MAX_SPEED, "m/s")


@dataclass(frozen=True)
class EnvConfig:
    """Configuration of ``pursuit_evasion_v0``; every field is a keyword of ``parallel_env()``.

    An unknown keyword raises ``TypeError`` naming it; a bad value raises ``ValueError``
    naming the key and what is allowed. Speeds are stored per agent (pursuers first).
    """

    #: Preset name (see :mod:`pursuit_env.maps`) or a :class:`Workspace`.
    map: str | Workspace = "cluttered"
    #: Options of the preset, e.g. ``{"seed": 3, "cell_size": 0.5}``. The map is built once
    #: per env, not per reset, so its factorisations are reused across episodes.
    map_options: Mapping[str, Any] = field(default_factory=dict)
    #: ``None`` (one map), or a pool of layout seeds of a seeded preset (``cluttered``,
    #: ``maze``): each reset draws one uniformly with the reset's RNG and plays on that
    #: map, built on first use with ``map_options`` and kept, with its factorisations, for
    #: the :data:`MAP_CACHE` most recently used seeds. For training across maps.
    map_seeds: Sequence[int] | None = None
    n_pursuers: int = 1
    n_evaders: int = 1
    #: Top speed in m/s (at most 1000): one number per team, or a sequence with one per agent.
    pursuer_speed: float | Sequence[float] = 1.0
    evader_speed: float | Sequence[float] = 1.0
    #: Step length in seconds (at most ``MAX_DT`` = 10).
    dt: float = 0.1
    #: Steps before truncation.
    max_cycles: int = 500
    #: Capture distance in metres (closest approach within a step).
    capture_radius: float = 0.5
    #: ``None`` for seeded random starts, or a mapping agent id -> (x, y) for some or all.
    starts: Mapping[str, Sequence[float]] | None = None
    #: Smallest pursuer-evader distance of random starts, metres.
    min_start_distance: float = 8.0
    #: A captured evader terminates and leaves ``env.agents``; False keeps it playing
    #: (the paper's lock experiments), with its capture time recorded.
    terminate_on_capture: bool = True
    #: Number of obstacle-range rays in an observation, evenly spaced from +x.
    n_rays: int = 8
    #: Range of the rays in metres (at most 1e4; obstacles farther away read as this range).
    ray_range: float = 8.0
    #: Add 3 observation entries: the descent direction of the harmonic potential whose
    #: sinks are the agent's opponents (the way round clutter), and a reachable flag.
    observe_field: bool = False
    #: Who sees whom (:mod:`pursuit_env.sensing`): ``"full"`` (everyone, through walls) or
    #: ``"line_of_sight"`` (only along a segment clear of clutter). An agent not seen has
    #: a slot of zeros in the observation; its present flag means "seen now".
    visibility: str = "full"
    #: ``None`` (unlimited) or metres: agents farther away are not seen. Combines with
    #: ``visibility``.
    sensing_radius: float | None = None
    #: Add ``3 N`` observation entries: per agent, where it was last seen relative to the
    #: observer and the time since (memory, for policies without one).
    observe_last_seen: bool = False
    #: Evader reward per second alive (pursuers get minus the team total / n_pursuers).
    reward_alive: float = 1.0
    #: Evader penalty when captured.
    capture_penalty: float = 10.0
    #: Optional shaping: evader earns ``distance_shaping * (change in metres of its
    #: distance to the nearest pursuer)`` per step; zero-sum like the rest.
    distance_shaping: float = 0.0
    render_mode: str | None = None

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        if not isinstance(self.map, str | Workspace):
            raise ValueError(
                f"map must be a preset name or a Workspace, got {type(self.map).__name__}"
            )
        if not isinstance(self.map_options, Mapping):
            raise ValueError(f"map_options must be a dict, got {type(self.map_options).__name__}")
        if isinstance(self.map, Workspace) and self.map_options:
            raise ValueError(
                "map_options apply to preset names only; the Workspace is already built"
            )
        set_("map_options", dict(self.map_options))
        if self.map_seeds is not None:
            set_("map_seeds", check_map_seeds(self.map_seeds, self.map, self.map_options))
        set_("n_pursuers", _count("n_pursuers", self.n_pursuers))
        set_("n_evaders", _count("n_evaders", self.n_evaders))
        set_("pursuer_speed", _speeds("pursuer_speed", self.pursuer_speed, self.n_pursuers))
        set_("evader_speed", _speeds("evader_speed", self.evader_speed, self.n_evaders))
        set_("dt", at_most("dt", positive("dt", self.dt), MAX_DT, "seconds per step"))
        set_("max_cycles", _count("max_cycles", self.max_cycles, 1, 10**9))
        set_("capture_radius", positive("capture_radius", self.capture_radius))
        set_(
            "min_start_distance",
            non_negative("min_start_distance", self.min_start_distance),
        )
        if not isinstance(self.terminate_on_capture, bool):
            raise ValueError(
                f"terminate_on_capture must be a bool, got {self.terminate_on_capture!r}"
            )
        set_("n_rays", _count("n_rays", self.n_rays, 0, 360))
        if not isinstance(self.observe_field, bool):
            raise ValueError(f"observe_field must be a bool, got {self.observe_field!r}")
        set_(
            "ray_range",
            at_most("ray_range", positive("ray_range", self.ray_range), MAX_RANGE, "metres"),
        )
        if not isinstance(self.visibility, str) or self.visibility not in VISIBILITY:
            raise ValueError(
                f"visibility must be one of {list(VISIBILITY)}, got {self.visibility!r}"
            )
        if self.sensing_radius is not None:
            try:
                set_("sensing_radius", positive("sensing_radius", self.sensing_radius))
            except ValueError:
                raise ValueError(
                    "sensing_radius must be None (unlimited) or a finite number of metres "
                    f"> 0, got {self.sensing_radius!r}"
                ) from None
        if not isinstance(self.observe_last_seen, bool):
            raise ValueError(f"observe_last_seen must be a bool, got {self.observe_last_seen!r}")
        for key in ("reward_alive", "capture_penalty", "distance_shaping"):
            bounded = at_most(
                key, non_negative(key, getattr(self, key)), MAX_REWARD, "keeps rewards finite"
            )
            set_(key, bounded)
        if self.render_mode is not None and self.render_mode not in RENDER_MODES:
            raise ValueError(
                f"render_mode must be None or one of {RENDER_MODES}, got {self.render_mode!r}"
            )
        if self.starts is not None:
            set_("starts", check_starts(self.starts, self.agent_ids))

    @property
    def agent_ids(self) -> tuple[str, ...]:
        return agent_ids(self.n_pursuers, self.n_evaders)

    @property
    def partial(self) -> bool:
        """Whether some agents may not see others (line of sight, or a sensing radius)."""
        return self.visibility != "full" or self.sensing_radius is not None

    @property
    def speeds(self) -> tuple[float, ...]:
        """Top speed of every agent, pursuers first."""
        return tuple(self.pursuer_speed) + tuple(self.evader_speed)  # type: ignore[arg-type]

    @classmethod
    def from_kwargs(cls, **cfg: Any) -> EnvConfig:
        """Like ``EnvConfig(**cfg)`` but an unknown key is a TypeError listing the allowed."""
        allowed = [f.name for f in fields(cls)]
        unknown = sorted(set(cfg) - set(allowed))
        if unknown:
            raise TypeError(f"unknown configuration key(s) {unknown}; allowed: {allowed}")
        return cls(**cfg)


#: Maps an env keeps built (with their factorisations) when ``map_seeds`` is set: about
#: 1-100 MB each at 128 x 128 cells, depending on the fields played on it.
MAP_CACHE = 8
#: The presets that take a layout seed (``map_seeds`` needs one of them).
SEEDED_MAPS = ("cluttered", "maze")


def check_map_seeds(seeds: Any, map_: Any, map_options: Mapping[str, Any]) -> tuple[int, ...]:
    """Validate ``map_seeds``: a non-empty sequence of integers >= 0 for a seeded preset
    whose ``map_options`` give no ``seed``; returns it as a tuple of ints."""
    if not isinstance(map_, str) or map_ not in SEEDED_MAPS:
        shown = map_ if isinstance(map_, str) else type(map_).__name__
        raise ValueError(
            f"map_seeds needs a seeded preset map, one of {list(SEEDED_MAPS)}; got map={shown!r}"
        )
    if "seed" in map_options:
        raise ValueError("map_seeds and map_options['seed'] both set the layout; give one of them")
    if isinstance(seeds, np.ndarray):
        seeds = seeds.tolist()
    if isinstance(seeds, str | bytes) or not isinstance(seeds, Sequence) or len(seeds) == 0:
        raise ValueError(f"map_seeds must be a non-empty list of integers >= 0, got {seeds!r}")
    out = []
    for s in seeds:
        if isinstance(s, bool | np.bool_) or not isinstance(s, numbers.Integral) or s < 0:
            raise ValueError(f"map_seeds must hold integers >= 0, got {s!r} in {list(seeds)!r}")
        out.append(int(s))
    return tuple(out)


def check_starts(starts: Any, ids: Sequence[str]) -> dict[str, tuple[float, float]]:
    """Validate a starts mapping (ids known, points finite pairs); returns a plain dict."""
    if not isinstance(starts, Mapping):
        raise ValueError(
            f"starts must be a mapping agent id -> (x, y), got {type(starts).__name__}"
        )
    out = {}
    for k, v in starts.items():
        if k not in ids:
            raise ValueError(f"starts names unknown agent {k!r}; agents: {list(ids)}")
        try:
            x, y = (float(c) for c in v)
        except (TypeError, ValueError):
            raise ValueError(f"starts[{k!r}] must be an (x, y) pair, got {v!r}") from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"starts[{k!r}] must be finite, got {v!r}")
        out[k] = (x, y)
    return out
