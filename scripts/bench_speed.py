"""``python scripts/bench_speed.py`` is ``pursuit-env bench`` (:mod:`agents.commands.bench_speed`).

A thin wrapper for a checkout: the options, outputs and exit statuses are the command's;
``python scripts/bench_speed.py --help`` lists them.
"""

import sys

from agents.commands.bench_speed import main

if __name__ == "__main__":
    sys.exit(main(prog="bench_speed.py"))
