"""The benchmark as an API: a matrix of pursuers x evaders x maps x speed ratios x seeds.

:func:`run_benchmark` checks every argument, plays the matrix (in this process, a pool of
fresh worker processes, or as Ray tasks) and returns its episodes and summary table; with
``out_dir`` it also writes ``episodes.csv`` (as episodes finish, so an interrupt keeps
them; ``resume=True`` plays only the missing ones), ``summary.csv``, ``summary.md``, the
heat map ``capture_rate.png`` / ``capture_rate.pdf`` and ``metadata.json`` (the settings,
the env configuration, the versions and the git commit of each run). The command
``pursuit-env benchmark`` (:mod:`agents.commands.benchmark`) is a thin layer over it.

>>> from agents.benchmark import run_benchmark
>>> res = run_benchmark(["PurePursuit"], ["StraightFlee"], ["open"], seeds=2, max_cycles=20)
>>> [(r["pursuer"], r["evader"], r["episodes"]) for r in res.summary]
[('PurePursuit', 'StraightFlee', 2)]

What it takes:

- **Policies**: a spec ``Name`` or ``Name:key=value,...`` (a class of
  :data:`agents.POLICIES`), or a class of one's own by dotted path,
  ``package.module.Class:key=value`` (:func:`agents.make_policy`). For a team of several
  agents, one spec plays every agent (a copy each), or specs joined by ``+`` give one per
  agent in order: ``WavePursuer+PurePursuit`` is ``pursuer_0`` and ``pursuer_1``
  (:func:`team_specs`).
- **Maps**: a preset (``cluttered``, ``maze:cell_size=0.5``, ``cluttered:seed=A..B`` for a
  family of layouts) or a file, ``.txt``, ``.png`` or ``.npy``, with ``cell_size`` as its
  only option (metres per cell, default 1): ``mymap.png:cell_size=0.25``
  (:func:`map_layout`, :func:`pursuit_env.maps.load`).
- **env_kwargs**: any key of :class:`pursuit_env.config.EnvConfig` (team sizes
  ``n_pursuers`` / ``n_evaders``, speeds, ``dt``, ``n_rays``, ``observe_field``, ...) but
  those the benchmark sets itself (:data:`OWN_KEYS`).
- **Speeds**: each speed ratio ``r`` plays the evaders at ``r`` times the pursuer speed
  (``pursuer_speed`` of ``env_kwargs``, default 1 m/s; the fastest pursuer's when it is one
  per agent). ``evader_speed`` in ``env_kwargs`` sets the evader speeds instead, and then
  giving speed ratios too is a conflict (:class:`BenchmarkArgumentError`); the ratio
  recorded is then the fastest evader's speed over the fastest pursuer's.

Its parts: :class:`Job` (one episode) and :func:`play`; the tables (:func:`summarise`,
:func:`markdown`, :func:`heatmap`); ``episodes.csv`` (:data:`COLUMNS`,
:func:`read_episodes`, :func:`write_episodes`; floats written with ``repr``, so they read
back exactly); the runners :func:`run_local` and :func:`run_ray`, which give the same
results. Every episode is seeded on its own, so the tables do not depend on the number of
processes or the order the episodes finish in.
"""

from __future__ import annotations

import csv
import datetime
import difflib
import importlib.metadata
import importlib.util
import itertools
import json
import math
import os
import platform
import re
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future, as_completed
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

import agents
import pursuit_env
from pursuit_env import pursuit_evasion_v0
from pursuit_env.analysis import wilson_interval
from pursuit_env.config import EnvConfig
from pursuit_env.jsonio import write_json
from pursuit_env.maps import load as load_map
from pursuit_env.maps import make_map
from pursuit_env.rollout import run_episode

from ._paths import install_hint
from .base import Policy
from .pool import fresh_worker_pool, stop_workers

__all__ = [
    "COLUMNS",
    "DISTRIBUTIONS",
    "MAP_FILE_TYPES",
    "OWN_KEYS",
    "BenchmarkArgumentError",
    "BenchmarkInterrupted",
    "BenchmarkResult",
    "EpisodeFailed",
    "Job",
    "Result",
    "check_env_kwargs",
    "check_policy",
    "describe",
    "env_config",
    "episode_key",
    "git_commit",
    "heatmap",
    "is_map_file",
    "make_env",
    "map_config",
    "map_layout",
    "markdown",
    "play",
    "read_episodes",
    "run_benchmark",
    "run_local",
    "run_ray",
    "short_label",
    "spec_identity",
    "summarise",
    "team_identity",
    "team_specs",
    "versions",
    "write_episodes",
]


class BenchmarkArgumentError(ValueError):
    """A bad argument of :func:`run_benchmark`, found before the first episode.

    ``argument`` is the parameter it is about (``"maps"``, ``"env_kwargs"``, ...; None for
    one about several), so the command line can name its option.
    """

    def __init__(self, argument: str | None, message: str) -> None:
        super().__init__(f"{argument}: {message}" if argument else message)
        self.argument = argument
        self.message = message


class BenchmarkInterrupted(KeyboardInterrupt):
    """Ctrl-C during the episodes: those that finished are kept (``done`` of ``total``)."""

    def __init__(self, done: int, total: int) -> None:
        super().__init__(f"interrupted: {done} of {total} episodes finished")
        self.done = done
        self.total = total


class EpisodeFailed(RuntimeError):
    """An episode raised: no new one was started; those that finished are kept (in
    ``episodes.csv`` with an ``out_dir``, so ``resume=True`` plays the rest).

    Attributes
    ----------
    failures : list of (Job or None, BaseException)
        The failed episodes (None: a Ray task) and their exceptions.
    done, total : int
        Episodes finished (kept ones included) and in the matrix.
    """

    def __init__(self, failures: list, done: int, total: int) -> None:
        job, exc = failures[0]
        what = describe(job) if job is not None else "a Ray task"
        super().__init__(f"the episode {what} failed: {type(exc).__name__}: {exc}")
        self.failures = failures
        self.done = done
        self.total = total


@dataclass(frozen=True)
class Job:
    """One episode of the matrix: the teams' policy specs (:func:`team_specs`), the map
    spec, the speed ratio (the evaders' speed over the pursuers', unless ``env_kwargs``
    gives ``evader_speed``), the seed, the steps, ``terminate_on_capture``,
    ``observe_field``, what the agents see (``visibility``, ``sensing_radius``,
    ``observe_last_seen``) and any other env configuration keys (``env_kwargs``)."""

    pursuer: str
    evader: str
    map: str
    speed_ratio: float
    seed: int
    max_cycles: int
    terminate_on_capture: bool
    #: The observations carry the field features (for learned policies trained with them).
    observe_field: bool = False
    visibility: str = "full"
    sensing_radius: float | None = None
    observe_last_seen: bool = False
    #: Other :class:`~pursuit_env.config.EnvConfig` keys (team sizes, speeds, ``dt``, ...).
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Result:
    """What one episode did: a row of ``episodes.csv`` (times in s, distances in m).

    With several evaders, ``captured`` means every evader was caught and the capture time
    is the last capture's; the distances are those of the nearest pursuer-evader pair at
    each step. The capture time is NaN without a capture, the survival time then the
    episode's length."""

    pursuer: str
    evader: str
    map: str
    speed_ratio: float
    seed: int
    captured: bool
    capture_time: float
    survival_time: float
    mean_distance: float
    min_distance: float


#: The columns of ``episodes.csv``: the fields of :class:`Result`, in order.
COLUMNS = [f.name for f in fields(Result)]

EpisodeKey = tuple[str, str, str, float, int]


def episode_key(x: Job | Result) -> EpisodeKey:
    """What tells one row of ``episodes.csv`` from another (the rest is in metadata.json)."""
    return (x.pursuer, x.evader, x.map, x.speed_ratio, x.seed)


def build(spec: str, root: str | None = None) -> Policy:
    """The policy of one agent's ``spec``; with ``root``, a relative ``path=`` is taken
    from ``root``, and a dotted path (``package.module.Class``) is imported with ``root``
    at the end of ``sys.path`` (so a module in the folder the benchmark runs in is found,
    in worker processes too; installed modules of the same name come first)."""
    if root is None:
        return agents.from_spec(spec)
    name, kwargs = agents.parse_spec(spec)
    if "path" in kwargs:
        kwargs["path"] = str(Path(root) / Path(kwargs["path"]).expanduser())
    if name not in agents.POLICIES and "." in name and str(root) not in sys.path:
        sys.path.append(str(root))
    return agents.make_policy(name, **kwargs)


#: Where one agent's spec ends and the next one's begins in a team spec: a ``+`` followed
#: by a whole policy name (``Name`` or ``package.module.Class``, then ``:``, ``+`` or the
#: end) and not right after ``=``; so ``1e+3``, ``heading=+inf`` and a path such as
#: ``path=runs/ppo+bc/model.zip`` stay whole.
_TEAM_SEPARATOR = re.compile(r"(?<!=)\+(?=[A-Za-z_][\w.]*(?::|\+|$))")


def team_specs(spec: str, n: int | None = None) -> list[str]:
    """The policy spec of each agent of a team: ``"A+B"`` -> ``["A", "B"]``.

    A single spec plays every agent of the team (a copy each); specs joined by ``+``
    give one per agent, in order (``pursuer_0``, ``pursuer_1``, ...). A ``+`` separates
    two specs where a whole policy name follows it (then ``:``, ``+`` or the end) and no
    ``=`` precedes it; elsewhere (``speed=1e+3``, ``heading=+inf``,
    ``path=runs/ppo+bc/model.zip``) it is part of a value.

    Parameters
    ----------
    spec : str
        A team spec.
    n : int, optional
        The team size: a single spec is repeated ``n`` times, and a list of another
        length is refused.

    Raises
    ------
    ValueError
        An empty spec between ``+`` signs, or as many specs as neither 1 nor ``n``.
    """
    pieces = _TEAM_SEPARATOR.split(spec)
    if any(not p for p in pieces) or spec.endswith("+"):
        raise ValueError(f"team spec {spec!r} has an empty policy spec around a '+'")
    if n is None:
        return pieces
    if len(pieces) == 1:
        return pieces * n
    if len(pieces) != n:
        raise ValueError(
            f"{spec!r} gives {len(pieces)} policies for a team of {n}; give one spec for "
            f"the whole team, or {n} joined by '+' (one per agent, in order)"
        )
    return pieces


#: The map files :func:`map_layout` takes besides presets (:func:`pursuit_env.maps.load`).
MAP_FILE_TYPES = (".txt", ".png", ".npy")


def is_map_file(name: str) -> bool:
    """Whether the name of a map spec is a file (ends in one of :data:`MAP_FILE_TYPES`)."""
    return Path(name).suffix.lower() in MAP_FILE_TYPES


def map_layout(spec: str, seed: int) -> tuple[str, dict[str, Any]]:
    """The preset (or map file) and its options that the map spec ``spec`` gives the
    episode seeded ``seed``.

    A spec is ``NAME`` or ``NAME:key=value,...`` with the preset's options, e.g.
    ``cluttered:seed=7`` (one layout) or ``maze:cell_size=0.5``. ``seed=A..B`` is a
    family of layouts, for evaluation on maps a policy never trained on: the episode
    seeded ``s`` plays layout ``A + s mod (B - A + 1)``, so ``B - A + 1`` consecutive
    seeds play every layout once. A name ending in ``.txt``, ``.png`` or ``.npy`` is a
    map file (one character, pixel or element a cell), whose one option is
    ``cell_size`` (metres per cell, default 1).

    Raises
    ------
    ValueError
        A malformed spec or range, or a map file with another option than ``cell_size``
        (a preset's options are checked when the map is built).
    """
    name, _, rest = spec.partition(":")
    options: dict[str, Any] = {}
    for item in filter(None, rest.split(",")):
        key, eq, val = item.partition("=")
        if not eq or not key:
            raise ValueError(f"bad option {item!r} in map spec {spec!r}; use key=value")
        if key == "seed" and ".." in val:
            lo, _, hi = val.partition("..")
            try:
                a, b = int(lo), int(hi)
            except ValueError:
                raise ValueError(
                    f"map spec {spec!r}: seed range {val!r} must be A..B with integers A <= B"
                ) from None
            if not 0 <= a <= b:
                raise ValueError(f"map spec {spec!r}: seed range {val!r} needs 0 <= A <= B")
            options[key] = a + seed % (b - a + 1)
            continue
        options[key] = agents.parse_spec(f"x:{key}={val}")[1][key]
    if is_map_file(name) and set(options) - {"cell_size"}:
        raise ValueError(
            f"map file {name!r} takes the option cell_size only (metres per cell, default "
            f"1), got {sorted(options)}"
        )
    return name, options


def map_config(spec: str, seed: int, root: str | None = None) -> dict[str, Any]:
    """The ``map`` (and ``map_options``) keys of the env config for the map spec ``spec``
    and the episode seeded ``seed``: a preset's name and options, or the
    :class:`~pursuit_env.workspace.Workspace` read from a map file (a relative path is
    taken from ``root``, default the working directory).

    Raises
    ------
    ValueError
        A bad spec (:func:`map_layout`), or a map file that cannot be read or is refused.
    """
    name, options = map_layout(spec, seed)
    if not is_map_file(name):
        return {"map": name, "map_options": options}
    path = Path(name).expanduser()
    if root is not None:
        path = Path(root) / path
    try:
        return {"map": load_map(path, **options)}
    except OSError as e:
        raise ValueError(f"cannot read map file {name!r}: {e.strerror or e}") from None


#: Env configuration keys the benchmark sets itself, with where they are given instead.
OWN_KEYS = {
    "map": "the maps",
    "map_options": "the maps (preset:key=value,...)",
    "map_seeds": "the maps (preset:seed=A..B)",
    "max_cycles": "max_cycles (--max-cycles)",
    "terminate_on_capture": "terminate_on_capture (--no-terminate)",
    "render_mode": "nothing (a benchmark renders no episode)",
}

#: Env configuration keys that :class:`Job` holds as fields of its own.
_JOB_KEYS = ("observe_field", "visibility", "sensing_radius", "observe_last_seen")


def check_env_kwargs(env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """``env_kwargs`` checked: known :class:`EnvConfig` keys not in :data:`OWN_KEYS`, JSON
    values, each value valid; returned as plain JSON data (tuples become lists).

    Raises
    ------
    ValueError
        Naming the key and what is allowed (the config's own checks for the values).
    """
    if not isinstance(env_kwargs, Mapping):
        raise ValueError(
            f"must be a mapping of env configuration keys, got {type(env_kwargs).__name__}"
        )
    allowed = [f.name for f in fields(EnvConfig) if f.name not in OWN_KEYS]
    for key in env_kwargs:
        if key in OWN_KEYS:
            raise ValueError(f"{key!r} is set by {OWN_KEYS[key]}, not here")
        if key not in allowed:
            close = difflib.get_close_matches(key, allowed, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(
                f"unknown env configuration key {key!r}{hint}; allowed: {', '.join(allowed)}"
            )
    try:
        plain = json.loads(json.dumps(dict(env_kwargs), allow_nan=False))
    except (TypeError, ValueError) as e:
        raise ValueError(f"values must be JSON data (numbers, strings, lists, ...): {e}") from None
    try:
        EnvConfig(**plain)
    except (TypeError, ValueError) as e:
        raise ValueError(str(e)) from None
    return plain


def _fastest(speed: Any) -> float:
    return float(max(speed)) if isinstance(speed, list | tuple) else float(speed)


def env_config(job: Job, root: str | None = None) -> dict[str, Any]:
    """The keyword arguments of ``job``'s env (:class:`pursuit_env.config.EnvConfig`).

    The pursuers run ``pursuer_speed`` of ``job.env_kwargs`` (default 1 m/s) and the
    evaders ``speed_ratio`` times the fastest pursuer's speed, unless ``job.env_kwargs``
    gives ``evader_speed``.
    """
    bad = sorted(set(job.env_kwargs) & (set(OWN_KEYS) | set(_JOB_KEYS)))
    if bad:
        raise ValueError(f"Job.env_kwargs holds {bad}, which the Job sets itself")
    cfg: dict[str, Any] = {
        **map_config(job.map, job.seed, root),
        "max_cycles": job.max_cycles,
        "terminate_on_capture": job.terminate_on_capture,
        "observe_field": job.observe_field,
        "visibility": job.visibility,
        "sensing_radius": job.sensing_radius,
        "observe_last_seen": job.observe_last_seen,
        "pursuer_speed": 1.0,
        **job.env_kwargs,
    }
    if "evader_speed" not in job.env_kwargs:
        cfg["evader_speed"] = job.speed_ratio * _fastest(cfg["pursuer_speed"])
    return cfg


def make_env(job: Job, root: str | None = None) -> Any:
    """The env of ``job``'s episode (:func:`env_config`) on the layout its map spec gives
    its seed (:func:`map_layout`)."""
    return pursuit_evasion_v0.parallel_env(**env_config(job, root))


def play(job: Job, root: str | None = None) -> Result:
    """Play one episode of ``job`` (policy and map paths relative to ``root``, default the
    cwd): one policy per agent, built from the team specs (:func:`team_specs`)."""
    env = make_env(job, root)
    cfg = env.config
    policies = {}
    for team, spec, n in (
        ("pursuer", job.pursuer, cfg.n_pursuers),
        ("evader", job.evader, cfg.n_evaders),
    ):
        for k, one in enumerate(team_specs(spec, n)):
            policies[f"{team}_{k}"] = build(one, root)
    ep = run_episode(env, policies, seed=job.seed)
    d = ep.min_distance
    cap = ep.capture_time
    return Result(
        job.pursuer,
        job.evader,
        job.map,
        job.speed_ratio,
        job.seed,
        cap is not None,
        math.nan if cap is None else cap,
        float(ep.times[-1]) if cap is None else cap,
        float(np.nanmean(d)),
        float(np.nanmin(d)),
    )


def summarise(results: list[Result]) -> list[dict]:
    """One row per cell (pursuer, evader, map, speed ratio), in the order of ``results``:
    the capture rate with its Wilson 95% interval, the median capture time, the mean and
    smallest distance and the mean survival time."""
    keys = []
    for r in results:
        k = (r.pursuer, r.evader, r.map, r.speed_ratio)
        if k not in keys:
            keys.append(k)
    rows = []
    for k in keys:
        rs = [r for r in results if (r.pursuer, r.evader, r.map, r.speed_ratio) == k]
        caps = [r.capture_time for r in rs if r.captured]
        lo, hi = wilson_interval(len(caps), len(rs))
        rows.append(
            {
                "pursuer": k[0],
                "evader": k[1],
                "map": k[2],
                "speed_ratio": k[3],
                "episodes": len(rs),
                "capture_rate": len(caps) / len(rs),
                "capture_rate_lo": lo,
                "capture_rate_hi": hi,
                "median_capture_time": float(np.median(caps)) if caps else math.nan,
                "mean_distance": float(np.mean([r.mean_distance for r in rs])),
                "min_distance": float(np.min([r.min_distance for r in rs])),
                "mean_survival_time": float(np.mean([r.survival_time for r in rs])),
            }
        )
    return rows


def markdown(rows: list[dict]) -> str:
    """The :func:`summarise` rows as a Markdown table (``summary.md``)."""
    out = [
        "| pursuer | evader | map | v_e / v_p | captured (95% CI) | median time to capture | mean distance | min distance | mean survival |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        med = "-" if math.isnan(r["median_capture_time"]) else f"{r['median_capture_time']:.1f} s"
        out.append(
            f"| {r['pursuer']} | {r['evader']} | {r['map']} | {r['speed_ratio']:g} | "
            f"{round(r['capture_rate'] * r['episodes'])}/{r['episodes']} "
            f"({r['capture_rate_lo']:.2f}-{r['capture_rate_hi']:.2f}) | {med} | "
            f"{r['mean_distance']:.2f} m | {r['min_distance']:.2f} m | {r['mean_survival_time']:.1f} s |"
        )
    return "\n".join(out)


def short_label(spec: str, width: int = 20) -> str:
    """A policy or map spec as a figure label: the class name (a dotted path's last part),
    then one parameter a line, a ``path`` as its file name, each line wrapped at
    ``width`` characters; the agents of a team spec one below the other, joined by ``+``."""
    blocks = []
    for one in _TEAM_SEPARATOR.split(spec):
        name, _, rest = one.partition(":")
        name = Path(name).name if is_map_file(name) else name.rpartition(".")[2]
        lines = [name]
        for item in filter(None, rest.split(",")):
            key, _, val = item.partition("=")
            lines.append(f"{key}={Path(val).name if key == 'path' else val}")
        wrapped = [w for ln in lines for w in textwrap.wrap(ln, width, break_on_hyphens=False)]
        blocks.append("\n".join(wrapped or [one]))
    return "\n+ ".join(blocks)


def _distinct_labels(specs: Sequence[str], width: int) -> list[str]:
    """:func:`short_label` of each spec, or the whole spec wrapped where two would read
    the same (``path=a/model.zip`` and ``path=b/model.zip``)."""
    labels = [short_label(s, width) for s in specs]
    return [
        lab if labels.count(lab) == 1 else "\n".join(textwrap.wrap(s, width)) or s
        for s, lab in zip(specs, labels, strict=True)
    ]


def heatmap(rows: list[dict], path: Path, formats: Sequence[str] = ("png", "pdf")) -> list[Path]:
    """The capture rate of every cell as a heat map: a panel per map and speed ratio,
    pursuers down, evaders across, each cell its rate and Wilson 95% interval
    (``0.45 [0.25, 0.66]``), the episodes per cell in the caption.

    Labels of any length stay readable (:func:`short_label`: wrapped, one parameter a
    line, paths as file names); the figure grows with them.

    Parameters
    ----------
    rows : list of dict
        :func:`summarise` rows.
    path : Path
        Where it goes; its suffix is replaced by each of ``formats``.
    formats : sequence of str
        File types for matplotlib (``"png"`` at 200 dpi, ``"pdf"``, ``"svg"``, ...).

    Returns
    -------
    list of Path
        The files written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = sorted({(r["map"], r["speed_ratio"]) for r in rows})
    pursuers = list(dict.fromkeys(r["pursuer"] for r in rows))
    evaders = list(dict.fromkeys(r["evader"] for r in rows))
    ylabels = _distinct_labels(pursuers, 20)
    xlabels = _distinct_labels(evaders, 22)
    char = 0.065  # inches per character at 7 pt
    ylab_w = max(len(ln) for lab in ylabels for ln in lab.split("\n")) * char + 0.5
    xlab_h = max(lab.count("\n") + 1 for lab in xlabels) * 0.13 + 0.45
    cell_w = max(1.0, max(len(ln) for lab in xlabels for ln in lab.split("\n")) * char + 0.1)
    cell_h = max(0.6, max(lab.count("\n") + 1 for lab in ylabels) * 0.13 + 0.15)
    panel_w = cell_w * len(evaders)
    fig, axes = plt.subplots(
        1,
        len(panels),
        figsize=(
            ylab_w + (panel_w + 0.25) * len(panels) + 1.1,
            1.0 + xlab_h + cell_h * len(pursuers),
        ),
        squeeze=False,
        constrained_layout=True,
    )
    im = None
    for k, (ax, (m, ratio)) in enumerate(zip(axes[0], panels, strict=True)):
        grid = np.full((len(pursuers), len(evaders)), np.nan)
        text = {}
        for r in rows:
            if (r["map"], r["speed_ratio"]) == (m, ratio):
                i, j = pursuers.index(r["pursuer"]), evaders.index(r["evader"])
                grid[i, j] = r["capture_rate"]
                text[i, j] = (
                    f"{r['capture_rate']:.2f}\n"
                    f"[{r['capture_rate_lo']:.2f}, {r['capture_rate_hi']:.2f}]"
                )
        im = ax.imshow(grid, vmin=0, vmax=1, cmap="RdYlGn", aspect="auto")
        for (i, j), t in text.items():  # white where the colour map is dark
            dark = grid[i, j] < 0.2 or grid[i, j] > 0.85
            ax.text(j, i, t, ha="center", va="center", fontsize=7, color="w" if dark else "k")
        ax.set_xticks(range(len(evaders)), xlabels, fontsize=7)
        ax.set_yticks(range(len(pursuers)), ylabels if k == 0 else [], fontsize=7)
        ax.set_xlabel("evader", fontsize=8)
        if k == 0:
            ax.set_ylabel("pursuer", fontsize=8)
        ax.set_title(
            "\n".join(
                [
                    *textwrap.wrap(", ".join(short_label(m, 60).split("\n")), 40),
                    f"v_e / v_p = {ratio:g}",
                ]
            ),
            fontsize=8,
        )
    bar = fig.colorbar(im, ax=axes[0].tolist(), shrink=0.9)
    bar.set_label("capture rate", fontsize=8)
    bar.ax.tick_params(labelsize=7)
    ns = sorted({r["episodes"] for r in rows})
    n = f"{ns[0]}" if len(ns) == 1 else f"{ns[0]}-{ns[-1]}"
    # wrapped to the figure's width (about 0.075 in a character at 9 pt): never clipped
    title = f"Capture rate with its Wilson 95% interval; n = {n} episodes per cell"
    width = max(20, int(fig.get_figwidth() / 0.075))
    fig.suptitle("\n".join(textwrap.wrap(title, width)), fontsize=9)
    out = []
    for fmt in formats:
        target = Path(path).with_suffix(f".{fmt}")
        fig.savefig(target, dpi=200 if fmt == "png" else None, bbox_inches="tight")
        out.append(target)
    plt.close(fig)
    return out


# --- episodes.csv ---------------------------------------------------------------------------


def _parse_bool(text: str) -> bool:
    if text not in ("True", "False"):
        raise ValueError(f"expected True or False, got {text!r}")
    return text == "True"


#: How each column of ``episodes.csv`` reads back (csv writes floats with repr: exact).
_PARSE: dict[str, Callable[[str], Any]] = {
    "str": str,
    "int": int,
    "float": float,
    "bool": _parse_bool,
}


def result_of_row(row: dict[str, str]) -> Result:
    """The :class:`Result` of one ``episodes.csv`` row (ValueError naming a bad column)."""
    values = {}
    for f in fields(Result):
        try:
            values[f.name] = _PARSE[str(f.type)](row[f.name])
        except (TypeError, ValueError) as e:
            raise ValueError(f"column {f.name}: {e}") from None
    return Result(**values)


def read_episodes(path: Path) -> list[Result]:
    """The episodes recorded in ``path``.

    A last line without its newline is a row whose write was cut short (the process was
    killed mid-row): it is cut off the file, and its episode is played again.

    Raises
    ------
    ValueError
        The header is not :data:`COLUMNS`, a row does not parse, or an episode is there twice.
    """
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        keep = data.rfind(b"\n") + 1
        with open(path, "r+b") as fh:
            fh.truncate(keep)
        data = data[:keep]
        print(f"note: cut an incomplete last row off {path}", file=sys.stderr)
    lines = data.decode("utf-8").splitlines()
    if not lines:
        return []
    reader = csv.DictReader(lines)
    if reader.fieldnames != COLUMNS:
        raise ValueError(f"{path} has the columns {reader.fieldnames}, expected {COLUMNS}")
    out: list[Result] = []
    seen: set[EpisodeKey] = set()
    for line, row in enumerate(reader, start=2):
        try:
            r = result_of_row(row)
        except ValueError as e:
            raise ValueError(f"{path}, line {line}: {e}") from None
        if episode_key(r) in seen:
            raise ValueError(f"{path}, line {line}: episode {describe(r)} is there twice")
        seen.add(episode_key(r))
        out.append(r)
    return out


def write_episodes(path: Path, results: Sequence[Result]) -> None:
    """Write ``results`` to ``path`` in their order, through a temporary file (atomic)."""
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(asdict(r) for r in results)
    tmp.replace(path)


def describe(x: Job | Result) -> str:
    """One episode in words, for messages."""
    return f"{x.pursuer} vs {x.evader} on {x.map} at v_e/v_p = {x.speed_ratio:g}, seed {x.seed}"


def spec_identity(spec: str, root: str) -> tuple:
    """What makes two policy specs the same policy: the name and the parameters by value
    (``speed=1`` is ``speed=1.0``, the order does not count), a ``path`` resolved.

    A name and the dotted path of the same class are the same (``WavePursuer`` and
    ``agents.pursuers.WavePursuer``). A parameter spelled out at its default value is not
    recognised (that would need every policy's defaults): ``WavePursuer`` and
    ``WavePursuer:damping=12`` are two policies.
    """
    name, kwargs = agents.parse_spec(spec)
    if name in agents.POLICIES or "." in name:
        try:
            cls = agents.policy_class(name)
            name = f"{cls.__module__}.{cls.__qualname__}"
        except ValueError:  # refused when the policy is built, with the reason
            pass
    items = []
    for k, v in kwargs.items():
        if k == "path":
            v = str((Path(root) / Path(v).expanduser()).resolve())
        items.append((k, (type(v) is bool, v)))  # True == 1 in Python; not here
    return (name, frozenset(items))


def team_identity(spec: str, n: int, root: str) -> tuple:
    """What makes two team specs the same team: :func:`spec_identity` of each agent's spec
    (so for a team of two, ``A`` is ``A+A``)."""
    return tuple(spec_identity(s, root) for s in team_specs(spec, n))


# --- running --------------------------------------------------------------------------------


Failures = list[tuple[Job | None, BaseException]]


def run_local(
    jobs: list[Job], processes: int, root: str, on_result: Callable[[Result], None]
) -> Failures:
    """Play ``jobs`` (in this process, or a pool of ``processes``), ``on_result`` as each ends.

    After the first failure no new episode starts; the ones under way finish and are kept.
    Returns the failed jobs with their exceptions. Ctrl-C stops the workers and raises
    ``KeyboardInterrupt``.
    """
    failures: Failures = []
    if processes == 1 or len(jobs) <= 1:
        for j in jobs:
            try:
                r = play(j, root)
            except Exception as e:
                failures.append((j, e))
                break
            on_result(r)
        return failures
    with fresh_worker_pool(min(processes, len(jobs)), ignore_interrupts=True) as ex:
        futures: dict[Future, Job] = {ex.submit(play, j, root): j for j in jobs}
        try:
            for fut in as_completed(futures):
                if fut.cancelled():
                    continue
                exc = fut.exception()
                if exc is None:
                    on_result(fut.result())
                    continue
                failures.append((futures[fut], exc))
                for f in futures:
                    f.cancel()
        except BaseException:  # Ctrl-C, or on_result failing (a full disk)
            stop_workers(ex)
            raise
    return failures


def play_task(job: dict, root: str) -> dict:
    """A Ray task's body: :func:`play` on plain data (dicts pickle the same everywhere)."""
    return asdict(play(Job(**job), root))


def run_ray(
    jobs: list[Job],
    num_cpus: int,
    address: str | None = None,
    ship_code: bool = False,
    on_result: Callable[[Result], None] | None = None,
    root: str | None = None,
) -> tuple[list[Result], int]:
    """Play ``jobs`` as Ray tasks (one CPU each); results in job order, and the CPUs used.

    Connects to ``address`` (a running cluster) or starts a local instance with
    ``num_cpus`` CPUs, and shuts down what it started. ``on_result`` is called as each
    episode finishes (in the order they finish). Relative paths in the specs are taken
    from ``root`` (default the working directory); on a cluster every node must see them.
    """
    from agents.rllib import init_ray

    ray, started = init_ray(address, num_cpus, ship_code=ship_code, rllib=False)
    try:
        task = ray.remote(num_cpus=1)(play_task)
        root = os.getcwd() if root is None else root
        refs = [task.remote(asdict(j), root) for j in jobs]
        index = {ref: i for i, ref in enumerate(refs)}
        results: list[Result | None] = [None] * len(refs)

        def completed():  # in batches: one wait per result is quadratic in 10^4 tasks
            pending = list(refs)
            while pending:
                n = min(len(pending), 64)
                done, pending = ray.wait(pending, num_returns=n, timeout=0.5)
                yield from done

        for ref in completed():
            r = results[index[ref]] = Result(**ray.get(ref))
            if on_result is not None:
                on_result(r)
        cpus = int(ray.cluster_resources().get("CPU", 0))
    finally:
        if started:
            ray.shutdown()
    return results, cpus


def progress(total: int) -> Any:
    """A progress bar on stderr with ``update()`` and ``close()`` (tqdm, when installed)."""
    try:
        from tqdm import tqdm

        return tqdm(total=total, desc="episodes", file=sys.stderr)
    except ImportError:  # pragma: no cover - tqdm comes with the train extra

        class _Silent:
            def update(self, n: int = 1) -> None:
                pass

            def close(self) -> None:
                pass

        return _Silent()


# --- what a run records -----------------------------------------------------------------------

#: The distributions whose versions :func:`versions` records (None where not installed).
DISTRIBUTIONS = (
    "numpy",
    "scipy",
    "gymnasium",
    "pettingzoo",
    "numba",
    "matplotlib",
    "torch",
    "stable-baselines3",
    "sb3-contrib",
    "ray",
)


def versions() -> dict[str, str | None]:
    """The versions a run depends on: the package, Python, and :data:`DISTRIBUTIONS`
    (None: not installed). Read from the installed metadata, so nothing is imported."""
    out: dict[str, str | None] = {
        "pursuit_env": pursuit_env.__version__,
        "python": platform.python_version(),
    }
    for dist in DISTRIBUTIONS:
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            out[dist] = None
    return out


def git_commit() -> dict[str, Any]:
    """The git commit of the code that runs: ``{"commit": sha, "dirty": bool}`` (dirty:
    tracked files differ from the commit), or ``{"commit": None, "reason": why}`` when the
    package is not a git checkout (an installed package) or git cannot tell."""
    src = Path(agents.__file__).resolve().parent.parent

    def git(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            ["git", "-C", str(src), *args], capture_output=True, text=True, timeout=20
        )

    try:
        top = git("rev-parse", "--show-toplevel")
        if top.returncode != 0 or Path(top.stdout.strip()).resolve() != src:
            return {"commit": None, "reason": f"not a git checkout (the package is at {src})"}
        head = git("rev-parse", "HEAD")
        status = git("status", "--porcelain", "--untracked-files=no")
    except FileNotFoundError:
        return {"commit": None, "reason": "git is not installed"}
    except (OSError, subprocess.SubprocessError) as e:
        return {"commit": None, "reason": f"git failed: {type(e).__name__}: {e}"}
    if head.returncode != 0:
        reason = " ".join(head.stderr.split()) or "no commit"
        return {"commit": None, "reason": f"git rev-parse HEAD failed: {reason}"}
    return {"commit": head.stdout.strip(), "dirty": bool(status.stdout.strip())}


def _config_record(env: Any) -> dict[str, Any]:
    """An env's configuration as JSON data (a map file's Workspace as its name)."""
    out = {}
    for k, v in vars(env.config).items():
        out[k] = v.name if hasattr(v, "occupancy") else v
    return out


# --- the run -----------------------------------------------------------------------------------


@dataclass
class BenchmarkResult:
    """What :func:`run_benchmark` returns.

    Attributes
    ----------
    episodes : list of Result
        Every episode of the matrix, in its order (pursuer, evader, map, ratio, seed).
    summary : list of dict
        One row per cell (:func:`summarise`).
    metadata : dict
        What ``metadata.json`` holds (also without an ``out_dir``).
    played, kept : int
        Episodes played by this call, and kept from an earlier run (``resume``).
    elapsed_s : float
    out_dir : Path or None
    ray_cpus : int
        The CPUs of the Ray cluster (``backend="ray"``), else 0.
    """

    episodes: list[Result]
    summary: list[dict]
    metadata: dict
    played: int
    kept: int
    elapsed_s: float
    out_dir: Path | None = None
    ray_cpus: int = 0

    @property
    def table(self) -> str:
        """The summary as a Markdown table (``summary.md``)."""
        return markdown(self.summary)


#: Episode settings added after runs were made, with what a run without them played.
LATER_KEYS = {
    "observe_field": False,
    "visibility": "full",
    "sensing_radius": None,
    "observe_last_seen": False,
    "env_kwargs": {},
}

#: The files of a finished run besides episodes.csv and metadata.json.
TABLE_FILES = ("summary.csv", "summary.md", "capture_rate.png", "capture_rate.pdf")


def _error(argument: str | None, message: str) -> BenchmarkArgumentError:
    return BenchmarkArgumentError(argument, " ".join(message.split()))


def _why(e: BaseException) -> str:
    text = " ".join(str(e).split())
    if isinstance(e, ValueError | TypeError):
        return text or type(e).__name__
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def _refuse_duplicates(argument: str, values: Sequence, identity: Callable = lambda v: v) -> None:
    first: dict = {}
    for v in values:
        k = identity(v)
        if k in first:
            a, b = (f"{x:g}" if isinstance(x, float) else repr(x) for x in (first[k], v))
            same = f"{b} is given twice" if a == b else f"{a} and {b} are the same"
            raise _error(
                argument,
                f"{same}; give each once (a repeated value would count a cell's episodes twice)",
            )
        first[k] = v


def _count(argument: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
        raise _error(argument, f"must be an integer >= {low}, got {value!r}")
    return int(value)


def _check_speed_ratios(
    speed_ratios: Sequence[float] | None, env_kwargs: Mapping[str, Any]
) -> list[float]:
    """The speed ratios of the run (see the module docstring for the precedence)."""
    if "evader_speed" in env_kwargs:
        if speed_ratios is not None:
            raise _error(
                "speed_ratios",
                "conflicts with evader_speed in env_kwargs: both set the evader speed; give "
                "speed ratios (times the pursuer speed) or evader_speed, not both",
            )
        return [
            _fastest(env_kwargs["evader_speed"]) / _fastest(env_kwargs.get("pursuer_speed", 1.0))
        ]
    ratios = [1.0] if speed_ratios is None else list(speed_ratios)
    if not ratios:
        raise _error("speed_ratios", "needs at least one ratio")
    for r in ratios:
        if isinstance(r, bool) or not isinstance(r, int | float) or not math.isfinite(r) or r <= 0:
            raise _error("speed_ratios", f"must be finite numbers > 0, got {r!r}")
    return [float(r) for r in ratios]


def check_policy(
    spec: str,
    agent_id: str,
    envs: Mapping[str, Any],
    *,
    root: str | None = None,
    seed: int = 0,
    label: str | None = None,
) -> Policy:
    """The policy of one agent's ``spec``, checked before any episode is played.

    It is built (:func:`build`, with ``root`` for relative paths and modules of one's
    own), must play the team of ``agent_id``, and is reset as ``agent_id`` on every env of
    ``envs`` (map name -> env, the name said in an error, none if empty; some parameters
    are checked only at reset, such as a learned model's observation layout).

    Raises
    ------
    ValueError
        One line naming the spec (or ``label``) and why, whatever the policy raised (a
        class of one's own may raise anything).
    """
    where = spec if label is None else label
    team = agent_id.split("_")[0]
    try:
        policy = build(spec, root)
    except Exception as e:
        raise ValueError(f"{where}: {_why(e)}") from None
    plays = getattr(policy, "team", "any")
    if plays not in ("any", team):
        raise ValueError(f"{where} plays the {plays} team, not the {team}s")
    for m, env in envs.items():
        env.reset(seed=seed)
        try:
            policy.reset(env, agent_id, rng=np.random.default_rng(0))
        except Exception as e:
            on = f" on map {m}" if m else ""
            raise ValueError(f"{spec}{on}: {_why(e)}") from None
    return policy


def _check_policies(
    option: str,
    team: str,
    specs: Sequence[str],
    n: int,
    envs: Mapping[str, Any],
    root: str,
    seed_offset: int,
) -> None:
    """Every team spec parses, fits the team, builds, plays ``team`` and resets on each map."""
    for spec in specs:
        try:
            per_agent = team_specs(spec, n)
        except ValueError as e:
            raise _error(option, f"{e} ({team}s: n_{team}s={n})") from None
        for k, one in enumerate(per_agent):
            label = spec if one == spec else f"{spec}: {one}"
            try:
                check_policy(one, f"{team}_{k}", envs, root=root, seed=seed_offset, label=label)
            except ValueError as e:
                raise _error(option, str(e)) from None


def _make_out_dir(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise _error("out_dir", f"cannot create {str(out)!r}: {e.strerror or e}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise _error("out_dir", f"{str(out)!r} is not writable")


def _resume_from(
    settings: dict, out: Path, jobs: list[Job]
) -> tuple[dict[EpisodeKey, Result], list[dict]]:
    """The episodes ``resume`` keeps, and the earlier runs from metadata.json."""
    log, meta_path = out / "episodes.csv", out / "metadata.json"
    if not log.exists():
        return {}, []
    try:
        old = read_episodes(log)
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise _error("resume", str(e)) from None
    if not old:
        return {}, []
    try:
        meta = json.loads(meta_path.read_text())
        recorded = meta["episode_settings"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise _error(
            "resume",
            f"{meta_path} does not say how the episodes in {log} were played "
            f"({type(e).__name__}: {e}); use another output folder",
        ) from None
    differ = [
        f"{k}={recorded.get(k, LATER_KEYS.get(k))!r} there, {v!r} here"
        for k, v in settings.items()
        if recorded.get(k, LATER_KEYS.get(k)) != v
    ]
    if differ:
        raise _error(
            "resume",
            f"{log} was played with other settings ({'; '.join(differ)}); resume with the "
            "same ones or use another output folder",
        )
    wanted = {episode_key(j) for j in jobs}
    extra = [r for r in old if episode_key(r) not in wanted]
    if extra:
        raise _error(
            "resume",
            f"{log} holds {len(extra)} episode(s) this run would not play, e.g. "
            f"{describe(extra[0])}; resume with arguments that include them",
        )
    runs = meta.get("runs", [])
    return {episode_key(r): r for r in old}, runs if isinstance(runs, list) else []


def _refuse_to_replace_unfinished(out: Path) -> None:
    log = out / "episodes.csv"
    try:
        status = json.loads((out / "metadata.json").read_text())["runs"][-1]["status"]
        n = log.read_bytes().count(b"\n") - 1
    except (OSError, ValueError, KeyError, IndexError, TypeError):
        return
    if status != "complete" and n > 0:
        raise _error(
            "out_dir",
            f"{log} holds {n} episode(s) of an unfinished run ({status}); pass --resume to play "
            "the rest, or remove it to start again",
        )


def run_benchmark(
    pursuers: Sequence[str] = ("WavePursuer", "HarmonicPursuer"),
    evaders: Sequence[str] = ("HarmonicEvader", "RandomEvader"),
    maps: Sequence[str] = ("cluttered",),
    *,
    seeds: int = 10,
    seed_offset: int = 0,
    speed_ratios: Sequence[float] | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    max_cycles: int = 500,
    terminate_on_capture: bool = True,
    processes: int = 1,
    backend: str = "process",
    address: str | None = None,
    ship_code: bool = False,
    out_dir: str | Path | None = None,
    resume: bool = False,
    plot: bool = True,
    figure_formats: Sequence[str] = ("png", "pdf"),
    progress_bar: bool = False,
    root: str | Path | None = None,
    command: str | None = None,
) -> BenchmarkResult:
    """Play the matrix pursuers x evaders x maps x speed ratios x seeds and summarise it.

    Every argument is checked before the first episode (each policy is built and reset on
    each map); a bad one raises :class:`BenchmarkArgumentError` naming it and what is
    allowed. Seeds are ``seed_offset .. seed_offset + seeds - 1`` in every cell.

    Parameters
    ----------
    pursuers, evaders : sequence of str
        Team specs: a policy spec (``Name:key=value,...`` or ``package.module.Class:...``)
        for every agent of the team, or one per agent joined by ``+``
        (:func:`team_specs`). Each is a row (a column) of the tables.
    maps : sequence of str
        Map specs: presets with options, families of layouts, or ``.txt`` / ``.png`` /
        ``.npy`` files (:func:`map_layout`).
    seeds : int
        Episodes per cell.
    seed_offset : int
        The first seed.
    speed_ratios : sequence of float, optional
        Evader speed over pursuer speed, one cell each (default ``[1]``). Refused together
        with ``evader_speed`` in ``env_kwargs``.
    env_kwargs : mapping, optional
        Env configuration keys (:class:`pursuit_env.config.EnvConfig`) but
        :data:`OWN_KEYS`: ``n_pursuers``, ``n_evaders``, ``pursuer_speed``,
        ``evader_speed``, ``dt``, ``capture_radius``, ``n_rays``, ``observe_field``,
        ``visibility``, ...
    max_cycles : int
        Steps per episode.
    terminate_on_capture : bool
        False keeps a captured evader playing (lock experiments).
    processes : int
        1 plays in this process; more, in a pool of fresh worker processes; with
        ``backend="ray"``, the CPUs of a new local Ray instance.
    backend : {"process", "ray"}
    address : str, optional
        With ``backend="ray"``: a running cluster to join.
    ship_code : bool
        With ``backend="ray"``: upload the packages to the cluster's workers.
    out_dir : str or Path, optional
        Where the files go (``episodes.csv`` as episodes finish, then ``summary.csv``,
        ``summary.md``, the heat map and ``metadata.json``); None writes nothing.
    resume : bool
        Play only the episodes not yet in ``out_dir/episodes.csv`` (same settings).
        Without it, a finished run there is replaced and an unfinished one refused.
    plot : bool
        Write the heat map (:func:`heatmap`, needs matplotlib) in ``figure_formats``.
    progress_bar : bool
        A progress bar on stderr.
    root : str or Path, optional
        Where relative ``path=`` values and map files are taken from (default the
        working directory).
    command : str, optional
        The command line recorded in ``metadata.json``.

    Returns
    -------
    BenchmarkResult

    Raises
    ------
    BenchmarkArgumentError
        A bad argument (nothing was played).
    EpisodeFailed
        An episode raised; the finished ones are kept.
    KeyboardInterrupt
        Interrupted; the finished ones are kept (``metadata.json`` says so).
    """
    root = os.getcwd() if root is None else str(root)
    pursuers, evaders, maps = list(pursuers), list(evaders), list(maps)
    for argument, values in (("pursuers", pursuers), ("evaders", evaders), ("maps", maps)):
        if not values or not all(isinstance(v, str) for v in values):
            raise _error(argument, f"must be a non-empty list of specs (strings), got {values!r}")
    seeds = _count("seeds", seeds, 1)
    seed_offset = _count("seed_offset", seed_offset, 0)
    max_cycles = _count("max_cycles", max_cycles, 1)
    processes = _count("processes", processes, 1)
    if backend not in ("process", "ray"):
        raise _error("backend", f"must be 'process' or 'ray', got {backend!r}")
    if backend != "ray" and (address or ship_code):
        raise _error("backend", "address and ship_code go with the ray backend")
    if backend == "ray" and importlib.util.find_spec("ray") is None:
        raise _error("backend", f"ray needs the 'ray' extra ({install_hint('ray')})")
    if plot and out_dir is not None and importlib.util.find_spec("matplotlib") is None:
        raise _error(
            None,
            f"the heat map needs matplotlib (the viz extra: {install_hint('viz')}); "
            "install it, or pass --no-plot (plot=False)",
        )
    if resume and out_dir is None:
        raise _error("resume", "needs an out_dir with the episodes to resume")
    try:
        env_kwargs = check_env_kwargs({} if env_kwargs is None else env_kwargs)
    except ValueError as e:
        raise _error("env_kwargs", str(e)) from None
    ratios = _check_speed_ratios(speed_ratios, env_kwargs)
    job_keys = {k: env_kwargs[k] for k in _JOB_KEYS if k in env_kwargs}
    rest = {k: v for k, v in env_kwargs.items() if k not in _JOB_KEYS}
    n_pursuers = env_kwargs.get("n_pursuers", 1)
    n_evaders = env_kwargs.get("n_evaders", 1)

    def job(p: str, e: str, m: str, r: float, seed: int) -> Job:
        return Job(p, e, m, r, seed, max_cycles, terminate_on_capture, **job_keys, env_kwargs=rest)

    for argument, team, specs, n in (
        ("pursuers", "pursuer", pursuers, n_pursuers),
        ("evaders", "evader", evaders, n_evaders),
    ):
        for spec in specs:
            try:
                for one in team_specs(spec):
                    agents.parse_spec(one)
            except ValueError as e:
                raise _error(argument, str(e)) from None
        try:
            _refuse_duplicates(argument, specs, lambda s: team_identity(s, n, root))  # noqa: B023
        except ValueError as e:
            if isinstance(e, BenchmarkArgumentError):
                raise
            raise _error(argument, f"{e} ({team}s: n_{team}s={n})") from None
    _refuse_duplicates("maps", maps)
    _refuse_duplicates("speed_ratios", ratios)
    envs: dict[str, Any] = {}
    configs = []
    for m in maps:
        try:
            name, options = map_layout(m, seed_offset)
            if not is_map_file(name):
                make_map(name, **options)
        except (TypeError, ValueError) as e:
            raise _error("maps", str(e)) from None
        for r in ratios:
            try:
                env = make_env(job("", "", m, r, seed_offset), root)
                env.reset(seed=seed_offset)
            except (TypeError, ValueError, RuntimeError) as e:
                arg = "maps" if is_map_file(name) else None
                raise _error(arg, f"map {m!r} at speed ratio {r:g}: {e}") from None
            envs.setdefault(m, env)
            configs.append({"map": m, "speed_ratio": r, "config": _config_record(env)})
    _check_policies("pursuers", "pursuer", pursuers, n_pursuers, envs, root, seed_offset)
    _check_policies("evaders", "evader", evaders, n_evaders, envs, root, seed_offset)

    jobs = [
        job(p, e, m, r, seed_offset + s)
        for p, e, m, r in itertools.product(pursuers, evaders, maps, ratios)
        for s in range(seeds)
    ]
    settings = {
        "max_cycles": max_cycles,
        "terminate_on_capture": terminate_on_capture,
        "observe_field": job_keys.get("observe_field", False),
        "visibility": job_keys.get("visibility", "full"),
        "sensing_radius": job_keys.get("sensing_radius"),
        "observe_last_seen": job_keys.get("observe_last_seen", False),
        "pursuer_speed": env_kwargs.get("pursuer_speed", 1.0),
        "pursuit_env": pursuit_env.__version__,
        "env_kwargs": rest,
    }
    out = None if out_dir is None else Path(out_dir)
    done: dict[EpisodeKey, Result] = {}
    runs: list[dict] = []
    if out is not None:
        _make_out_dir(out)
        if resume:
            done, runs = _resume_from(settings, out, jobs)
        else:
            _refuse_to_replace_unfinished(out)
    todo = [j for j in jobs if episode_key(j) not in done]
    kept = len(done)
    run: dict[str, Any] = {
        "command": command,
        "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "episodes": len(jobs),
        "kept": kept,
        "played": 0,
        "status": "running",
        "elapsed_s": 0.0,
        "benchmark": {
            "pursuers": pursuers,
            "evaders": evaders,
            "maps": maps,
            "speed_ratios": ratios,
            "seeds": seeds,
            "seed_offset": seed_offset,
            "backend": backend,
            "processes": processes,
        },
        "versions": versions(),
        "git": git_commit(),
    }
    runs.append(run)

    def metadata() -> dict:
        return {"episode_settings": settings, "env_configs": configs, "runs": runs}

    def save_metadata(**update: Any) -> None:
        run.update(update)
        if out is not None:
            write_json(out / "metadata.json", metadata())

    t0 = time.perf_counter()
    fh = None
    if out is not None:
        for name in TABLE_FILES:  # the tables of another run
            (out / name).unlink(missing_ok=True)
        save_metadata()
        fh = open(out / "episodes.csv", "a" if done else "w", newline="", encoding="utf-8")
    bar = progress(len(todo)) if progress_bar else None
    ray_cpus = 0
    failures: Failures = []
    try:
        writer = None if fh is None else csv.DictWriter(fh, fieldnames=COLUMNS)
        if writer is not None and not done:
            writer.writeheader()
            fh.flush()

        def record(r: Result) -> None:
            if writer is not None:
                writer.writerow(asdict(r))
                fh.flush()  # an interrupt or a late error keeps it
            done[episode_key(r)] = r
            run["played"] += 1
            if bar is not None:
                bar.update(1)

        try:
            if backend == "ray":
                try:
                    _, ray_cpus = run_ray(todo, processes, address, ship_code, record, root)
                except ImportError:
                    save_metadata(status="failed", elapsed_s=time.perf_counter() - t0)
                    raise
                except Exception as e:  # a task failed: stop, keep what finished
                    failures = [(None, e)]
            else:
                failures = run_local(todo, processes, root, record)
        except KeyboardInterrupt:
            save_metadata(status="interrupted", elapsed_s=time.perf_counter() - t0)
            raise BenchmarkInterrupted(len(done), len(jobs)) from None
    finally:
        if bar is not None:
            bar.close()
        if fh is not None:
            fh.close()
    elapsed = time.perf_counter() - t0
    if failures:
        save_metadata(status="failed", elapsed_s=elapsed)
        raise EpisodeFailed(failures, len(done), len(jobs))
    results = [done[episode_key(j)] for j in jobs]
    rows = summarise(results)
    if out is not None:
        write_episodes(out / "episodes.csv", results)  # the matrix's order
        with open(out / "summary.csv", "w", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        (out / "summary.md").write_text(markdown(rows) + "\n")
        if plot:
            heatmap(rows, out / "capture_rate.png", figure_formats)
    save_metadata(status="complete", elapsed_s=elapsed)
    return BenchmarkResult(results, rows, metadata(), len(todo), kept, elapsed, out, ray_cpus)
