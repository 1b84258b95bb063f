"""Marks for field tests that need numba's JIT to finish in time."""

from __future__ import annotations

import numba
import pytest

#: Minutes long with ``NUMBA_DISABLE_JIT=1`` (hundreds of steps of the 128^2 grid in pure
#: Python): skipped there, so ``.ci/nojit`` stays short; run with the JIT on.
jit_only = pytest.mark.skipif(
    numba.config.DISABLE_JIT, reason="minutes without numba's JIT (NUMBA_DISABLE_JIT=1)"
)
