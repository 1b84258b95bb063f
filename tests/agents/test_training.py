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
