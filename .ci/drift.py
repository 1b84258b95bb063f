"""Print the installed packages whose version differs from a lock file (used by .ci/latest)."""

from __future__ import annotations

import re
import sys
from importlib.metadata import distributions


def canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def main(lock_path: str) -> int:
    locked = {}
    for line in open(lock_path):
        m = re.match(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;#]+)", line)
        if m:
            locked[canonical(m[1])] = m[2]
    installed = {canonical(d.metadata["Name"]): d.version for d in distributions()}
    rows = [
        (name, locked[name], installed.get(name, "(not installed)"))
        for name in sorted(locked)
        if installed.get(name) != locked[name]
    ]
    skip = {"pip", "setuptools", "wheel", "pursuit-env", "torch"}  # tooling, us, pinned apart
    rows += [
        (n, "(not locked)", v)
        for n, v in sorted(installed.items())
        if n not in locked and n not in skip
    ]
    print(f"drift against {lock_path}: {len(rows)} package(s) differ")
    for name, want, have in rows:
        print(f"  {name}: lock {want}, installed {have}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
