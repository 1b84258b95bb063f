"""``python scripts/soak.py`` is ``pursuit-env soak`` (:mod:`agents.commands.soak`).

A thin wrapper for a checkout: the options, outputs and exit statuses are the command's;
``python scripts/soak.py --help`` lists them.
"""

import sys

from agents.commands.soak import main

if __name__ == "__main__":
    sys.exit(main(prog="soak.py"))
