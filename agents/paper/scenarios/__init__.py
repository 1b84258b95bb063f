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

from .common import (
    A_PURSUERS,
    A_TARGETS,
    LOCKED,
    SAFE,
    TUNING_MAP,
    TUNING_SEEDS,
    VERDICT_SEEDS,
    WALLS,
    WAVE_REGIMES,
    Claim,
    Context,
)
from .locks import b3_holds, episode_metrics, scenario_b, scenario_c, scenario_d, sensitivity
from .passive import scenario_a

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
