"""The soak run (scripts/soak.py): a fast smoke of its report, its failure detection, and
a long run marked ``slow`` (excluded from the default run and CI: ``pytest -m slow``)."""

from __future__ import annotations

import importlib.util
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def load_soak():
    name = "soak"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / "soak.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # dataclasses look their module up by name
    spec.loader.exec_module(mod)
    return mod


soak = load_soak()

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
    assert soak.main([*SMOKE, "--quiet"]) == 0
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
        soak.main(["--steps", "400", "--modes", "random", "--field-steps", "0", "--windows", "4"])
        == 0
    )
    captured = capsys.readouterr()
    lines = [ln for ln in captured.err.splitlines() if ln.startswith("[soak random]")]
    assert len(lines) == 4 and "400/400 steps" in lines[-1]
    assert "[soak" not in captured.out


def test_memory_growth_beyond_the_bound_fails(monkeypatch, capsys):
    """A leak (RSS rising 20 MB per window) is reported and makes the exit status 1."""
    rss = iter(np.arange(100.0, 10_000.0, 20.0))
    monkeypatch.setattr(soak, "rss_mb", lambda: float(next(rss)))
    args = ["--steps", "400", "--modes", "random", "--field-steps", "0", "--windows", "5"]
    assert soak.main([*args, "--quiet"]) == 1
    out = capsys.readouterr().out
    assert "**Result: FAIL**" in out
    assert re.search(r"random: RSS grew 60\.0 MB after warm-up \(bound 50\.0 MB\)", out)


def test_nan_in_the_field_fails(monkeypatch, capsys):
    """A field that turns NaN is counted, named and makes the exit status 1."""

    class Poisoned(soak.WaveField):
        @property
        def u(self):
            u = super().u.copy()
            if self.time > 1.0:
                u[5, 5] = np.nan
            return u

    monkeypatch.setattr(soak, "WaveField", Poisoned)
    assert soak.main(["--steps", "0", "--field-steps", "40", "--windows", "4", "--quiet"]) == 1
    out = capsys.readouterr().out
    assert "**Result: FAIL**" in out
    assert "field: 30 step(s) with NaN/inf (step 11: NaN/inf in the wave field)" in out


def test_growth_after_warmup_uses_the_end_of_the_warmup_as_baseline():
    r = soak.PhaseResult("x", 100, warmup_windows=2)
    for i, rss in enumerate([150.0, 180.0, 181.0, 179.0, 185.0]):
        r.windows.append(soak.Window(i, 20 * (i + 1), 1000.0, rss, 0.0))
    assert r.growth_after_warmup_mb == pytest.approx(5.0)
    assert r.throughput_ratio == pytest.approx(1.0)
    r.warmup_windows = 0
    assert r.growth_after_warmup_mb == pytest.approx(35.0)
    assert math.isnan(soak.PhaseResult("y", 0).throughput_ratio)


def test_bad_arguments_are_refused():
    with pytest.raises(SystemExit):
        soak.main(["--windows", "0"])
    with pytest.raises(SystemExit):
        soak.main(["--modes", "lazy"])
    with pytest.raises(ValueError, match="mode"):
        soak.env_soak("lazy", 10, window=5)


@pytest.mark.slow
def test_long_soak_stays_bounded(capsys):
    """2 x 10^5 env steps (half scripted, half random) and 10^5 wave-field steps on the
    cluttered map: no NaN/inf, nobody leaves free space, RSS grows less than 50 MB after
    warm-up, the wave field stays within |U| <= 10. Prints the Markdown summary."""
    code = soak.main(["--steps", "200000", "--field-steps", "100000", "--quiet"])
    out = capsys.readouterr().out
    with capsys.disabled():
        print("\n" + out)
    assert code == 0, out
    rows = table_rows(out)
    for name in ("scripted", "random", "field"):
        assert rows[name][7] == "0" and rows[name][8] == "0"
        assert float(rows[name][6].split()[0]) <= 50.0
    assert float(rows["field"][9].split()[0]) <= 10.0
