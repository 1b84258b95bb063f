"""scripts/cotrain.py: one tiny generation end to end (both responses trained, the cross-play
table and the exploitability figure written), a rerun that resumes without training again,
and bad arguments refused before anything is made."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pursuit_env.cli import run_script

pytest.importorskip("stable_baselines3")

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "cotrain.py"

TINY = [
    "--generations", "1", "--budget-s", "3", "--n-envs", "4", "--groups", "2",
    "--bc-steps", "200", "--max-cycles", "40", "--eval-episodes", "1",
    "--eval-maps", "cluttered:seed=5000..5001", "--processes", "1",
]  # fmt: skip


def test_one_generation_trains_both_teams_evaluates_and_resumes(tmp_path, capsys):
    out = tmp_path / "ct"
    assert run_script(SCRIPT, [*TINY, "--out-dir", str(out)]) == 0
    state = json.loads((out / "league.json").read_text())
    assert set(state["responses"]) == {"E1", "P1"}
    assert state["responses"]["P1"]["timesteps"] > 0
    assert "E1/model.zip" in json.dumps(state["responses"]["P1"]["opponents"])
    md = (out / "crossplay.md").read_text()
    for label in ("WavePursuer", "HarmonicPursuer", "P1", "HarmonicEvader", "RandomEvader", "E1"):
        assert f" {label} |" in md
    gains = json.loads((out / "gains.json").read_text())
    assert gains[0]["generation"] == 1 and {"evader", "pursuer"} <= set(gains[0])
    assert (out / "exploitability.png").is_file() and (out / "exploitability.pdf").is_file()
    mtime = (out / "E1" / "model.zip").stat().st_mtime_ns
    capsys.readouterr()
    assert run_script(SCRIPT, [*TINY, "--out-dir", str(out)]) == 0
    said = capsys.readouterr().out
    assert "E1: finished earlier, kept" in said and "P1: finished earlier, kept" in said
    assert (out / "E1" / "model.zip").stat().st_mtime_ns == mtime


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--n-envs", "6", "--groups", "4"], "multiple of --groups"),
        (["--generations", "0"], "generations"),
        (["--address", "auto"], "--address goes with --backend ray"),
        (["--eval-episodes", "-1"], "--eval-episodes"),
    ],
)
def test_bad_arguments_are_one_line_and_exit_2(tmp_path, capsys, extra, message):
    out = tmp_path / "ct"
    assert run_script(SCRIPT, ["--out-dir", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not out.exists()
