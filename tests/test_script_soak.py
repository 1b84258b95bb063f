"""The soak run (scripts/soak.py) end to end: a fast smoke of its report, its failure
detection, and a long run marked ``slow`` (excluded from the default run and CI:
``pytest -m slow``). The phases on their own: tests/agents/test_soak.py."""

from __future__ import annotations

import re

import numpy as np
import pytest
from test_scripts import run_script

import agents.soak


def soak(argv: list[str]) -> int:
    """``python scripts/soak.py *argv`` (in this process); its exit status."""
    return run_script("soak", argv)


SMOKE = ["--steps", "3000", "--field-steps", "400", "--windows", "4", "--warmup-windows", "1"]


def table_rows(out: str) -> dict[str, list[str]]:
    """Rows of the summary table by phase name."""
    rows = {}
    for line in out.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells and cells[0] in ("scripted", "random", "field"):
            rows.setdefault(cells[0], cells)
    return rows


def test_main_smoke_reports_throughput_memory_and_field_bounds(capsys):
    assert soak([*SMOKE, "--quiet"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("## Soak: 3,000 env steps on `cluttered` + 400 wave-field steps")
    rows = table_rows(out)
    assert set(rows) == {"scripted", "random", "field"}
    for name, cells in rows.items():
        steps, episodes = (int(c.replace(",", "")) for c in (cells[1], cells[3]))
        assert steps == (1500 if name != "field" else 400)
        assert (episodes >= 1) == (name != "field")
        first, last = (float(x.replace(",", "")) for x in cells[5].split("/"))
        assert first > 0 and last > 0  # steps/s per window
        assert re.fullmatch(r"[+-]\d+\.\d MB", cells[6])  # RSS growth after warm-up
        assert cells[7] == "0" and cells[8] == "0"  # no NaN/inf, nobody left free space
    max_u = float(rows["field"][9].split()[0])  # "1.0000 (min U -0.002)"
    assert 0.5 < max_u <= 10.0
    assert re.search(r"Peak RSS \(getrusage\): \d+\.\d MB", out)
    assert "factorised operator(s)" in out
    for phase in ("scripted", "random", "field"):  # a per-window table for each phase
        assert f"### {phase}: per window" in out
    last_windows = [ln for ln in out.splitlines() if ln.startswith("| 3 | ")]
    assert len(last_windows) == 3  # four windows (0..3) in each phase's table
    assert "**Result: PASS**" in out and "<= 50.0 MB" in out


def test_progress_goes_to_stderr_one_line_per_window(capsys):
    assert (
        soak(["--steps", "400", "--modes", "random", "--field-steps", "0", "--windows", "4"]) == 0
    )
    captured = capsys.readouterr()
    lines = [ln for ln in captured.err.splitlines() if ln.startswith("[soak random]")]
    assert len(lines) == 4 and "400/400 steps" in lines[-1]
    assert "[soak" not in captured.out


def test_memory_growth_beyond_the_bound_fails(monkeypatch, capsys):
    """A leak (RSS rising 20 MB per window) is reported and makes the exit status 1."""
    rss = iter(np.arange(100.0, 10_000.0, 20.0))
    monkeypatch.setattr(agents.soak, "rss_mb", lambda: float(next(rss)))
    args = ["--steps", "400", "--modes", "random", "--field-steps", "0", "--windows", "5"]
    assert soak([*args, "--quiet"]) == 1
    out = capsys.readouterr().out
    assert "**Result: FAIL**" in out
    assert re.search(r"random: RSS grew 60\.0 MB after warm-up \(bound 50\.0 MB\)", out)


def test_nan_in_the_field_fails(monkeypatch, capsys):
    """A field that turns NaN is counted, named and makes the exit status 1."""

    class Poisoned(agents.soak.WaveField):
        @property
        def u(self):
            u = super().u.copy()
            if self.time > 1.0:
                u[5, 5] = np.nan
            return u

    monkeypatch.setattr(agents.soak, "WaveField", Poisoned)
    assert soak(["--steps", "0", "--field-steps", "40", "--windows", "4", "--quiet"]) == 1
    out = capsys.readouterr().out
    assert "**Result: FAIL**" in out
    assert "field: 30 step(s) with NaN/inf (step 11: NaN/inf in the wave field)" in out


def test_bad_arguments_are_refused(capsys):
    assert soak(["--windows", "0"]) == 2
    assert soak(["--modes", "lazy"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert (
        err[-1]
        == "soak.py: error: argument --modes: invalid choice: 'lazy' (choose from 'scripted', 'random')"
    )


@pytest.mark.slow
def test_long_soak_stays_bounded(capsys):
    """2 x 10^5 env steps (half scripted, half random) and 10^5 wave-field steps on the
    cluttered map: no NaN/inf, nobody leaves free space, RSS grows less than 50 MB after
    warm-up, the wave field stays within |U| <= 10. Prints the Markdown summary."""
    code = soak(["--steps", "200000", "--field-steps", "100000", "--quiet"])
    out = capsys.readouterr().out
    with capsys.disabled():
        print("\n" + out)
    assert code == 0, out
    rows = table_rows(out)
    for name in ("scripted", "random", "field"):
        assert rows[name][7] == "0" and rows[name][8] == "0"
        assert float(rows[name][6].split()[0]) <= 50.0
    assert float(rows["field"][9].split()[0]) <= 10.0
