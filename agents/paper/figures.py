"""The paper's figures redrawn from the scenarios' episodes (matplotlib, the ``viz`` extra).

Each function draws one figure, in the paper's layout (traces over the map, the relative
distance and the evader's coordinates against time) and saves it as PNG and PDF. Every
panel has a letter, axis labels and a legend; titles give the number of episodes ``n``
a panel summarises, or the seed of the one it shows. :data:`FIGURES` names the files
(without the suffix); :func:`figure_contrasts` is the headline: wave minus harmonic per
claim, with the paired intervals.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pursuit_env.analysis import LOCK_RADIUS, path_curvature, relative_distance
from pursuit_env.maps import make_map
from pursuit_env.rollout import Episode

from .episodes import RING_CORRIDOR, ring_room
from .scenarios import A_PURSUERS, SAFE

__all__ = [
    "FIGURES",
    "SUFFIXES",
    "figure_18",
    "figure_20",
    "figure_contrasts",
    "figure_sensitivity",
    "figures_11_13",
    "figures_14_17",
    "save",
]

#: The figures' file names (without the suffix), by scenario (S: the sensitivity sweep,
#: H: the headline contrasts).
FIGURES = {
    "A": "fig11-13_ring_oscillating",
    "B": "fig14-17_harmonic_evader",
    "C": "fig18_curvature_vs_distance",
    "D": "fig20_random_evader",
    "S": "sensitivity_wave",
    "H": "headline_contrasts",
}
#: Every figure is written in each of these formats.
SUFFIXES = (".png", ".pdf")

PURSUER_COLOUR = "tab:red"
EVADER_COLOUR = "tab:blue"
CONTROL_COLOUR = "tab:gray"


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig: Any, base: Path, dpi: int = 100) -> None:
    """Write ``fig`` as ``base.png`` and ``base.pdf`` and close it."""
    for suffix in SUFFIXES:
        fig.savefig(base.with_suffix(suffix), dpi=dpi)
    _plt().close(fig)


def _letter(ax: Any, i: int) -> None:
    ax.text(
        -0.1,
        1.06,
        f"({chr(ord('a') + i)})",
        transform=ax.transAxes,
        fontsize=10,
        fontweight="bold",
        va="bottom",
        ha="right",
    )


def _map(ax: Any, ws: Any) -> None:
    ax.imshow(
        np.where(ws.occupancy, 0.25, 1.0),
        origin="lower",
        extent=(0, ws.width, 0, ws.height),
        cmap="gray",
        vmin=0,
        vmax=1,
    )
    ax.set_aspect("equal")
    ax.set(xlabel="x (m)", ylabel="y (m)")


def _traces(ax: Any, ep: Episode, ws: Any, title: str, evader: str = "evader") -> None:
    _map(ax, ws)
    for i, c, lab in ((0, PURSUER_COLOUR, "pursuer"), (1, EVADER_COLOUR, evader)):
        xy = ep.positions[:, i]
        ax.plot(xy[:, 0], xy[:, 1], color=c, lw=1.2, label=lab)
        ax.plot(*xy[0], "o", color=c, ms=4, label=f"{lab} start")
    ax.set_title(title, fontsize=8)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=6, loc="upper right")


def _distance(
    ax: Any, ep: Episode, title: str, safe: bool = True, label: str = "relative distance"
) -> None:
    ax.plot(ep.times, relative_distance(ep), "k", lw=1, label=label)
    if safe:
        ax.axhline(SAFE, color=EVADER_COLOUR, ls="--", lw=0.8, label=f"{SAFE:g} m safe distance")
    ax.axhline(LOCK_RADIUS, color=PURSUER_COLOUR, ls=":", lw=0.8, label=f"{LOCK_RADIUS} m lock")
    ax.set(xlabel="t (s)", ylabel="distance (m)")
    ax.set_title(title, fontsize=8)
    ax.legend(fontsize=6, loc="upper right")


def _evader_xy(ax: Any, ep: Episode, title: str) -> None:
    ax.plot(ep.times, ep.positions[:, 1, 0], color=EVADER_COLOUR, lw=1, label="evader x")
    ax.plot(ep.times, ep.positions[:, 1, 1], color=EVADER_COLOUR, lw=1, ls="--", label="evader y")
    ax.set(xlabel="t (s)", ylabel="position (m)")
    ax.set_title(title, fontsize=8)
    ax.legend(fontsize=6)


def figures_11_13(episodes: dict, base: Path, seed: int = 0) -> None:
    """Figs. 11-13: each saturated-descent pursuer against the oscillating target on the
    ring (the first seed): the traces, and x and y against time."""
    plt = _plt()
    ws = ring_room()
    n = len(next(iter(episodes.values())))
    fig, axes = plt.subplots(
        3, 2, figsize=(12, 10), gridspec_kw={"width_ratios": [1.2, 1]}, constrained_layout=True
    )
    for row, p in enumerate(A_PURSUERS):
        ep = episodes[(p, "oscillating")][0]
        ax = axes[row, 0]
        _traces(ax, ep, ws, f"{p} pursuer vs oscillating target (seed {seed} of n = {n})", "target")
        x0, x1, y0, y1 = RING_CORRIDOR
        ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ls=":", lw=0.8, ec="k"))
        _letter(ax, 2 * row)
        ax = axes[row, 1]
        for i, c, lab in ((0, PURSUER_COLOUR, "pursuer"), (1, EVADER_COLOUR, "target")):
            ax.plot(ep.times, ep.positions[:, i, 0], color=c, lw=1, label=f"{lab} x")
            ax.plot(ep.times, ep.positions[:, i, 1], color=c, lw=1, ls="--", label=f"{lab} y")
        cap = "" if ep.capture_time is None else f", captured at {ep.capture_time:.1f} s"
        ax.set(xlabel="t (s)", ylabel="position (m)")
        ax.set_title(f"{p}: x (solid) and y (dashed) against time{cap}", fontsize=8)
        ax.legend(fontsize=6, ncol=2)
        _letter(ax, 2 * row + 1)
    fig.suptitle(
        "Figs. 11-13: eq. 37 descent saturated at 1 m/s on the ring (dotted: the pursuer's "
        "corridor)",
        fontsize=10,
    )
    save(fig, base)


def figures_14_17(episodes: dict, metrics: dict, base: Path, walls: str = "reflecting") -> None:
    """Figs. 14-17: per pursuer and evader speed (the first seed), the traces, the relative
    distance (with the safe distance and the lock radius) and the evader's x and y; a last
    row shows B3's statistic, the lock fraction, over every episode at 1.05."""
    plt = _plt()
    ws = make_map("cluttered", seed=0)
    rows = [("harmonic", 0.95), ("wave/tuned", 0.95), ("harmonic", 1.05), ("wave/tuned", 1.05)]
    n = len(episodes[(*rows[0], walls)])
    fig, axes = plt.subplots(5, 3, figsize=(12, 17), constrained_layout=True)
    for row, (p, v) in enumerate(rows):
        ep = episodes[(p, v, walls)][0]
        name = p.split("/")[0]
        _traces(
            axes[row, 0], ep, ws, f"Evader-harmonic vs pursuer-{name}, Ve={v}, Vp=1.00 (seed 0)"
        )
        _distance(axes[row, 1], ep, f"relative distance ({name}, Ve={v})")
        _evader_xy(axes[row, 2], ep, "X-Y evader")
        for col in range(3):
            _letter(axes[row, col], 3 * row + col)
    # The verdicts' statistics over all episodes, paired by seed: B3's two, then B1's.
    panels = (
        ("lock_fraction", 1.05, "lock fraction post-closing", (0.95, "locked (0.95)"), "B3 statistic"),
        ("p95", 1.05, "p95 distance post-closing (m)", (LOCK_RADIUS, f"{LOCK_RADIUS} m lock"), "p95 distance post-closing"),
        ("late_mean_distance", 0.95, "late mean distance (m)", None, "B1 statistic"),
    )  # fmt: skip
    for col, (key, speed, ylabel, line, title) in enumerate(panels):
        ax = axes[4, col]
        w = [m[key] for m in metrics[("wave/tuned", speed, walls)]]
        h = [m[key] for m in metrics[("harmonic", speed, walls)]]
        _paired(ax, h, w, "harmonic", "wave", ylabel)
        if line is not None:
            ax.axhline(line[0], color=PURSUER_COLOUR, ls=":", lw=0.8, label=line[1])
            ax.legend(fontsize=6)
        ax.set_title(f"{title}, Ve={speed}, n = {n} paired seeds", fontsize=8)
        _letter(ax, 12 + col)
    fig.suptitle(f"Figs. 14-17: harmonic evader ({walls} walls), tuned wave pursuer", fontsize=10)
    save(fig, base, dpi=90)


def _paired(ax: Any, a: list, b: list, la: str, lb: str, ylabel: str) -> None:
    """Two values per seed, joined by a line (a on the left, b on the right)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    for y0, y1 in zip(a, b, strict=True):
        ax.plot([0, 1], [y0, y1], color="0.75", lw=0.8, zorder=1)
    ax.scatter(np.zeros(a.size), a, color=CONTROL_COLOUR, s=14, zorder=2, label=la)
    ax.scatter(np.ones(b.size), b, color=PURSUER_COLOUR, s=14, zorder=2, label=lb)
    ax.set_xticks([0, 1], [la, lb])
    ax.set_xlim(-0.5, 1.5)
    ax.set(ylabel=ylabel, xlabel="pursuer (one line per seed)")


def figure_18(ep: Episode, per_episode: dict, base: Path) -> None:
    """Fig. 18: (a) the evader path's curvature and the relative distance, normalised, for
    one episode of the wave pursuer at 1.05; (b) the verdict's statistic, the per-episode
    Spearman r, for every episode of the wave pursuer and of the harmonic control."""
    plt = _plt()
    d = relative_distance(ep)
    ok = np.isfinite(d)
    kappa = path_curvature(ep.positions[ok, 1], ep.dt)
    fig, axes = plt.subplots(
        1, 2, figsize=(13, 3.8), gridspec_kw={"width_ratios": [2.4, 1]}, constrained_layout=True
    )
    ax = axes[0]
    t = ep.times[ok]
    ax.plot(t, d[ok] / np.nanmax(d), "k", lw=1, label="relative distance (normalised)")
    ax.plot(
        t,
        kappa / max(kappa.max(), 1e-12),
        "tab:orange",
        lw=1,
        label="evader path curvature (normalised)",
    )
    ax.set(xlabel="t (s)", ylabel="normalised value")
    ax.set_title("Wave pursuer, Ve = 1.05, seed 0: curvature and relative distance", fontsize=9)
    ax.legend(fontsize=7)
    _letter(ax, 0)
    ax = axes[1]
    r = per_episode["reflecting"]
    n = sum(np.isfinite(r["wave"]))
    _paired(ax, r["harmonic"], r["wave"], "harmonic", "wave", "Spearman r (curvature, drop)")
    ax.axhline(0, color="k", lw=0.6)
    ax.legend(fontsize=6)
    ax.set_title(f"Verdict statistic over all episodes, n = {n}", fontsize=9)
    _letter(ax, 1)
    save(fig, base)


def figure_20(episodes: dict, base: Path, walls: str = "reflecting") -> None:
    """Fig. 20: the random evader at 1.20 against the wave pursuer (first seed): traces,
    the relative distance (the harmonic control's beside it) and the evader's x and y."""
    plt = _plt()
    ws = make_map("cluttered", seed=0)
    ep = episodes[("wave/tuned", walls)][0]
    ctl = episodes[("harmonic", walls)][0]
    n = len(episodes[("wave/tuned", walls)])
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2), constrained_layout=True)
    _traces(
        axes[0], ep, ws, f"Evader-random vs pursuer-wave, ve = 1.20, vp = 1.00 (seed 0 of n = {n})"
    )
    ax = axes[1]
    ax.plot(ctl.times, relative_distance(ctl), color=CONTROL_COLOUR, lw=1, label="harmonic control")
    _distance(ax, ep, "relative distance (seed 0)", safe=False, label="wave pursuer")
    _evader_xy(axes[2], ep, "X-Y traces of the evader")
    for i, ax in enumerate(axes):
        _letter(ax, i)
    save(fig, base)


def figure_sensitivity(sweep: dict, base: Path, n: int) -> None:
    """Heat maps of the sensitivity sweep's two rates over wave speed x damping."""
    plt = _plt()
    speeds = sorted({a for a, _ in sweep})
    damps = sorted({g for _, g in sweep})
    metrics = ["A oscillating captured", "B 1.05 locked"]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4), constrained_layout=True)
    for i, (ax, mname) in enumerate(zip(axes, metrics, strict=True)):
        grid = np.full((len(speeds), len(damps)), np.nan)
        for (a, g), v in sweep.items():
            grid[speeds.index(a), damps.index(g)] = v[mname]
        im = ax.imshow(grid, vmin=0, vmax=1, cmap="RdYlGn", origin="lower")
        for (r, c), v in np.ndenumerate(grid):
            ax.text(c, r, f"{v:.2f}", ha="center", va="center", fontsize=8)
        ax.set_xticks(range(len(damps)), [f"{g:g}" for g in damps])
        ax.set_yticks(range(len(speeds)), [f"{a:g}" for a in speeds])
        ax.set(xlabel="damping (1/s)", ylabel="wave speed (m/s)")
        ax.set_title(f"{mname} (rate, n = {n} per cell)", fontsize=9)
        _letter(ax, i)
    fig.colorbar(im, ax=axes.tolist(), shrink=0.8, label="rate")
    save(fig, base)


def figure_contrasts(claims: list, base: Path) -> None:
    """The headline: per claim with a paired statistic, wave minus harmonic (mean over
    seeds with its paired-bootstrap 95% interval); the primary entry in colour, the crossed
    variants in grey. A green title is a claim that holds, a red one one that does not."""
    plt = _plt()
    by_claim: dict[tuple, list] = {}
    for c in claims:
        if c.contrast is not None:
            by_claim.setdefault((c.scenario, c.figure), []).append(c)
    keys = list(by_claim)
    if not keys:
        return
    fig, axes = plt.subplots(
        1, len(keys), figsize=(3.1 * len(keys), 3.6), constrained_layout=True, squeeze=False
    )
    for i, (ax, key) in enumerate(zip(axes[0], keys, strict=True)):
        entries = sorted(by_claim[key], key=lambda c: not c.primary)
        for j, c in enumerate(entries):
            k = c.contrast
            m, lo, hi = k["mean_difference"], k["low"], k["high"]
            colour = PURSUER_COLOUR if c.primary else CONTROL_COLOUR
            if np.isfinite(m):
                ax.errorbar(
                    [j],
                    [m],
                    yerr=[[m - lo], [hi - m]],
                    fmt="o",
                    color=colour,
                    capsize=3,
                    label="primary" if c.primary else None,
                )
                p = k["p"]
                ax.annotate(
                    "p=-" if not np.isfinite(p) else f"p={p:.2g}",
                    (j, hi),
                    textcoords="offset points",
                    xytext=(0, 4),
                    ha="center",
                    fontsize=6,
                )
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xticks(
            range(len(entries)),
            [", ".join(str(v) for v in c.variant.values()) or "-" for c in entries],
            rotation=45,
            ha="right",
            fontsize=6,
        )
        primary = entries[0]
        n = primary.contrast["n"]
        better = {"less": "below", "greater": "above"}.get(primary.contrast["alternative"])
        if better:
            ax.text(
                0.98,
                0.02,
                f"wave better {better} 0",
                transform=ax.transAxes,
                ha="right",
                va="bottom",
                fontsize=6,
                style="italic",
            )
        ax.plot([], [], "o", color=CONTROL_COLOUR, label="crossed variant")
        ax.legend(fontsize=6, loc="best")
        ax.set_ylabel(f"{primary.contrast['wave']} - {primary.contrast['control']}\n"
                      f"{primary.contrast['metric']}", fontsize=7)  # fmt: skip
        ax.set_title(
            f"{primary.scenario} (Fig. {primary.figure}), n = {n}",
            fontsize=8,
            color="tab:green" if primary.holds else "tab:red",
        )
        ax.tick_params(labelsize=7)
        _letter(ax, i)
    fig.suptitle(
        "Wave minus harmonic per claim (paired by seed, mean and 95% bootstrap interval; "
        "one-sided Wilcoxon p)",
        fontsize=9,
    )
    save(fig, base)
