"""The numba kernels' first compile is announced on one line (pursuit_env._jit): at a real
compile of one of the package's kernels, once, and never when numba's cache has them."""

from __future__ import annotations

import os
import subprocess
import sys
import types

import pytest

import pursuit_env._jit as jit

CODE = (
    "import numpy as np\n"
    "from pursuit_env import pursuit_evasion_v0\n"
    "env = pursuit_evasion_v0.parallel_env(map='open', max_cycles=3)\n"
    "env.reset(seed=0)\n"
    "env.step({a: np.zeros(2) for a in env.agents})\n"
)


def run(cache, **extra):
    env = {k: v for k, v in os.environ.items() if k not in (jit.ANNOUNCED, "NUMBA_DISABLE_JIT")}
    env |= {"NUMBA_CACHE_DIR": str(cache), **extra}
    done = subprocess.run([sys.executable, "-c", CODE], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done.stderr.splitlines()


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("numba-cache")


def test_a_fresh_cache_announces_once(cache):
    assert run(cache) == [jit.MESSAGE]


def test_a_warm_cache_says_nothing(cache):
    run(cache)  # warm (if the test above did not run first)
    assert run(cache) == []


def test_a_child_of_the_announcing_process_says_nothing(tmp_path):
    assert run(tmp_path, **{jit.ANNOUNCED: "1"}) == []


def test_the_jit_off_says_nothing(tmp_path):
    assert run(tmp_path, NUMBA_DISABLE_JIT="1") == []


def fake_event(module: str):
    def f():
        pass

    f.__module__ = module
    return types.SimpleNamespace(data={"dispatcher": types.SimpleNamespace(py_func=f)})


def test_only_this_packages_kernels_count(monkeypatch, capsys):
    monkeypatch.setenv(jit.ANNOUNCED, "")  # restored after the test
    listener = jit.CompileAnnouncer()
    listener.on_start(fake_event("someone_else.kernels"))
    assert capsys.readouterr().err == "" and not os.environ[jit.ANNOUNCED]
    listener.on_start(fake_event("pursuit_env.motion"))
    listener.on_start(fake_event("pursuit_env.fields.green"))
    assert capsys.readouterr().err == jit.MESSAGE + "\n"
    assert os.environ[jit.ANNOUNCED] == "1"
