"""agents.league: the co-training plan, its folder and resume rule, the cross-play table and
the gains of each best response."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import pytest

from agents.league import (
    Cell,
    League,
    Plan,
    cross_play,
    cross_play_markdown,
    gains,
    plot_gains,
)


def episodes(cells: dict[tuple[str, str], tuple[int, int]]) -> list[SimpleNamespace]:
    out = []
    for (p, e), (k, n) in cells.items():
        out += [SimpleNamespace(pursuer=p, evader=e, captured=i < k) for i in range(n)]
    return out


def test_cross_play_counts_each_cell_with_its_wilson_interval():
    rows = episodes(
        {("spec-p1", "HarmonicEvader"): (3, 10), ("WavePursuer", "HarmonicEvader"): (0, 4)}
    )
    table = cross_play(rows, {"spec-p1": "P1"})
    c = table[("P1", "HarmonicEvader")]
    assert (c.k, c.n, c.rate) == (3, 10, 0.3) and c.lo < 0.3 < c.hi
    assert table[("WavePursuer", "HarmonicEvader")].lo == 0.0
    md = cross_play_markdown(table, ["WavePursuer", "P1"], ["HarmonicEvader", "E1"])
    assert "| P1 | 3/10 (0.11-0.60) | - |" in md and md.count("\n") == 3


def test_gains_of_each_response_on_the_generation_it_answers():
    """E1 answers WavePursuer (it drops its captures from 14 to 4 of 100); P1 answers E1
    (20 of 100, against WavePursuer's 4); generation 2 is not evaluated yet."""
    table = {
        ("WavePursuer", "HarmonicEvader"): Cell(14, 100, 0, 1),
        ("WavePursuer", "E1"): Cell(4, 100, 0, 1),
        ("P1", "E1"): Cell(20, 100, 0, 1),
    }
    rows = gains(table, 2)
    assert rows[0]["evader"]["gain"] == pytest.approx(0.10)
    assert rows[0]["pursuer"]["gain"] == pytest.approx(0.16)
    assert rows[0]["evader"]["lo"] > 0 and rows[0]["pursuer"]["lo"] > 0  # both significant
    assert rows[1] == {"generation": 2}


def test_the_exploitability_figure_is_written_as_png_and_pdf(tmp_path):
    pytest.importorskip("matplotlib")
    table = {("WavePursuer", "HarmonicEvader"): Cell(14, 100, 0, 1)}
    table |= {("WavePursuer", "E1"): Cell(4, 100, 0, 1), ("P1", "E1"): Cell(20, 100, 0, 1)}
    files = plot_gains(gains(table, 1), tmp_path / "x.png")
    assert [f.suffix for f in files] == [".png", ".pdf"]
    assert all(f.stat().st_size > 1000 for f in files)


def test_league_resumes_its_plan_and_refuses_another(tmp_path):
    plan = Plan(generations=2, budget_s=5.0)
    league = League(tmp_path / "run", plan)
    assert league.steps() == [("evader", 1), ("pursuer", 1), ("evader", 2), ("pursuer", 2)]
    assert not league.finished("evader", 1)
    argv = league.argv("evader", 1)
    assert argv[argv.index("--opponents") + 1] == '["WavePursuer"]'
    assert "--bc-from" in argv and argv[argv.index("--bc-from") + 1] == "HarmonicEvader"
    p1 = league.argv("pursuer", 1)
    assert "E1/model.zip,batch=true" in p1[p1.index("--opponents") + 1]
    e2 = league.argv("evader", 2)
    assert e2[e2.index("--init-from") + 1].endswith("E1/model.zip")
    assert "P1/model.zip" in e2[e2.index("--opponents") + 1]
    seeds = [
        int(league.argv(t, k)[league.argv(t, k).index("--seed") + 1]) for t, k in league.steps()
    ]
    assert seeds == [10, 11, 12, 13]
    # a finished response: its model.json says it stopped on its budget
    run = tmp_path / "run" / "E1"
    run.mkdir()
    (run / "model.zip").write_bytes(b"")
    cfg = {"training": {"stopped_by": "interrupt", "timesteps": 7}, "opponents": {"p": "W"}}
    (run / "model.json").write_text(json.dumps(cfg))
    league.start("evader", 1)
    assert not league.finished("evader", 1)  # interrupted: trained again
    cfg["training"]["stopped_by"] = "time_budget"
    (run / "model.json").write_text(json.dumps(cfg))
    league.record("evader", 1, 3.0)
    again = League(tmp_path / "run", plan)
    assert again.finished("evader", 1) and again.responses["E1"]["timesteps"] == 7
    assert [label for label, _ in again.members("evader")] == [
        "HarmonicEvader",
        "RandomEvader",
        "E1",
    ]
    with pytest.raises(ValueError, match=r"another plan \(budget_s differ\)"):
        League(tmp_path / "run", Plan(generations=2, budget_s=6.0))
    longer = League(tmp_path / "run", Plan(generations=3, budget_s=5.0))  # extended
    assert longer.finished("evader", 1) and longer.steps()[-1] == ("pursuer", 3)
    fp = League(tmp_path / "fp", Plan(generations=2, budget_s=5.0, opponents="all"))
    e2 = fp.argv("evader", 2)
    mixture = json.loads(e2[e2.index("--opponents") + 1])
    assert mixture[0].startswith("LearnedPolicy:") and mixture[1] == "WavePursuer"


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(generations=0), "generations"),
        (dict(budget_s=math.inf), "budget_s"),
        (dict(opponents="some"), "opponents"),
        (dict(bc_steps=1), "bc_steps"),
        (dict(max_cycles=0), "max_cycles"),
    ],
)
def test_a_bad_plan_is_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Plan(**kwargs)
