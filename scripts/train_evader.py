"""``python scripts/train_evader.py`` is ``pursuit-env train`` (:mod:`agents.commands.train_evader`).

A thin wrapper for a checkout: the options, outputs and exit statuses are the command's;
``python scripts/train_evader.py --help`` lists them.
"""

import sys

from agents.commands.train_evader import main

if __name__ == "__main__":
    sys.exit(main(prog="train_evader.py"))
