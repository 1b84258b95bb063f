"""``python scripts/reproduce_paper.py`` is ``pursuit-env reproduce`` (:mod:`agents.commands.reproduce_paper`).

A thin wrapper for a checkout: the options, outputs and exit statuses are the command's;
``python scripts/reproduce_paper.py --help`` lists them.
"""

import sys

from agents.commands.reproduce_paper import main

if __name__ == "__main__":
    sys.exit(main(prog="reproduce_paper.py"))
