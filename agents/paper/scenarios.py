"""The paper's claims (Section VII), each with the rule that judges it on measured episodes.

A scenario plays its episodes over the seeds of a :class:`Context` and returns its
:class:`Claim` objects (the claim, the rule, the numbers measured for it and the verdict),
the per-cell numbers behind them and the episodes, which the figures draw. The scenarios
and the choices the paper leaves open are described in ``scripts/reproduce_paper.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from pursuit_env.analysis import (
    LOCK_RADIUS,
    bootstrap_mean_ci,
    closing_step,
    curvature_drop_correlation,
    format_mean_ci,
    format_rate,
    fraction_within,
    late_evader_spread,
    late_mean_distance,
    max_distance_after_closing,
    relative_distance,
    time_in_box,
    x_reversals_in_box,
)
from pursuit_env.rollout import Episode

from .episodes import CORRIDOR, Run, kw, play_all

__all__ = [
    "A_PURSUERS",
    "A_TARGETS",
    "SAFE",
    "Claim",
    "Context",
    "scenario_a",
    "scenario_b",
    "scenario_c",
    "scenario_d",
    "sensitivity",
]

#: The harmonic evader's safe distance in metres (Figs. 14-15).
SAFE = 4.0

#: Scenario A's targets: policy name and parameters (heading in rad, speeds in m/s).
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
#: Scenario A's pursuers, by the paper's names.
A_PURSUERS = {"Laplace": "HarmonicPursuer", "Diffusion": "DiffusionPursuer", "Wave": "WavePursuer"}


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
    """What every scenario shares: the seeds, the worker processes, the episode length."""

    seeds: list[int]
    processes: int
    max_cycles: int
    wave_kw: tuple = ()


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


def scenario_a(ctx: Context) -> tuple[list[Claim], dict, dict]:
    """Figs. 11-13: the three field pursuers against passive targets in the corridor room.

    Returns
    -------
    claims : list of Claim
        A1 (equal on the stationary, linear and slow targets), A2 (Laplace paralysed by
        the oscillating or the reactive target), A3 (diffusion lags, wave follows).
    details : dict
        Per pursuer and target: captures, capture time, time in the corridor, reversals.
    episodes : dict
        ``(pursuer name, target name) -> episodes``, one per seed.
    """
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
            "capture_time": bootstrap_mean_ci(
                [x.capture_time if x.capture_time is not None else np.nan for x in e]
            ),
            "corridor_time": bootstrap_mean_ci([time_in_box(x, CORRIDOR) for x in e]),
            "reversals": bootstrap_mean_ci([x_reversals_in_box(x, CORRIDOR) for x in e]),
            "mean_distance": bootstrap_mean_ci(
                [float(np.nanmean(relative_distance(x))) for x in e]
            ),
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
            "Laplace captured (oscillating)": format_rate(lap["captured"], n),
            "Laplace time in corridor (s, oscillating)": format_mean_ci(
                lap["corridor_time"], digits=1
            ),
            "Laplace x-reversals in corridor (oscillating)": format_mean_ci(
                lap["reversals"], digits=1
            ),
            "Laplace captured (reactive)": format_rate(rea["Laplace"]["captured"], n),
            "Laplace time in corridor (s, reactive)": format_mean_ci(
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
            "Wave captured": format_rate(wav["captured"], n),
            "Diffusion captured": format_rate(dif["captured"], n),
            "Wave capture time (s)": format_mean_ci(wav["capture_time"], digits=1),
            "Diffusion capture time (s)": format_mean_ci(dif["capture_time"], digits=1),
        },
    )
    a3.holds = wav["captured"] / n >= 0.8 and (
        dif["captured"] < wav["captured"]
        or (dif["captured"] == wav["captured"] and dif["capture_time"][0] > wav["capture_time"][0])
    )
    detail = {
        f"{p} / {t}": {
            "captured": format_rate(v["captured"], n),
            "capture time (s)": format_mean_ci(v["capture_time"], digits=1),
            "time in corridor (s)": format_mean_ci(v["corridor_time"], digits=1),
            "x-reversals in corridor": format_mean_ci(v["reversals"], digits=1),
        }
        for (p, t), v in table.items()
    }
    return [a1, a2, a3], detail, res


def scenario_b(ctx: Context) -> tuple[list[Claim], dict, dict]:
    """Figs. 14-17: the harmonic and the wave pursuer against the harmonic evader.

    Returns
    -------
    claims : list of Claim
        B1 (at 0.95 both pin the evader, the wave pursuer tighter), B2 (at 1.05 the
        harmonic pursuer cannot lock), B3 (at 1.05 the wave pursuer keeps its lock).
    details : dict
        Per pursuer and evader speed: late distance, roaming, closings, time within 4 m.
    episodes : dict
        ``(pursuer class name, evader speed) -> episodes``, one per seed.
    """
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
            "late_mean_distance": bootstrap_mean_ci([late_mean_distance(x) for x in e]),
            "evader_spread_late": bootstrap_mean_ci([late_evader_spread(x) for x in e]),
            "max_after_close": [max_distance_after_closing(x) for x in e],
            "closed": sum(closing_step(x) is not None for x in e),
            "within_4m": bootstrap_mean_ci([fraction_within(x, SAFE, after=10.0) for x in e]),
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
            "Harmonic late mean distance (m)": format_mean_ci(h95["late_mean_distance"]),
            "Wave late mean distance (m)": format_mean_ci(w95["late_mean_distance"]),
            "Harmonic evader roaming, late (m)": format_mean_ci(h95["evader_spread_late"]),
            "Wave evader roaming, late (m)": format_mean_ci(w95["evader_spread_late"]),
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
            "late mean distance (m)": format_mean_ci(h105["late_mean_distance"]),
            "time within 4 m": format_mean_ci(h105["within_4m"]),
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
            "closed in": format_rate(w105["closed"], n),
            "stayed within 1.5 m after closing": format_rate(sum(stay), n),
            "largest distance after closing (m), median": round(
                float(np.median(w105["max_after_close"])), 2
            ),
        },
    )
    b3.holds = sum(stay) / n >= 0.8
    detail = {
        f"{p} vs evader {v}": {
            k: (format_mean_ci(val) if isinstance(val, tuple) else val)
            for k, val in mm.items()
            if k != "max_after_close"
        }
        for (p, v), mm in m.items()
    }
    return [b1, b2, b3], detail, res


def scenario_c(ctx: Context, b_episodes: dict) -> list[Claim]:
    """Fig. 18: on scenario B's wave pursuer at 1.05, do drops of the distance coincide
    with peaks of the evader path's curvature?"""
    eps = b_episodes[("WavePursuer", 1.05)]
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
            "Spearman r (moving samples), mean over episodes": format_mean_ci(
                bootstrap_mean_ci(r), digits=3
            ),
            "episodes with r > 0": f"{sum(v > 0 for v in r)}/{len(r)}",
            "combined p (Fisher)": round(fisher, 4),
            "Spearman r with rest counted as zero curvature": format_mean_ci(
                bootstrap_mean_ci(r_all), digits=3
            ),
        },
    )
    lo = bootstrap_mean_ci(r)[1]
    c.holds = bool(np.isfinite(lo) and lo > 0 and fisher < 0.05)
    return [c]


def scenario_d(ctx: Context) -> tuple[list[Claim], list[Episode]]:
    """Fig. 20: the random evader (risk level 0.6) at 1.20 against the wave pursuer."""
    flat = [
        b_run(ctx, "WavePursuer", ctx.wave_kw, "RandomEvader", kw(risk_level=0.6), 1.2, s)
        for s in ctx.seeds
    ]
    eps = play_all(flat, ctx.processes)
    n = len(ctx.seeds)
    closed = [closing_step(e) is not None for e in eps]
    locked = []
    for e in eps:
        k = closing_step(e)
        locked.append(
            k is not None and float(np.mean(relative_distance(e)[k:] <= 2 * LOCK_RADIUS)) >= 0.8
        )
    d = Claim(
        "D",
        "20",
        "Random evader (risk 0.6, 20% faster): the wave pursuer catches up and establishes a lock.",
        f"in >= 80% of episodes the pursuer closes within {LOCK_RADIUS} m, and afterwards stays within "
        f"{2 * LOCK_RADIUS} m for >= 80% of the remaining time",
        {
            "closed in": format_rate(sum(closed), n),
            "locked": format_rate(sum(locked), n),
            "late mean distance (m)": format_mean_ci(
                bootstrap_mean_ci([late_mean_distance(e) for e in eps])
            ),
        },
    )
    d.holds = sum(locked) / n >= 0.8
    return [d], eps


def sensitivity(ctx: Context, grid: list[tuple[float, float]]) -> dict:
    """Claim A's oscillating-target capture rate and claim B's 1.05 lock rate per
    ``(wave speed a, damping gamma)`` of the wave pursuer.

    Returns
    -------
    dict
        ``(a, gamma) -> {metric name: value}``.
    """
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
            "B 1.05 stayed within 1.5 m": sum(
                max_distance_after_closing(e) <= LOCK_RADIUS for e in eb
            )
            / n,
            "B 1.05 late mean distance": float(np.mean([late_mean_distance(e) for e in eb])),
        }
    return out
