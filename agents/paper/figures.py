"""The paper's figures redrawn from the scenarios' episodes (matplotlib, the ``viz`` extra).

Each function draws one PNG, in the paper's layout: traces over the map, the relative
distance and the evader's coordinates against time. :data:`FIGURES` names the files.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pursuit_env.analysis import LOCK_RADIUS, path_curvature, relative_distance
from pursuit_env.maps import make_map
from pursuit_env.rollout import Episode

from .episodes import corridor_room
from .scenarios import A_PURSUERS, SAFE

__all__ = [
    "FIGURES",
    "figure_18",
    "figure_20",
    "figure_sensitivity",
    "figures_11_13",
    "figures_14_17",
]

#: The figures' file names (without ``.png``), by scenario (S: the sensitivity sweep).
FIGURES = {
    "A": "fig11-13_corridor_oscillating",
    "B": "fig14-17_harmonic_evader",
    "C": "fig18_curvature_vs_distance",
    "D": "fig20_random_evader",
    "S": "sensitivity_wave",
}


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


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


def _traces(ax: Any, ep: Episode, ws: Any, title: str) -> None:
    _map(ax, ws)
    for i, c in ((0, "tab:red"), (1, "tab:blue")):
        xy = ep.positions[:, i]
        ax.plot(
            xy[:, 0], xy[:, 1], color=c, lw=1.2, label=("pursuer" if i == 0 else "target/evader")
        )
        ax.plot(*xy[0], "o", color=c, ms=4)
    ax.set_title(title, fontsize=9)
    ax.tick_params(labelsize=7)


def figures_11_13(episodes: dict, path: Path) -> None:
    """Figs. 11-13: each pursuer against the oscillating target (first seed): the traces,
    and x and y against time."""
    plt = _plt()
    ws = corridor_room()
    fig, axes = plt.subplots(
        3, 2, figsize=(12, 10), gridspec_kw={"width_ratios": [1.2, 1]}, constrained_layout=True
    )
    for row, p in enumerate(A_PURSUERS):
        ep = episodes[(p, "oscillating")][0]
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


def figures_14_17(episodes: dict, path: Path) -> None:
    """Figs. 14-17: per pursuer and evader speed (first seed), the traces, the relative
    distance (with the safe distance and the lock radius) and the evader's x and y."""
    plt = _plt()
    ws = make_map("cluttered")
    fig, axes = plt.subplots(4, 3, figsize=(12, 14), constrained_layout=True)
    for row, (p, v) in enumerate(episodes):
        ep = episodes[(p, v)][0]
        name = p.replace("Pursuer", "")
        _traces(axes[row, 0], ep, ws, f"Evader-harmonic vs pursuer-{name.lower()}, Ve={v}, Vp=1.00")
        axes[row, 1].plot(ep.times, relative_distance(ep), "k", lw=1)
        axes[row, 1].axhline(SAFE, color="tab:blue", ls="--", lw=0.8)
        axes[row, 1].axhline(LOCK_RADIUS, color="tab:red", ls=":", lw=0.8)
        axes[row, 1].set(xlabel="t (s)", ylabel="m", title="relative distance")
        axes[row, 2].plot(ep.times, ep.positions[:, 1, 0], label="x")
        axes[row, 2].plot(ep.times, ep.positions[:, 1, 1], label="y")
        axes[row, 2].set(xlabel="t (s)", ylabel="m", title="X-Y evader")
        axes[row, 2].legend(fontsize=7)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def figure_18(ep: Episode, path: Path) -> None:
    """Fig. 18: the evader path's curvature and the relative distance, both normalised."""
    plt = _plt()
    d = relative_distance(ep)
    ok = np.isfinite(d)
    kappa = path_curvature(ep.positions[ok, 1], ep.dt)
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


def figure_20(ep: Episode, path: Path) -> None:
    """Fig. 20: the random evader at 1.20 against the wave pursuer: traces, relative
    distance, the evader's x and y."""
    plt = _plt()
    ws = make_map("cluttered")
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), constrained_layout=True)
    _traces(axes[0], ep, ws, "Evader-random vs pursuer-wave, ve = 1.20, vp = 1.00")
    axes[1].plot(ep.times, relative_distance(ep), "k", lw=1)
    axes[1].set(xlabel="t (s)", ylabel="m", title="relative distance")
    axes[2].plot(ep.times, ep.positions[:, 1, 0], label="evader x")
    axes[2].plot(ep.times, ep.positions[:, 1, 1], label="evader y")
    axes[2].set(xlabel="t (s)", ylabel="m", title="X-Y traces")
    axes[2].legend(fontsize=7)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def figure_sensitivity(sweep: dict, path: Path) -> None:
    """Heat maps of the sensitivity sweep's two rates over wave speed x damping."""
    plt = _plt()
    speeds = sorted({a for a, _ in sweep})
    damps = sorted({g for _, g in sweep})
    metrics = ["A oscillating captured", "B 1.05 stayed within 1.5 m"]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2), constrained_layout=True)
    for ax, mname in zip(axes, metrics, strict=True):
        grid = np.full((len(speeds), len(damps)), np.nan)
        for (a, g), v in sweep.items():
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
