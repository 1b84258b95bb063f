"""With numba's JIT off (``NUMBA_DISABLE_JIT=1``) every kernel runs as the Python it is
compiled from, so it can be stepped through in a debugger: an episode played that way
matches the compiled one.

Also a script, for ``.ci/nojit`` and for the test's child process::

    NUMBA_DISABLE_JIT=1 python tests/test_nojit.py PURSUER EVADER STEPS SEED [OUT.npy] [--small]

plays one episode (on the default map, or with ``--small`` on the test's 12 m map), prints a
one-line summary and saves the positions to ``OUT.npy``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numba
import numpy as np
import pytest

HERE = Path(__file__).resolve()
ROOT = HERE.parent.parent
#: A 48 x 48 cluttered map, so the child without the JIT takes seconds, not minutes.
SMALL_MAP = {"size": 12.0, "n_obstacles": 4, "seed": 1}


def play(pursuer: str, evader: str, steps: int, seed: int, small: bool = True) -> np.ndarray:
    """Positions ``(T + 1, 2, 2)`` of one episode of ``pursuer`` against ``evader``."""
    import agents
    from pursuit_env import pursuit_evasion_v0
    from pursuit_env.rollout import run_episode

    cfg = {"map": "cluttered", "map_options": SMALL_MAP, "min_start_distance": 4.0}
    env = pursuit_evasion_v0.parallel_env(**(cfg if small else {}))
    policies = {"pursuer_0": agents.from_spec(pursuer), "evader_0": agents.from_spec(evader)}
    return run_episode(env, policies, seed=seed, max_steps=steps).positions


@pytest.mark.skipif(numba.config.DISABLE_JIT, reason="compares against the compiled kernels")
@pytest.mark.parametrize("pursuer", ["WavePursuer", "DiffusionPursuer"])
def test_an_episode_without_the_jit_matches_the_compiled_one(pursuer, tmp_path):
    """100 steps against HarmonicEvader (the wave pursuer catches it at step 98), positions
    to 1e-9 m; a child process plays the episode with the JIT off."""
    out = tmp_path / "positions.npy"
    cmd = [sys.executable, "-W", "error", str(HERE), pursuer, "HarmonicEvader", "100", "0"]
    cmd += [str(out), "--small"]
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "jit off" in proc.stdout
    interpreted = np.load(out)
    compiled = play(pursuer, "HarmonicEvader", 100, 0)
    assert interpreted.shape == compiled.shape and len(compiled) >= 99
    np.testing.assert_allclose(interpreted, compiled, rtol=0, atol=1e-9)  # NaN after capture


def main(argv: list[str]) -> int:
    small = "--small" in argv
    pursuer, evader, steps, seed, *out = [a for a in argv if a != "--small"]
    from pursuit_env.fields import substeps

    jit = "jit off" if numba.config.DISABLE_JIT else "jit on"
    assert numba.config.DISABLE_JIT == (not hasattr(substeps.batch_substeps, "py_func"))
    t0 = time.perf_counter()
    positions = play(pursuer, evader, int(steps), int(seed), small=small)
    seconds = time.perf_counter() - t0
    if out:
        np.save(out[0], positions)
    print(f"{pursuer} vs {evader}: {len(positions) - 1} steps in {seconds:.1f} s ({jit})")
    return 0


if __name__ == "__main__":
    # Run as a script, this folder comes first on the path, and its tests/agents would
    # shadow the agents package.
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != HERE.parent]
    sys.exit(main(sys.argv[1:]))
