"""The pre-registered tests of ``docs/adversaries.md`` on benchmark episodes.

Reads one or more ``episodes.csv`` of ``pursuit-env benchmark`` and compares a candidate
policy with a reference, cell by cell (opponent, map spec, speed ratio), on the seeds both
played: evaders by survival time (one-sided Mann-Whitney U), pursuers by captures
(one-sided Fisher's exact test). Prints a Markdown table; ``--out`` also writes it.

Run:  pursuit-env compare --episodes EPISODES.csv [MORE.csv ...] \
          --team evader --candidate LearnedPolicy:model=evader \
          --reference HarmonicEvader
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from agents.benchmark import read_episodes
from agents.compare import compare, markdown
from pursuit_env.cli import ArgsParser, arg


@dataclass(frozen=True)
class Args:
    episodes: list[str] = arg([], help="episodes.csv files of the benchmark (one or more)")
    team: str = arg("evader", help="the side compared", choices=["evader", "pursuer"])
    candidate: str = arg("", help="the candidate's policy spec, as in episodes.csv")
    reference: str = arg("", help="the reference's policy spec, as in episodes.csv")
    out: str | None = arg(None, help="also write the table to this file")


def main(argv: Sequence[str] | None = None, prog: str = "pursuit-env compare") -> int:
    ap = ArgsParser(Args, prog=prog, description=__doc__)
    args = ap.parse(argv)
    if not args.episodes or not args.candidate or not args.reference:
        ap.error("--episodes, --candidate and --reference are all needed")
    results = []
    for path in args.episodes:
        try:
            results += read_episodes(Path(path))
        except (OSError, ValueError) as e:
            ap.error(f"argument --episodes: {path}: {e}")
    try:
        rows = compare(results, args.team, args.candidate, args.reference)
    except ValueError as e:
        ap.error(str(e))
    if not rows:
        ap.error(f"no cell where both {args.candidate} and {args.reference} played {args.team}")
    table = markdown(rows, args.candidate, args.reference)
    print(table)
    if args.out:
        Path(args.out).write_text(table + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
