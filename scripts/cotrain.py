"""``python scripts/cotrain.py`` is ``pursuit-env cotrain`` (:mod:`agents.commands.cotrain`).

A thin wrapper for a checkout: the options, outputs and exit statuses are the command's;
``python scripts/cotrain.py --help`` lists them.
"""

import sys

from agents.commands.cotrain import main

if __name__ == "__main__":
    sys.exit(main(prog="cotrain.py"))
