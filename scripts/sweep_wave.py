"""``python scripts/sweep_wave.py`` is ``pursuit-env sweep-wave`` (:mod:`agents.commands.sweep_wave`).

A thin wrapper for a checkout: the options, outputs and exit statuses are the command's;
``python scripts/sweep_wave.py --help`` lists them.
"""

import sys

from agents.commands.sweep_wave import main

if __name__ == "__main__":
    sys.exit(main(prog="sweep_wave.py"))
