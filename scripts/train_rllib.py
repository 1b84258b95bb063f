"""``python scripts/train_rllib.py`` is ``pursuit-env train-rllib`` (:mod:`agents.commands.train_rllib`).

A thin wrapper for a checkout: the options, outputs and exit statuses are the command's;
``python scripts/train_rllib.py --help`` lists them.
"""

import sys

from agents.commands.train_rllib import main

if __name__ == "__main__":
    sys.exit(main(prog="train_rllib.py"))
