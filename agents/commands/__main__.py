"""``python -m agents.commands <command> ...`` is ``pursuit-env <command> ...``."""

import sys

from agents.commands import main

if __name__ == "__main__":  # not when a tool walks the package's modules
    sys.exit(main())
