"""Reproduce the paper's simulation claims (Section VII, Figs. 11-20) and judge each one.

Every scenario, metric, test and verdict rule is the pre-registered protocol,
``docs/paper/protocol.md``, committed before the full run. Every experiment is a named
scenario run over the verdict seeds (0..19 by default, disjoint from the tuning seeds
1000..1007 of ``pursuit-env sweep-wave``); the script writes figures in the paper's style
(PNG and PDF), ``results.md`` and ``results.json`` (each measured number next to the
paper's claim, with a verdict computed by the protocol's rule), the headline contrast
figure (wave minus harmonic per claim) and a descriptive sensitivity sweep of the wave
pursuer's wave speed and damping.

Scenarios (the protocol gives every choice and its reason):

A  Figs. 11-13, passive targets on ``ring_room`` (a ring of 4 m corridors round a block;
   the target's lever on the pursuer's saddle is 1), pursuers with eq. 37's
   unnormalised descent saturated at 1 m/s (``agents.paper.saturated``); stationary,
   linear, slow, oscillating (4 f A = 1.2 m/s >= v_p) and reactive targets.
B  Figs. 14-17, the harmonic evader at 0.95 and 1.05 against the harmonic pursuer and two
   wave regimes (tuned: primary; lightly damped), crossed with the evader's walls
   (reflecting: primary; absorbing), cluttered map (seed 0), 90 s.
C  Fig. 18, on B's 1.05 episodes: curvature peaks against drops of the distance, the wave
   pursuer against the harmonic control.
D  Fig. 20, the random evader (risk 0.6) at 1.20, the wave pursuer against the harmonic
   control, crossed with the evader's walls.

Each claim has one primary entry in ``results.json``'s ``claims`` (``"primary": true``)
and its crossed variants. Wave claims are paired contrasts against the harmonic pursuer
on the same seeds (Wilcoxon signed-rank). ``--quick`` (2 seeds, 30 s episodes) is a smoke
run of every code path and gives no verdicts; so does any run with fewer than 20 seeds.

``results.json`` is standard JSON: a number that is not finite (a p-value with too few
samples) is written as ``null``, with the reason in a sibling key ``"<key>_reason"``.
Worker processes start from a fresh interpreter (forkserver, else spawn), never as forks
of this one (:mod:`agents.pool`).

The parts live in the package: the metrics and tests in :mod:`pursuit_env.analysis`, the
episodes, scenarios, figures and report in :mod:`agents.paper`.

Run:  pursuit-env reproduce [--seeds 20] [--seed-start 0] [--out-dir results/paper]
      [--processes 2] [--quick] [--update-docs]
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import agents
from agents.commands import checkout_root, command_line
from agents.paper import figures, report
from agents.paper.figures import FIGURES
from agents.paper.scenarios import (
    TUNING_MAP,
    TUNING_SEEDS,
    VERDICT_SEEDS,
    Claim,
    Context,
    scenario_a,
    scenario_b,
    scenario_c,
    scenario_d,
    sensitivity,
)
from pursuit_env.cli import ArgsParser, arg, int_at_least, positive_int

#: The protocol's episode length in steps of 0.1 s (90 s).
PROTOCOL_CYCLES = 900


@dataclass(frozen=True)
class Args:
    seeds: int = arg(
        VERDICT_SEEDS,
        help=f"seeds per cell (>= 1; >= {VERDICT_SEEDS} for a verdict)",
        type=positive_int,
    )
    seed_start: int = arg(
        0,
        help="the first verdict seed (>= 0; the seeds must not meet the tuning seeds "
        f"{TUNING_SEEDS[0]}..{TUNING_SEEDS[-1]})",
        type=int_at_least(0),
    )
    max_cycles: int = arg(
        PROTOCOL_CYCLES,
        help=f"steps of 0.1 s per episode (>= 1; {PROTOCOL_CYCLES} for a verdict)",
        type=positive_int,
    )
    out_dir: str = arg("results/paper", help="where the figures, results.md and results.json go")
    processes: int = arg(2, help="worker processes (>= 1)", type=positive_int)
    quick: bool = arg(False, help="smoke run, no verdicts: 2 seeds, 30 s episodes, a 2-point sweep")
    update_docs: bool = arg(
        False,
        help="write the verdicts and figures into docs/reproduction.md, between its markers "
        "(in a checkout; links relative to the page)",
    )


#: The sensitivity sweep of the wave pursuer: (wave speed a in m/s, damping gamma in 1/s).
GRID = [(a, g) for a in (5.0, 10.0, 20.0) for g in (2.0, 12.0)]
QUICK_GRID = [(10.0, 2.0), (10.0, 12.0)]


def main(argv: Sequence[str] | None = None, prog: str = "pursuit-env reproduce") -> int:
    ap = ArgsParser(Args, prog=prog, description=__doc__)
    args = ap.parse(argv)
    root = checkout_root()
    if args.update_docs and root is None:
        ap.error(
            "argument --update-docs: needs a checkout of the repository (docs/reproduction.md)"
        )
    page = None if root is None else root / "docs" / "reproduction.md"
    n_seeds, max_cycles, grid = args.seeds, args.max_cycles, GRID
    if args.quick:
        n_seeds, max_cycles, grid = 2, 300, QUICK_GRID
    seeds = list(range(args.seed_start, args.seed_start + n_seeds))
    if set(seeds) & set(TUNING_SEEDS):
        ap.error(
            f"argument --seed-start: the verdict seeds {seeds[0]}..{seeds[-1]} meet the tuning "
            f"seeds {TUNING_SEEDS[0]}..{TUNING_SEEDS[-1]}; choose seeds disjoint from them"
        )
    # The protocol's verdicts need its seeds per cell and its episode length.
    why_not = [
        reason
        for reason, off in (
            ("--quick", args.quick),
            (f"{n_seeds} seeds < {VERDICT_SEEDS}", n_seeds < VERDICT_SEEDS),
            (f"{max_cycles} steps != {PROTOCOL_CYCLES}", max_cycles != PROTOCOL_CYCLES),
        )
        if off
    ]
    verdicts = not why_not
    out = Path(args.out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        ap.error(f"argument --out-dir: cannot create {str(out)!r}: {e.strerror or e}")
    ctx = Context(seeds, args.processes, max_cycles)
    if not verdicts:
        print(
            f"smoke run ({', '.join(why_not)}): every file is written, no verdict is given "
            "(docs/paper/protocol.md)"
        )
    t0 = time.perf_counter()
    claims: list[Claim] = []
    details: dict = {}

    # A (Figs. 11-13): the three field pursuers against passive targets in the corridor room.
    timings: dict[str, float] = {}

    def lap(name: str, since: float) -> float:
        now = time.perf_counter()
        timings[name] = now - since
        return now

    # A (Figs. 11-13): the three saturated-descent pursuers against passive targets, ring.
    found, details["A"], episodes_a = scenario_a(ctx)
    claims += found
    figures.figures_11_13(episodes_a, out / FIGURES["A"], seed=seeds[0])
    t = lap("A", t0)

    # B (Figs. 14-17): the harmonic and the wave pursuers against the harmonic evader.
    found, details["B"], episodes_b, metrics_b = scenario_b(ctx)
    claims += found
    figures.figures_14_17(episodes_b, metrics_b, out / FIGURES["B"])
    t = lap("B", t)

    # C (Fig. 18): B's 1.05 episodes, curvature of the evader's path against drops.
    found, r_c = scenario_c(ctx, episodes_b)
    claims += found
    figures.figure_18(episodes_b[("wave/tuned", 1.05, "reflecting")][0], r_c, out / FIGURES["C"])
    t = lap("C", t)

    # D (Fig. 20): the random evader, 20% faster than the pursuers.
    found, episodes_d = scenario_d(ctx)
    claims += found
    figures.figure_20(episodes_d, out / FIGURES["D"])
    t = lap("D", t)

    # The wave pursuer's sensitivity to its wave speed and damping (descriptive).
    sweep = sensitivity(ctx, grid)
    figures.figure_sensitivity(sweep, out / FIGURES["S"], n=len(seeds))
    t = lap("sensitivity", t)

    # The headline: wave minus harmonic per claim.
    figures.figure_contrasts(claims, out / FIGURES["H"])

    # The report: every claim with its numbers and verdict.
    meta = {
        "seeds": seeds,
        "tuning_seeds": TUNING_SEEDS,
        "tuning_map": TUNING_MAP,
        "verdict_maps": {"A": "ring_room", "B-D": "cluttered:0"},
        "protocol": "docs/paper/protocol.md",
        "verdicts": verdicts,
        "max_cycles": max_cycles,
        "dt": 0.1,
        "wave": agents.WavePursuer().params,
        "elapsed_s": time.perf_counter() - t0,
        "elapsed_by_scenario_s": timings,
        "processes": args.processes,
        "command": command_line(prog, argv if argv is not None else sys.argv[1:]),
        "quick": args.quick,
    }
    text = report.write_results(claims, details, sweep, meta, out)
    if args.update_docs:
        report.update_page(text, out, page)
    for c in claims:
        verdict = "holds" if c.holds else "does not hold"
        if not verdicts:
            verdict = f"({verdict}, no verdict)"
        variant = "primary" if c.primary else ", ".join(f"{k}={v}" for k, v in c.variant.items())
        print(f"{c.scenario} (Fig. {c.figure}) [{variant}]: {verdict}  -  {c.claim}")
    print(f"\nwrote {out}/results.md, results.json and figures in {meta['elapsed_s']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
