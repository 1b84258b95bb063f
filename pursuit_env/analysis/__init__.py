"""Measuring episodes and reporting them: metrics of a pursuit, and the statistics over seeds.

- :mod:`pursuit_env.analysis.metrics`: per episode, closing in and holding a lock
  (Figs. 14-17, 20), time and reversals in a region (Figs. 11-13), the curvature of the
  evader's path and its correlation with drops of the distance (Fig. 18).
- :mod:`pursuit_env.analysis.stats`: over seeds, the Wilson interval of a capture rate and
  a bootstrap interval of a mean, a paired contrast of two policies on matched seeds
  (Wilcoxon signed-rank and a paired bootstrap), and how a report prints them.
"""

from .metrics import (
    LOCK_RADIUS,
    closing_step,
    curvature_drop_correlation,
    fraction_within,
    late_evader_spread,
    late_mean_distance,
    lock_fraction,
    max_distance_after_closing,
    path_curvature,
    post_closing_quantile,
    relative_distance,
    time_in_box,
    x_reversals_in_box,
)
from .stats import (
    PairedContrast,
    bootstrap_mean_ci,
    format_contrast,
    format_mean_ci,
    format_rate,
    newcombe_interval,
    paired_contrast,
    wilson_interval,
)

__all__ = [
    "LOCK_RADIUS",
    "PairedContrast",
    "bootstrap_mean_ci",
    "closing_step",
    "curvature_drop_correlation",
    "format_contrast",
    "format_mean_ci",
    "format_rate",
    "newcombe_interval",
    "fraction_within",
    "late_evader_spread",
    "late_mean_distance",
    "lock_fraction",
    "max_distance_after_closing",
    "paired_contrast",
    "path_curvature",
    "post_closing_quantile",
    "relative_distance",
    "time_in_box",
    "wilson_interval",
    "x_reversals_in_box",
]
