"""agents.benchmark: an episode's result, the tables, episodes.csv and the runners."""

from __future__ import annotations

import math
import os

import pytest

from agents.benchmark import (
    COLUMNS,
    Job,
    Result,
    markdown,
    play,
    read_episodes,
    run_local,
    spec_identity,
    summarise,
    write_episodes,
)

JOB = Job("PurePursuit", "RandomEvader", "open", 1.0, 0, 20, True)


def result(pursuer: str, seed: int, capture_time: float) -> Result:
    captured = not math.isnan(capture_time)
    survival = capture_time if captured else 50.0
    return Result(pursuer, "RandomEvader", "open", 1.0, seed, captured, capture_time,
                  survival, 5.0 + seed, 1.0 + seed)  # fmt: skip


def test_play_gives_one_row_of_episodes_csv():
    r = play(JOB)
    assert list(vars(r)) == COLUMNS
    assert (r.pursuer, r.evader, r.map, r.speed_ratio, r.seed) == (
        "PurePursuit",
        "RandomEvader",
        "open",
        1.0,
        0,
    )
    assert r.captured == (not math.isnan(r.capture_time))
    assert 0 < r.survival_time <= 2.0 and r.min_distance <= r.mean_distance
    assert repr(play(JOB)) == repr(r)  # seeded (repr: the capture time may be NaN)


def test_summary_per_cell_and_its_table():
    rows = summarise([result("A", 0, 3.0), result("A", 1, math.nan), result("B", 0, 2.0)])
    assert [(r["pursuer"], r["episodes"], r["capture_rate"]) for r in rows] == [
        ("A", 2, 0.5),
        ("B", 1, 1.0),
    ]
    a = rows[0]
    assert a["median_capture_time"] == 3.0 and a["mean_survival_time"] == (3.0 + 50.0) / 2
    assert a["min_distance"] == 1.0 and a["capture_rate_lo"] < 0.5 < a["capture_rate_hi"]
    table = markdown(rows).splitlines()
    assert len(table) == 4 and table[2].startswith("| A | RandomEvader | open | 1 | 1/2 (")
    assert markdown(summarise([result("C", 0, math.nan)])).splitlines()[2].split(" | ")[5] == "-"


def test_episodes_csv_reads_back_exactly_and_a_cut_row_is_dropped(tmp_path, capsys):
    results = [result("A", 0, 1 / 3), result("A", 1, math.nan)]
    path = tmp_path / "episodes.csv"
    write_episodes(path, results)
    assert repr(read_episodes(path)) == repr(results)  # floats exact, NaN kept
    path.write_bytes(path.read_bytes() + b"A,RandomEvader,op")  # a row cut short by a kill
    assert repr(read_episodes(path)) == repr(results)
    assert "cut an incomplete last row" in capsys.readouterr().err
    path.write_text(path.read_text().replace(",1,", ",x,", 1))  # the seed of line 3
    with pytest.raises(ValueError, match="line 3: column seed"):
        read_episodes(path)


def test_distinct_values_are_not_duplicates():
    ident = spec_identity
    assert ident("LinearTarget:speed=1", ".") == ident("LinearTarget:speed=1.0", ".")
    assert ident("LinearTarget:speed=1", ".") != ident("LinearTarget:speed=true", ".")
    assert ident("WavePursuer:ode=paper", ".") != ident("WavePursuer:ode=lead", ".")
    assert ident("WavePursuer", ".") != ident("HarmonicPursuer", ".")
    assert ident("WavePursuer:damping=2,wave_speed=5", ".") == ident(
        "WavePursuer:wave_speed=5.0,damping=2", "."
    )


def test_workers_play_the_episodes_of_this_process():
    """Fresh worker interpreters import agents.benchmark and play what this process plays."""
    got = []
    assert run_local([JOB, JOB], 2, os.getcwd(), got.append) == []
    assert repr(got) == repr([play(JOB)] * 2)


def test_an_episode_failing_in_a_worker_stops_the_pool_and_keeps_the_rest():
    good = [Job("PurePursuit", "RandomEvader", "open", 1.0, s, 20, True) for s in range(6)]
    bad = Job("PurePursuit", "RandomEvader", "no-such-map", 1.0, 0, 20, True)
    got = []
    failures = run_local([good[0], bad, *good[1:]], 2, os.getcwd(), got.append)
    assert [(job, type(e)) for job, e in failures] == [(bad, ValueError)]
    assert "unknown map 'no-such-map'" in str(failures[0][1])
    seeds = [r.seed for r in got]
    assert len(set(seeds)) == len(seeds) and set(seeds) <= set(range(6))
