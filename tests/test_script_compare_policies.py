"""scripts/compare_policies.py on a small benchmark run."""

from __future__ import annotations

from test_scripts import run_script


def test_compares_two_evaders_of_a_benchmark_run_and_refuses_what_it_cannot(tmp_path, capsys):
    out = tmp_path / "b"
    argv = [
        "--pursuers", "PurePursuit", "--evaders", "StationaryTarget", "StraightFlee",
        "--maps", "open", "--seeds", "4", "--max-cycles", "30", "--processes", "1",
        "--out-dir", str(out), "--no-plot",
    ]  # fmt: skip
    assert run_script("benchmark", argv) == 0
    capsys.readouterr()
    episodes = str(out / "episodes.csv")
    table = tmp_path / "t.md"
    assert run_script("compare_policies", ["--episodes", episodes, "--candidate", "StraightFlee", "--reference", "StationaryTarget", "--out", str(table)]) == 0  # fmt: skip
    printed = capsys.readouterr().out
    assert (
        "| PurePursuit | open | 1 | 4 |" in printed and table.read_text().strip() == printed.strip()
    )
    assert run_script("compare_policies", ["--episodes", episodes, "--candidate", "Nope", "--reference", "StationaryTarget"]) == 2  # fmt: skip
    assert "no cell where both" in capsys.readouterr().err
    assert run_script("compare_policies", ["--candidate", "A", "--reference", "B"]) == 2
