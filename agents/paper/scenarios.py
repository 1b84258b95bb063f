"""The paper's claims (Section VII), each with the rule that judges it on measured episodes.

A scenario plays its episodes over the seeds of a :class:`Context` and returns its
:class:`Claim` objects (the claim, the rule, the numbers measured for it and the verdict),
the per-cell numbers behind them and the episodes, which the figures draw. Every
scenario, metric and rule is the pre-registered protocol, ``docs/paper/protocol.md``;
each claim has one primary entry (reflecting walls, the tuned wave regime) and its
crossed variants as further entries (``primary=False``). Every wave claim is a paired
contrast against the harmonic pursuer on the same seeds
(:func:`pursuit_env.analysis.paired_contrast`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from pursuit_env.analysis import (
    LOCK_RADIUS,
    PairedContrast,
    bootstrap_mean_ci,
    closing_step,
    curvature_drop_correlation,
    format_contrast,
    format_mean_ci,
    format_rate,
    fraction_within,
    late_evader_spread,
    late_mean_distance,
    lock_fraction,
    paired_contrast,
    post_closing_quantile,
    time_in_box,
    x_reversals_in_box,
)
from pursuit_env.rollout import Episode

from .episodes import RING_CORRIDOR, Run, kw, play_all

__all__ = [
    "A_PURSUERS",
    "A_TARGETS",
    "LOCKED",
    "SAFE",
    "TUNING_MAP",
    "TUNING_SEEDS",
    "VERDICT_SEEDS",
    "WALLS",
    "WAVE_REGIMES",
    "Claim",
    "Context",
    "b3_holds",
    "episode_metrics",
    "scenario_a",
    "scenario_b",
    "scenario_c",
    "scenario_d",
    "sensitivity",
]

#: The harmonic evader's safe distance in metres (Figs. 14-15).
SAFE = 4.0
#: A pursuer is *locked* on an episode when at least this fraction of its post-closing
#: time is within :data:`~pursuit_env.analysis.LOCK_RADIUS` (protocol, section 3).
LOCKED = 0.95
#: The protocol's verdict seeds: at least this many per cell (seeds 0..19).
VERDICT_SEEDS = 20
#: The seeds ``scripts/sweep_wave.py`` tunes the wave pursuer on, and its map: disjoint
#: from every verdict seed and map (protocol, section 1).
TUNING_SEEDS = list(range(1000, 1008))
TUNING_MAP = "cluttered:1"
#: The verdict map of scenarios B-D (``cluttered``, seed 0).
B_MAP = "cluttered:0"

#: Scenario A's targets: policy name and parameters (heading in rad, speeds in m/s).
A_TARGETS = {
    "stationary": ("StationaryTarget", kw()),
    "linear": ("LinearTarget", kw(heading=0.0, speed=0.5)),
    "slow": ("LinearTarget", kw(heading=0.0, speed=0.2)),
    # Along x (the normal of heading pi/2): 4 f A = 1.2 m/s >= v_p; no drift.
    "oscillating": (
        "SinusoidalTarget",
        kw(heading=math.pi / 2, speed=0.0, amplitude=2.0, frequency=0.15),
    ),
    # The mechanism the paper gives for Fig. 11: a target that counters the tracker's moves.
    "reactive": ("CounterEvader", kw(axis_heading=0.0, gain=1.0, drift_speed=0.0)),
}
#: Scenario A's pursuers, by the paper's names (eq. 37 saturated, agents.paper.saturated).
A_PURSUERS = {
    "Laplace": "SaturatedHarmonic",
    "Diffusion": "SaturatedDiffusion",
    "Wave": "SaturatedWave",
}
#: The wave pursuer's two regimes crossed in B: the tuned defaults (primary) and a lightly
#: damped one close to eq. 3.
WAVE_REGIMES = {"tuned": kw(), "light": kw(damping=1.0)}
#: The evader's wall conditions crossed in B-D (the first is primary).
WALLS = ("reflecting", "absorbing")


@dataclass
class Claim:
    """A claim of the paper, the numbers measured for it and the verdict of its rule.

    ``primary`` marks the one entry per claim that is the verdict (reflecting walls, the
    tuned wave regime); ``variant`` names the crossed choices of the others. ``control``
    (C, D) is the harmonic pursuer's name and its numbers beside the wave pursuer's;
    ``contrast`` is the paired wave-minus-harmonic statistic the headline figure draws.
    """

    scenario: str
    figure: str
    claim: str
    rule: str
    measured: dict = field(default_factory=dict)
    holds: bool | None = None
    primary: bool = True
    variant: dict = field(default_factory=dict)
    control: dict | None = None
    contrast: dict | None = None


@dataclass
class Context:
    """What every scenario shares: the seeds, the worker processes, the episode length."""

    seeds: list[int]
    processes: int
    max_cycles: int
    wave_kw: tuple = ()


def _contrast_dict(c: PairedContrast, metric: str, wave: str, control: str) -> dict:
    return {
        "metric": metric,
        "wave": wave,
        "control": control,
        "alternative": c.alternative,
        "mean_difference": c.mean,
        "low": c.low,
        "high": c.high,
        "p": c.p,
        "n": c.n,
    }


def a_run(ctx: Context, pursuer: str, pursuer_kw: tuple, target: str, seed: int) -> Run:
    """An episode of scenario A: ring room, target top speed 2 m/s, terminate on capture."""
    tcls, tkw = A_TARGETS[target]
    return Run(pursuer, pursuer_kw, tcls, tkw, "ring_room", 2.0, ctx.max_cycles, True, seed, "ring")


def b_run(
    ctx: Context,
    pursuer: str,
    pursuer_kw: tuple,
    evader: str,
    evader_kw: tuple,
    speed: float,
    seed: int,
) -> Run:
    """An episode of scenarios B-D: cluttered map (seed 0), random starts, no termination."""
    return Run(
        pursuer, pursuer_kw, evader, evader_kw, B_MAP, speed, ctx.max_cycles, False, seed, "random"
    )


def _play_grouped(ctx: Context, runs: dict) -> dict:
    """Play ``{key: [Run per seed]}`` in one pool; ``{key: [Episode per seed]}``."""
    keys = list(runs)
    eps = play_all([r for k in keys for r in runs[k]], ctx.processes)
    n = len(ctx.seeds)
    return {k: eps[i * n : (i + 1) * n] for i, k in enumerate(keys)}


def scenario_a(ctx: Context) -> tuple[list[Claim], dict, dict]:
    """Figs. 11-13: the three saturated-descent pursuers against passive targets on the ring.

    Returns
    -------
    claims : list of Claim
        A1 (equal on the stationary, linear and slow targets), A2 (Laplace paralysed;
        primary: oscillating, non-primary: reactive), A3 (diffusion lags, wave follows;
        the same two entries).
    details : dict
        Per pursuer and target: captures, capture time, time in the corridor, reversals.
    episodes : dict
        ``(pursuer name, target name) -> episodes``, one per seed.
    """
    res = _play_grouped(
        ctx,
        {
            (p, t): [a_run(ctx, cls, ctx.wave_kw if p == "Wave" else kw(), t, s) for s in ctx.seeds]
            for p, cls in A_PURSUERS.items()
            for t in A_TARGETS
        },
    )
    n = len(ctx.seeds)
    horizon = ctx.max_cycles * 0.1
    table = {}
    for (p, t), e in res.items():
        times = [x.capture_time if x.capture_time is not None else math.nan for x in e]
        table[(p, t)] = {
            "captured": sum(np.isfinite(times)),
            "times": times,
            "censored": [v if np.isfinite(v) else horizon for v in times],
            "capture_time": bootstrap_mean_ci(times),
            "corridor_time": bootstrap_mean_ci([time_in_box(x, RING_CORRIDOR) for x in e]),
            "reversals": bootstrap_mean_ci([x_reversals_in_box(x, RING_CORRIDOR) for x in e]),
        }
    # A1: equal on the first three targets.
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
        "every pursuer captures >= 90% of episodes on each of the three targets, and the mean "
        "capture times differ by at most 20% between pursuers",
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
    a2s, a3s = [], []
    half = 0.5 * horizon
    for target in ("oscillating", "reactive"):
        primary = target == "oscillating"
        lap = table[("Laplace", target)]
        a2 = Claim(
            "A",
            "11",
            "Oscillating target: the quasi-stationary Laplace pursuer is paralysed "
            "(a limit cycle in the corridor).",
            f"against the {target} target the Laplace pursuer captures <= 20% of the episodes "
            f"and spends on average more than half the episode ({half:g} s) in its corridor",
            {
                "Laplace captured": format_rate(lap["captured"], n),
                "Laplace time in corridor (s)": format_mean_ci(lap["corridor_time"], digits=1),
                "Laplace x-reversals in corridor": format_mean_ci(lap["reversals"], digits=1),
                "Laplace capture time (s)": format_mean_ci(lap["capture_time"], digits=1),
            },
            primary=primary,
            variant={"target": target},
        )
        a2.holds = lap["captured"] / n <= 0.2 and lap["corridor_time"][0] > half
        if not a2.holds:
            a2.measured["verdict note"] = (
                "the Laplace pursuer does not freeze"
                if lap["captured"] / n > 0.2
                else "the Laplace pursuer captures rarely but leaves its corridor"
            )
        wav, dif = table[("Wave", target)], table[("Diffusion", target)]
        vs_dif = paired_contrast(wav["censored"], dif["censored"], alternative="less")
        vs_lap = paired_contrast(wav["censored"], lap["censored"], alternative="less")
        a3 = Claim(
            "A",
            "12-13",
            "Oscillating target: the diffusion pursuer lags, the wave pursuer follows.",
            f"against the {target} target the wave pursuer captures >= 80% of the episodes and "
            f"captures sooner than the diffusion pursuer (capture time, uncaptured = {horizon:g} s; "
            "one-sided Wilcoxon signed-rank on the paired seeds, p < 0.05)",
            {
                "Wave captured": format_rate(wav["captured"], n),
                "Diffusion captured": format_rate(dif["captured"], n),
                "Wave capture time (s)": format_mean_ci(wav["capture_time"], digits=1),
                "Diffusion capture time (s)": format_mean_ci(dif["capture_time"], digits=1),
                "wave - diffusion capture time (s)": format_contrast(vs_dif, digits=1),
                "p (wave sooner than diffusion)": vs_dif.p,
                "wave - Laplace capture time (s)": format_contrast(vs_lap, digits=1),
            },
            primary=primary,
            variant={"target": target},
            contrast=_contrast_dict(
                vs_lap, "capture time (s), uncaptured = horizon", "Wave", "Laplace"
            ),
        )
        a3.holds = bool(wav["captured"] / n >= 0.8 and vs_dif.p < 0.05)
        a2s.append(a2)
        a3s.append(a3)
    claims = [a1, *a2s, *a3s]
    detail = {
        f"{p} / {t}": {
            "captured": format_rate(v["captured"], n),
            "capture time (s)": format_mean_ci(v["capture_time"], digits=1),
            "time in corridor (s)": format_mean_ci(v["corridor_time"], digits=1),
            "x-reversals in corridor": format_mean_ci(v["reversals"], digits=1),
        }
        for (p, t), v in table.items()
    }
    return claims, detail, res


def episode_metrics(ep: Episode) -> dict:
    """The per-episode numbers of B-D (protocol, section 3)."""
    return {
        "lock_fraction": lock_fraction(ep),
        "p95": post_closing_quantile(ep, 0.95),
        "closed": closing_step(ep) is not None,
        "late_mean_distance": late_mean_distance(ep),
        "late_evader_spread": late_evader_spread(ep),
        "within_4m": fraction_within(ep, SAFE, after=10.0),
    }


def _column(ms: list[dict], key: str) -> list:
    return [m[key] for m in ms]


def _summary(ms: list[dict]) -> dict:
    """A cell's per-episode metrics summarised (rates with Wilson, means with bootstrap)."""
    n = len(ms)
    locked = sum(m["lock_fraction"] >= LOCKED for m in ms)
    return {
        "closed in": format_rate(sum(_column(ms, "closed")), n),
        "locked (>= 95% of post-closing time within 1.5 m)": format_rate(locked, n),
        "lock fraction": format_mean_ci(bootstrap_mean_ci(_column(ms, "lock_fraction"))),
        "p95 distance post-closing (m)": format_mean_ci(bootstrap_mean_ci(_column(ms, "p95"))),
        "late mean distance (m)": format_mean_ci(
            bootstrap_mean_ci(_column(ms, "late_mean_distance"))
        ),
        "late evader roaming (m)": format_mean_ci(
            bootstrap_mean_ci(_column(ms, "late_evader_spread"))
        ),
        "time within 4 m after 10 s": format_mean_ci(bootstrap_mean_ci(_column(ms, "within_4m"))),
    }


def b3_holds(wave_lock: list[float], harmonic_lock: list[float]) -> tuple[bool, PairedContrast]:
    """B3's rule (protocol, section 3) on per-episode lock fractions over paired seeds.

    Holds iff the wave pursuer is locked (lock fraction >= :data:`LOCKED`) in >= 80% of
    the episodes and its lock fraction beats the harmonic pursuer's: one-sided Wilcoxon
    signed-rank, p < 0.05. Returns the verdict and the contrast (wave minus harmonic).
    """
    w = np.asarray(wave_lock, dtype=float)
    c = paired_contrast(w, harmonic_lock, alternative="greater")
    rate = float(np.mean(w >= LOCKED)) if w.size else 0.0
    return bool(rate >= 0.8 and np.isfinite(c.p) and c.p < 0.05), c


def scenario_b(ctx: Context) -> tuple[list[Claim], dict, dict, dict]:
    """Figs. 14-17: the harmonic and the wave pursuer against the harmonic evader.

    Returns
    -------
    claims : list of Claim
        B1 (at 0.95 both pin the evader, the wave pursuer tighter), B2 (at 1.05 the
        harmonic pursuer cannot lock), B3 (at 1.05 the wave pursuer keeps its lock), each
        with its primary entry and the crossed variants (walls, wave regime).
    details : dict
        Per cell: closings, locks, lock fraction, p95, late distance, roaming, within 4 m.
    episodes : dict
        ``(pursuer label, evader speed, walls) -> episodes``; labels ``"harmonic"``,
        ``"wave/tuned"``, ``"wave/light"``.
    metrics : dict
        The same keys -> per-episode :func:`episode_metrics`.
    """
    runs = {}
    for walls in WALLS:
        ekw = kw(walls=walls)
        for v in (0.95, 1.05):
            runs[("harmonic", v, walls)] = [
                b_run(ctx, "HarmonicPursuer", kw(), "HarmonicEvader", ekw, v, s) for s in ctx.seeds
            ]
            for regime, wkw in WAVE_REGIMES.items():
                wkw = ctx.wave_kw if regime == "tuned" else wkw
                runs[(f"wave/{regime}", v, walls)] = [
                    b_run(ctx, "WavePursuer", wkw, "HarmonicEvader", ekw, v, s) for s in ctx.seeds
                ]
    res = _play_grouped(ctx, runs)
    met = {k: [episode_metrics(e) for e in eps] for k, eps in res.items()}
    n = len(ctx.seeds)
    claims: list[Claim] = []
    b1s, b2s, b3s = [], [], []
    for walls in WALLS:
        h95, h105 = met[("harmonic", 0.95, walls)], met[("harmonic", 1.05, walls)]
        locked_h = sum(m["lock_fraction"] >= LOCKED for m in h105)
        within = bootstrap_mean_ci(_column(h105, "within_4m"))
        b2 = Claim(
            "B",
            "15",
            "Evader at 1.05: the harmonic pursuer cannot lock; it keeps within about 4 m most "
            "of the time.",
            "the harmonic pursuer is locked (>= 95% of post-closing time within 1.5 m) in at "
            "most 20% of the episodes, and after the first 10 s it is within 4 m for more than "
            "half of the time (mean over seeds)",
            {
                "harmonic locked": format_rate(locked_h, n),
                "harmonic lock fraction": format_mean_ci(
                    bootstrap_mean_ci(_column(h105, "lock_fraction"))
                ),
                "time within 4 m": format_mean_ci(within),
                "late mean distance (m)": format_mean_ci(
                    bootstrap_mean_ci(_column(h105, "late_mean_distance"))
                ),
            },
            primary=walls == "reflecting",
            variant={"walls": walls},
        )
        b2.holds = bool(locked_h / n <= 0.2 and within[0] > 0.5)
        b2s.append(b2)
        for regime in WAVE_REGIMES:
            primary = walls == "reflecting" and regime == "tuned"
            variant = {"walls": walls, "wave": regime}
            w95, w105 = met[(f"wave/{regime}", 0.95, walls)], met[(f"wave/{regime}", 1.05, walls)]
            tight = paired_contrast(
                _column(w95, "late_mean_distance"),
                _column(h95, "late_mean_distance"),
                alternative="less",
            )
            late = {
                name: bootstrap_mean_ci(_column(ms, "late_mean_distance"))
                for name, ms in (("harmonic", h95), ("wave", w95))
            }
            roam = {
                name: bootstrap_mean_ci(_column(ms, "late_evader_spread"))
                for name, ms in (("harmonic", h95), ("wave", w95))
            }
            b1 = Claim(
                "B",
                "14, 16",
                "Evader at 0.95: both pursuers pin it; the wave pursuer locks tighter.",
                f"for both pursuers the mean over seeds of the late (second-half) mean distance is "
                f"below {LOCK_RADIUS} m and of the evader's late roaming (RMS) below 1 m; and the "
                "wave pursuer's late mean distance is smaller than the harmonic one's (one-sided "
                "Wilcoxon signed-rank on the paired seeds, p < 0.05)",
                {
                    "Harmonic late mean distance (m)": format_mean_ci(late["harmonic"]),
                    "Wave late mean distance (m)": format_mean_ci(late["wave"]),
                    "Harmonic evader roaming, late (m)": format_mean_ci(roam["harmonic"]),
                    "Wave evader roaming, late (m)": format_mean_ci(roam["wave"]),
                    "wave - harmonic late mean distance (m)": format_contrast(tight),
                    "p (wave tighter)": tight.p,
                },
                primary=primary,
                variant=variant,
                contrast=_contrast_dict(tight, "late mean distance (m)", "wave", "harmonic"),
            )
            pinned = all(late[k][0] < LOCK_RADIUS and roam[k][0] < 1.0 for k in late)
            b1.holds = bool(pinned and np.isfinite(tight.p) and tight.p < 0.05)
            b1s.append(b1)
            wl, hl = _column(w105, "lock_fraction"), _column(h105, "lock_fraction")
            holds, lock_c = b3_holds(wl, hl)
            p95_c = paired_contrast(_column(w105, "p95"), _column(h105, "p95"), alternative="less")
            b3 = Claim(
                "B",
                "17",
                "Evader at 1.05: the wave pursuer stays within 1.5 m at all times after it "
                "closes in.",
                f"the wave pursuer is locked (>= 95% of post-closing time within {LOCK_RADIUS} m) "
                "in >= 80% of the episodes, and its lock fraction is larger than the harmonic "
                "pursuer's (one-sided Wilcoxon signed-rank on the paired seeds, p < 0.05)",
                {
                    "wave closed in": format_rate(sum(_column(w105, "closed")), n),
                    "wave locked": format_rate(sum(v >= LOCKED for v in wl), n),
                    "harmonic locked": format_rate(sum(v >= LOCKED for v in hl), n),
                    "wave lock fraction": format_mean_ci(bootstrap_mean_ci(wl)),
                    "harmonic lock fraction": format_mean_ci(bootstrap_mean_ci(hl)),
                    "wave - harmonic lock fraction": format_contrast(lock_c),
                    "p (wave locks more)": lock_c.p,
                    "wave - harmonic p95 distance post-closing (m)": format_contrast(p95_c),
                    "p (wave p95 smaller)": p95_c.p,
                },
                primary=primary,
                variant=variant,
                contrast=_contrast_dict(lock_c, "lock fraction", "wave", "harmonic"),
            )
            b3.holds = holds
            b3s.append(b3)
    claims = [*_primary_first(b1s), *_primary_first(b2s), *_primary_first(b3s)]
    detail = {
        f"{p} vs evader {v}, {walls} walls": _summary(ms) for (p, v, walls), ms in met.items()
    }
    return claims, detail, res, met


def _primary_first(claims: list[Claim]) -> list[Claim]:
    return sorted(claims, key=lambda c: not c.primary)


def _correlations(eps: list[Episode], seeds: list[int]) -> dict:
    rs = [curvature_drop_correlation(e, seed=s) for e, s in zip(eps, seeds, strict=True)]
    rs_all = [
        curvature_drop_correlation(e, seed=s, moving_only=False)
        for e, s in zip(eps, seeds, strict=True)
    ]
    r = [x[0] for x in rs]
    ps = [x[1] for x in rs if np.isfinite(x[1])]
    fisher = float(stats.combine_pvalues(ps, method="fisher").pvalue) if ps else math.nan
    return {
        "r": r,
        "mean_r": bootstrap_mean_ci(r),
        "positive": sum(v > 0 for v in r if np.isfinite(v)),
        "defined": sum(np.isfinite(v) for v in r),
        "fisher": fisher,
        "r_all": bootstrap_mean_ci([x[0] for x in rs_all]),
    }


def _correlation_numbers(c: dict) -> dict:
    return {
        "Spearman r (moving samples), mean over episodes": format_mean_ci(c["mean_r"], digits=3),
        "episodes with r > 0": f"{c['positive']}/{c['defined']}",
        "combined p (Fisher)": c["fisher"],
        "Spearman r with rest counted as zero curvature": format_mean_ci(c["r_all"], digits=3),
    }


def scenario_c(ctx: Context, b_episodes: dict) -> tuple[list[Claim], dict]:
    """Fig. 18: on scenario B's 1.05 episodes, do drops of the distance coincide with peaks
    of the evader path's curvature, for the tuned wave pursuer more than for the harmonic
    control on the same seeds?

    Returns the claims (primary: reflecting walls; absorbing) and, per walls, the
    per-episode correlations ``{"wave": [...], "harmonic": [...]}`` that Fig. 18 draws.
    """
    claims, per_episode = [], {}
    for walls in WALLS:
        wave = _correlations(b_episodes[("wave/tuned", 1.05, walls)], ctx.seeds)
        harm = _correlations(b_episodes[("harmonic", 1.05, walls)], ctx.seeds)
        per_episode[walls] = {"wave": wave["r"], "harmonic": harm["r"]}
        vs = paired_contrast(wave["r"], harm["r"], alternative="greater")
        c = Claim(
            "C",
            "18",
            "Sudden drops in relative distance coincide with peaks in the evader path's "
            "curvature (wave pursuer, 1.05), a sign that the wave approach directs motion "
            "better than the harmonic one.",
            "over samples where the evader moves, the wave pursuer's mean per-episode Spearman "
            "correlation between curvature and the distance drop over the next second is "
            "positive with a bootstrap 95% interval above 0, the per-episode circular-shift "
            "permutation p-values combine (Fisher) to p < 0.05, and the wave pursuer's "
            "correlation is larger than the harmonic pursuer's on the paired seeds (one-sided "
            "Wilcoxon signed-rank, p < 0.05)",
            {
                **_correlation_numbers(wave),
                "wave - harmonic r": format_contrast(vs, digits=3),
                "p (wave r larger)": vs.p,
            },
            primary=walls == "reflecting",
            variant={"walls": walls, "wave": "tuned"},
            control={"pursuer": "HarmonicPursuer", **_correlation_numbers(harm)},
            contrast=_contrast_dict(vs, "Spearman r (curvature, drop)", "wave", "harmonic"),
        )
        lo = wave["mean_r"][1]
        c.holds = bool(
            np.isfinite(lo)
            and lo > 0
            and np.isfinite(wave["fisher"])
            and wave["fisher"] < 0.05
            and np.isfinite(vs.p)
            and vs.p < 0.05
        )
        claims.append(c)
    return claims, per_episode


def scenario_d(ctx: Context) -> tuple[list[Claim], dict]:
    """Fig. 20: the random evader (risk level 0.6) at 1.20 against the tuned wave pursuer,
    and the harmonic pursuer as control on the same seeds.

    Returns the claims (primary: reflecting walls; absorbing) and the episodes,
    ``(pursuer label, walls) -> episodes``.
    """
    runs = {}
    for walls in WALLS:
        ekw = kw(risk_level=0.6, walls=walls)
        runs[("wave/tuned", walls)] = [
            b_run(ctx, "WavePursuer", ctx.wave_kw, "RandomEvader", ekw, 1.2, s) for s in ctx.seeds
        ]
        runs[("harmonic", walls)] = [
            b_run(ctx, "HarmonicPursuer", kw(), "RandomEvader", ekw, 1.2, s) for s in ctx.seeds
        ]
    res = _play_grouped(ctx, runs)
    n = len(ctx.seeds)
    claims = []
    for walls in WALLS:
        w = [episode_metrics(e) for e in res[("wave/tuned", walls)]]
        h = [episode_metrics(e) for e in res[("harmonic", walls)]]
        wl, hl = _column(w, "lock_fraction"), _column(h, "lock_fraction")
        vs = paired_contrast(wl, hl, alternative="greater")
        locked = sum(v >= LOCKED for v in wl)

        def numbers(ms: list[dict]) -> dict:
            return {
                "closed in": format_rate(sum(_column(ms, "closed")), n),
                "locked": format_rate(sum(m["lock_fraction"] >= LOCKED for m in ms), n),
                "lock fraction": format_mean_ci(bootstrap_mean_ci(_column(ms, "lock_fraction"))),
                "p95 distance post-closing (m)": format_mean_ci(
                    bootstrap_mean_ci(_column(ms, "p95"))
                ),
                "late mean distance (m)": format_mean_ci(
                    bootstrap_mean_ci(_column(ms, "late_mean_distance"))
                ),
            }

        d = Claim(
            "D",
            "20",
            "Random evader (risk 0.6, 20% faster): the wave pursuer catches up and establishes "
            "a lock.",
            f"the wave pursuer is locked (>= 95% of post-closing time within {LOCK_RADIUS} m) in "
            ">= 80% of the episodes, and its lock fraction is larger than the harmonic "
            "pursuer's on the paired seeds (one-sided Wilcoxon signed-rank, p < 0.05)",
            {
                **numbers(w),
                "wave - harmonic lock fraction": format_contrast(vs),
                "p (wave locks more)": vs.p,
            },
            primary=walls == "reflecting",
            variant={"walls": walls, "wave": "tuned"},
            control={"pursuer": "HarmonicPursuer", **numbers(h)},
            contrast=_contrast_dict(vs, "lock fraction", "wave", "harmonic"),
        )
        d.holds = bool(locked / n >= 0.8 and np.isfinite(vs.p) and vs.p < 0.05)
        claims.append(d)
    return claims, res


def sensitivity(ctx: Context, grid: list[tuple[float, float]]) -> dict:
    """Claim A's oscillating-target capture rate and claim B's 1.05 lock rate and late
    distance per ``(wave speed a, damping gamma)`` of the wave pursuer (descriptive).

    Returns
    -------
    dict
        ``(a, gamma) -> {metric name: value}``.
    """
    out = {}
    runs = []
    for a, g in grid:
        wkw = kw(wave_speed=a, damping=g)
        runs += [a_run(ctx, "SaturatedWave", wkw, "oscillating", s) for s in ctx.seeds]
        runs += [b_run(ctx, "WavePursuer", wkw, "HarmonicEvader", kw(), 1.05, s) for s in ctx.seeds]
    eps = play_all(runs, ctx.processes)
    n = len(ctx.seeds)
    for i, (a, g) in enumerate(grid):
        ea = eps[2 * i * n : (2 * i + 1) * n]
        eb = eps[(2 * i + 1) * n : (2 * i + 2) * n]
        out[(a, g)] = {
            "A oscillating captured": sum(e.capture_time is not None for e in ea) / n,
            "B 1.05 locked": sum(lock_fraction(e) >= LOCKED for e in eb) / n,
            "B 1.05 late mean distance": float(np.mean([late_mean_distance(e) for e in eb])),
        }
    return out
