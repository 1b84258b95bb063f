"""The pre-registered tests of the learned adversaries (``docs/adversaries.md``) on
benchmark episodes: one policy against a reference, cell by cell.

A *cell* is the rest of an episode's key (the opponent, the map spec, the speed ratio);
both sides must have played the same seeds in it. Evaders are compared on survival time
(one-sided Mann-Whitney U, the candidate surviving longer), pursuers on captures
(one-sided Fisher's exact test, the candidate capturing more often), each with its
interval: a bootstrap 95% interval of the mean survival, a Wilson 95% interval of the
capture rate.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from scipy import stats

from pursuit_env.analysis import bootstrap_mean_ci, format_mean_ci, format_rate

from .benchmark import Result

__all__ = ["compare", "markdown"]


def compare(results: Iterable[Result], team: str, candidate: str, reference: str) -> list[dict]:
    """One row per cell where both ``candidate`` and ``reference`` played ``team``.

    Parameters
    ----------
    results : iterable of Result
        Benchmark episodes (``read_episodes`` of one or several ``episodes.csv``).
    team : {"evader", "pursuer"}
        Which side the two policies play.
    candidate, reference : str
        Policy specs as they appear in ``episodes.csv``.

    Returns
    -------
    list of dict
        ``opponent``, ``map``, ``speed_ratio``, ``n``, and for each side the captures and
        the mean survival; ``test``, ``statistic`` and the one-sided ``p``.

    Raises
    ------
    ValueError
        An unknown team, or a cell where the two sides played different seeds.
    """
    if team not in ("evader", "pursuer"):
        raise ValueError(f"team must be 'evader' or 'pursuer', got {team!r}")
    other = "pursuer" if team == "evader" else "evader"
    cells: dict[tuple, dict[str, dict[int, Result]]] = {}
    for r in results:
        side = getattr(r, team)
        if side in (candidate, reference):
            key = (getattr(r, other), r.map, r.speed_ratio)
            cells.setdefault(key, {}).setdefault(side, {})[r.seed] = r
    rows = []
    for (opponent, map_, ratio), sides in cells.items():
        if len(sides) < 2:
            continue
        a, b = sides[candidate], sides[reference]
        if set(a) != set(b):
            raise ValueError(
                f"{opponent} on {map_} at {ratio:g}: {candidate} and {reference} played "
                f"different seeds ({len(a)} and {len(b)} episodes)"
            )
        seeds = sorted(a)
        sa = [a[s].survival_time for s in seeds]
        sb = [b[s].survival_time for s in seeds]
        ca = sum(a[s].captured for s in seeds)
        cb = sum(b[s].captured for s in seeds)
        n = len(seeds)
        if team == "evader":
            test = "Mann-Whitney U, one-sided (candidate survives longer)"
            stat, p = stats.mannwhitneyu(sa, sb, alternative="greater")
        else:
            test = "Fisher's exact, one-sided (candidate captures more)"
            stat, p = stats.fisher_exact([[ca, n - ca], [cb, n - cb]], alternative="greater")
        rows.append(
            {
                "opponent": opponent, "map": map_, "speed_ratio": ratio, "n": n,
                "candidate_captured": ca, "reference_captured": cb,
                "candidate_survival": bootstrap_mean_ci(sa), "reference_survival": bootstrap_mean_ci(sb),
                "candidate_median_capture": _median_capture(a, seeds),
                "reference_median_capture": _median_capture(b, seeds),
                "test": test, "statistic": float(stat), "p": float(p),
            }
        )  # fmt: skip
    return rows


def _median_capture(side: dict[int, Result], seeds: list[int]) -> float:
    times = [side[s].capture_time for s in seeds if side[s].captured]
    return float(np.median(times)) if times else float("nan")


def markdown(rows: list[dict], candidate: str, reference: str) -> str:
    """The rows of :func:`compare` as a Markdown table."""
    out = [
        f"| opponent | map | v_e / v_p | n | {candidate} captured | {reference} captured | "
        f"{candidate} mean survival (s) | {reference} mean survival (s) | test | p |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        out.append(
            f"| {r['opponent']} | {r['map']} | {r['speed_ratio']:g} | {r['n']} | "
            f"{format_rate(r['candidate_captured'], r['n'])} | "
            f"{format_rate(r['reference_captured'], r['n'])} | "
            f"{format_mean_ci(r['candidate_survival'])} | {format_mean_ci(r['reference_survival'])} | "
            f"{r['test']} | {r['p']:.3g} |"
        )
    return "\n".join(out)
