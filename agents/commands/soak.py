"""Soak run: many env steps unattended, to show nothing degrades, grows or blows up.

Three phases, each reported per time window:

* ``scripted``: ``WavePursuer`` against ``HarmonicEvader`` (their fields advanced every
  step) on the chosen map, auto-resetting at every episode end (episode ``k`` is seeded
  ``seed + k``);
* ``random``: random actions (norms up to 1.5, one step in ten far above 1), the same way;
* ``field``: a ``WaveField`` with default parameters driven by a target wandering at
  1 m/s (sliding along walls), ``dt`` = 0.1 s.

Every step checks that observations, rewards and the field hold no NaN or inf and that
every agent is in free space. Reported: steps/s per window (throughput must not
degrade; not a pass/fail criterion, the CPU may be shared), the current RSS per window
and its growth, the peak RSS (``resource.getrusage``), the number of episodes and
captures, and the max ``|U|`` of the wave field. ``--steps`` env steps are split evenly
over the env phases.

Exit status 1 when the RSS grows by more than ``--max-growth-mb`` (default 50 MB) after
the warm-up windows (default 2 of 20) in any phase, when any NaN / inf appears, when an
agent leaves free space, or when the wave field's max ``|U|`` exceeds ``--max-abs-u``
(default 10, ten times ``C``); else 0. A Markdown summary goes to stdout, one progress
line per window to stderr.

The phases and the report are :mod:`agents.soak`.

Run:  pursuit-env soak                   # 10^6 env steps + 10^5 field steps
      pursuit-env soak --steps 200000   # about ten minutes on a laptop core
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass

from agents.soak import MODES, check, env_soak, field_soak, summary_markdown
from pursuit_env.cli import ArgsParser, arg, one_line
from pursuit_env.maps import make_map


@dataclass(frozen=True)
class Args:
    steps: int = arg(10**6, help="env steps, split over the modes")
    modes: list[str] = arg(list(MODES), help="env phases", choices=MODES)
    field_steps: int = arg(10**5, help="wave-field steps (0: skip)")
    windows: int = arg(20, help="reporting windows per phase")
    warmup_windows: int = arg(2, help="windows left out of the growth and throughput checks")
    map: str = arg("cluttered", help="the map preset")
    seed: int = arg(0, help="episode k is seeded seed + k")
    max_growth_mb: float = arg(50.0, help="bound on the RSS growth after the warm-up (MB)")
    max_abs_u: float = arg(10.0, help="bound on the wave field's max |U|")
    quiet: bool = arg(False, help="no progress lines on stderr")


def main(argv: Sequence[str] | None = None, prog: str = "pursuit-env soak") -> int:
    ap = ArgsParser(Args, prog=prog, description=__doc__)
    args = ap.parse(argv)
    if args.steps < 0 or args.field_steps < 0 or args.windows < 1:
        ap.error("--steps and --field-steps must be >= 0 and --windows >= 1")
    if not 0 <= args.warmup_windows < args.windows:
        ap.error("--warmup-windows must be in [0, --windows)")
    try:
        make_map(args.map)
    except (TypeError, ValueError) as e:
        ap.error(f"argument --map: {one_line(e)}")

    def progress(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    prog = None if args.quiet else progress
    results = []
    per_mode = args.steps // len(args.modes)
    for mode in args.modes:
        if per_mode:
            results.append(
                env_soak(
                    mode,
                    per_mode,
                    window=math.ceil(per_mode / args.windows),
                    map_name=args.map,
                    seed=args.seed,
                    warmup_windows=args.warmup_windows,
                    progress=prog,
                )
            )
    if args.field_steps:
        results.append(
            field_soak(
                args.field_steps,
                window=math.ceil(args.field_steps / args.windows),
                map_name=args.map,
                seed=args.seed,
                warmup_windows=args.warmup_windows,
                progress=prog,
            )
        )
    failures = check(results, args.max_growth_mb, args.max_abs_u)
    report = summary_markdown(
        results,
        failures,
        steps=args.steps,
        field_steps=args.field_steps,
        map_name=args.map,
        seed=args.seed,
        max_growth_mb=args.max_growth_mb,
        max_abs_u=args.max_abs_u,
    )
    print(report)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
