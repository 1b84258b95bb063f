"""Print ``name==floor`` for every ``>=`` requirement of pyproject.toml's core and the extras
named on the command line (used by .ci/lowest). A requirement without a floor is an error:
every declared dependency must say the oldest release it works with."""

from __future__ import annotations

import re
import sys

import tomllib


def floors(extras: list[str]) -> list[str]:
    with open("pyproject.toml", "rb") as f:
        project = tomllib.load(f)["project"]
    reqs = list(project["dependencies"])
    for extra in extras:
        reqs += project["optional-dependencies"][extra]
    pins = []
    for req in reqs:
        m = re.fullmatch(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)(\[[^\]]*\])?\s*>=\s*([^,;\s]+)\s*", req)
        if m is None:
            raise SystemExit(f"pyproject.toml: {req!r} has no single '>=' floor")
        pins.append(f"{m[1]}=={m[3]}")
    return pins


if __name__ == "__main__":
    print("\n".join(floors(sys.argv[1:])))
