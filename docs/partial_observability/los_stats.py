"""The pre-registered test of docs/partial_observability.md on the benchmark's episodes.

Run:  python docs/partial_observability/los_stats.py docs/partial_observability/eval/episodes.csv
"""

import sys
from pathlib import Path

from scipy.stats import mannwhitneyu

from agents.benchmark import read_episodes
from pursuit_env.analysis import bootstrap_mean_ci, wilson_interval

rows = read_episodes(Path(sys.argv[1]))


def cell(p, e):
    rs = sorted((r for r in rows if r.pursuer == p and r.evader == e), key=lambda r: r.seed)
    return rs


obs_p, full_p = "WavePursuer:information=observed", "WavePursuer"
for e in sorted({r.evader for r in rows}):
    a, b = cell(obs_p, e), cell(full_p, e)
    for name, rs in ((obs_p, a), (full_p, b)):
        k = sum(r.captured for r in rs)
        lo, hi = wilson_interval(k, len(rs))
        m, mlo, mhi = bootstrap_mean_ci([r.survival_time for r in rs])
        print(
            f"| {e} | {name} | {k}/{len(rs)} [{lo:.2f}, {hi:.2f}] | {m:.2f} s [{mlo:.2f}, {mhi:.2f}] |"
        )
    p = mannwhitneyu(
        [r.survival_time for r in a], [r.survival_time for r in b], alternative="greater"
    ).pvalue
    print(
        f"{e}: one-sided Mann-Whitney (survives longer against the observing pursuer) p = {p:.3g}"
    )
