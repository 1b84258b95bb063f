"""Process pools for playing episodes: workers start from a fresh interpreter, never forks.

A fork of a process that has used torch's OpenMP threads (after building a
``LearnedPolicy``, say) hangs in its first large torch operation, so the workers of the
benchmark and of the paper's reproduction start with the ``forkserver`` method, or
``spawn`` where there is none (:func:`safe_start_method`); so do the training's
``SubprocVecEnv`` workers (:func:`agents.training.make_venv`). Issue 18 met the hang with
a ``[128, 128]`` PPO in a 2-process benchmark;
``tests/agents/test_learned.py::test_a_pool_of_learned_policies_after_torch_threads_started_does_not_hang``
replays it (it hangs with ``fork``). A worker unpickles the function it runs by its module
name, so that function lives in an importable module of the package, not in a script.
"""

from __future__ import annotations

import multiprocessing
import signal
from concurrent.futures import ProcessPoolExecutor

__all__ = ["fresh_worker_pool", "safe_start_method", "stop_workers"]


def safe_start_method() -> str:
    """``"forkserver"`` where the platform has it, else ``"spawn"``: never ``"fork"``."""
    return "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"


def fresh_worker_pool(processes: int, *, ignore_interrupts: bool = False) -> ProcessPoolExecutor:
    """A pool of ``processes`` workers from a fresh interpreter (forkserver, else spawn).

    Parameters
    ----------
    processes : int
        Worker processes.
    ignore_interrupts : bool
        The workers ignore SIGINT: Ctrl-C is then the parent's to handle, which stops
        them itself (:func:`stop_workers`).
    """
    ctx = multiprocessing.get_context(safe_start_method())
    if not ignore_interrupts:
        return ProcessPoolExecutor(processes, mp_context=ctx)
    return ProcessPoolExecutor(
        processes,
        mp_context=ctx,
        initializer=signal.signal,
        initargs=(signal.SIGINT, signal.SIG_IGN),
    )


def stop_workers(ex: ProcessPoolExecutor) -> None:
    """Cancel what has not started and end the workers of ``ex`` now (for Ctrl-C)."""
    terminate = getattr(ex, "terminate_workers", None)  # Python >= 3.14
    if terminate is not None:
        terminate()
        return
    processes = list((getattr(ex, "_processes", None) or {}).values())
    ex.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        p.terminate()
