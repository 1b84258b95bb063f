"""Reproduce the paper's simulation claims (Section VII, Figs. 11-20) and judge each one.

Every experiment is a named scenario run over seeds; the script writes figures in the
paper's style, ``results.md`` and ``results.json`` (each measured number next to the
paper's claim, with a verdict computed by a rule written in the scenario), and a
sensitivity sweep of the wave pursuer's wave speed and damping for claims A and B.

Scenarios (choices the paper leaves open are made here, one reason each):

A  Figs. 11-13, passive targets, terminate on capture, 90 s. The paper's tracker is left
   "undecided whether to exit the corridor from the right side or the left side", so the
   map (``corridor_room``, 30 x 20 m) puts the pursuer at (15, 5.5) inside a 3 m wide,
   20 m long corridor open at both ends, and the target above the corridor's roof at
   (16, 14): either exit leads to it. Targets: stationary; linear 0.5 m/s along +x; slow
   0.2 m/s; and 0.1 m/s upwards with a 2 m, 0.15 Hz oscillation along x about x = 16 (1.9
   m/s peak, so the target's top speed is 2 m/s against the pursuer's 1 m/s). The
   oscillation carries the target across x = 15, where the shorter exit flips; its mean
   sits 1 m to the right, so a tracker that integrates time should commit to the right
   exit. Starts are jittered by the seed. A fifth target, ``reactive``, is the mechanism
   the paper gives for Fig. 11: it moves along x against the tracker's x-motion (at up
   to 2 m/s) while drifting upwards. Claim: equal on the first three; on the oscillating
   target the Laplace pursuer is paralysed, the diffusion pursuer lags, the wave pursuer
   follows.
B  Figs. 14-17, harmonic evader (safe distance 4 m) against the harmonic and the wave
   pursuer at evader speeds 0.95 and 1.05 (pursuer 1.00), cluttered map, random starts
   8 m apart, terminate_on_capture=False (locking is about distance over time), 90 s.
C  Fig. 18, the wave pursuer at 1.05 from B: do drops in the relative distance coincide
   with peaks of the evader path's curvature?
D  Fig. 20, random evader (risk level 0.6) at 1.20 against the wave pursuer, cluttered
   map, terminate_on_capture=False, 90 s.

``results.json`` is standard JSON: a number that is not finite (a median distance after
closing in when the pursuer never closed in, a p-value with too few samples) is written as
``null``, with the reason in a sibling key ``"<key>_reason"``. Worker processes start from
a fresh interpreter (forkserver, else spawn), never as forks of this one (see
``scripts/benchmark.py``).

Run:  python scripts/reproduce_paper.py [--seeds 10] [--out-dir results/paper] [--quick]
      [--update-readme]
"""

from __future__ import annotations

import argparse
import contextlib
import math
import multiprocessing
import sys
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import stats

import agents
from pursuit_env import pursuit_evasion_v0
from pursuit_env.analysis import bootstrap_mean_ci, wilson_interval
from pursuit_env.jsonio import dumps, write_json
from pursuit_env.rollout import Episode, run_episode

#: The figures the script writes, by scenario (S: the sensitivity sweep).
FIGURES = {
    "A": "fig11-13_corridor_oscillating",
    "B": "fig14-17_harmonic_evader",
    "C": "fig18_curvature_vs_distance",
    "D": "fig20_random_evader",
    "S": "sensitivity_wave",
}
LOCK_RADIUS = 1.5  # the paper's "one and a half meter or less" (Fig. 17)
SAFE = 4.0  # the harmonic evader's safe distance (Figs. 14-15)

#: Why a measured number can be undefined or infinite, by its key: results.json writes it
#: as null with this text in ``"<key>_reason"`` (standard JSON has no NaN or Infinity).
REASONS = {
    "mean_capture_times_s": "null for a pursuer that captured the target in no episode "
    "(no capture time to average)",
    "relative_spread": "a pursuer captured the target in no episode, so the mean capture "
    "times cannot be compared",
    "p (wave tighter)": "the Mann-Whitney test needs at least 2 seeds",
    "largest distance after closing (m), median": f"in at least half the episodes the wave "
    f"pursuer never came within {LOCK_RADIUS} m, so there was no distance after closing "
    "(infinite)",
    "combined p (Fisher)": "no episode had enough samples with the evader moving (20) for a "
    "correlation",
    "B 1.05 late mean distance": "no distance was recorded in the second half of the episodes",
}

# ----------------------------------------------------------------------------- episodes


@dataclass(frozen=True)
class Run:
    """One episode to play: everything is a plain value, so it pickles to workers."""

    pursuer: str
    pursuer_kw: tuple
    target: str
    target_kw: tuple
    map: str
    evader_speed: float
    max_cycles: int
    terminate: bool
    seed: int
    starts: str  # "corridor" (jittered fixed starts) or "random"


def corridor_room():
    """Scenario A's map: a 3 m x 20 m corridor open at both ends, the target's side above."""
    from pursuit_env.workspace import Rectangle, Workspace

    walls = (Rectangle(5.0, 3.0, 25.0, 4.0), Rectangle(5.0, 7.0, 25.0, 8.0))
    return Workspace(30.0, 20.0, 0.25, walls, name="corridor_room")


def corridor_starts(seed: int) -> dict:
    rng = np.random.default_rng([seed, 11])
    return {
        "pursuer_0": (15.0 + rng.uniform(-0.5, 0.5), 5.5 + rng.uniform(-0.3, 0.3)),
        "evader_0": (16.0 + rng.uniform(-0.5, 0.5), 14.0 + rng.uniform(-0.5, 0.5)),
    }


def build_map(name: str):
    return corridor_room() if name == "corridor_room" else name


def play(run: Run) -> dict:
    env = pursuit_evasion_v0.parallel_env(
        map=build_map(run.map),
        max_cycles=run.max_cycles,
        evader_speed=run.evader_speed,
        terminate_on_capture=run.terminate,
        min_start_distance=8.0 if run.starts == "random" else 0.0,
    )
    options = {"starts": corridor_starts(run.seed)} if run.starts == "corridor" else None
    pol = {
        "pursuer_0": agents.make_policy(run.pursuer, **dict(run.pursuer_kw)),
        "evader_0": agents.make_policy(run.target, **dict(run.target_kw)),
    }
    ep = run_episode(env, pol, seed=run.seed, options=options)
    return {"episode": ep}


@contextlib.contextmanager
def _importable_in_workers() -> Iterator[None]:
    """Let fresh worker interpreters import this script by name while a pool runs.

    Workers unpickle :func:`play` and :class:`Run` by module name: run as a script, the
    module is ``__main__`` and multiprocessing re-runs it there; loaded by path (as the
    tests do), its folder has to be on ``sys.path``, which workers copy.
    """
    here = str(Path(__file__).resolve().parent)
    if __name__ == "__main__" or here in sys.path:
        yield
        return
    sys.path.append(here)
    try:
        yield
    finally:
        sys.path.remove(here)


def worker_pool(processes: int) -> ProcessPoolExecutor:
    """Workers started from a fresh interpreter (forkserver, else spawn), not forks of this
    process: a fork of a process that has used torch's OpenMP threads can hang."""
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
    return ProcessPoolExecutor(processes, mp_context=ctx)


def play_all(runs: list[Run], processes: int) -> list[Episode]:
    if processes > 1:
        with _importable_in_workers(), worker_pool(processes) as ex:
            out = list(ex.map(play, runs, chunksize=1))
    else:
        out = [play(r) for r in runs]
    return [o["episode"] for o in out]


# ----------------------------------------------------------------------------- statistics


wilson = wilson_interval
mean_ci = bootstrap_mean_ci


def fmt_ci(m: tuple[float, float, float], unit: str = "", digits: int = 2) -> str:
    if not np.isfinite(m[0]):
        return "-"
    return f"{m[0]:.{digits}f}{unit} [{m[1]:.{digits}f}, {m[2]:.{digits}f}]"


def fmt_rate(k: int, n: int) -> str:
    lo, hi = wilson(k, n)
    return f"{k}/{n} [{lo:.2f}, {hi:.2f}]"


# ----------------------------------------------------------------------------- metrics


def distance(ep: Episode) -> np.ndarray:
    return ep.distances[:, 0, 0]


def closing_time(ep: Episode, radius: float = LOCK_RADIUS) -> int | None:
    """First step at which the pursuer comes within ``radius`` (None if never)."""
    hit = np.flatnonzero(distance(ep) <= radius)
    return int(hit[0]) if hit.size else None


def max_after_close(ep: Episode, radius: float = LOCK_RADIUS) -> float:
    """Largest distance after the pursuer first closes within ``radius`` (inf if never)."""
    k = closing_time(ep, radius)
    return math.inf if k is None else float(np.nanmax(distance(ep)[k:]))


def fraction_within(ep: Episode, r: float, after: float = 0.0) -> float:
    d = distance(ep)
    d = d[ep.times >= after]
    return float(np.mean(d <= r))


def late_mean_distance(ep: Episode) -> float:
    d = distance(ep)
    return float(np.nanmean(d[len(d) // 2 :]))


def evader_spread_late(ep: Episode) -> float:
    """How far the evader roams in the second half (RMS distance from its mean position)."""
    xy = ep.positions[len(ep.times) // 2 :, 1]
    return float(np.sqrt(np.nanmean(np.sum((xy - np.nanmean(xy, axis=0)) ** 2, axis=1))))


def time_in_corridor(ep: Episode) -> float:
    """Seconds the pursuer spends inside scenario A's corridor (5 < x < 25, 4 < y < 7)."""
    xy = ep.positions[:, 0]
    inside = (xy[:, 0] > 5) & (xy[:, 0] < 25) & (xy[:, 1] > 4) & (xy[:, 1] < 7)
    return float(np.count_nonzero(inside) * ep.dt)


def x_reversals(ep: Episode) -> int:
    """How often the pursuer reverses its x-motion while in the corridor (a limit cycle)."""
    xy = ep.positions[:, 0]
    inside = (xy[:, 0] > 5) & (xy[:, 0] < 25) & (xy[:, 1] > 4) & (xy[:, 1] < 7)
    vx = np.diff(xy[:, 0])
    s = np.sign(vx[inside[1:] & (np.abs(vx) > 1e-3)])
    return int(np.count_nonzero(s[1:] != s[:-1]))


def curvature(xy: np.ndarray, dt: float, smooth: int = 5) -> np.ndarray:
    """Curvature |x' y'' - y' x''| / |v|^3 of a sampled path, after a moving average."""
    k = np.ones(smooth) / smooth
    x = np.convolve(xy[:, 0], k, mode="same")
    y = np.convolve(xy[:, 1], k, mode="same")
    dx, dy = np.gradient(x, dt), np.gradient(y, dt)
    ddx, ddy = np.gradient(dx, dt), np.gradient(dy, dt)
    speed = np.hypot(dx, dy)
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = np.abs(dx * ddy - dy * ddx) / speed**3
    kappa[speed < 0.05] = 0.0  # at rest the heading is undefined
    kappa[:smooth] = kappa[-smooth:] = 0.0
    return np.nan_to_num(kappa)


def curvature_drop_correlation(
    ep: Episode, seed: int, n_perm: int = 500, moving_only: bool = True
) -> tuple[float, float]:
    """Spearman correlation of the evader's curvature with the drop of the distance over
    the next second (``d(t) - d(t + 1 s)``), and a circular-shift permutation p-value
    (one-sided, > 0). Circular shifts keep each series' autocorrelation, unlike shuffles.

    With ``moving_only`` (the statistic the verdict uses) only samples where the evader
    moves (speed > 0.05 m/s) count: curvature is undefined at rest, and the harmonic
    evader rests exactly while a far pursuer closes in, which would tie "zero curvature"
    to "distance falling" by construction. ``moving_only=False`` (rest counted as zero
    curvature) is reported beside it.
    """
    d = distance(ep)
    ok = np.isfinite(d)
    d = d[ok]
    xy = ep.positions[ok, 1]
    lag = max(1, round(1.0 / ep.dt))
    drop = np.zeros_like(d)
    drop[:-lag] = d[:-lag] - d[lag:]
    kappa = curvature(xy, ep.dt)
    speed = np.zeros(len(d))
    speed[1:] = np.hypot(*np.diff(xy, axis=0).T) / ep.dt
    keep = np.arange(len(d)) < len(d) - lag
    if moving_only:
        keep &= speed > 0.05
    a, b = kappa[keep], drop[keep]
    n = a.size
    if n < 20 or np.ptp(a) == 0 or np.ptp(b) == 0:
        return (math.nan, math.nan)
    r = stats.spearmanr(a, b).statistic
    rng = np.random.default_rng(seed)
    lo = min(lag * 5, n // 4)
    shifts = rng.integers(max(lo, 1), n - max(lo, 1), size=n_perm)
    null = np.array([stats.spearmanr(np.roll(a, s), b).statistic for s in shifts])
    p = (1 + np.sum(null >= r)) / (1 + n_perm)
    return (float(r), float(p))


# ----------------------------------------------------------------------------- scenarios


@dataclass
class Claim:
    """A claim of the paper, the numbers measured for it and the verdict of its rule."""

    scenario: str
    figure: str
    claim: str
    rule: str
    measured: dict = field(default_factory=dict)
    holds: bool | None = None


@dataclass
class Context:
    seeds: list[int]
    processes: int
    max_cycles: int
    out: Path
    wave_kw: tuple = ()


def kw(**k) -> tuple:
    return tuple(sorted(k.items()))


def a_run(ctx: Context, pursuer: str, pursuer_kw: tuple, target: str, seed: int) -> Run:
    """An episode of scenario A: corridor room, target top speed 2 m/s, terminate on capture."""
    tcls, tkw = A_TARGETS[target]
    return Run(
        pursuer, pursuer_kw, tcls, tkw, "corridor_room", 2.0, ctx.max_cycles, True, seed, "corridor"
    )


def b_run(
    ctx: Context,
    pursuer: str,
    pursuer_kw: tuple,
    evader: str,
    evader_kw: tuple,
    speed: float,
    seed: int,
) -> Run:
    """An episode of scenarios B-D: cluttered map, random starts, no termination on capture."""
    return Run(
        pursuer,
        pursuer_kw,
        evader,
        evader_kw,
        "cluttered",
        speed,
        ctx.max_cycles,
        False,
        seed,
        "random",
    )


A_TARGETS = {
    "stationary": ("StationaryTarget", kw()),
    "linear": ("LinearTarget", kw(heading=0.0, speed=0.5)),
    "slow": ("LinearTarget", kw(heading=0.0, speed=0.2)),
    "oscillating": (
        "SinusoidalTarget",
        kw(heading=math.pi / 2, speed=0.1, amplitude=2.0, frequency=0.15),
    ),
    # The mechanism the paper gives for Fig. 11: a target that counters the tracker's moves.
    "reactive": (
        "CounterEvader",
        kw(axis_heading=0.0, gain=1.0, drift_heading=math.pi / 2, drift_speed=0.1),
    ),
}
A_PURSUERS = {"Laplace": "HarmonicPursuer", "Diffusion": "DiffusionPursuer", "Wave": "WavePursuer"}


def scenario_a(ctx: Context) -> tuple[list[Claim], dict]:
    runs = {
        (p, t): [a_run(ctx, cls, ctx.wave_kw if p == "Wave" else kw(), t, s) for s in ctx.seeds]
        for p, cls in A_PURSUERS.items()
        for t in A_TARGETS
    }
    keys = list(runs)
    flat = [r for k in keys for r in runs[k]]
    eps = play_all(flat, ctx.processes)
    n = len(ctx.seeds)
    res = {k: eps[i * n : (i + 1) * n] for i, k in enumerate(keys)}
    table = {}
    for (p, t), e in res.items():
        caps = [x.capture_time for x in e if x.capture_time is not None]
        table[(p, t)] = {
            "captured": len(caps),
            "n": n,
            "capture_time": mean_ci(
                [x.capture_time if x.capture_time is not None else np.nan for x in e]
            ),
            "corridor_time": mean_ci([time_in_corridor(x) for x in e]),
            "reversals": mean_ci([x_reversals(x) for x in e]),
            "mean_distance": mean_ci([float(np.nanmean(distance(x))) for x in e]),
        }
    # Claim A1: equal on the first three targets.
    eq = {}
    for t in ("stationary", "linear", "slow"):
        rates = [table[(p, t)]["captured"] / n for p in A_PURSUERS]
        times = [table[(p, t)]["capture_time"][0] for p in A_PURSUERS]
        spread = (
            (max(times) - min(times)) / max(min(times), 1e-9)
            if all(np.isfinite(times))
            else math.inf
        )
        eq[t] = {"capture_rates": rates, "mean_capture_times_s": times, "relative_spread": spread}
    a1 = Claim(
        "A",
        "11-13",
        "Stationary, linear and slow targets: the three pursuers are equivalent (all converge).",
        "every pursuer captures >= 90% of episodes on each of the three targets, and the mean capture times "
        "differ by at most 20% between pursuers",
        {
            t: {
                k: (np.round(v, 3).tolist() if isinstance(v, list) else round(v, 3))
                for k, v in d.items()
            }
            for t, d in eq.items()
        },
    )
    a1.holds = all(
        min(d["capture_rates"]) >= 0.9 and d["relative_spread"] <= 0.2 for d in eq.values()
    )
    osc = {p: table[(p, "oscillating")] for p in A_PURSUERS}
    rea = {p: table[(p, "reactive")] for p in A_PURSUERS}
    lap, dif, wav = osc["Laplace"], osc["Diffusion"], osc["Wave"]
    half = 0.5 * ctx.max_cycles * 0.1

    def paralysed(v: dict) -> bool:
        return v["captured"] / n <= 0.2 and v["corridor_time"][0] > half

    a2 = Claim(
        "A",
        "11",
        "Oscillating target: the quasi-stationary Laplace pursuer is paralysed (a limit cycle in the corridor).",
        "Laplace captures <= 20% of the episodes and spends on average more than half the episode in the corridor, "
        "against the oscillating target or against the reactive one",
        {
            "Laplace captured (oscillating)": fmt_rate(lap["captured"], n),
            "Laplace time in corridor (s, oscillating)": fmt_ci(lap["corridor_time"], digits=1),
            "Laplace x-reversals in corridor (oscillating)": fmt_ci(lap["reversals"], digits=1),
            "Laplace captured (reactive)": fmt_rate(rea["Laplace"]["captured"], n),
            "Laplace time in corridor (s, reactive)": fmt_ci(
                rea["Laplace"]["corridor_time"], digits=1
            ),
        },
    )
    a2.holds = paralysed(lap) or paralysed(rea["Laplace"])
    a3 = Claim(
        "A",
        "12-13",
        "Oscillating target: the diffusion pursuer lags, the wave pursuer follows.",
        "Wave captures >= 80% of episodes, and Diffusion captures fewer or, if as many, later (mean capture time)",
        {
            "Wave captured": fmt_rate(wav["captured"], n),
            "Diffusion captured": fmt_rate(dif["captured"], n),
            "Wave capture time (s)": fmt_ci(wav["capture_time"], digits=1),
            "Diffusion capture time (s)": fmt_ci(dif["capture_time"], digits=1),
        },
    )
    a3.holds = wav["captured"] / n >= 0.8 and (
        dif["captured"] < wav["captured"]
        or (dif["captured"] == wav["captured"] and dif["capture_time"][0] > wav["capture_time"][0])
    )
    figure_a(res, ctx.out / f"{FIGURES['A']}.png")
    detail = {
        f"{p} / {t}": {
            "captured": fmt_rate(v["captured"], n),
            "capture time (s)": fmt_ci(v["capture_time"], digits=1),
            "time in corridor (s)": fmt_ci(v["corridor_time"], digits=1),
            "x-reversals in corridor": fmt_ci(v["reversals"], digits=1),
        }
        for (p, t), v in table.items()
    }
    return [a1, a2, a3], detail


def scenario_b(ctx: Context) -> tuple[list[Claim], dict, dict]:
    combos = [(p, v) for p in ("HarmonicPursuer", "WavePursuer") for v in (0.95, 1.05)]
    flat = [
        b_run(ctx, p, ctx.wave_kw if p == "WavePursuer" else kw(), "HarmonicEvader", kw(), v, s)
        for p, v in combos
        for s in ctx.seeds
    ]
    eps = play_all(flat, ctx.processes)
    n = len(ctx.seeds)
    res = {c: eps[i * n : (i + 1) * n] for i, c in enumerate(combos)}
    m = {}
    for c, e in res.items():
        m[c] = {
            "late_mean_distance": mean_ci([late_mean_distance(x) for x in e]),
            "evader_spread_late": mean_ci([evader_spread_late(x) for x in e]),
            "max_after_close": [max_after_close(x) for x in e],
            "closed": sum(closing_time(x) is not None for x in e),
            "within_4m": mean_ci([fraction_within(x, SAFE, after=10.0) for x in e]),
        }
    h95, w95 = m[("HarmonicPursuer", 0.95)], m[("WavePursuer", 0.95)]
    h105, w105 = m[("HarmonicPursuer", 1.05)], m[("WavePursuer", 1.05)]
    b1 = Claim(
        "B",
        "14, 16",
        "Evader at 0.95: both pursuers pin it; the wave pursuer locks tighter.",
        f"for both pursuers the mean distance over the second half is below {LOCK_RADIUS} m and the evader roams "
        "less than 1 m (RMS) there; and the wave pursuer's late mean distance is below the harmonic one's "
        "with a one-sided Mann-Whitney p < 0.05",
        {
            "Harmonic late mean distance (m)": fmt_ci(h95["late_mean_distance"]),
            "Wave late mean distance (m)": fmt_ci(w95["late_mean_distance"]),
            "Harmonic evader roaming, late (m)": fmt_ci(h95["evader_spread_late"]),
            "Wave evader roaming, late (m)": fmt_ci(w95["evader_spread_late"]),
        },
    )
    hl = [late_mean_distance(x) for x in res[("HarmonicPursuer", 0.95)]]
    wl = [late_mean_distance(x) for x in res[("WavePursuer", 0.95)]]
    p_tight = (
        float(stats.mannwhitneyu(wl, hl, alternative="less").pvalue) if len(hl) > 1 else math.nan
    )
    b1.measured["p (wave tighter)"] = round(p_tight, 4)
    pinned = all(
        mm["late_mean_distance"][0] < LOCK_RADIUS and mm["evader_spread_late"][0] < 1.0
        for mm in (h95, w95)
    )
    b1.holds = bool(pinned and p_tight < 0.05)
    b2 = Claim(
        "B",
        "15",
        "Evader at 1.05: the harmonic pursuer cannot lock; it keeps within about 4 m most of the time.",
        f"the harmonic pursuer's late mean distance is above {LOCK_RADIUS} m, and after the first 10 s it is within "
        "4 m for more than half of the time (mean over seeds)",
        {
            "late mean distance (m)": fmt_ci(h105["late_mean_distance"]),
            "time within 4 m": fmt_ci(h105["within_4m"]),
        },
    )
    b2.holds = h105["late_mean_distance"][0] > LOCK_RADIUS and h105["within_4m"][0] > 0.5
    stay = [v <= LOCK_RADIUS + 1e-9 for v in w105["max_after_close"]]
    b3 = Claim(
        "B",
        "17",
        "Evader at 1.05: the wave pursuer stays within 1.5 m at all times after it closes in.",
        f"in >= 80% of episodes the wave pursuer closes within {LOCK_RADIUS} m and never again exceeds it",
        {
            "closed in": fmt_rate(w105["closed"], n),
            "stayed within 1.5 m after closing": fmt_rate(sum(stay), n),
            "largest distance after closing (m), median": round(
                float(np.median(w105["max_after_close"])), 2
            ),
        },
    )
    b3.holds = sum(stay) / n >= 0.8
    figure_b(res, ctx.out / f"{FIGURES['B']}.png")
    detail = {
        f"{p} vs evader {v}": {
            k: (fmt_ci(val) if isinstance(val, tuple) else val)
            for k, val in mm.items()
            if k != "max_after_close"
        }
        for (p, v), mm in m.items()
    }
    return [b1, b2, b3], detail, res


def scenario_c(ctx: Context, b_res: dict) -> list[Claim]:
    eps = b_res[("WavePursuer", 1.05)]
    rs = [curvature_drop_correlation(e, seed=s) for e, s in zip(eps, ctx.seeds, strict=True)]
    rs_all = [
        curvature_drop_correlation(e, seed=s, moving_only=False)
        for e, s in zip(eps, ctx.seeds, strict=True)
    ]
    r = [x[0] for x in rs if np.isfinite(x[0])]
    ps = [x[1] for x in rs if np.isfinite(x[1])]
    r_all = [x[0] for x in rs_all if np.isfinite(x[0])]
    fisher = float(stats.combine_pvalues(ps, method="fisher").pvalue) if ps else math.nan
    c = Claim(
        "C",
        "18",
        "Sudden drops in relative distance coincide with peaks in the evader path's curvature (wave pursuer, 1.05).",
        "over samples where the evader moves, the mean per-episode Spearman correlation between curvature and "
        "the distance drop over the next second is positive with a bootstrap 95% interval above 0, and the "
        "per-episode circular-shift permutation p-values combine (Fisher) to p < 0.05",
        {
            "Spearman r (moving samples), mean over episodes": fmt_ci(mean_ci(r), digits=3),
            "episodes with r > 0": f"{sum(v > 0 for v in r)}/{len(r)}",
            "combined p (Fisher)": round(fisher, 4),
            "Spearman r with rest counted as zero curvature": fmt_ci(mean_ci(r_all), digits=3),
        },
    )
    lo = mean_ci(r)[1]
    c.holds = bool(np.isfinite(lo) and lo > 0 and fisher < 0.05)
    figure_c(eps[0], ctx.out / f"{FIGURES['C']}.png")
    return [c]


def scenario_d(ctx: Context) -> tuple[list[Claim], list[Episode]]:
    flat = [
        b_run(ctx, "WavePursuer", ctx.wave_kw, "RandomEvader", kw(risk_level=0.6), 1.2, s)
        for s in ctx.seeds
    ]
    eps = play_all(flat, ctx.processes)
    n = len(ctx.seeds)
    closed = [closing_time(e) is not None for e in eps]
    locked = []
    for e in eps:
        k = closing_time(e)
        locked.append(k is not None and float(np.mean(distance(e)[k:] <= 2 * LOCK_RADIUS)) >= 0.8)
    d = Claim(
        "D",
        "20",
        "Random evader (risk 0.6, 20% faster): the wave pursuer catches up and establishes a lock.",
        f"in >= 80% of episodes the pursuer closes within {LOCK_RADIUS} m, and afterwards stays within "
        f"{2 * LOCK_RADIUS} m for >= 80% of the remaining time",
        {
            "closed in": fmt_rate(sum(closed), n),
            "locked": fmt_rate(sum(locked), n),
            "late mean distance (m)": fmt_ci(mean_ci([late_mean_distance(e) for e in eps])),
        },
    )
    d.holds = sum(locked) / n >= 0.8
    figure_d(eps[0], ctx.out / f"{FIGURES['D']}.png")
    return [d], eps


def sensitivity(ctx: Context, grid: list[tuple[float, float]]) -> dict:
    """Claim A's oscillating-target capture rate and claim B's 1.05 lock rate per (a, gamma)."""
    out = {}
    runs = []
    for a, g in grid:
        wkw = kw(wave_speed=a, damping=g)
        runs += [a_run(ctx, "WavePursuer", wkw, "oscillating", s) for s in ctx.seeds]
        runs += [b_run(ctx, "WavePursuer", wkw, "HarmonicEvader", kw(), 1.05, s) for s in ctx.seeds]
    eps = play_all(runs, ctx.processes)
    n = len(ctx.seeds)
    for i, (a, g) in enumerate(grid):
        ea = eps[2 * i * n : (2 * i + 1) * n]
        eb = eps[(2 * i + 1) * n : (2 * i + 2) * n]
        out[(a, g)] = {
            "A oscillating captured": sum(e.capture_time is not None for e in ea) / n,
            "B 1.05 stayed within 1.5 m": sum(max_after_close(e) <= LOCK_RADIUS for e in eb) / n,
            "B 1.05 late mean distance": float(np.mean([late_mean_distance(e) for e in eb])),
        }
    figure_sensitivity(out, ctx.out / f"{FIGURES['S']}.png")
    return out


# ----------------------------------------------------------------------------- figures


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _map(ax, ws) -> None:
    ax.imshow(
        np.where(ws.occupancy, 0.25, 1.0),
        origin="lower",
        extent=(0, ws.width, 0, ws.height),
        cmap="gray",
        vmin=0,
        vmax=1,
    )
    ax.set_aspect("equal")


def _traces(ax, ep: Episode, ws, title: str) -> None:
    _map(ax, ws)
    for i, c in ((0, "tab:red"), (1, "tab:blue")):
        xy = ep.positions[:, i]
        ax.plot(
            xy[:, 0], xy[:, 1], color=c, lw=1.2, label=("pursuer" if i == 0 else "target/evader")
        )
        ax.plot(*xy[0], "o", color=c, ms=4)
    ax.set_title(title, fontsize=9)
    ax.tick_params(labelsize=7)


def _workspace(name: str):
    from pursuit_env.maps import make_map

    return make_map(name)


def figure_a(res: dict, path: Path) -> None:
    plt = _plt()
    ws = corridor_room()
    fig, axes = plt.subplots(
        3, 2, figsize=(12, 10), gridspec_kw={"width_ratios": [1.2, 1]}, constrained_layout=True
    )
    for row, p in enumerate(A_PURSUERS):
        ep = res[(p, "oscillating")][0]
        _traces(axes[row, 0], ep, ws, f"{p} pursuer vs oscillating target: traces")
        ax = axes[row, 1]
        for i, c, lab in ((0, "tab:red", "pursuer"), (1, "tab:blue", "target")):
            ax.plot(ep.times, ep.positions[:, i, 0], color=c, lw=1, label=f"{lab} x")
            ax.plot(ep.times, ep.positions[:, i, 1], color=c, lw=1, ls="--", label=f"{lab} y")
        ax.set(xlabel="t (s)", ylabel="m", title=f"{p}: x (solid) and y (dashed) against time")
        ax.legend(fontsize=6, ncol=2)
    axes[0, 0].legend(fontsize=7, loc="upper right")
    fig.savefig(path, dpi=100)
    plt.close(fig)


def figure_b(res: dict, path: Path) -> None:
    plt = _plt()
    ws = _workspace("cluttered")
    fig, axes = plt.subplots(4, 3, figsize=(12, 14), constrained_layout=True)
    for row, (p, v) in enumerate(res):
        ep = res[(p, v)][0]
        name = p.replace("Pursuer", "")
        _traces(axes[row, 0], ep, ws, f"Evader-harmonic vs pursuer-{name.lower()}, Ve={v}, Vp=1.00")
        axes[row, 1].plot(ep.times, distance(ep), "k", lw=1)
        axes[row, 1].axhline(SAFE, color="tab:blue", ls="--", lw=0.8)
        axes[row, 1].axhline(LOCK_RADIUS, color="tab:red", ls=":", lw=0.8)
        axes[row, 1].set(xlabel="t (s)", ylabel="m", title="relative distance")
        axes[row, 2].plot(ep.times, ep.positions[:, 1, 0], label="x")
        axes[row, 2].plot(ep.times, ep.positions[:, 1, 1], label="y")
        axes[row, 2].set(xlabel="t (s)", ylabel="m", title="X-Y evader")
        axes[row, 2].legend(fontsize=7)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def figure_c(ep: Episode, path: Path) -> None:
    plt = _plt()
    d = distance(ep)
    ok = np.isfinite(d)
    kappa = curvature(ep.positions[ok, 1], ep.dt)
    fig, ax = plt.subplots(figsize=(10, 3.5), constrained_layout=True)
    t = ep.times[ok]
    ax.plot(t, d[ok] / np.nanmax(d), "k", lw=1, label="relative distance (normalised)")
    ax.plot(
        t,
        kappa / max(kappa.max(), 1e-12),
        "tab:orange",
        lw=1,
        label="evader path curvature (normalised)",
    )
    ax.set(
        xlabel="t (s)",
        title="Fig. 18: curvature of the evader's path and the relative distance (wave pursuer, Ve = 1.05)",
    )
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def figure_d(ep: Episode, path: Path) -> None:
    plt = _plt()
    ws = _workspace("cluttered")
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), constrained_layout=True)
    _traces(axes[0], ep, ws, "Evader-random vs pursuer-wave, ve = 1.20, vp = 1.00")
    axes[1].plot(ep.times, distance(ep), "k", lw=1)
    axes[1].set(xlabel="t (s)", ylabel="m", title="relative distance")
    axes[2].plot(ep.times, ep.positions[:, 1, 0], label="evader x")
    axes[2].plot(ep.times, ep.positions[:, 1, 1], label="evader y")
    axes[2].set(xlabel="t (s)", ylabel="m", title="X-Y traces")
    axes[2].legend(fontsize=7)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def figure_sensitivity(out: dict, path: Path) -> None:
    plt = _plt()
    speeds = sorted({a for a, _ in out})
    damps = sorted({g for _, g in out})
    metrics = ["A oscillating captured", "B 1.05 stayed within 1.5 m"]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2), constrained_layout=True)
    for ax, mname in zip(axes, metrics, strict=True):
        grid = np.full((len(speeds), len(damps)), np.nan)
        for (a, g), v in out.items():
            grid[speeds.index(a), damps.index(g)] = v[mname]
        im = ax.imshow(grid, vmin=0, vmax=1, cmap="RdYlGn", origin="lower")
        for (i, j), v in np.ndenumerate(grid):
            ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=8)
        ax.set_xticks(range(len(damps)), [f"{g:g}" for g in damps])
        ax.set_yticks(range(len(speeds)), [f"{a:g}" for a in speeds])
        ax.set(xlabel="damping (1/s)", ylabel="wave speed (m/s)", title=mname)
    fig.colorbar(im, ax=axes.tolist(), shrink=0.8)
    fig.savefig(path, dpi=100)
    plt.close(fig)


# ----------------------------------------------------------------------------- report


def report(claims: list[Claim], details: dict, sens: dict, meta: dict, out: Path) -> str:
    lines = [
        "| claim | figure | the paper says | rule | measured | verdict |",
        "|---|---|---|---|---|---|",
    ]
    for c in claims:
        measured = "; ".join(f"{k}: {v}" for k, v in c.measured.items() if not isinstance(v, dict))
        if not measured:
            measured = "; ".join(
                f"{t}: rates {v['capture_rates']}, mean times {v['mean_capture_times_s']} s"
                for t, v in c.measured.items()
            )
        lines.append(
            f"| {c.scenario} | {c.figure} | {c.claim} | {c.rule} | {measured} | "
            f"**{'holds' if c.holds else 'does not hold'}** |"
        )
    table = "\n".join(lines)
    sens_lines = [
        "| wave speed (m/s) | damping (1/s) | " + " | ".join(next(iter(sens.values()))) + " |",
        "|---|---|" + "---|" * len(next(iter(sens.values()))),
    ]
    for (a, g), v in sorted(sens.items()):
        sens_lines.append(f"| {a:g} | {g:g} | " + " | ".join(f"{x:.2f}" for x in v.values()) + " |")
    md = [
        f"Seeds {meta['seeds']}, {meta['max_cycles']} steps of {meta['dt']} s; wave pursuer {meta['wave']}. "
        f"Made by `{meta['command']}` in {meta['elapsed_s']:.0f} s.",
        "",
        table,
        "",
        "Sensitivity of the wave pursuer (claim A: oscillating target captured; claim B: evader at 1.05 held within "
        "1.5 m after closing):",
        "",
        "\n".join(sens_lines),
        "",
        "Per-cell numbers:",
        "",
        "```",
        dumps(details, reasons=REASONS, indent=1),
        "```",
    ]
    text = "\n".join(md) + "\n"
    (out / "results.md").write_text(text)
    payload = {
        "meta": meta,
        "claims": [{**c.__dict__, "holds": bool(c.holds)} for c in claims],
        "details": details,
        "sensitivity": {f"a={a:g},gamma={g:g}": v for (a, g), v in sens.items()},
    }
    write_json(out / "results.json", payload, reasons=REASONS, indent=1)
    return text


README_START = "<!-- reproduce_paper:start -->"
README_END = "<!-- reproduce_paper:end -->"


def update_readme(text: str, out: Path, readme: Path) -> None:
    rel = out.as_posix()
    text = (
        text.split("Per-cell numbers:")[0]
        + f"Per-cell numbers: [{rel}/results.md]({rel}/results.md).\n"
    )
    figs = "\n".join(f"![{name}]({rel}/{name}.png)" for name in FIGURES.values())
    body = f"{README_START}\n{text}\n{figs}\n{README_END}"
    s = readme.read_text()
    if README_START in s:
        s = s[: s.index(README_START)] + body + s[s.index(README_END) + len(README_END) :]
    else:
        s += "\n" + body + "\n"
    readme.write_text(s)


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return value


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="reproduce_paper.py",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument(
        "--seeds", type=positive_int, default=10, help="seeds per claim (>= 1; >= 10 for a verdict)"
    )
    ap.add_argument(
        "--max-cycles", type=positive_int, default=900, help="steps of 0.1 s per episode (>= 1)"
    )
    ap.add_argument("--out-dir", default="results/paper")
    ap.add_argument("--processes", type=positive_int, default=2, help="worker processes (>= 1)")
    ap.add_argument(
        "--quick",
        action="store_true",
        help="2 seeds, 30 s episodes, a 2-point sweep: every file, fast",
    )
    ap.add_argument("--update-readme", action="store_true", help="write the results into README.md")
    args = ap.parse_args(argv)
    seeds, max_cycles = args.seeds, args.max_cycles
    grid = [(a, g) for a in (5.0, 10.0, 20.0) for g in (2.0, 12.0)]
    if args.quick:
        seeds, max_cycles, grid = 2, 300, [(10.0, 2.0), (10.0, 12.0)]
    out = Path(args.out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        ap.error(f"argument --out-dir: cannot create {str(out)!r}: {e.strerror or e}")
    ctx = Context(list(range(seeds)), args.processes, max_cycles, out)
    t0 = time.perf_counter()
    steps: list[tuple[str, Callable]] = []
    claims: list[Claim] = []
    details: dict = {}
    ca, da = scenario_a(ctx)
    claims += ca
    details["A"] = da
    cb, db, b_res = scenario_b(ctx)
    claims += cb
    details["B"] = db
    claims += scenario_c(ctx, b_res)
    cd, _ = scenario_d(ctx)
    claims += cd
    sens = sensitivity(ctx, grid)
    del steps
    wave = agents.WavePursuer()
    meta = {
        "seeds": f"0..{seeds - 1}",
        "max_cycles": max_cycles,
        "dt": 0.1,
        "wave": wave.params,
        "elapsed_s": time.perf_counter() - t0,
        "command": "python scripts/reproduce_paper.py "
        + " ".join(argv if argv is not None else sys.argv[1:]),
        "quick": args.quick,
    }
    text = report(claims, details, sens, meta, out)
    if args.update_readme:
        update_readme(text, out, Path(__file__).resolve().parents[1] / "README.md")
    for c in claims:
        print(
            f"{c.scenario} (Fig. {c.figure}): {'holds' if c.holds else 'does not hold'}  -  {c.claim}"
        )
    print(f"\nwrote {out}/results.md, results.json and figures in {meta['elapsed_s']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
