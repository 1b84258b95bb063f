"""``python scripts/field_demo.py`` is ``pursuit-env field-demo`` (:mod:`agents.commands.field_demo`).

A thin wrapper for a checkout: the options, outputs and exit statuses are the command's;
``python scripts/field_demo.py --help`` lists them.
"""

import sys

from agents.commands.field_demo import main

if __name__ == "__main__":
    sys.exit(main(prog="field_demo.py"))
