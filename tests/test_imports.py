"""The package layout: dependencies point one way (agents -> pursuit_env), and importing
pursuit_env (or its fields) registers the ids without loading an env module or agents."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

import pursuit_env

PACKAGE = Path(pursuit_env.__file__).parent


def _imported_modules(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.append(node.module)
    return names


def test_no_pursuit_env_module_imports_agents():
    files = sorted(PACKAGE.rglob("*.py"))
    assert len(files) > 20  # the walk sees the package, fields included
    offenders = {
        str(f.relative_to(PACKAGE)): m
        for f in files
        for m in _imported_modules(f)
        if m == "agents" or m.startswith("agents.")
    }
    assert offenders == {}


def _fresh(code: str) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


LOADED = (
    "import json, sys; import gymnasium, pettingzoo;"
    "mods = sorted(m for m in sys.modules if m.split('.')[0] in ('agents', 'pursuit_env', "
    "'stable_baselines3', 'torch'));"
    "print(json.dumps({'modules': mods, "
    "'gym': sorted(i for i in gymnasium.registry if i.startswith('PursuitEnv/')), "
    "'pz': 'pursuit_env/PursuitEvasion-v0' in pettingzoo.parallel_registry "
    "and 'pursuit_env/PursuitEvasion-v0' in pettingzoo.aec_registry}))"
)


@pytest.mark.parametrize("module", ["pursuit_env", "pursuit_env.fields"])
def test_import_registers_without_loading_envs_or_agents(module):
    got = _fresh(f"import warnings; warnings.simplefilter('error'); import {module}; " + LOADED)
    assert got["gym"] == [
        "PursuitEnv/Evade-v0",
        "PursuitEnv/EvadeHarmonic-v0",
        "PursuitEnv/Pursue-v0",
    ]
    assert got["pz"]
    heavy = [
        m
        for m in got["modules"]
        if m.split(".")[0] in ("agents", "stable_baselines3", "torch")
        or m in ("pursuit_env.env", "pursuit_env.pursuit_evasion_v0", "pursuit_env.batch")
    ]
    assert heavy == []


def test_gymnasium_make_loads_the_env_from_agents_by_its_entry_point():
    got = _fresh(
        "import gymnasium; e = gymnasium.make('pursuit_env:PursuitEnv/Evade-v0', map='open');"
        "import json; print(json.dumps({'cls': type(e.unwrapped).__module__ + '.' + "
        "type(e.unwrapped).__name__}))"
    )
    assert got["cls"] == "agents.envs.single.SingleAgentEnv"


@pytest.mark.parametrize("old", ["pursuit_env.vector", "pursuit_env.single_agent"])
def test_old_import_paths_are_gone(old):
    import importlib

    with pytest.raises(ModuleNotFoundError):
        importlib.import_module(old)
