"""The ``pursuit-env`` command (agents.commands): its subcommands, its one-line errors, the
scripts that wrap it, and a wheel that carries the shipped models and the entry point."""

from __future__ import annotations

import importlib
import inspect
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import agents
import agents.commands as commands
import pursuit_env
from agents._paths import checkout_root, models_dir, shipped_models

ROOT = Path(__file__).resolve().parents[2]


def test_every_command_is_a_module_with_main_taking_argv_and_prog():
    checked = 0
    for name, (module, text) in commands.COMMANDS.items():
        try:
            m = importlib.import_module(f"agents.commands.{module}")
        except ModuleNotFoundError as e:  # an extra this venv lacks (train, ray)
            assert (e.name or "").partition(".")[0] in commands.EXTRAS, (name, e)
            continue
        params = list(inspect.signature(m.main).parameters)
        assert params == ["argv", "prog"], (name, params)
        assert m.__doc__ and text
        checked += 1
    assert checked >= 8  # the core ones need no extra


def test_help_lists_every_command(capsys):
    assert commands.main(["--help"]) == 0
    out = capsys.readouterr().out
    assert all(f"  {name} " in out for name in commands.COMMANDS)
    assert commands.main([]) == 2  # no command: the usage, and a usage error


def test_unknown_command_is_one_line_exit_2(capsys):
    assert commands.main(["benchmrk"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "unknown command 'benchmrk'" in err and "benchmark" in err


def test_a_missing_extra_is_one_line_naming_it(monkeypatch, capsys):
    def missing(*args, **kwargs):
        raise ModuleNotFoundError("No module named 'stable_baselines3'", name="stable_baselines3")

    monkeypatch.setattr(importlib, "import_module", missing)
    assert commands.main(["train", "--help"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'train' extra" in err and "pursuit-env train" in err


def test_an_unrelated_missing_module_is_not_hidden(monkeypatch):
    def missing(*args, **kwargs):
        raise ModuleNotFoundError("No module named 'nothere'", name="nothere")

    monkeypatch.setattr(importlib, "import_module", missing)
    with pytest.raises(ModuleNotFoundError):
        commands.main(["demo"])


def test_subcommand_help_uses_the_command_name(capsys):
    with pytest.raises(SystemExit) as e:
        commands.main(["demo", "--help"])
    assert e.value.code == 0
    assert capsys.readouterr().out.startswith("usage: pursuit-env demo ")


def test_version(capsys):
    assert commands.main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"pursuit-env {pursuit_env.__version__}"


def test_every_script_is_a_thin_wrapper_of_its_command():
    modules = {module for module, _ in commands.COMMANDS.values()}
    scripts = {p.stem for p in (ROOT / "scripts").glob("*.py")}
    assert scripts == modules
    for name in scripts:
        text = (ROOT / "scripts" / f"{name}.py").read_text()
        assert f"from agents.commands.{name} import main" in text
        assert f'sys.exit(main(prog="{name}.py"))' in text
        assert len(text.splitlines()) <= 15, f"scripts/{name}.py holds more than a wrapper"


def test_command_line_records_the_shell_command():
    assert commands.command_line("pursuit-env train", ["--n-envs", "2", "a b"]) == (
        "pursuit-env train --n-envs 2 'a b'"
    )
    assert commands.command_line("train_evader.py", []) == "python scripts/train_evader.py"


def test_the_packages_listed_are_the_tree():
    setuptools = pytest.importorskip("setuptools")
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+ (the floors run 3.10)
    find_packages = setuptools.find_packages

    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    found = find_packages(str(ROOT), include=["pursuit_env*", "agents*"])
    assert sorted(cfg["packages"]) == sorted([*found, "agents.models"])
    assert cfg["package-dir"] == {"agents.models": "models"}


def test_shipped_models_are_found_by_name():
    assert checkout_root() == ROOT and models_dir() == ROOT / "models"
    assert {"evader", "pursuer"} <= set(shipped_models())
    pytest.importorskip("stable_baselines3")
    p = agents.LearnedPolicy.shipped("evader")
    assert p.path == ROOT / "models" / "evader.zip"
    assert repr(p) == "LearnedPolicy(model='evader', algo='ppo')"
    assert repr(agents.from_spec("LearnedPolicy:model=pursuer")).startswith(
        "LearnedPolicy(model='pursuer'"
    )


def test_an_unknown_shipped_model_lists_the_shipped_ones():
    with pytest.raises(ValueError, match=r"unknown shipped model 'evadr'; shipped: evader, "):
        agents.LearnedPolicy.shipped("evadr")
    with pytest.raises(ValueError, match="exactly one"):
        agents.LearnedPolicy("models/evader.zip", model="evader")
    with pytest.raises(ValueError, match="exactly one"):
        agents.LearnedPolicy()


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out, src = tmp_path_factory.mktemp("wheel"), tmp_path_factory.mktemp("src") / "pursuit-env"
    # a copy of what the wheel is built from, so the build leaves nothing in the checkout
    skip = shutil.ignore_patterns("__pycache__", "*.egg-info")
    for name in ("agents", "pursuit_env", "models"):
        shutil.copytree(ROOT / name, src / name, ignore=skip)
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy(ROOT / name, src / name)
    # with build isolation: pip fetches the setuptools pyproject.toml asks for
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(src)]
    subprocess.run(cmd, check=True, capture_output=True)
    (whl,) = out.glob("pursuit_env-*.whl")
    return whl


def test_the_wheel_carries_the_models_and_the_command(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    for model in shipped_models():
        assert f"agents/models/{model}.zip" in names and f"agents/models/{model}.json" in names
    entry = next(n for n in names if n.endswith("entry_points.txt"))
    text = zipfile.ZipFile(wheel).read(entry).decode()
    assert "pursuit-env = agents.commands:main" in text
    assert not any(n.startswith(("scripts/", "tests/", "models/")) for n in names)


def test_installed_outside_a_checkout_the_models_and_the_command_work(wheel, tmp_path):
    target, work = tmp_path / "site", tmp_path / "work"
    work.mkdir()
    cmd = [
        sys.executable,
        "-m",
        "pip",
        "install",
        "--no-deps",
        "-q",
        "--target",
        str(target),
        str(wheel),
    ]
    subprocess.run(cmd, check=True, capture_output=True)
    env = {
        "PYTHONPATH": str(target),
        "PATH": "/usr/bin:/bin",
        "NUMBA_CACHE_DIR": str(tmp_path / "nb"),
    }
    code = (
        "import agents, agents._paths as p; print(agents.__file__); print(p.checkout_root()); "
        "print(p.models_dir()); print(sorted(p.shipped_models()))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=work, env=env, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr
    file, root, models, names = out.stdout.splitlines()
    assert file.startswith(str(target)) and root == "None"
    assert models == str(target / "agents" / "models")
    assert names == str(sorted(shipped_models()))
    version = subprocess.run([str(target / "bin" / "pursuit-env"), "--version"], cwd=work, env=env,
                             capture_output=True, text=True)  # fmt: skip
    assert version.returncode == 0 and version.stdout.startswith("pursuit-env ")


def test_citation_cff_carries_the_package_version():
    text = (ROOT / "CITATION.cff").read_text()
    assert f"\nversion: {pursuit_env.__version__}\n" in text


def one_error_line(capsys, argv) -> str:
    """The stderr of ``pursuit-env *argv``, which must exit 2 with one line."""
    try:
        status = commands.main(argv)
    except SystemExit as e:
        status = e.code
    err = capsys.readouterr().err
    assert status == 2, err
    assert err.count("\n") == 1, err
    return err


@pytest.mark.parametrize(
    "argv, says",
    [
        (["soak", "--map", "nope", "--steps", "10"], "argument --map: unknown map 'nope'"),
        (["field-demo", "--out", "/nonexistent_dir/x.png"], "argument --out: '/nonexistent_dir'"),
        (["demo", "--pursuer", "WavePursuer:dampin=2"], "did you mean 'damping'?"),
        (["demo", "--evader", "WavePursuer"], "plays the pursuer team, not the evaders"),
        (["profile", "--pursuer", "Nope"], "unknown policy 'Nope'"),
        (["sweep-wave", "--map", "mazee"], "argument --map: unknown map 'mazee'"),
        (["benchmark", "--maps", "mazee"], "unknown map 'mazee'"),
        (
            [
                "benchmark",
                "--visibility",
                "full",
                "--env-kwargs",
                '{"visibility": "line_of_sight"}',
            ],
            "'visibility' is also given by --visibility",
        ),
    ],
)
def test_typos_are_one_line_and_exit_2(capsys, argv, says):
    assert says in one_error_line(capsys, argv)


def test_cotrain_checks_its_evaluation_maps_before_training(capsys, tmp_path):
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "run"
    err = one_error_line(capsys, ["cotrain", "--eval-maps", "mazee", "--out-dir", str(out)])
    assert "--eval-maps: unknown map 'mazee'" in err and not out.exists()


def test_a_policy_module_in_the_working_folder_is_found(capsys, tmp_path, monkeypatch):
    from test_benchmark_api import RAISING_POLICY

    (tmp_path / "folder_policy.py").write_text(RAISING_POLICY)
    monkeypatch.chdir(tmp_path)
    err = one_error_line(capsys, ["demo", "--pursuer", "folder_policy.Bad"])
    assert "argument --pursuer: folder_policy.Bad: KeyError: 'boom'" in err


def test_no_command_prints_the_usage_on_stderr(capsys):
    assert commands.main([]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith("usage: pursuit-env <command>")


def test_install_hints_name_this_checkout():
    from agents._paths import install_hint

    assert install_hint("viz") == f'pip install "{ROOT}[viz]"'
    assert install_hint("train").startswith(
        "install torch first"
    ) and f'"{ROOT}[train]"' in install_hint("train")
