"""Reproduce the paper's simulation claims (Section VII, Figs. 11-20) and judge each one.

Every experiment is a named scenario run over seeds; the script writes figures in the
paper's style, ``results.md`` and ``results.json`` (each measured number next to the
paper's claim, with a verdict computed by a rule written in the scenario), and a
sensitivity sweep of the wave pursuer's wave speed and damping for claims A and B.

Scenarios (choices the paper leaves open are made here, one reason each):

A  Figs. 11-13, passive targets, terminate on capture, 90 s. The paper's tracker is left
   "undecided whether to exit the corridor from the right side or the left side", so the
   map (``corridor_room``, 30 x 20 m) puts the pursuer at (15, 5.5) inside a 3 m wide,
   20 m long corridor open at both ends, and the target above the corridor's roof at
   (16, 14): either exit leads to it. Targets: stationary; linear 0.5 m/s along +x; slow
   0.2 m/s; and 0.1 m/s upwards with a 2 m, 0.15 Hz oscillation along x about x = 16 (1.9
   m/s peak, so the target's top speed is 2 m/s against the pursuer's 1 m/s). The
   oscillation carries the target across x = 15, where the shorter exit flips; its mean
   sits 1 m to the right, so a tracker that integrates time should commit to the right
   exit. Starts are jittered by the seed. A fifth target, ``reactive``, is the mechanism
   the paper gives for Fig. 11: it moves along x against the tracker's x-motion (at up
   to 2 m/s) while drifting upwards. Claim: equal on the first three; on the oscillating
   target the Laplace pursuer is paralysed, the diffusion pursuer lags, the wave pursuer
   follows.
B  Figs. 14-17, harmonic evader (safe distance 4 m) against the harmonic and the wave
   pursuer at evader speeds 0.95 and 1.05 (pursuer 1.00), cluttered map, random starts
   8 m apart, terminate_on_capture=False (locking is about distance over time), 90 s.
C  Fig. 18, the wave pursuer at 1.05 from B: do drops in the relative distance coincide
   with peaks of the evader path's curvature?
D  Fig. 20, random evader (risk level 0.6) at 1.20 against the wave pursuer, cluttered
   map, terminate_on_capture=False, 90 s.

``results.json`` is standard JSON: a number that is not finite (a median distance after
closing in when the pursuer never closed in, a p-value with too few samples) is written as
``null``, with the reason in a sibling key ``"<key>_reason"``. Worker processes start from
a fresh interpreter (forkserver, else spawn), never as forks of this one
(:mod:`agents.pool`).

The parts live in the package: the metrics in :mod:`pursuit_env.analysis`, the episodes,
scenarios, figures and report in :mod:`agents.paper`.

Run:  python scripts/reproduce_paper.py [--seeds 10] [--out-dir results/paper] [--quick]
      [--update-readme]
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

import agents
from agents.paper import figures, report
from agents.paper.figures import FIGURES
from agents.paper.scenarios import (
    Claim,
    Context,
    scenario_a,
    scenario_b,
    scenario_c,
    scenario_d,
    sensitivity,
)
from pursuit_env.cli import ArgsParser, arg, positive_int


@dataclass(frozen=True)
class Args:
    seeds: int = arg(10, help="seeds per claim (>= 1; >= 10 for a verdict)", type=positive_int)
    max_cycles: int = arg(900, help="steps of 0.1 s per episode (>= 1)", type=positive_int)
    out_dir: str = arg("results/paper", help="where the figures, results.md and results.json go")
    processes: int = arg(2, help="worker processes (>= 1)", type=positive_int)
    quick: bool = arg(False, help="2 seeds, 30 s episodes, a 2-point sweep: every file, fast")
    update_readme: bool = arg(False, help="write the results into README.md")


#: The sensitivity sweep of the wave pursuer: (wave speed a in m/s, damping gamma in 1/s).
GRID = [(a, g) for a in (5.0, 10.0, 20.0) for g in (2.0, 12.0)]
QUICK_GRID = [(10.0, 2.0), (10.0, 12.0)]
README = Path(__file__).resolve().parents[1] / "README.md"


def main(argv: list[str] | None = None) -> int:
    ap = ArgsParser(Args, prog="reproduce_paper.py", description=__doc__)
    args = ap.parse(argv)
    seeds, max_cycles, grid = args.seeds, args.max_cycles, GRID
    if args.quick:
        seeds, max_cycles, grid = 2, 300, QUICK_GRID
    out = Path(args.out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        ap.error(f"argument --out-dir: cannot create {str(out)!r}: {e.strerror or e}")
    ctx = Context(list(range(seeds)), args.processes, max_cycles)
    t0 = time.perf_counter()
    claims: list[Claim] = []
    details: dict = {}

    # A (Figs. 11-13): the three field pursuers against passive targets in the corridor room.
    found, details["A"], episodes_a = scenario_a(ctx)
    claims += found
    figures.figures_11_13(episodes_a, out / f"{FIGURES['A']}.png")

    # B (Figs. 14-17): the harmonic and the wave pursuer against the harmonic evader.
    found, details["B"], episodes_b = scenario_b(ctx)
    claims += found
    figures.figures_14_17(episodes_b, out / f"{FIGURES['B']}.png")

    # C (Fig. 18): B's wave pursuer at 1.05, curvature of the evader's path against drops.
    claims += scenario_c(ctx, episodes_b)
    figures.figure_18(episodes_b[("WavePursuer", 1.05)][0], out / f"{FIGURES['C']}.png")

    # D (Fig. 20): the random evader, 20% faster than the wave pursuer.
    found, episodes_d = scenario_d(ctx)
    claims += found
    figures.figure_20(episodes_d[0], out / f"{FIGURES['D']}.png")

    # The wave pursuer's sensitivity to its wave speed and damping, for claims A and B.
    sweep = sensitivity(ctx, grid)
    figures.figure_sensitivity(sweep, out / f"{FIGURES['S']}.png")

    # The report: every claim with its numbers and verdict.
    meta = {
        "seeds": f"0..{seeds - 1}",
        "max_cycles": max_cycles,
        "dt": 0.1,
        "wave": agents.WavePursuer().params,
        "elapsed_s": time.perf_counter() - t0,
        "command": "python scripts/reproduce_paper.py "
        + " ".join(argv if argv is not None else sys.argv[1:]),
        "quick": args.quick,
    }
    text = report.write_results(claims, details, sweep, meta, out)
    if args.update_readme:
        report.update_readme(text, out, README)
    for c in claims:
        print(
            f"{c.scenario} (Fig. {c.figure}): {'holds' if c.holds else 'does not hold'}  -  {c.claim}"
        )
    print(f"\nwrote {out}/results.md, results.json and figures in {meta['elapsed_s']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
