"""The test run is clean: a new warning fails CI (pyproject.toml's pytest configuration).

A warning nobody reads is how a deprecation becomes a break on the next release; every one
the suite tolerates is ignored by name, with why, in pyproject.toml.
"""

from __future__ import annotations

import re
import sys
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def pytest_config() -> dict:
    if sys.version_info < (3, 11):  # the floors' run on Python 3.10: no tomllib
        pytest.skip("tomllib needs Python 3.11")
    import tomllib

    with open(ROOT / "pyproject.toml", "rb") as f:
        return tomllib.load(f)["tool"]["pytest"]["ini_options"]


def test_warnings_are_errors_and_each_exception_is_by_message():
    config = pytest_config()
    filters = config["filterwarnings"]
    assert filters[0] == "error"
    for rule in filters[1:]:  # an ignore names its message, never a whole category
        action, message, *rest = rule.split(":", 2)
        assert action == "ignore" and message.strip(), rule
    assert not re.search(r"(^|\s)(-W|--disable-warnings|-p\s*no:warnings)", config["addopts"])


def test_a_warning_in_a_test_is_an_error():
    """The configuration is in force in this very run."""
    with pytest.raises(UserWarning, match="a new warning"):
        warnings.warn("a new warning", UserWarning, stacklevel=1)
    with pytest.raises(RuntimeWarning):
        import numpy as np

        np.array([1.0]) / np.array([0.0])
