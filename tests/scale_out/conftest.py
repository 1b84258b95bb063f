"""Shared set-up of the Ray tests: one local Ray instance with 2 CPUs per test module.

Every test here is marked ``ray`` and skips where RLlib is not installed (the default dev
environment); ``.ci/ray`` installs the ``ray`` extra and sets ``PURSUIT_ENV_REQUIRE_RAY=1``,
which turns a missing Ray into an error instead of a skip.
"""

from __future__ import annotations

import pytest


@pytest.fixture(scope="module")
def ray_local():
    """``ray``, connected to a local instance with 2 CPUs for the module (as in CI)."""
    pytest.importorskip("ray.rllib")  # not "ray": see test_scale_out.py
    import ray

    if ray.is_initialized():
        yield ray
        return
    ray.init(address="local", num_cpus=2, include_dashboard=False)
    try:
        yield ray
    finally:
        ray.shutdown()
