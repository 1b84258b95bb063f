"""``python scripts/profile_step.py`` is ``pursuit-env profile`` (:mod:`agents.commands.profile_step`).

A thin wrapper for a checkout: the options, outputs and exit statuses are the command's;
``python scripts/profile_step.py --help`` lists them.
"""

import sys

from agents.commands.profile_step import main

if __name__ == "__main__":
    sys.exit(main(prog="profile_step.py"))
