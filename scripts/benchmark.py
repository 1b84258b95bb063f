"""``python scripts/benchmark.py`` is ``pursuit-env benchmark`` (:mod:`agents.commands.benchmark`).

A thin wrapper for a checkout: the options, outputs and exit statuses are the command's;
``python scripts/benchmark.py --help`` lists them. From Python, without a command line:
``agents.benchmark.run_benchmark``.
"""

import sys

from agents.commands.benchmark import main

if __name__ == "__main__":
    sys.exit(main(prog="benchmark.py"))
