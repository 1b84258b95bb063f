"""Learning curves: capture rate and survival time on held-out evaluation episodes against env steps.

``pursuit-env train`` evaluates its model every ``--eval-freq`` env steps on the
same held-out episodes (:class:`agents.training.SeededEval`) and hands each evaluation's
episodes to a :class:`Curve`, which adds one row to ``curve.csv`` in the run folder:

====================  ===========================================================
``timesteps``         env steps trained so far (all envs together)
``episodes``          evaluation episodes
``captures``          of them, episodes that ended in a capture (the learner's team
                      decides what a capture is: :func:`agents.training.capture_rule`)
``capture_rate``      ``captures / episodes``, with its Wilson 95% interval
                      ``capture_ci_low``, ``capture_ci_high``
``mean_survival_s``   the evader's mean survival time (s: the time to capture, or
                      the episode's length), with a percentile-bootstrap 95%
                      interval ``survival_ci_low``, ``survival_ci_high`` (2,000
                      resamples, seed 0)
====================  ===========================================================

At the end of the run the curve is drawn to ``curve.png`` and ``curve.pdf`` (two panels,
the confidence intervals as bands). :func:`plot_curves` draws the curves of several runs
on one figure. Needs numpy and, to draw, matplotlib (the ``viz`` extra); not SB3.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from pursuit_env.analysis.stats import bootstrap_mean_ci, wilson_interval

__all__ = ["COLUMNS", "Curve", "curve_row", "plot_curves", "read_curve", "write_curve"]

#: The columns of ``curve.csv``, in order.
COLUMNS = [
    "timesteps",
    "episodes",
    "captures",
    "capture_rate",
    "capture_ci_low",
    "capture_ci_high",
    "mean_survival_s",
    "survival_ci_low",
    "survival_ci_high",
]


def curve_row(
    timesteps: int, captured: Sequence[bool], survival_s: Sequence[float]
) -> dict[str, float]:
    """One evaluation point of a curve (see the module docstring).

    Parameters
    ----------
    timesteps : int
        Env steps trained when the evaluation ran.
    captured : sequence of bool
        Per evaluation episode: did it end in a capture.
    survival_s : sequence of float
        Per evaluation episode: the evader's survival time in seconds.
    """
    if len(captured) != len(survival_s):
        raise ValueError(f"{len(captured)} capture flags but {len(survival_s)} survival times")
    n, k = len(captured), int(sum(bool(c) for c in captured))
    lo, hi = wilson_interval(k, n)
    mean, s_lo, s_hi = bootstrap_mean_ci(survival_s, seed=0, n_boot=2000)
    return {
        "timesteps": int(timesteps),
        "episodes": n,
        "captures": k,
        "capture_rate": k / n if n else math.nan,
        "capture_ci_low": lo,
        "capture_ci_high": hi,
        "mean_survival_s": mean,
        "survival_ci_low": s_lo,
        "survival_ci_high": s_hi,
    }


def write_curve(path: str | Path, rows: Sequence[Mapping[str, Any]]) -> Path:
    """Write ``rows`` as ``curve.csv`` (:data:`COLUMNS`), through a temporary file."""
    p = Path(path)
    tmp = p.with_name(f".{p.name}.tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({c: r[c] for c in COLUMNS})
    tmp.replace(p)
    return p


def read_curve(path: str | Path) -> list[dict[str, float]]:
    """The rows of a ``curve.csv`` (or of the ``curve.csv`` in a run folder), as numbers."""
    p = Path(path)
    if p.is_dir():
        p = p / "curve.csv"
    with open(p, newline="") as fh:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(fh)]


class Curve:
    """The learning curve of one run: a row per evaluation, rewritten to ``path`` each time.

    Parameters
    ----------
    path : str or Path
        The ``curve.csv`` to write.
    dt : float
        Seconds per env step (an episode of ``l`` steps lasted ``l * dt``).
    """

    def __init__(self, path: str | Path, dt: float) -> None:
        self.path, self.dt = Path(path), float(dt)
        self.rows: list[dict[str, float]] = []

    def add(self, timesteps: int, episodes: Sequence[tuple[bool, int]]) -> dict[str, float]:
        """Add the evaluation at ``timesteps`` of ``(captured, length in steps)`` episodes."""
        row = curve_row(timesteps, [c for c, _ in episodes], [n * self.dt for _, n in episodes])
        self.rows.append(row)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        write_curve(self.path, self.rows)
        return row

    def plot(
        self,
        out: str | Path | None = None,
        label: str = "held-out evaluation",
        title: str | None = None,
    ) -> list[Path]:
        """Draw the curve to ``out`` (default: beside the CSV) ``.png`` and ``.pdf``; none
        without an evaluation."""
        if not self.rows:
            return []
        out = self.path.with_suffix("") if out is None else Path(out)
        return plot_curves({label: self.rows}, out, title=title)


def _rows(run: str | Path | Sequence[Mapping[str, float]]) -> Sequence[Mapping[str, float]]:
    return read_curve(run) if isinstance(run, str | Path) else run


def plot_curves(
    runs: Mapping[str, Any] | Sequence[str | Path], out: str | Path, *, title: str | None = None
) -> list[Path]:
    """Several runs' learning curves on one figure: ``out.png`` and ``out.pdf``.

    Parameters
    ----------
    runs : mapping or sequence
        Label -> a run folder, a ``curve.csv`` or its rows (:func:`read_curve`); or a
        sequence of run folders / CSVs, each labelled by its folder's name.
    out : str or Path
        The figure's path without (or with) a suffix; both ``.png`` and ``.pdf`` are written.
    title : str, optional
        The figure's title.

    Returns
    -------
    list of Path
        The PNG and the PDF.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not isinstance(runs, Mapping):
        runs = {(Path(r).name if Path(r).is_dir() else Path(r).parent.name): r for r in runs}
    fig, (ax_c, ax_s) = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    for label, run in runs.items():
        rows = _rows(run)
        x = [r["timesteps"] for r in rows]
        for ax, key, lo, hi in (
            (ax_c, "capture_rate", "capture_ci_low", "capture_ci_high"),
            (ax_s, "mean_survival_s", "survival_ci_low", "survival_ci_high"),
        ):
            (line,) = ax.plot(x, [r[key] for r in rows], marker="o", ms=3, label=label)
            ax.fill_between(
                x, [r[lo] for r in rows], [r[hi] for r in rows], color=line.get_color(), alpha=0.2
            )
    ax_c.set(xlabel="env steps", ylabel="capture rate (Wilson 95% CI)", ylim=(-0.02, 1.02))
    ax_s.set(xlabel="env steps", ylabel="mean survival time, s (bootstrap 95% CI)")
    for ax in (ax_c, ax_s):
        ax.grid(alpha=0.3)
    ax_s.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    base = Path(out)
    base = base.with_suffix("") if base.suffix in (".png", ".pdf") else base
    base.parent.mkdir(parents=True, exist_ok=True)
    paths = [base.with_name(base.name + ".png"), base.with_name(base.name + ".pdf")]
    for p in paths:
        fig.savefig(p, dpi=120)
    plt.close(fig)
    return paths
