"""scripts/reproduce_paper.py end to end: --quick writes every file, one primary entry per
claim, the controls and the seeds, and says it gives no verdicts; a bad argument is one line
with exit status 2 (the parts: tests/agents/test_paper.py,
tests/test_analysis.py)."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pytest
from test_scripts import run_script

from agents.paper.figures import FIGURES


def strict_json(path: Path):
    """``path`` parsed as standard JSON: ``NaN``, ``Infinity`` and ``-Infinity`` raise."""

    def refuse(name: str):
        raise ValueError(f"{path.name} holds {name}, which is not JSON")

    return json.loads(path.read_text(), parse_constant=refuse)


def test_quick_run_writes_every_file_and_says_it_gives_no_verdicts(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    argv = ["--quick", "--out-dir", str(tmp_path), "--processes", "1"]
    assert run_script("reproduce_paper", argv) == 0
    assert len(FIGURES) == 6
    for name in FIGURES.values():
        assert (tmp_path / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
        assert (tmp_path / f"{name}.pdf").read_bytes()[:5] == b"%PDF-"
    res = strict_json(tmp_path / "results.json")  # standard JSON: no NaN, no Infinity
    claims = res["claims"]
    assert all(
        isinstance(c["holds"], bool)
        and c["measured"]
        and c["rule"]
        and c["scenario"]
        and c["figure"]
        for c in claims
    )
    # Exactly one primary entry per claim of the paper; the crossed variants are the rest.
    primaries = Counter((c["scenario"], c["figure"]) for c in claims if c["primary"])
    every = {(c["scenario"], c["figure"]) for c in claims}
    assert set(primaries) == every and set(primaries.values()) == {1}
    assert sorted(every) == [
        ("A", "11"), ("A", "11-13"), ("A", "12-13"), ("B", "14, 16"), ("B", "15"), ("B", "17"),
        ("C", "18"), ("D", "20"),
    ]  # fmt: skip
    assert all(c["variant"] for c in claims if not c["primary"])
    assert {c["variant"]["walls"] for c in claims if c["scenario"] == "B"} == {
        "reflecting",
        "absorbing",
    }
    assert {c["variant"].get("wave") for c in claims if c["figure"] == "17"} == {"tuned", "light"}
    # C and D carry the harmonic control beside the wave pursuer's numbers.
    for c in claims:
        if c["scenario"] in ("C", "D"):
            assert c["control"]["pursuer"] == "HarmonicPursuer" and len(c["control"]) > 2
        else:
            assert "control" not in c
    assert {(k["scenario"], k["figure"]) for k in res["contrasts"]} >= {("B", "17"), ("D", "20")}
    meta = res["meta"]
    assert meta["seeds"] == [0, 1] and all(isinstance(s, int) for s in meta["tuning_seeds"])
    assert not set(meta["seeds"]) & set(meta["tuning_seeds"])
    assert meta["verdicts"] is False and meta["quick"] is True
    md = (tmp_path / "results.md").read_text()
    assert "Smoke run (2 seeds, 300 steps): no verdicts" in md and "**holds**" not in md
    assert md.count("smoke run, no verdict)") == len(claims)
    assert len(res["sensitivity"]) == 2
    assert res["meta"]["command"] == f"python scripts/reproduce_paper.py {' '.join(argv)}"
    out = capsys.readouterr().out
    assert "no verdict is given" in out and f"wrote {tmp_path}/results.md" in out
    assert out.count("[primary]") == len(primaries)


def test_verdict_seeds_that_meet_the_tuning_seeds_are_refused(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["--seed-start", "995", "--out-dir", str(out)]
    assert run_script("reproduce_paper", argv) == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert "--seed-start" in last and "meet the tuning seeds 1000..1007" in last
    assert not out.exists()


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["--seeds", "0"], "--seeds"),  # a ZeroDivisionError before
        (["--seeds", "-3"], "--seeds"),
        (["--seeds", "two"], "--seeds"),
        (["--max-cycles", "0"], "--max-cycles"),
        (["--processes", "0"], "--processes"),
        (["--seed-start", "-1"], "--seed-start"),
    ],
)
def test_a_bad_argument_is_one_line_and_status_2(tmp_path, capsys, argv, option):
    out = tmp_path / "out"
    assert run_script("reproduce_paper", [*argv, "--out-dir", str(out)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    low = 0 if option == "--seed-start" else 1
    assert last.startswith(
        f"reproduce_paper.py: error: argument {option}: must be an integer >= {low}"
    )
    assert not out.exists()


def test_an_out_dir_under_a_file_is_one_line_and_status_2(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    assert (
        run_script("reproduce_paper", ["--quick", "--out-dir", str(tmp_path / "file" / "s")]) == 2
    )
    assert "argument --out-dir: cannot create" in capsys.readouterr().err.strip().splitlines()[-1]
