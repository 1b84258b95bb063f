"""``python scripts/compare_policies.py`` is ``pursuit-env compare`` (:mod:`agents.commands.compare_policies`).

A thin wrapper for a checkout: the options, outputs and exit statuses are the command's;
``python scripts/compare_policies.py --help`` lists them.
"""

import sys

from agents.commands.compare_policies import main

if __name__ == "__main__":
    sys.exit(main(prog="compare_policies.py"))
