"""What the scenarios share: the protocol's constants, :class:`Claim`, :class:`Context`
and the runs of scenarios A and B."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from pursuit_env.analysis import (
    PairedContrast,
)

from ..episodes import Run, kw, play_all

#: The harmonic evader's safe distance in metres (Figs. 14-15).
SAFE = 4.0
#: A pursuer is *locked* on an episode when at least this fraction of its post-closing
#: time is within :data:`~pursuit_env.analysis.LOCK_RADIUS` (protocol, section 3).
LOCKED = 0.95
#: The protocol's verdict seeds: at least this many per cell (seeds 0..19).
VERDICT_SEEDS = 20
#: The seeds ``pursuit-env sweep-wave`` tunes the wave pursuer on, and its map: disjoint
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
