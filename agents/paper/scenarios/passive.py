"""Scenario A (Figs. 11-13): passive targets on the ring, unnormalised descent."""

from __future__ import annotations

import math

import numpy as np

from pursuit_env.analysis import (
    bootstrap_mean_ci,
    format_contrast,
    format_mean_ci,
    format_rate,
    paired_contrast,
    time_in_box,
    x_reversals_in_box,
)

from ..episodes import RING_CORRIDOR, kw
from .common import (
    A_PURSUERS,
    A_TARGETS,
    Claim,
    Context,
    _contrast_dict,
    _play_grouped,
    a_run,
)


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
