"""The scripts run end to end and produce what they promise."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def load_script(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_field_demo_reaches_target_and_writes_png(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    out = tmp_path / "demo.png"
    assert load_script("field_demo").main(["--out", str(out), "--seed", "1"]) == 0
    assert out.stat().st_size > 10_000
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "reached the target" in capsys.readouterr().out


def test_bench_speed_quick_prints_ratios(capsys):
    assert load_script("bench_speed").main(["--quick", "--sizes", "64", "--steps", "20"]) == 0
    out = capsys.readouterr().out
    rows = [ln for ln in out.splitlines() if ln.startswith("| 64^2")]
    assert len(rows) == 3
    speedup = float(re.search(r"\| (\d+)x \|", rows[0]).group(1))
    assert speedup > 1  # a ratio is printed; its size is the benchmark's business, not a test's
    diff = float(rows[0].split("|")[5])
    assert diff <= 1e-10


def test_readme_quick_start_matches_ci():
    """The README's test command is the one .ci/run runs, after the same set-up."""
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    blocks = re.findall(r"```bash\n(.*?)\n```", readme, flags=re.S)
    quick = blocks[:2]
    assert quick[0].endswith("python scripts/field_demo.py") or "demo.py" in quick[0]
    assert quick[1].endswith("python -m pytest")
    assert "pip install torch==2.13.0" in quick[1] and "torch==2.13.0" in ci
    assert 'pip install -q -e ".[viz,train,dev]"' in ci and '".[viz,train,dev]"' in quick[1]
    assert ci.rstrip().endswith("python -m pytest")
