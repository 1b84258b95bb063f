"""``python scripts/demo.py`` is ``pursuit-env demo`` (:mod:`agents.commands.demo`).

A thin wrapper for a checkout: the options, outputs and exit statuses are the command's;
``python scripts/demo.py --help`` lists them.
"""

import sys

from agents.commands.demo import main

if __name__ == "__main__":
    sys.exit(main(prog="demo.py"))
