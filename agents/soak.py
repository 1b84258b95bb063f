"""The soak run's phases and report: many env steps, to show nothing degrades, grows or blows up.

``pursuit-env soak`` is the command line. A phase (:func:`env_soak`: scripted or random
actions on the env, auto-resetting; :func:`field_soak`: a ``WaveField`` driven by a
wandering target) checks every step for NaN/inf and for agents outside free space, and
closes a :class:`Window` every so many steps with its steps/s and resident set size
(:func:`rss_mb`). :func:`check` compares the :class:`PhaseResult` objects with the bounds,
:func:`summary_markdown` reports them.
"""

from __future__ import annotations

import math
import resource
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

import agents
from pursuit_env import pursuit_evasion_v0
from pursuit_env.fields import WaveField, operator_cache_info
from pursuit_env.maps import make_map
from pursuit_env.rollout import policy_rng

__all__ = [
    "MODES",
    "PhaseResult",
    "Window",
    "WindowClock",
    "check",
    "env_soak",
    "field_soak",
    "peak_rss_mb",
    "rss_mb",
    "summary_markdown",
]

MODES = ("scripted", "random")


# ------------------------------------------------------------------ memory


def peak_rss_mb() -> float:
    """Peak resident set size of this process in MB (``getrusage``; KB on Linux)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (2**20 if sys.platform == "darwin" else 2**10)


def rss_mb() -> float:
    """Current resident set size in MB (``/proc/self/statm``; the peak where unavailable)."""
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
        return pages * resource.getpagesize() / 2**20
    except (OSError, ValueError, IndexError):
        return peak_rss_mb()


# ------------------------------------------------------------------ results


@dataclass
class Window:
    """One reporting window of a phase."""

    index: int
    steps: int  # cumulative steps at the end of the window
    steps_per_s: float
    rss_mb: float
    rss_change_mb: float  # against the previous window (the phase start for the first)
    max_abs_u: float = math.nan  # field phase only
    min_u: float = math.nan  # field phase only: U below 0 is V above C (no maximum principle)


@dataclass
class PhaseResult:
    """What a soak phase did."""

    name: str
    steps: int
    seconds: float = 0.0
    episodes: int = 0
    captures: int = 0
    nonfinite: int = 0  # steps with a NaN or inf in observations, rewards, state or field
    left_free_space: int = 0  # steps with an agent outside free space
    first_problem: str = ""
    warmup_windows: int = 2
    windows: list[Window] = field(default_factory=list)
    max_abs_u: float = math.nan
    min_u: float = math.nan
    #: operator_cache_info() at the end of the phase (factorisations and column caches)
    cache: dict = field(default_factory=dict)

    @property
    def growth_after_warmup_mb(self) -> float:
        """Largest RSS after the warm-up windows minus the RSS at the end of the warm-up."""
        k = self.warmup_windows
        if len(self.windows) <= k:
            return 0.0
        first = self.windows[0]
        base = self.windows[k - 1].rss_mb if k else first.rss_mb - first.rss_change_mb
        return max(w.rss_mb for w in self.windows[k:]) - base

    @property
    def throughput_ratio(self) -> float:
        """Steps/s of the last window over the first window after the warm-up."""
        after = self.windows[self.warmup_windows :] or self.windows
        if not after or after[0].steps_per_s <= 0:
            return math.nan
        return after[-1].steps_per_s / after[0].steps_per_s

    def note(self, kind: str, message: str) -> None:
        setattr(self, kind, getattr(self, kind) + 1)
        if not self.first_problem:
            self.first_problem = message


class WindowClock:
    """Closes a window every ``window`` steps: steps/s and RSS."""

    def __init__(
        self, result: PhaseResult, window: int, progress: Callable[[str], None] | None
    ) -> None:
        self.result, self.window, self.progress = result, max(1, window), progress
        self.t0 = self.t = time.perf_counter()
        self.rss = rss_mb()
        self.done = 0

    def tick(self, step: int, **extra: float) -> None:
        """Call after ``step`` steps (cumulative); closes a window when due."""
        if step % self.window and step != self.result.steps:
            return
        now, rss = time.perf_counter(), rss_mb()
        w = Window(
            index=len(self.result.windows),
            steps=step,
            steps_per_s=(step - self.done) / max(now - self.t, 1e-9),
            rss_mb=rss,
            rss_change_mb=rss - self.rss,
            **extra,
        )
        self.result.windows.append(w)
        self.t, self.rss, self.done = now, rss, step
        self.result.seconds = now - self.t0
        if self.progress is not None:
            extra_txt = "".join(f", {k} {v:.4g}" for k, v in extra.items())
            self.progress(
                f"[soak {self.result.name}] {step:,}/{self.result.steps:,} steps, "
                f"{w.steps_per_s:,.0f} steps/s, RSS {rss:.1f} MB ({w.rss_change_mb:+.1f}){extra_txt}"
            )


# ------------------------------------------------------------------ phases


def env_soak(
    mode: str,
    steps: int,
    *,
    window: int,
    map_name: str = "cluttered",
    seed: int = 0,
    warmup_windows: int = 2,
    max_cycles: int = 500,
    progress: Callable[[str], None] | None = None,
) -> PhaseResult:
    """Run ``steps`` env steps in ``mode`` ("scripted" or "random"), auto-resetting."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    res = PhaseResult(mode, steps, warmup_windows=warmup_windows)
    env = pursuit_evasion_v0.parallel_env(map=map_name, max_cycles=max_cycles)
    ws = env.workspace
    rng = np.random.default_rng([seed, 7])
    policies: dict = {}

    def new_episode():
        obs, _ = env.reset(seed=seed + res.episodes)
        res.episodes += 1
        if mode == "scripted":
            policies.clear()
            policies.update(pursuer_0=agents.WavePursuer(), evader_0=agents.HarmonicEvader())
            for k, (aid, pol) in enumerate(policies.items()):
                pol.reset(env, aid, rng=policy_rng(seed + res.episodes, k))
        return obs

    clock = WindowClock(res, window, progress)
    obs = new_episode()
    for step in range(1, steps + 1):
        if not env.agents:
            res.captures += int(env.sim.captured.sum())
            obs = new_episode()
        if mode == "scripted":
            actions = {a: policies[a].act(obs[a]) for a in env.agents}
        else:
            scale = 1e6 if rng.random() < 0.1 else 1.5
            actions = {a: rng.uniform(-scale, scale, 2) for a in env.agents}
        obs, rewards, _, _, _ = env.step(actions)
        finite = all(np.isfinite(o).all() for o in obs.values())
        finite &= all(math.isfinite(r) for r in rewards.values())
        finite &= bool(np.isfinite(env.state()).all())
        if not finite:
            res.note("nonfinite", f"step {step}: NaN/inf in observations, rewards or state")
        if not ws.is_free(env.sim.positions).all():
            res.note("left_free_space", f"step {step}: positions {env.sim.positions.tolist()}")
        clock.tick(step)
    res.captures += int(env.sim.captured.sum())
    res.cache = operator_cache_info()
    env.close()
    return res


def field_soak(
    steps: int,
    *,
    window: int,
    map_name: str = "cluttered",
    dt: float = 0.1,
    speed: float = 1.0,
    seed: int = 0,
    warmup_windows: int = 2,
    progress: Callable[[str], None] | None = None,
) -> PhaseResult:
    """Drive a default ``WaveField`` for ``steps`` steps by a target wandering at ``speed``."""
    res = PhaseResult("field", steps, warmup_windows=warmup_windows)
    ws = make_map(map_name)
    rng = np.random.default_rng([seed, 11])
    target = ws.random_free_points(rng, 1)
    f = WaveField(ws).reset(target)
    heading = rng.uniform(0.0, 2 * np.pi)
    clock = WindowClock(res, window, progress)
    window_max = overall = 0.0
    window_min = lowest = math.inf
    for step in range(1, steps + 1):
        heading += rng.normal(scale=0.3)
        d = speed * dt * np.array([[np.cos(heading), np.sin(heading)]])
        moved = ws.clip_motion(target, d)
        if np.allclose(moved, target):  # stuck in a corner: turn round
            heading += np.pi
        target = moved
        f.step(dt, target)
        u = f.u
        if not np.isfinite(u).all():
            res.note("nonfinite", f"step {step}: NaN/inf in the wave field")
        m, lo = float(np.nanmax(np.abs(u))), float(np.nanmin(u))
        window_max, overall = max(window_max, m), max(overall, m)
        window_min, lowest = min(window_min, lo), min(lowest, lo)
        before = len(res.windows)
        clock.tick(step, max_abs_u=window_max, min_u=window_min)
        if len(res.windows) > before:
            window_max, window_min = 0.0, math.inf
    res.max_abs_u, res.min_u = overall, lowest
    res.cache = operator_cache_info()
    return res


# ------------------------------------------------------------------ report


def check(results: list[PhaseResult], max_growth_mb: float, max_abs_u: float) -> list[str]:
    """Why the soak failed (empty when it passed)."""
    out = []
    for r in results:
        if r.nonfinite:
            out.append(f"{r.name}: {r.nonfinite} step(s) with NaN/inf ({r.first_problem})")
        if r.left_free_space:
            out.append(f"{r.name}: {r.left_free_space} step(s) outside free space")
        if r.growth_after_warmup_mb > max_growth_mb:
            out.append(
                f"{r.name}: RSS grew {r.growth_after_warmup_mb:.1f} MB after warm-up "
                f"(bound {max_growth_mb} MB)"
            )
        if r.name == "field" and not r.max_abs_u <= max_abs_u:
            out.append(f"field: max |U| = {r.max_abs_u:.4g} exceeds {max_abs_u}")
    return out


def summary_markdown(
    results: list[PhaseResult],
    failures: list[str],
    *,
    steps: int,
    field_steps: int,
    map_name: str,
    seed: int,
    max_growth_mb: float,
    max_abs_u: float,
) -> str:
    """The Markdown report: a table of the phases, the caches, a table per phase's windows,
    and the verdict against the bounds (``failures``: :func:`check`)."""
    lines = [
        f"## Soak: {steps:,} env steps on `{map_name}` + {field_steps:,} wave-field steps "
        f"(seed {seed})",
        "",
        "| phase | steps | seconds | episodes | captures | steps/s (first / last window after warm-up) "
        "| RSS growth after warm-up | NaN/inf steps | steps outside free space | max abs U |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        after = r.windows[r.warmup_windows :] or r.windows
        sps = f"{after[0].steps_per_s:,.0f} / {after[-1].steps_per_s:,.0f}" if after else "-"
        u = f"{r.max_abs_u:.4f} (min U {r.min_u:.3g})" if r.name == "field" else "-"
        lines.append(
            f"| {r.name} | {r.steps:,} | {r.seconds:.0f} | {r.episodes:,} | {r.captures:,} | {sps} "
            f"| {r.growth_after_warmup_mb:+.1f} MB | {r.nonfinite} | {r.left_free_space} | {u} |"
        )
    lines += ["", f"Peak RSS (getrusage): {peak_rss_mb():.1f} MB."]
    for r in results:
        c = r.cache
        if c:
            lines.append(
                f"- {r.name}: at the end, {c['operators']} factorised operator(s) with "
                f"{c['column_cache_bytes'] / 2**20:.0f} MB of column cache reserved (filled "
                f"as columns are solved, then LRU); {c['columns_solved']:,} columns solved, "
                f"{c['columns_reused']:,} reused."
            )
    for r in results:
        lines += [
            "",
            f"### {r.name}: per window (warm-up: the first {r.warmup_windows})",
            "",
            "| window | steps | steps/s | RSS (MB) | RSS change (MB) |"
            + (" max abs U | min U |" if r.name == "field" else ""),
            "|---|---|---|---|---|" + ("---|---|" if r.name == "field" else ""),
        ]
        for w in r.windows:
            row = (
                f"| {w.index} | {w.steps:,} | {w.steps_per_s:,.0f} | {w.rss_mb:.1f} "
                f"| {w.rss_change_mb:+.1f} |"
            )
            if r.name == "field":
                row += f" {w.max_abs_u:.4f} | {w.min_u:.3g} |"
            lines.append(row)
    verdict = "PASS" if not failures else "FAIL"
    lines += [
        "",
        f"**Result: {verdict}** (bounds: RSS growth after warm-up <= {max_growth_mb} MB per "
        f"phase, no NaN/inf, every agent in free space, wave field max abs U <= {max_abs_u})",
    ]
    lines += [f"- {f}" for f in failures]
    return "\n".join(lines)
