"""agents.training: the parts of an SB3 training run, each on its own."""

from __future__ import annotations

import signal
import threading

import gymnasium
import pytest

pytest.importorskip("stable_baselines3")

from agents.model_config import read_config  # noqa: E402
from agents.training import (  # noqa: E402 - needs stable-baselines3
    RunRecord,
    TimeBudget,
    capture_rule,
    close_quietly,
    deferred_interrupt,
    describe_env,
    make_env,
    make_venv,
    save_model,
)

OPEN = {"map": "open", "max_cycles": 20}


def test_capture_rule_per_team():
    assert capture_rule("evader_0", False) == "episodes in which evader_0 was captured"
    assert capture_rule("pursuer_0", True) == "episodes that ended with every evader captured"
    assert capture_rule("pursuer_0", False) is None  # nothing tells


@pytest.mark.parametrize(("pursuer", "captures"), [(False, 1), (True, 2)])
def test_time_budget_counts_episodes_and_captures(pursuer, captures):
    budget = TimeBudget(None, pursuer=pursuer)
    budget.locals = {
        "dones": [True, True, False],
        "infos": [{"captured": True}, {"TimeLimit.truncated": False}, {"captured": True}],
    }
    assert budget._on_step() is True
    assert (budget.episodes, budget.captures) == (2, captures)
    spent = TimeBudget(0.0)
    spent.locals = {"dones": [], "infos": []}
    assert spent._on_step() is False and spent.stopped


class Model:
    """What save_model and RunRecord ask of an SB3 model."""

    num_timesteps = 128

    def __init__(self, fail: bool = False):
        self.fail = fail

    def save(self, path):
        path.write_bytes(b"zip")
        if self.fail:
            raise OSError("disk full")


def test_save_model_is_whole_or_absent(tmp_path):
    assert save_model(Model(), tmp_path / "m.zip").read_bytes() == b"zip"
    with pytest.raises(OSError, match="disk full"):
        save_model(Model(fail=True), tmp_path / "n.zip")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.zip"]  # no temporary left


def test_deferred_interrupt_holds_ctrl_c_until_the_file_is_written():
    done = []
    with pytest.raises(KeyboardInterrupt):
        with deferred_interrupt():
            signal.raise_signal(signal.SIGINT)
            done.append("written")
    assert done == ["written"]
    with deferred_interrupt(reraise=False):
        signal.raise_signal(signal.SIGINT)  # dropped
    out = []
    thread = threading.Thread(target=lambda: out.append(deferred_interrupt().__enter__()))
    thread.start()
    thread.join()  # off the main thread it does nothing (and does not fail)
    assert out == [None]


def test_run_record_writes_the_model_json(tmp_path):
    stats = TimeBudget(None)
    stats.episodes, stats.captures = 4, 1
    record = RunRecord({"algo": "ppo", "learner": "evader_0"}, stats, "captures of evader_0")
    record.write(tmp_path / "m.zip", Model(), "final", stopped_by="total_timesteps")
    cfg = read_config(tmp_path / "m.zip")
    assert cfg["saved"] == {"as": "final", "timesteps": 128}
    tr = cfg["training"]
    assert (tr["timesteps"], tr["episodes"], tr["captures"], tr["stopped_by"]) == (
        128, 4, 1, "total_timesteps"
    )  # fmt: skip
    RunRecord({}, stats, None).write(tmp_path / "p.zip", Model(), "checkpoint")
    tr = read_config(tmp_path / "p.zip")["training"]
    assert tr["captures"] is None and "terminate_on_capture=False" in tr["captures_reason"]


def test_describe_env_and_the_vec_envs():
    env = gymnasium.make("PursuitEnv/Evade-v0", **OPEN).unwrapped
    env.reset(seed=0)
    about = describe_env(env)
    assert about["learner"] == "evader_0" and about["observation_shape"] == [24]
    assert about["env_config"]["map"] == "open" and "WavePursuer" in about["opponents"]["pursuer_0"]
    for batched in (False, True):
        venv = make_venv("PursuitEnv/Evade-v0", OPEN, 2 if batched else 1, 0, batched)
        try:
            assert venv.num_envs == (2 if batched else 1)
            assert venv.reset().shape == ((2 if batched else 1), 24)
        finally:
            venv.close()


def _sigint_handler_after_thunk(conn) -> None:
    make_env("PursuitEnv/Evade-v0", OPEN)()
    conn.send(signal.getsignal(signal.SIGINT) is signal.SIG_IGN)


def test_env_workers_ignore_ctrl_c_and_the_parent_keeps_it():
    """Ctrl-C reaches the whole process group; only the parent may handle it (issue 15)."""
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=_sigint_handler_after_thunk, args=(child,))
    proc.start()
    try:
        assert parent.recv() is True  # the worker ignores SIGINT
    finally:
        proc.join(timeout=60)
    before = signal.getsignal(signal.SIGINT)
    make_env("PursuitEnv/Evade-v0", OPEN)()  # in this process (a DummyVecEnv): untouched
    assert signal.getsignal(signal.SIGINT) is before


def test_after_an_interrupt_the_workers_are_stopped_even_with_half_a_message_in_a_pipe():
    """Ctrl-C while a step's results are being read can leave half a message in a pipe;
    SB3's close reads every pending result first and would wait for ever (a CI run hung
    there). ``graceful=False`` stops the workers without reading, through every wrapper."""
    import os

    from agents.training import wrap_venv

    venv = wrap_venv(make_venv("PursuitEnv/Evade-v0", OPEN, 2, seed=0), normalize=True)
    venv.reset()
    inner = venv.venv.venv
    inner.step_async([[0.0, 0.0], [0.0, 0.0]])
    os.read(inner.remotes[0].fileno(), 2)  # half of the first result's length header
    closer = threading.Thread(target=close_quietly, args=(venv,), kwargs={"graceful": False})
    closer.start()
    closer.join(timeout=60)
    assert not closer.is_alive(), "close_quietly(graceful=False) waited on the pipe"
    assert inner.closed and not any(p.is_alive() for p in inner.processes)


# --- normalisation, memory, the algorithms, the curves (issue 18) ------------------------------


def test_wrap_venv_normalises_then_stacks_and_save_model_writes_the_statistics(tmp_path):
    from stable_baselines3.common.vec_env import VecFrameStack, VecNormalize

    from agents.model_config import normalization_path
    from agents.training import make_model, wrap_venv

    venv = wrap_venv(make_venv("PursuitEnv/Evade-v0", OPEN, 1, 0), normalize=True, frame_stack=2)
    assert isinstance(venv, VecFrameStack) and isinstance(venv.venv, VecNormalize)
    assert venv.venv.training and venv.venv.norm_reward and venv.reset().shape == (1, 48)
    ev = wrap_venv(make_venv("PursuitEnv/Evade-v0", OPEN, 1, 0), normalize=True, training=False)
    assert not ev.training and not ev.norm_reward
    model = make_model("ppo", venv, net_arch=[8], hyper={"n_steps": 16, "batch_size": 16})
    assert model.n_steps == 16 and model.get_vec_normalize_env() is venv.venv
    save_model(model, tmp_path / "model.zip")
    save_model(model, tmp_path / "ppo_16_steps.zip")
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["model.zip", "ppo_16_steps.zip", "ppo_16_steps_vecnormalize.pkl", "vecnormalize.pkl"]  # fmt: skip
    assert normalization_path(tmp_path / "eval" / "best_model.zip").name == "best_model_vecnormalize.pkl"  # fmt: skip
    stats = TimeBudget(None)
    RunRecord({"algo": "ppo"}, stats, None).write(tmp_path / "model.zip", model, "final")
    assert read_config(tmp_path / "model.zip")["vecnormalize"] == "vecnormalize.pkl"
    venv.close()
    ev.close()


def test_make_model_takes_each_algorithms_hyperparameters():
    from agents.training import make_model

    venv = make_venv("PursuitEnv/Evade-v0", OPEN, 1, 0)
    hyper = {"learning_rate": 1e-3, "batch_size": 32, "n_steps": 32, "buffer_size": 500}
    sac = make_model("sac", venv, net_arch=[8], hyper=hyper)
    assert sac.buffer_size == 500 and sac.batch_size == 32
    pytest.importorskip("sb3_contrib")
    rec = make_model("recurrent_ppo", venv, net_arch=[8], hyper=hyper, lstm_hidden_size=12)
    assert type(rec).__name__ == "RecurrentPPO" and rec.policy.lstm_actor.hidden_size == 12
    with pytest.raises(ValueError, match="algo must be one of"):
        make_model("dqn", venv, net_arch=[8], hyper={})
    venv.close()


def test_json_kwargs_and_check_run_dir_name_the_flag(tmp_path):
    from agents.training import check_run_dir, json_kwargs

    kw = json_kwargs('{"map": "open"}', "pursuer_0", '{"evader_0": "RandomEvader"}', '{"a": 1}')
    assert kw == {
        "map": "open",
        "learner": "pursuer_0",
        "opponents": {"evader_0": "RandomEvader"},
        "opponent_kwargs": {"a": 1},
    }
    assert json_kwargs("{}", None, "RandomEvader", "{}") == {"opponents": "RandomEvader"}
    with pytest.raises(ValueError, match="--env-kwargs is not valid JSON"):
        json_kwargs("{map", None, None, "{}")
    with pytest.raises(ValueError, match="--opponent-kwargs must be a JSON object"):
        json_kwargs("{}", None, None, "[1]")
    (tmp_path / "f").write_text("")
    check_run_dir(tmp_path / "new" / "run")  # can be made; nothing is made
    assert not (tmp_path / "new").exists()
    with pytest.raises(ValueError, match="is a file, not a folder"):
        check_run_dir(tmp_path / "f" / "run")


def test_curve_rows_intervals_csv_and_the_figure_of_several_runs(tmp_path):
    pytest.importorskip("matplotlib")
    from agents.curves import COLUMNS, Curve, curve_row, plot_curves, read_curve

    row = curve_row(1000, [True, False, False, True], [3.0, 5.0, 5.0, 1.0])
    assert row["capture_rate"] == 0.5 and row["mean_survival_s"] == 3.5
    assert 0.1 < row["capture_ci_low"] < 0.5 < row["capture_ci_high"] < 0.9  # Wilson
    assert 1.0 <= row["survival_ci_low"] < 3.5 < row["survival_ci_high"] <= 5.0
    with pytest.raises(ValueError, match="capture flags"):
        curve_row(0, [True], [])
    for name, caught in (("a", [True, True]), ("b", [False, False])):
        curve = Curve(tmp_path / name / "curve.csv", dt=0.1)
        for steps in (100, 200):
            curve.add(steps, [(c, 40) for c in caught])
        paths = curve.plot(title=name)
        assert [p.name for p in paths] == ["curve.png", "curve.pdf"]
    rows = read_curve(tmp_path / "a")
    assert list(rows[0]) == COLUMNS and [r["timesteps"] for r in rows] == [100, 200]
    assert rows[0]["mean_survival_s"] == pytest.approx(4.0) and rows[0]["captures"] == 2
    out = plot_curves([tmp_path / "a", tmp_path / "b" / "curve.csv"], tmp_path / "both.png")
    assert [p.name for p in out] == ["both.png", "both.pdf"]
    assert out[0].read_bytes()[:4] == b"\x89PNG" and out[1].read_bytes()[:4] == b"%PDF"
    assert Curve(tmp_path / "c.csv", 0.1).plot() == []  # no evaluation, no figure


def test_subprocess_envs_never_fork():
    """Workers of a parent running torch threads must not be forks (issue 18 item 8)."""
    venv = make_venv("PursuitEnv/Evade-v0", OPEN, 2, 0)
    try:
        kinds = {type(p).__name__ for p in venv.venv.processes}
        assert kinds <= {"ForkServerProcess", "SpawnProcess"}, kinds
    finally:
        venv.close()
