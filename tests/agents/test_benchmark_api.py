"""agents.benchmark.run_benchmark, the benchmark as an API: env settings and their
precedence over speed ratios, map files, policies by dotted path, one policy per agent,
what metadata.json records, the figures; and the command's one-line errors."""

from __future__ import annotations

import json
import sys
import textwrap

import numpy as np
import pytest

import agents
import agents.benchmark as bm
from agents.benchmark import BenchmarkArgumentError, run_benchmark
from agents.commands import main as pursuit_env_main

#: The smallest matrix: one cell of two short episodes in this process.
TINY = {"seeds": 2, "max_cycles": 20}

#: A user's own policies, importable by dotted path once its folder is on sys.path.
USER_MODULE = '''
import numpy as np
import agents

SEEN = []


class StandStill(agents.Policy):
    """An evader of one's own: never moves."""

    team = "evader"

    def __init__(self, *, speed=0.0):
        self.speed = speed

    def _reset(self, view):
        SEEN.append(self.agent_id)

    def _act(self, view, observation):
        return np.zeros(2)


class Chaser(agents.PurePursuit):
    """A subclass whose __init__ passes **kwargs on: its parameters are its parents' too."""

    def __init__(self, *, gain=1.0, **kwargs):
        super().__init__(**kwargs)
        self.gain = gain
'''


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    """A module ``<name>`` of user policies in a fresh folder, which is the working
    directory (dotted paths are imported with it on sys.path); its name is returned."""
    name = f"user_policies_{tmp_path.name.replace('-', '_')}"
    (tmp_path / f"{name}.py").write_text(textwrap.dedent(USER_MODULE))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [*sys.path])  # the benchmark appends the folder
    yield name
    sys.modules.pop(name, None)


def refused(argument: str | None, match: str, *args, **kwargs) -> str:
    """run_benchmark(*args, **kwargs) must refuse ``argument`` with a message matching."""
    with pytest.raises(BenchmarkArgumentError, match=match) as info:
        run_benchmark(*args, **kwargs)
    assert info.value.argument == argument
    assert "\n" not in str(info.value)
    return info.value.message


# --- the API ----------------------------------------------------------------------------------


def test_the_api_returns_the_tables_and_the_command_writes_the_same(tmp_path, capsys):
    res = run_benchmark(["PurePursuit"], ["StraightFlee", "StationaryTarget"], ["open"], **TINY)
    assert [(r.evader, r.seed) for r in res.episodes] == [
        ("StraightFlee", 0), ("StraightFlee", 1), ("StationaryTarget", 0), ("StationaryTarget", 1)
    ]  # fmt: skip
    assert [r["episodes"] for r in res.summary] == [2, 2] and res.played == 4
    assert res.out_dir is None and res.metadata["runs"][0]["status"] == "complete"
    out = tmp_path / "cli"
    argv = ["--pursuers", "PurePursuit", "--evaders", "StraightFlee", "StationaryTarget",
            "--maps", "open", "--seeds", "2", "--max-cycles", "20", "--processes", "1",
            "--no-plot", "--out-dir", str(out)]  # fmt: skip
    assert pursuit_env_main(["benchmark", *argv]) == 0
    assert (out / "summary.md").read_text() == res.table + "\n"
    assert res.table in capsys.readouterr().out


def test_arguments_are_checked_in_the_api_too():
    refused("seeds", "integer >= 1", ["PurePursuit"], ["StraightFlee"], ["open"], seeds=0)
    refused("maps", "unknown map 'mazee'", ["PurePursuit"], ["StraightFlee"], ["mazee"])
    refused("resume", "needs an out_dir", ["PurePursuit"], ["StraightFlee"], resume=True)
    refused("pursuers", "non-empty list", [], ["StraightFlee"])
    real = bm.importlib.util.find_spec
    with pytest.MonkeyPatch.context() as mp:  # no matplotlib: refused before any episode
        mp.setattr(bm.importlib.util, "find_spec", lambda n: None if n == "matplotlib" else real(n))
        refused(None, "needs matplotlib", ["PurePursuit"], ["StraightFlee"], ["open"], out_dir=".")
    line = refused("pursuers", "dampin", ["WavePursuer:dampin=2"], ["StraightFlee"], ["open"])
    assert line.startswith("WavePursuer:dampin=2: WavePursuer has no parameter 'dampin'")
    assert "did you mean 'damping'" in line and "allowed: wave_speed, damping, ode" in line


# --- env settings and speeds ----------------------------------------------------------------------


def test_env_kwargs_reach_every_episode_and_are_recorded(tmp_path):
    kw = {"n_pursuers": 2, "n_evaders": 2, "dt": 0.05, "n_rays": 4, "capture_radius": 0.4}
    res = run_benchmark(["PurePursuit"], ["StraightFlee"], ["open"], env_kwargs=kw,
                        out_dir=tmp_path, plot=False, **TINY)  # fmt: skip
    assert all(r.survival_time <= 20 * 0.05 + 1e-9 for r in res.episodes)  # dt = 0.05 s
    meta = json.loads((tmp_path / "metadata.json").read_text())
    assert meta["episode_settings"]["env_kwargs"] == kw
    config = meta["env_configs"][0]["config"]
    assert {k: config[k] for k in kw} == kw and config["evader_speed"] == [1.0, 1.0]


def test_speed_ratios_scale_the_pursuer_speed_and_evader_speed_conflicts_with_them():
    res = run_benchmark(["PurePursuit"], ["StraightFlee"], ["open"], speed_ratios=[0.5],
                        env_kwargs={"pursuer_speed": 2.0}, **TINY)  # fmt: skip
    (config,) = res.metadata["env_configs"]
    assert config["config"]["pursuer_speed"] == (2.0,) and config["config"]["evader_speed"] == (
        1.0,
    )
    # one speed per pursuer: the ratio is of the fastest one's
    res = run_benchmark(["PurePursuit"], ["StraightFlee"], ["open"], speed_ratios=[0.5],
                        env_kwargs={"n_pursuers": 2, "pursuer_speed": [1.0, 3.0]}, **TINY)  # fmt: skip
    assert res.metadata["env_configs"][0]["config"]["evader_speed"] == (1.5,)
    # evader_speed given: the ratio recorded is the fastest evader's over the fastest pursuer's
    res = run_benchmark(["PurePursuit"], ["StraightFlee"], ["open"],
                        env_kwargs={"pursuer_speed": 2.0, "evader_speed": 1.5}, **TINY)  # fmt: skip
    assert {r.speed_ratio for r in res.episodes} == {0.75}
    assert res.metadata["env_configs"][0]["config"]["evader_speed"] == (1.5,)
    line = refused("speed_ratios", "conflicts with evader_speed", ["PurePursuit"], ["StraightFlee"],
                   ["open"], speed_ratios=[1.0], env_kwargs={"evader_speed": 1.5})  # fmt: skip
    assert "not both" in line


@pytest.mark.parametrize(
    ("env_kwargs", "match"),
    [
        ({"n_pursuer": 2}, "unknown env configuration key 'n_pursuer' .*; allowed: .*n_pursuers"),
        ({"dt": -1}, "dt must be finite and > 0"),
        ({"n_evaders": 0}, r"n_evaders must be an integer in \[1, 64\]"),
        ({"pursuer_speed": [1, 2]}, "pursuer_speed has 2 entries"),
        ({"max_cycles": 5}, "'max_cycles' is set by max_cycles"),
        ({"map": "maze"}, "'map' is set by the maps"),
        ({"visibility": "partial"}, "visibility must be one of"),
    ],
    ids=lambda v: json.dumps(v) if isinstance(v, dict) else None,
)
def test_a_bad_env_setting_names_the_key(env_kwargs, match):
    refused("env_kwargs", match, ["PurePursuit"], ["StraightFlee"], ["open"], env_kwargs=env_kwargs)


# --- maps from files -----------------------------------------------------------------------------


def test_maps_from_txt_png_and_npy_files(tmp_path, monkeypatch):
    pytest.importorskip("PIL")
    from PIL import Image

    grid = np.zeros((24, 32), dtype=bool)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = True
    grid[8:16, 14:18] = True  # a pillar
    (tmp_path / "room.txt").write_text(
        "\n".join("".join("#" if b else "." for b in row) for row in grid)
    )
    np.save(tmp_path / "room.npy", grid[::-1])  # .npy: row 0 at y = 0
    Image.fromarray(np.where(grid, 0, 255).astype(np.uint8)).save(tmp_path / "room.png")
    monkeypatch.chdir(tmp_path)  # relative map paths, as a user gives them
    maps = ["room.txt", "room.npy:cell_size=1", str(tmp_path / "room.png")]
    res = run_benchmark(["PurePursuit"], ["StationaryTarget"], maps, **TINY)
    by_map = {m: [r for r in res.episodes if r.map == m] for m in maps}
    assert all(len(v) == 2 for v in by_map.values())
    # the same grid three ways: the same episodes
    rows = [[(r.captured, r.capture_time, r.mean_distance) for r in v] for v in by_map.values()]
    assert repr(rows[0]) == repr(rows[1]) == repr(rows[2])
    cfg = {c["map"]: c["config"] for c in res.metadata["env_configs"]}
    assert cfg["room.txt"]["map"] == "room"
    half = run_benchmark(["PurePursuit"], ["StationaryTarget"], ["room.txt:cell_size=0.5"], **TINY)
    assert repr(half.episodes) != repr(by_map["room.txt"])  # cell_size reaches the map
    refused("maps", "takes the option cell_size only", ["PurePursuit"], ["StationaryTarget"], ["room.txt:seed=3"])  # fmt: skip
    refused("maps", "cannot read map file 'nope.png'", ["PurePursuit"], ["StationaryTarget"], ["nope.png"])  # fmt: skip


# --- policies by dotted path and one per agent -------------------------------------------------


def test_a_policy_of_ones_own_by_dotted_path(user_module):
    res = run_benchmark([f"{user_module}.Chaser:gain=2"], [f"{user_module}.StandStill"], ["open"], **TINY)  # fmt: skip
    assert [r.pursuer for r in res.episodes] == [f"{user_module}.Chaser:gain=2"] * 2
    assert sys.modules[user_module].SEEN  # its reset ran
    line = refused("pursuers", "cannot import module 'no_such_pkg.mod'", ["no_such_pkg.mod.Pursuer"], ["StraightFlee"], ["open"])  # fmt: skip
    assert "ModuleNotFoundError" in line
    line = refused("evaders", "has no attribute 'Nope'; its policy classes: .*StandStill",
                   ["PurePursuit"], [f"{user_module}.Nope"], ["open"])  # fmt: skip
    line = refused("pursuers", "Chaser has no parameter 'gian'", [f"{user_module}.Chaser:gian=2"],
                   ["StraightFlee"], ["open"])  # fmt: skip
    assert "(did you mean 'gain'?); allowed: gain" in line
    refused("pursuers", "plays the evader team", [f"{user_module}.StandStill"], ["StraightFlee"], ["open"])  # fmt: skip


def test_policy_parameters_follow_kwargs_to_the_parents(user_module):
    assert agents.policy_parameters(agents.DiffusionPursuer)[:2] == ["diffusivity", "boundary"]
    with pytest.raises(TypeError, match="DiffusionPursuer has no parameter 'x'; allowed: diffusivity, boundary"):  # fmt: skip
        agents.make_policy("DiffusionPursuer", x=1)
    with pytest.raises(
        ValueError, match=r"unknown policy 'Nope'; allowed: \[.*package.module.Class"
    ):
        agents.from_spec("Nope")
    # a class that keeps **kwargs for itself takes any parameter; one that passes them on
    # to object.__init__ is refused with the parameters its signatures show
    sys.path.append(".")  # as the benchmark does (the fixture restores sys.path)
    mod = __import__(user_module)
    assert agents.policy_parameters(mod.Chaser) is None
    with pytest.raises(TypeError, match="Chaser has no parameter 'gian' .*; allowed: gain$"):
        agents.from_spec(f"{user_module}.Chaser:gian=2")

    class Keeps(agents.PurePursuit):
        def __init__(self, **options):
            super().__init__()
            self.options = options

    assert agents.policy_parameters(Keeps) is None
    assert agents.policy_parameters(agents.PurePursuit) == []


def test_one_policy_per_agent_joined_by_plus(user_module):
    mod = user_module
    assert bm.team_specs("A+B:x=1e+3+C") == ["A", "B:x=1e+3", "C"]  # 1e+3 stays a number
    assert bm.team_specs("A", 3) == ["A", "A", "A"]
    kw = {"n_evaders": 2}
    res = run_benchmark(["PurePursuit"], [f"{mod}.StandStill+StraightFlee"], ["open"],
                        env_kwargs=kw, seeds=1, max_cycles=30)  # fmt: skip
    seen = sys.modules[mod].SEEN
    assert seen and set(seen) == {"evader_0"}  # the first evader only; StraightFlee the second
    one = run_benchmark(["PurePursuit"], ["StraightFlee"], ["open"], env_kwargs=kw, seeds=1, max_cycles=30)  # fmt: skip
    assert repr(one.episodes[0].mean_distance) != repr(res.episodes[0].mean_distance)
    line = refused("evaders", "gives 3 policies for a team of 2", ["PurePursuit"],
                   ["StraightFlee+StraightFlee+StraightFlee"], ["open"], env_kwargs=kw)  # fmt: skip
    assert "n_evaders=2" in line
    refused("evaders", "are the same", ["PurePursuit"], ["StraightFlee", "StraightFlee+StraightFlee"],
            ["open"], env_kwargs=kw)  # fmt: skip
    refused("pursuers", "empty policy spec", ["PurePursuit+"], ["StraightFlee"], ["open"])
    refused("pursuers", "'PurePursuit' and 'agents.baselines.PurePursuit' are the same",
            ["PurePursuit", "agents.baselines.PurePursuit"], ["StraightFlee"], ["open"])  # fmt: skip


# --- what a run records -----------------------------------------------------------------------


def test_metadata_records_the_commit_or_why_not(tmp_path, monkeypatch):
    here = bm.git_commit()
    assert len(here["commit"]) == 40 and isinstance(here["dirty"], bool)
    monkeypatch.setattr(agents, "__file__", str(tmp_path / "agents" / "__init__.py"))
    assert bm.git_commit() == {"commit": None, "reason": f"not a git checkout (the package is at {tmp_path})"}  # fmt: skip
    monkeypatch.setenv("PATH", str(tmp_path))  # no git there
    assert bm.git_commit() == {"commit": None, "reason": "git is not installed"}
    v = bm.versions()
    assert {"pursuit_env", "python", "numpy", "scipy", "gymnasium", "pettingzoo", "numba", "torch",
            "stable-baselines3"} <= set(v)  # fmt: skip


def test_resume_refuses_other_env_settings(tmp_path):
    args = (["PurePursuit"], ["StraightFlee"], ["open"])
    run_benchmark(*args, env_kwargs={"dt": 0.05}, out_dir=tmp_path, plot=False, **TINY)
    line = refused("resume", "env_kwargs=", *args, env_kwargs={"dt": 0.1}, out_dir=tmp_path, resume=True, **TINY)  # fmt: skip
    assert "{'dt': 0.05} there, {'dt': 0.1} here" in line
    again = run_benchmark(*args, env_kwargs={"dt": 0.05}, out_dir=tmp_path, resume=True, plot=False, **TINY)  # fmt: skip
    assert again.played == 0 and again.kept == 2


def test_the_heat_map_is_a_png_and_a_pdf_with_intervals_and_readable_labels(tmp_path):
    pytest.importorskip("matplotlib")
    long = (
        "LearnedPolicy:path=results/some/very/long/folder/name/best_model.zip,deterministic=false"
    )
    label = bm.short_label(long)
    assert label.splitlines() == ["LearnedPolicy", "path=best_model.zip", "deterministic=false"]
    assert (
        bm.short_label("pkg.mod.MyPursuer:gain=2+PurePursuit") == "MyPursuer\ngain=2\n+ PurePursuit"
    )
    same = ["LearnedPolicy:path=a/model.zip", "LearnedPolicy:path=b/model.zip", "PurePursuit"]
    assert bm._distinct_labels(same, 40) == same  # two that would shorten alike stay whole
    rows = [
        {"pursuer": p, "evader": long, "map": "maps/floor.png:cell_size=0.5", "speed_ratio": 1.0,
         "episodes": 20, "capture_rate": 0.45, "capture_rate_lo": 0.25, "capture_rate_hi": 0.66}
        for p in ("WavePursuer", long)
    ]  # fmt: skip
    files = bm.heatmap(rows, tmp_path / "capture_rate.png")
    assert [f.name for f in files] == ["capture_rate.png", "capture_rate.pdf"]
    assert (
        files[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and files[1].read_bytes()[:5] == b"%PDF-"
    )
    import matplotlib.pyplot as plt

    texts = []
    real_savefig = plt.Figure.savefig

    def spy(fig, *a, **k):
        texts.extend(t.get_text() for ax in fig.axes for t in ax.texts)
        texts.extend(ax.get_title() for ax in fig.axes)
        texts.extend(ax.get_xlabel() for ax in fig.axes)
        texts.append(fig._suptitle.get_text())
        return real_savefig(fig, *a, **k)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plt.Figure, "savefig", spy)
        bm.heatmap(rows, tmp_path / "again.png", formats=("svg",))
    assert "0.45\n[0.25, 0.66]" in texts and "evader" in texts
    assert any("n = 20 episodes per cell" in " ".join(t.split()) for t in texts)  # wrapped
    assert any(t.startswith("floor.png, cell_size=0.5") for t in texts)
    assert (tmp_path / "again.svg").exists()


# --- the command's errors: one line, exit status 2 -------------------------------------------


@pytest.mark.parametrize(
    ("extra", "expected"),
    [
        (["--maps", "mazee"], "argument --maps: unknown map 'mazee'; allowed: ['cluttered',"),
        (["--pursuers", "WavePursuer:dampin=2"], "argument --pursuers: WavePursuer:dampin=2: WavePursuer has no parameter 'dampin' (did you mean 'damping'?); allowed: wave_speed, damping,"),
        (["--pursuers", "Wavepursuer"], "argument --pursuers: Wavepursuer: unknown policy 'Wavepursuer'; allowed: ["),
        (["--evaders", "mylab.evaders.Sneaky:gain=2"], "argument --evaders: mylab.evaders.Sneaky:gain=2: policy 'mylab.evaders.Sneaky': cannot import module 'mylab.evaders' (ModuleNotFoundError: No module named 'mylab')"),
        (["--env-kwargs", "{n_pursuers: 2}"], "argument --env-kwargs: not valid JSON (Expecting property name"),
        (["--env-kwargs", "[1, 2]"], "argument --env-kwargs: must be a JSON object"),
        (["--env-kwargs", '{"n_pursuer": 2}'], "argument --env-kwargs: unknown env configuration key 'n_pursuer' (did you mean 'n_pursuers'?); allowed: n_pursuers, n_evaders,"),
        (["--env-kwargs", '{"dt": 0}'], "argument --env-kwargs: dt must be finite and > 0, got 0"),
        (["--env-kwargs", '{"max_cycles": 9}'], "argument --env-kwargs: 'max_cycles' is set by max_cycles (--max-cycles), not here"),
        (["--env-kwargs", '{"evader_speed": 2}', "--speed-ratios", "1"], "argument --speed-ratios: conflicts with evader_speed in env_kwargs"),
        (["--env-kwargs", '{"observe_field": true}', "--observe-field"], "argument --env-kwargs: 'observe_field' is also given by --observe-field; give it once"),
        (["--env-kwargs", '{"n_pursuers": 2}', "--pursuers", "PurePursuit+PurePursuit+PurePursuit"], "argument --pursuers: 'PurePursuit+PurePursuit+PurePursuit' gives 3 policies for a team of 2"),
        (["--maps", "nofile.txt"], "argument --maps: map 'nofile.txt' at speed ratio 1: cannot read map file 'nofile.txt': No such file or directory"),
    ],
    ids=lambda v: " ".join(v) if isinstance(v, list) else None,
)  # fmt: skip
def test_the_command_refuses_in_one_line(tmp_path, capsys, extra, expected):
    argv = ["benchmark", "--pursuers", "PurePursuit", "--evaders", "StraightFlee", "--maps",
            "open", "--seeds", "1", "--max-cycles", "5", "--processes", "1",
            "--out-dir", str(tmp_path / "out"), *extra]  # fmt: skip
    with pytest.raises(SystemExit) as info:
        pursuit_env_main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err  # one line, no usage block
    assert err.startswith(f"pursuit-env benchmark: error: {expected}"), err
    assert not (tmp_path / "out").exists()


def test_every_option_has_help_and_its_default(capsys):
    with pytest.raises(SystemExit):
        pursuit_env_main(["benchmark", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    for option, default in [
        ("--pursuers", "(default: ['WavePursuer', 'HarmonicPursuer'])"),
        ("--evaders", "(default: ['HarmonicEvader', 'RandomEvader'])"),
        ("--maps", "(default: ['cluttered'])"),
        ("--seeds", "(default: 10)"),
        ("--max-cycles", "(default: 500)"),
        ("--out-dir", "(default: results/benchmark)"),
        ("--speed-ratios", "(default: 1;"),
        ("--env-kwargs", "(default: none, the env's defaults)"),
        ("--processes", "(default: 2)"),
    ]:
        assert option in out and default in out, option


def test_ray_tasks_play_the_jobs_of_the_process_pool(monkeypatch, tmp_path):
    """run_ray on plain data (a stand-in for Ray: tasks run at once, here) gives run_local's
    results, env settings and per-agent specs included."""
    import agents.rllib

    class Ref:
        def __init__(self, value):
            self.value = value

    class FakeRay:
        def remote(self, num_cpus):
            return lambda fn: type("Task", (), {"remote": staticmethod(lambda *a: Ref(fn(*a)))})

        def wait(self, pending, num_returns, timeout):
            return pending[:num_returns], pending[num_returns:]

        def get(self, ref):
            return ref.value

        def cluster_resources(self):
            return {"CPU": 3}

    monkeypatch.setattr(agents.rllib, "init_ray", lambda *a, **k: (FakeRay(), False))
    kw = {"n_pursuers": 2, "dt": 0.05}
    jobs = [
        bm.Job("PurePursuit+WavePursuer", "StraightFlee", "open", 0.8, s, 20, True, env_kwargs=kw)
        for s in range(2)
    ]
    got, cpus = bm.run_ray(jobs, 3, root=str(tmp_path))
    local = []
    assert bm.run_local(jobs, 1, str(tmp_path), local.append) == []
    assert cpus == 3 and repr(got) == repr(local)


@pytest.mark.parametrize(
    "spec, want",
    [
        ("WavePursuer+PurePursuit", ["WavePursuer", "PurePursuit"]),
        ("LinearTarget:speed=1e+3+PurePursuit", ["LinearTarget:speed=1e+3", "PurePursuit"]),
        ("LinearTarget:heading=+inf", ["LinearTarget:heading=+inf"]),
        ("LearnedPolicy:path=runs/ppo+bc/model.zip", ["LearnedPolicy:path=runs/ppo+bc/model.zip"]),
        ("pkg.mod.Cls:g=2+PurePursuit:a=1", ["pkg.mod.Cls:g=2", "PurePursuit:a=1"]),
    ],
)
def test_a_plus_separates_specs_only_before_a_whole_policy_name(spec, want):
    assert bm.team_specs(spec) == want


#: A module of one's own whose pursuer ``Bad`` raises a KeyError at reset.
RAISING_POLICY = """from agents import ScriptedPolicy
class Bad(ScriptedPolicy):
    team = "pursuer"
    def _reset(self, view):
        raise KeyError("boom")
    def _decide(self, view):
        return view.positions[0] * 0
"""


def test_check_policy_names_the_spec_whatever_the_policy_raises(tmp_path, monkeypatch):
    (tmp_path / "raising_policy.py").write_text(RAISING_POLICY)
    monkeypatch.syspath_prepend(str(tmp_path))
    from pursuit_env import pursuit_evasion_v0

    env = pursuit_evasion_v0.parallel_env(map="open")
    with pytest.raises(ValueError, match=r"^raising_policy.Bad on map open: KeyError: 'boom'$"):
        bm.check_policy("raising_policy.Bad", "pursuer_0", {"open": env})
    with pytest.raises(ValueError, match=r"^WavePursuer plays the pursuer team, not the evaders$"):
        bm.check_policy("WavePursuer", "evader_0", {"open": env})
    assert type(bm.check_policy("PurePursuit", "pursuer_0", {"": env})).__name__ == "PurePursuit"
