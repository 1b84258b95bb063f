"""scripts/reproduce_paper.py end to end: --quick writes every file with a verdict per claim,
and a bad argument is one line with exit status 2 (the parts: tests/agents/test_paper.py,
tests/test_analysis.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from test_scripts import run_script

from agents.paper.figures import FIGURES


def strict_json(path: Path):
    """``path`` parsed as standard JSON: ``NaN``, ``Infinity`` and ``-Infinity`` raise."""

    def refuse(name: str):
        raise ValueError(f"{path.name} holds {name}, which is not JSON")

    return json.loads(path.read_text(), parse_constant=refuse)


def test_quick_run_writes_every_file_with_verdicts(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    assert run_script("reproduce_paper", ["--quick", "--out-dir", str(tmp_path)]) == 0
    assert len(FIGURES) == 5
    for name in FIGURES.values():
        assert (tmp_path / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
    res = strict_json(tmp_path / "results.json")  # standard JSON: no NaN, no Infinity
    assert [c["scenario"] for c in res["claims"]] == ["A", "A", "A", "B", "B", "B", "C", "D"]
    assert all(isinstance(c["holds"], bool) and c["measured"] and c["rule"] for c in res["claims"])
    md = (tmp_path / "results.md").read_text()
    assert md.count("**holds**") + md.count("**does not hold**") == 8
    assert len(res["sensitivity"]) == 2
    assert (
        res["meta"]["command"] == f"python scripts/reproduce_paper.py --quick --out-dir {tmp_path}"
    )
    out = capsys.readouterr().out
    assert out.count("hold") == 8 and f"wrote {tmp_path}/results.md" in out


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["--seeds", "0"], "--seeds"),  # a ZeroDivisionError before
        (["--seeds", "-3"], "--seeds"),
        (["--seeds", "two"], "--seeds"),
        (["--max-cycles", "0"], "--max-cycles"),
        (["--processes", "0"], "--processes"),
    ],
)
def test_a_bad_argument_is_one_line_and_status_2(tmp_path, capsys, argv, option):
    out = tmp_path / "out"
    assert run_script("reproduce_paper", [*argv, "--out-dir", str(out)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"reproduce_paper.py: error: argument {option}: must be an integer >= 1")
    assert not out.exists()


def test_an_out_dir_under_a_file_is_one_line_and_status_2(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    assert (
        run_script("reproduce_paper", ["--quick", "--out-dir", str(tmp_path / "file" / "s")]) == 2
    )
    assert "argument --out-dir: cannot create" in capsys.readouterr().err.strip().splitlines()[-1]
