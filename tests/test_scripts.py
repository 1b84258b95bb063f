"""The scripts run end to end and produce what they promise (run as from a shell, through
:func:`run_script`; the package's parts they are built from have their own tests)."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

from pursuit_env import cli

ROOT = Path(__file__).resolve().parents[1]


def run_script(name: str, argv: list[str]) -> int:
    """``python scripts/<name>.py *argv`` in this process (:func:`pursuit_env.cli.run_script`)."""
    return cli.run_script(ROOT / "scripts" / f"{name}.py", argv)


def test_field_demo_reaches_target_and_writes_png(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    out = tmp_path / "demo.png"
    assert run_script("field_demo", ["--out", str(out), "--seed", "1"]) == 0
    assert out.stat().st_size > 10_000
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "reached the target" in capsys.readouterr().out


def test_bench_speed_quick_prints_ratios(capsys):
    pytest.importorskip("stable_baselines3")  # the batched env is an SB3 VecEnv
    assert run_script("bench_speed", ["--quick", "--no-train"]) == 0
    out = capsys.readouterr().out
    ours = [ln for ln in out.splitlines() if ln.startswith("| pursuit_evasion_v0")]
    assert len(ours) == 2  # scripted, and under random actions as the peers run
    assert all(float(ln.split("|")[2].replace(",", "")) > 0 for ln in ours)
    batched = [ln for ln in out.splitlines() if ln.startswith("| BatchedPursuitEnv B=")]
    assert len(batched) >= 2 and all(re.search(r"\| [\d.]+x \|$", ln) for ln in batched)
    rows = [ln for ln in out.splitlines() if ln.startswith("| 64^2")]
    assert len(rows) == 1
    speedup = float(re.search(r"\| (\d+)x \|", rows[0]).group(1))
    assert speedup > 1  # a ratio is printed; its size is the benchmark's business, not a test's
    diff = float(rows[0].split("|")[5])
    assert diff <= 1e-10
    assert "Peak resident set" in out
    los = [ln for ln in out.splitlines() if ln.startswith(("| 1v1 ", "| 2v2 "))]
    assert len(los) == 2 and all(ln.endswith("% |") for ln in los)  # section 6


def test_bench_speed_peers_fall_back_to_older_names_and_report_api_changes(monkeypatch):
    """A renamed peer env is found under its older name; a broken one costs one line."""
    import types

    from agents import speed as mod

    class Env:
        def reset(self, seed=None):
            return {}, {}

    def changed_api(**kwargs):
        raise TypeError("parallel_env() got an unexpected keyword argument 'num_good'\nmore")

    pkg = types.ModuleType("fakepeer")
    pkg.__path__ = []
    new, old = types.ModuleType("fakepeer.tag_v2"), types.ModuleType("fakepeer.tag_v1")
    new.parallel_env, old.parallel_env = changed_api, lambda **kw: Env()
    for m in (pkg, new, old):
        monkeypatch.setitem(sys.modules, m.__name__, m)
    monkeypatch.setattr(mod, "PEERS", (
        ("renamed", "numpy", "fakepeer", ("tag_v2", "tag_v1"), {"num_good": 1}),
        ("broken", "numpy", "fakepeer", ("tag_v2",), {"num_good": 1}),
        ("absent", "no-such-distribution-xyz", "fakepeer", ("tag_v1",), {}),
    ))  # fmt: skip
    found, notes = mod.peers()
    assert [name.split(" ")[0] for name in found] == ["fakepeer.tag_v1"]  # v2 failed, v1 used
    assert "(numpy " in next(iter(found))  # the peer's version is in its label
    assert len(notes) == 2 and all("\n" not in n for n in notes)
    assert notes[0].startswith("broken (numpy ") and "TypeError: parallel_env()" in notes[0]
    assert notes[1].startswith("absent: not installed")


def test_profile_step_splits_the_step_into_kernels_and_python(capsys):
    import numba

    from pursuit_env.fields import stepping

    assert run_script("profile_step", ["--steps", "60", "--warmup", "20"]) == 0
    assert isinstance(stepping.one_copy_substeps, numba.core.registry.CPUDispatcher)  # restored
    out = capsys.readouterr().out
    total = float(re.search(r": ([\d.]+) us per env step", out).group(1))
    rows = {ln.split("|")[1].strip(): float(ln.split("|")[2]) for ln in out.splitlines()
            if ln.startswith("| ") and not ln.startswith("| part")}  # fmt: skip
    assert "kernel `one_copy_substeps`" in rows  # the wave field's substeps were timed
    assert rows["Python and numpy"] > 0
    assert abs(sum(rows.values()) - total) <= 0.02 * total + 1.0  # the parts add up
    assert run_script("profile_step", ["--steps", "0"]) == 2


def test_profile_step_runs_where_nothing_is_compiled_yet(tmp_path):
    """With an empty numba cache every kernel compiles during the run: the timers go in only
    after the warm-up, or a kernel compiling with its callees wrapped fails to type."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    cmd = [sys.executable, str(ROOT / "scripts" / "profile_step.py"), "--steps", "20",
           "--warmup", "3"]  # fmt: skip
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "us per env step" in done.stdout


def test_readme_quick_start_matches_ci():
    """The README's two Quick start commands are what .ci/run installs and runs: the first a
    plain install of the viz extra and the demo (CI: a fresh venv, an empty folder), the
    second the tested set, torch first, and the test command."""
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    quick = re.findall(r"```bash\n(.*?)\n```", readme, flags=re.S)[:2]
    venv = "python3.11 -m venv .venv && . .venv/bin/activate && "
    assert all(cmd.startswith(venv) for cmd in quick), quick
    steps = [cmd[len(venv) :].split(" && ") for cmd in quick]
    assert steps[0][-1] == "pursuit-env demo" and steps[1][-1] == "python -m pytest"
    # Every pip install of either command is one of .ci/run's, word for word.
    for cmd in (step for s in steps for step in s[:-1]):
        assert cmd.startswith("pip install "), cmd
        assert f"python -m pip install -q {cmd[len('pip install ') :]}" in ci, cmd
    assert steps[0][:-1] == ['pip install ".[viz]" -c .ci/lock.txt']  # no torch, not editable
    assert steps[1][:-1] == [
        "pip install torch==2.13.0 -c .ci/lock.txt",
        'pip install -e ".[viz,train,dev,docs]" -c .ci/lock.txt',
    ]
    # CI runs the demo from an empty folder with the fresh venv's command, and ends with the
    # test command.
    assert re.search(r'\(cd "\$FRESH" && "[^"]*\.ci-fresh-venv/bin/pursuit-env" demo', ci)
    assert ci.rstrip().endswith("python -m pytest")
    # The torch note for other machines (issue 19, item 9).
    assert "pip install torch --index-url https://download.pytorch.org/whl/cpu" in readme


def test_readme_is_at_most_250_lines():
    assert len((ROOT / "README.md").read_text().splitlines()) <= 250


def test_locks_pin_every_package_but_torch():
    """The committed locks are complete pins of the tested set, and torch stays out of them."""
    torch_pin = (ROOT / ".ci" / "torch.txt").read_text().split()
    assert torch_pin == ["torch==2.13.0"]
    for name in ("lock.txt", "lock-ray.txt"):
        lines = (ROOT / ".ci" / name).read_text().splitlines()
        reqs = [ln for ln in lines if ln and not ln.startswith((" ", "#"))]
        assert len(reqs) > 20 and all(re.fullmatch(r"[A-Za-z0-9._-]+==[^\s]+", r) for r in reqs)
        names = {r.split("==")[0].lower() for r in reqs}
        assert {"numpy", "scipy", "numba", "gymnasium", "pettingzoo"} <= names
        assert "torch" not in names and not any(n.startswith("nvidia") for n in names)
    ray = (ROOT / ".ci" / "lock-ray.txt").read_text()
    assert re.search(r"^ray==", ray, flags=re.M)


def test_demo_prints_outcome_and_writes_png_and_gif(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    assert run_script("demo", ["--out-dir", str(tmp_path), "--max-cycles", "40"]) == 0
    out = capsys.readouterr().out
    assert "result:" in out and ("captured at" in out or "not captured" in out)
    assert (tmp_path / "demo.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "demo.gif").read_bytes()[:6] == b"GIF89a"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--seed", "-1"], "argument --seed: must be an integer >= 0"),  # a numpy traceback before
        (["--max-cycles", "0"], "argument --max-cycles: must be an integer >= 1"),
        (["--evader-speed", "0"], "argument --evader-speed: must be a finite number > 0"),
        (["--evader-speed", "inf"], "argument --evader-speed: must be a finite number > 0"),
        (["--pursuer", "NoSuchPursuer"], "argument --pursuer: NoSuchPursuer: unknown policy"),
        (["--pursuer", "WavePursuer:damping=-1"], "argument --pursuer: WavePursuer:damping=-1: "),
        (
            ["--evader", "WavePursuer"],
            "argument --evader: WavePursuer plays the pursuer team, not the evaders",
        ),
        (["--evader", "LearnedPolicy:path=nope.zip"], "argument --evader: LearnedPolicy:path="),
    ],
)
def test_demo_refuses_a_bad_argument_in_one_line_before_playing(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    assert run_script("demo", [*argv, "--out-dir", str(out), "--no-gif"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith(f"demo.py: error: {message}")
    assert not out.exists()


def test_benchmark_tables_do_not_depend_on_the_number_of_processes(tmp_path):
    args = [
        "--pursuers",
        "HarmonicPursuer",
        "PurePursuit",
        "--evaders",
        "RandomEvader",
        "--maps",
        "open",
        "--seeds",
        "2",
        "--max-cycles",
        "60",
        "--no-plot",
    ]
    assert (
        run_script("benchmark", [*args, "--processes", "1", "--out-dir", str(tmp_path / "a")]) == 0
    )
    assert (
        run_script("benchmark", [*args, "--processes", "2", "--out-dir", str(tmp_path / "b")]) == 0
    )
    a = (tmp_path / "a" / "summary.md").read_text()
    assert a == (tmp_path / "b" / "summary.md").read_text()
    assert (tmp_path / "a" / "episodes.csv").read_text() == (
        tmp_path / "b" / "episodes.csv"
    ).read_text()
    assert a.count("\n") == 4  # header, rule, two rows


def test_benchmark_spec_parsing():
    import agents

    assert agents.parse_spec("LinearTarget:speed=0.4,heading=2") == (
        "LinearTarget",
        {"speed": 0.4, "heading": 2},
    )
    assert agents.parse_spec("WavePursuer:ode=paper") == ("WavePursuer", {"ode": "paper"})
    with pytest.raises(ValueError, match="key=value"):
        agents.parse_spec("WavePursuer:paper")


def test_demo_plays_the_shipped_learned_evader(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    # 300 steps, as in training: the time-remaining entry is part of the model's layout.
    args = ["--out-dir", str(tmp_path), "--max-cycles", "300", "--no-gif"]
    assert run_script("demo", [*args, "--evader", "LearnedPolicy:path=models/evader_ppo.zip"]) == 0
    assert "LearnedPolicy" in capsys.readouterr().out
    assert (tmp_path / "demo.png").exists()


def test_policy_specs_keep_paths_as_strings():
    import agents

    assert agents.parse_spec("LearnedPolicy:path=1e3") == ("LearnedPolicy", {"path": "1e3"})
    assert isinstance(agents.from_spec("WavePursuer:damping=2"), agents.WavePursuer)
