"""The numba kernels' one-time compile, announced on one line instead of up to a minute of silence.

Every kernel is compiled with ``cache=True``: the first use on a machine compiles them and
writes the machine code to numba's cache (``__pycache__`` beside the sources, or
``NUMBA_CACHE_DIR``); later processes load it in well under a second. The first
:class:`~pursuit_env.sim.PursuitSim` or potential field of a process calls
:func:`announce_compile`, which prints one line on stderr when a kernel has no cache entry
yet (:data:`SENTINELS`), and nothing otherwise (nor with ``NUMBA_DISABLE_JIT=1``, where nothing compiles).
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Iterator

__all__ = ["announce_compile", "kernels", "uncached"]

#: The kernels whose cache entries tell whether this machine has compiled the package: the
#: largest ones of an env step and of a field step (a kernel inlined into others, or one
#: only tests call, never gets an entry of its own, so not every kernel can tell).
SENTINELS = (
    ("motion", "move_and_capture"),
    ("regions", "agent_summaries"),
    ("observations", "observe"),
    ("fields.substeps", "one_copy_substeps"),
    ("fields.green", "combine_paths"),
)

_announced = False


def kernels() -> Iterator[object]:
    """The :data:`SENTINELS`' dispatchers; none with ``NUMBA_DISABLE_JIT=1`` (plain functions)."""
    from numba.core.registry import CPUDispatcher

    for module, name in SENTINELS:
        value = getattr(importlib.import_module(f"pursuit_env.{module}"), name)
        if isinstance(value, CPUDispatcher):
            yield value


def uncached() -> list[str] | None:
    """The :data:`SENTINELS` without a cache entry (names), or None if numba's cache layout
    is not the one this check knows (then it cannot tell)."""
    missing = []
    try:
        for k in kernels():
            index = k._cache._cache_file._index_path  # numba's cache index of the kernel
            if not os.path.exists(index):
                missing.append(f"{k.__module__}.{k.__name__}")
    except AttributeError:
        return None
    return missing


def announce_compile() -> None:
    """Print one line on stderr, once per process, when the kernels will compile now."""
    global _announced
    if _announced:
        return
    _announced = True
    missing = uncached()
    if missing == []:
        return
    print(
        "pursuit-env: compiling the numba kernels for this machine, once (up to a minute); "
        "later runs load them from numba's cache",
        file=sys.stderr,
        flush=True,
    )
