"""scripts/benchmark.py end to end: arguments checked before the first episode, nothing
lost, --resume, metadata.json as standard JSON, no hang with a large learned policy in a
process pool. (The matrix's parts, agents.benchmark: tests/agents/test_benchmark.py.)
"""

from __future__ import annotations

import csv
import json
import platform
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from test_scripts import ROOT, run_script

import agents.benchmark

#: A small, fast matrix: 2 pursuers x 1 evader x 1 map x 1 ratio x 3 seeds.
SMALL = [
    "--pursuers", "PurePursuit", "HarmonicPursuer", "--evaders", "RandomEvader",
    "--maps", "open", "--seeds", "3", "--max-cycles", "40", "--no-plot",
]  # fmt: skip
TABLES = ("episodes.csv", "summary.csv", "summary.md")


def strict_json(path: Path):
    """``path`` parsed as standard JSON: ``NaN``, ``Infinity`` and ``-Infinity`` raise."""

    def refuse(name: str):
        raise ValueError(f"{path.name} holds {name}, which is not JSON")

    return json.loads(path.read_text(), parse_constant=refuse)


def rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def bench(argv: list[str]) -> int:
    """``python scripts/benchmark.py *argv`` (in this process); its exit status."""
    return run_script("benchmark", argv)


def refused(argv: list[str], capsys) -> str:
    """Run the benchmark on ``argv``; it must exit with status 2 and one line of error."""
    assert bench(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith("benchmark.py: error: "), err
    return last


@pytest.fixture
def no_episodes(monkeypatch):
    """Fail the test if an episode is played in this process."""

    def play(*args, **kwargs):
        raise AssertionError("an episode was played before the arguments were checked")

    monkeypatch.setattr(agents.benchmark, "play", play)


@pytest.mark.parametrize(
    ("extra", "option"),
    [
        (["--maps", "open", "cluttred"], "--maps"),
        (["--speed-ratios", "1", "0"], "--speed-ratios"),
        (["--speed-ratios", "nan"], "--speed-ratios"),
        (["--speed-ratios", "-1"], "--speed-ratios"),
        (["--seeds", "0"], "--seeds"),
        (["--seed-offset", "-1"], "--seed-offset"),
        (["--max-cycles", "0"], "--max-cycles"),
        (["--processes", "0"], "--processes"),
        (["--pursuers", "NoSuchPursuer"], "--pursuers"),
        (["--pursuers", "WavePursuer:paper"], "--pursuers"),  # not key=value
        (["--pursuers", "WavePursuer:wave_speed=5,foo=1"], "--pursuers"),  # unknown parameter
        (["--pursuers", "WavePursuer:damping=-1"], "--pursuers"),  # checked at reset only
        (["--pursuers", "HarmonicEvader"], "--pursuers"),  # the other team
        (["--evaders", "LearnedPolicy:path=no/such/model.zip"], "--evaders"),
    ],
    ids=lambda v: " ".join(v) if isinstance(v, list) else v,
)
def test_a_bad_argument_is_one_line_and_status_2_before_any_episode(
    tmp_path, capsys, no_episodes, extra, option
):
    out = tmp_path / "out"
    # "Within seconds" is what no_episodes guarantees: the refusal comes before any episode.
    last = refused([*SMALL, "--processes", "1", "--out-dir", str(out), *extra], capsys)
    assert f"argument {option}: " in last
    assert not out.exists()  # a refused run leaves no folder behind


@pytest.mark.parametrize(
    ("extra", "option"),
    [
        (["--speed-ratios", "1", "1.0"], "--speed-ratios"),  # one row of "n = 6" before
        (["--speed-ratios", "0.9", "1", "9e-1"], "--speed-ratios"),
        (["--maps", "open", "open"], "--maps"),
        (["--evaders", "RandomEvader", "RandomEvader"], "--evaders"),
        (
            [
                "--pursuers",
                "WavePursuer:damping=2,wave_speed=5",
                "WavePursuer:wave_speed=5.0,damping=2",
            ],
            "--pursuers",
        ),
        (
            [
                "--evaders",
                "LearnedPolicy:path=models/evader_ppo.zip",
                "LearnedPolicy:path=./models/../models/evader_ppo.zip",
            ],
            "--evaders",
        ),  # fmt: skip
    ],
    ids=lambda v: " ".join(v) if isinstance(v, list) else v,
)
def test_repeated_values_are_refused_not_merged(
    tmp_path, capsys, no_episodes, monkeypatch, extra, option
):
    monkeypatch.chdir(ROOT)  # the shipped model's relative path
    last = refused([*SMALL, "--processes", "1", "--out-dir", str(tmp_path / "o"), *extra], capsys)
    assert f"argument {option}: " in last and "give each once" in last


def test_an_out_dir_under_a_file_is_refused_before_any_episode(tmp_path, capsys, no_episodes):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    last = refused([*SMALL, "--processes", "1", "--out-dir", str(blocker / "sub")], capsys)
    assert "argument --out-dir: cannot create" in last


def test_a_late_error_keeps_the_finished_episodes_and_resume_completes(
    tmp_path, capsys, monkeypatch
):
    real = agents.benchmark.play

    def flaky(job, root=None):
        if job.pursuer == "PurePursuit" and job.seed == 2:
            raise RuntimeError("boom")
        return real(job, root)

    out = tmp_path / "run"
    args = [*SMALL, "--processes", "1", "--out-dir", str(out)]
    assert bench([*args, "--seeds", "1"]) == 0  # an earlier, finished run there
    monkeypatch.setattr(agents.benchmark, "play", flaky)
    assert bench(args) == 1
    err = capsys.readouterr().err
    assert "RuntimeError: boom" in err and "--resume" in err.strip().splitlines()[-1]
    kept = rows(out / "episodes.csv")  # written as they finished, not at the end
    assert [(r["pursuer"], r["seed"]) for r in kept] == [("PurePursuit", "0"), ("PurePursuit", "1")]
    assert not (out / "summary.md").exists()  # the earlier run's table is gone
    assert strict_json(out / "metadata.json")["runs"][-1]["status"] == "failed"

    monkeypatch.setattr(agents.benchmark, "play", real)
    last = refused(args, capsys)  # without --resume, the unfinished run is not replaced
    assert "holds 2 episode(s) of an unfinished run (failed); pass --resume" in last
    assert bench([*args, "--resume"]) == 0
    assert bench([*SMALL, "--processes", "1", "--out-dir", str(tmp_path / "ref")]) == 0
    for name in TABLES:
        assert (out / name).read_bytes() == (tmp_path / "ref" / name).read_bytes(), name
    runs = strict_json(out / "metadata.json")["runs"]
    assert [(r["status"], r["kept"], r["played"]) for r in runs] == [
        ("failed", 0, 2),
        ("complete", 2, 4),
    ]


def test_resume_after_a_truncated_csv_gives_the_tables_of_an_uninterrupted_run(tmp_path, capsys):
    full, cut = tmp_path / "full", tmp_path / "cut"
    assert bench([*SMALL, "--processes", "2", "--out-dir", str(full)]) == 0
    shutil.copytree(full, cut)
    lines = (cut / "episodes.csv").read_text().splitlines(keepends=True)
    assert len(lines) == 7
    # Two rows in another order (as episodes finish), and a row cut short by a kill.
    (cut / "episodes.csv").write_text(lines[0] + lines[4] + lines[1] + lines[2][:15])
    (cut / "summary.csv").unlink()
    (cut / "summary.md").unlink()
    capsys.readouterr()
    assert bench([*SMALL, "--processes", "2", "--out-dir", str(cut), "--resume"]) == 0
    assert "(2 kept from" in capsys.readouterr().out
    for name in TABLES:
        assert (cut / name).read_bytes() == (full / name).read_bytes(), name
    meta = strict_json(cut / "metadata.json")
    assert meta["episode_settings"]["max_cycles"] == 40
    assert [(r["status"], r["kept"], r["played"]) for r in meta["runs"]] == [
        ("complete", 0, 6),
        ("complete", 2, 4),
    ]
    # Resuming a complete run plays nothing and writes the same tables.
    assert bench([*SMALL, "--processes", "2", "--out-dir", str(cut), "--resume"]) == 0
    for name in TABLES:
        assert (cut / name).read_bytes() == (full / name).read_bytes(), name


def test_resume_refuses_episodes_it_cannot_vouch_for(tmp_path, capsys):
    out = tmp_path / "run"
    assert bench([*SMALL, "--processes", "1", "--out-dir", str(out)]) == 0
    capsys.readouterr()
    args = [*SMALL, "--processes", "1", "--out-dir", str(out), "--resume"]
    last = refused([*args, "--max-cycles", "41"], capsys)  # another episode length
    assert "max_cycles=40 there, 41 here" in last
    last = refused([*args, "--no-terminate"], capsys)
    assert "terminate_on_capture" in last
    last = refused([*args, "--seeds", "2"], capsys)  # rows this run would not play
    assert "2 episode(s) this run would not play" in last
    (out / "metadata.json").unlink()
    last = refused(args, capsys)
    assert "does not say how the episodes" in last
    # More seeds is fine: the new ones are played, the rest kept.
    fresh = tmp_path / "fresh"
    assert bench([*SMALL, "--processes", "1", "--out-dir", str(fresh), "--resume"]) == 0
    assert bench([*args[:-1], "--out-dir", str(fresh), "--resume", "--seeds", "4"]) == 0
    assert len(rows(fresh / "episodes.csv")) == 8


def test_ctrl_c_keeps_the_finished_episodes(tmp_path):
    out = tmp_path / "run"
    args = [
        sys.executable, str(ROOT / "scripts" / "benchmark.py"),
        "--pursuers", "PurePursuit", "--evaders", "RandomEvader", "StraightFlee",
        "--maps", "open", "--seeds", "30", "--max-cycles", "80", "--no-terminate",
        "--processes", "2", "--no-plot", "--out-dir", str(out),
    ]  # fmt: skip
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            log = out / "episodes.csv"
            if log.exists() and log.read_text().count("\n") >= 4:  # header and 3 episodes
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the run ended before it could be interrupted"
        assert (out / "episodes.csv").exists(), "no episode was written while the run went on"
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "rerun with --resume" in err
    kept = rows(out / "episodes.csv")
    assert 3 <= len(kept) < 60
    assert strict_json(out / "metadata.json")["runs"][-1]["status"] == "interrupted"
    done = subprocess.run([*args, "--resume"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    final = rows(out / "episodes.csv")
    key = ("pursuer", "evader", "seed")
    assert [tuple(r[k] for k in key) for r in final] == [
        ("PurePursuit", e, str(s)) for e in ("RandomEvader", "StraightFlee") for s in range(30)
    ]
    assert all(r in final for r in kept)


def test_metadata_is_standard_json(tmp_path):
    out = tmp_path / "run"
    assert bench([*SMALL, "--processes", "1", "--out-dir", str(out)]) == 0
    meta = strict_json(out / "metadata.json")
    assert meta["episode_settings"] == {
        "max_cycles": 40,
        "terminate_on_capture": True,
        "observe_field": False,
        "visibility": "full",
        "sensing_radius": None,
        "observe_last_seen": False,
        "pursuer_speed": 1.0,
        "pursuit_env": meta["episode_settings"]["pursuit_env"],
        "env_kwargs": {},
    }
    (run,) = meta["runs"]
    assert run["status"] == "complete" and run["episodes"] == run["played"] == 6
    assert run["command"].startswith("python scripts/benchmark.py --pursuers PurePursuit")
    # the versions, the code's commit and each map's env configuration
    import pursuit_env

    assert run["versions"]["pursuit_env"] == pursuit_env.__version__
    assert run["versions"]["python"] == platform.python_version()
    assert run["versions"]["numpy"] == np.__version__
    assert {"scipy", "gymnasium", "pettingzoo", "numba", "torch"} <= set(run["versions"])
    assert re.fullmatch(r"[0-9a-f]{40}", run["git"]["commit"]) and "dirty" in run["git"]
    (config,) = meta["env_configs"]
    assert (config["map"], config["speed_ratio"]) == ("open", 1.0)
    assert config["config"]["max_cycles"] == 40 and config["config"]["dt"] == 0.1
    assert config["config"]["evader_speed"] == [1.0]


WIDE_MODEL = """
import sys
from stable_baselines3 import PPO
from agents.envs import SingleAgentEnv

env = SingleAgentEnv("evader_0", "PurePursuit", map="open", max_cycles=20)
PPO("MlpPolicy", env, policy_kwargs={"net_arch": [33000]}, seed=0, device="cpu").save(sys.argv[1])
"""


def test_a_large_learned_policy_does_not_hang_the_process_pool(tmp_path):
    """Loading the model in the parent (to check its spec) starts torch's OpenMP
    threads; forked workers then hung in their first large torch operation (a layer of
    of 33000 units here, above torch's grain of 32768; the [128, 128] model of the issue did so on other inputs).
    """
    pytest.importorskip("stable_baselines3")
    model = tmp_path / "wide.zip"
    subprocess.run([sys.executable, "-c", WIDE_MODEL, str(model)], check=True, timeout=300)
    script = [sys.executable, str(ROOT / "scripts" / "benchmark.py")]
    args = [
        "--pursuers", "PurePursuit", "--evaders", f"LearnedPolicy:path={model}",
        "--maps", "open", "--seeds", "2", "--max-cycles", "10", "--no-plot",
    ]  # fmt: skip
    for n in ("1", "2"):
        try:
            subprocess.run(
                [*script, *args, "--processes", n, "--out-dir", str(tmp_path / n)],
                check=True,
                capture_output=True,
                timeout=150,
            )
        except subprocess.TimeoutExpired:
            pytest.fail(f"the benchmark with {n} process(es) hung")
    for name in TABLES:
        assert (tmp_path / "2" / name).read_bytes() == (tmp_path / "1" / name).read_bytes()


# --- map specs: options and families of layouts ---------------------------------------------


def test_map_specs_give_options_and_a_layout_per_seed():
    from agents.benchmark import map_layout

    assert map_layout("cluttered", 3) == ("cluttered", {})
    assert map_layout("cluttered:seed=7,cell_size=0.5", 3) == (
        "cluttered", {"seed": 7, "cell_size": 0.5},
    )  # fmt: skip
    layouts = [map_layout("cluttered:seed=5000..5009", s)[1]["seed"] for s in range(10000, 10010)]
    assert sorted(layouts) == list(range(5000, 5010))  # ten consecutive seeds: every layout once
    for bad in ("cluttered:seed=9..2", "cluttered:seed=a..b", "cluttered:seed", "cluttered:=3"):
        with pytest.raises(ValueError, match="map spec|bad option"):
            map_layout(bad, 0)


def test_a_family_of_layouts_is_played_and_a_bad_map_spec_is_one_line(tmp_path, capsys):
    out = tmp_path / "fam"
    argv = [
        "--pursuers", "PurePursuit", "--evaders", "StationaryTarget",
        "--maps", "cluttered:seed=500..501", "--seeds", "2", "--max-cycles", "5",
        "--processes", "1", "--out-dir", str(out), "--no-plot",
    ]  # fmt: skip
    assert bench(argv) == 0
    rows = (out / "episodes.csv").read_text().splitlines()
    assert len(rows) == 3 and all("cluttered:seed=500..501" in r for r in rows[1:])
    assert "deterministic" in refused([*argv[:4], "--maps", "open:seed=3", *argv[6:]], capsys)


def test_observe_field_reaches_the_env_and_a_learned_policy_checks_it(tmp_path, capsys):
    out = tmp_path / "of"
    argv = [
        "--pursuers", "PurePursuit", "--evaders", "StationaryTarget", "--maps", "open",
        "--seeds", "1", "--max-cycles", "5", "--processes", "1", "--out-dir", str(out),
        "--no-plot",
    ]  # fmt: skip
    assert bench([*argv, "--observe-field"]) == 0
    assert strict_json(out / "metadata.json")["episode_settings"]["observe_field"] is True
    # the shipped evader was trained without the field features: its layout check refuses
    pytest.importorskip("stable_baselines3")
    learned = "LearnedPolicy:path=models/evader_ppo.zip"
    line = refused([*argv[:2], "--evaders", learned, *argv[4:], "--observe-field"], capsys)
    assert "observe_field" in line


def test_partial_observability_reaches_the_env_and_a_learned_policy_checks_it(tmp_path, capsys):
    """--visibility, --sensing-radius and --observe-last-seen (issue 20) play in the
    episodes, are recorded, and the shipped evader (trained with full visibility) refuses."""
    out = tmp_path / "po"
    argv = [
        "--pursuers", "WavePursuer:information=observed", "--evaders", "HarmonicEvader",
        "--maps", "cluttered", "--seeds", "1", "--max-cycles", "5", "--processes", "1",
        "--out-dir", str(out), "--no-plot",
    ]  # fmt: skip
    po = ["--visibility", "line_of_sight", "--sensing-radius", "6", "--observe-last-seen"]
    assert bench([*argv, *po]) == 0
    settings = strict_json(out / "metadata.json")["episode_settings"]
    assert (settings["visibility"], settings["sensing_radius"]) == ("line_of_sight", 6.0)
    assert settings["observe_last_seen"] is True
    assert "--visibility" in refused([*argv, "--visibility", "partial"], capsys)
    assert "--sensing-radius" in refused([*argv, "--sensing-radius", "0"], capsys)
    pytest.importorskip("stable_baselines3")
    learned = "LearnedPolicy:path=models/evader_ppo.zip"
    line = refused([*argv[:2], "--evaders", learned, *argv[4:], "--max-cycles", "300", *po[:2]], capsys)  # fmt: skip
    assert "visibility 'full' in training, 'line_of_sight' here" in line
