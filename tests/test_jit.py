"""The numba kernels' first compile is announced on one line (pursuit_env._jit), once per
process, and only when the cache has no entry for them."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np

import pursuit_env._jit as jit
from pursuit_env import pursuit_evasion_v0

LINE = "pursuit-env: compiling the numba kernels for this machine"


def test_announced_once_when_a_kernel_is_uncached(monkeypatch, capsys):
    monkeypatch.setattr(jit, "_announced", False)
    monkeypatch.setattr(jit, "uncached", lambda: ["pursuit_env.motion.move_and_capture"])
    jit.announce_compile()
    jit.announce_compile()
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(LINE)


def test_silent_when_every_kernel_is_cached(monkeypatch, capsys):
    monkeypatch.setattr(jit, "_announced", False)
    monkeypatch.setattr(jit, "uncached", lambda: [])
    jit.announce_compile()
    assert capsys.readouterr().err == ""


def test_after_an_env_step_and_a_field_step_the_sentinels_are_cached():
    env = pursuit_evasion_v0.parallel_env(map="open", observe_field=True, max_cycles=5)
    env.reset(seed=0)
    env.step({a: np.zeros(2) for a in env.agents})
    import agents

    pursuer = agents.WavePursuer()
    pursuer.reset(env, "pursuer_0")
    pursuer.act()
    missing = jit.uncached()
    if os.environ.get("NUMBA_DISABLE_JIT") == "1":
        assert missing == [] and list(jit.kernels()) == []
    else:
        assert missing == [], missing
        assert len(list(jit.kernels())) == len(jit.SENTINELS)


def test_a_fresh_cache_announces_on_stderr(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    env.pop("NUMBA_DISABLE_JIT", None)
    code = "from pursuit_env import Workspace; Workspace(width=4.0, height=4.0, cell_size=0.5)"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    lines = out.stderr.splitlines()
    assert [x for x in lines if x.startswith(LINE)] == lines and len(lines) == 1
