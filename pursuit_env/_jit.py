"""The numba kernels' one-time compile, announced on one line instead of up to a minute of silence.

Every kernel is compiled with ``cache=True``: the first use on a machine compiles them and
writes the machine code to numba's cache (``__pycache__`` beside the sources, or
``NUMBA_CACHE_DIR``); later processes load it in well under a second. A listener on
numba's ``numba:compile`` event, which fires for a real compile and not for a load from
the cache, prints one line on stderr when the first of this package's kernels starts
compiling. Nothing is printed when everything is cached, nor with ``NUMBA_DISABLE_JIT=1``
(nothing compiles), nor again in the processes the announcing one starts (worker pools,
training runs): it sets :data:`ANNOUNCED`, which they inherit.
"""

from __future__ import annotations

import os
import sys

from numba.core import event

__all__ = ["ANNOUNCED", "MESSAGE", "CompileAnnouncer", "install"]

#: Set in the environment once the line is printed (inherited by child processes).
ANNOUNCED = "PURSUIT_ENV_COMPILE_ANNOUNCED"

MESSAGE = (
    "pursuit-env: compiling the numba kernels for this machine, once (up to a minute); "
    "later runs load them from numba's cache"
)


class CompileAnnouncer(event.Listener):
    """Prints :data:`MESSAGE` at the first compile of a kernel of ``pursuit_env``."""

    def on_start(self, ev: event.Event) -> None:
        if os.environ.get(ANNOUNCED):
            return
        dispatcher = ev.data.get("dispatcher")
        module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
        if module.split(".")[0] != "pursuit_env":
            return
        os.environ[ANNOUNCED] = "1"
        print(MESSAGE, file=sys.stderr, flush=True)

    def on_end(self, ev: event.Event) -> None:
        pass


_listener: CompileAnnouncer | None = None


def install() -> None:
    """Register the announcer with numba (once per process; at ``import pursuit_env``)."""
    global _listener
    if _listener is None:
        _listener = CompileAnnouncer()
        event.register("numba:compile", _listener)
