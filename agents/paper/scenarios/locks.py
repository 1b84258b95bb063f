"""Scenarios B, C and D (Figs. 14-20): the harmonic and random evaders, locks and
curvature, and the sensitivity sweep of the wave pursuer."""

from __future__ import annotations

import math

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
)
from pursuit_env.rollout import Episode

from ..episodes import kw, play_all
from .common import (
    LOCKED,
    SAFE,
    WALLS,
    WAVE_REGIMES,
    Claim,
    Context,
    _contrast_dict,
    _play_grouped,
    a_run,
    b_run,
)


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
