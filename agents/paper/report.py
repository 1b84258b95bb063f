"""The reproduction's report: ``results.md`` and ``results.json``, and the README's block.

``results.json`` is standard JSON (:func:`pursuit_env.jsonio.write_json`): a measured
number that is not finite is written as ``null`` with the reason from :data:`REASONS` in
a sibling key ``"<key>_reason"``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pursuit_env.analysis import LOCK_RADIUS
from pursuit_env.jsonio import dumps, write_json

from .figures import FIGURES
from .scenarios import Claim

__all__ = ["README_END", "README_START", "REASONS", "update_readme", "write_results"]

#: Why a measured number can be undefined or infinite, by its key: results.json writes it
#: as null with this text in ``"<key>_reason"`` (standard JSON has no NaN or Infinity).
REASONS = {
    "mean_capture_times_s": "null for a pursuer that captured the target in no episode "
    "(no capture time to average)",
    "relative_spread": "a pursuer captured the target in no episode, so the mean capture "
    "times cannot be compared",
    "p (wave tighter)": "the Mann-Whitney test needs at least 2 seeds",
    "largest distance after closing (m), median": f"in at least half the episodes the wave "
    f"pursuer never came within {LOCK_RADIUS} m, so there was no distance after closing "
    "(infinite)",
    "combined p (Fisher)": "no episode had enough samples with the evader moving (20) for a "
    "correlation",
    "B 1.05 late mean distance": "no distance was recorded in the second half of the episodes",
}

README_START = "<!-- reproduce_paper:start -->"
README_END = "<!-- reproduce_paper:end -->"


def write_results(
    claims: list[Claim], details: dict, sweep: dict, meta: dict[str, Any], out: Path
) -> str:
    """Write ``results.md`` and ``results.json`` into ``out``; return the Markdown.

    Parameters
    ----------
    claims : list of Claim
        Every claim with its measured numbers and verdict.
    details : dict
        The per-cell numbers, by scenario.
    sweep : dict
        The sensitivity sweep, ``(wave speed, damping) -> {metric: value}``.
    meta : dict
        The run: ``seeds``, ``max_cycles``, ``dt``, ``wave`` (the wave pursuer's
        parameters), ``elapsed_s``, ``command``.
    out : Path
        An existing folder.
    """
    lines = [
        "| claim | figure | the paper says | rule | measured | verdict |",
        "|---|---|---|---|---|---|",
    ]
    for c in claims:
        measured = "; ".join(f"{k}: {v}" for k, v in c.measured.items() if not isinstance(v, dict))
        if not measured:
            measured = "; ".join(
                f"{t}: rates {v['capture_rates']}, mean times {v['mean_capture_times_s']} s"
                for t, v in c.measured.items()
            )
        lines.append(
            f"| {c.scenario} | {c.figure} | {c.claim} | {c.rule} | {measured} | "
            f"**{'holds' if c.holds else 'does not hold'}** |"
        )
    table = "\n".join(lines)
    columns = next(iter(sweep.values()))
    sweep_lines = [
        "| wave speed (m/s) | damping (1/s) | " + " | ".join(columns) + " |",
        "|---|---|" + "---|" * len(columns),
    ]
    for (a, g), v in sorted(sweep.items()):
        sweep_lines.append(
            f"| {a:g} | {g:g} | " + " | ".join(f"{x:.2f}" for x in v.values()) + " |"
        )
    md = [
        f"Seeds {meta['seeds']}, {meta['max_cycles']} steps of {meta['dt']} s; wave pursuer {meta['wave']}. "
        f"Made by `{meta['command']}` in {meta['elapsed_s']:.0f} s.",
        "",
        table,
        "",
        "Sensitivity of the wave pursuer (claim A: oscillating target captured; claim B: evader at 1.05 held within "
        "1.5 m after closing):",
        "",
        "\n".join(sweep_lines),
        "",
        "Per-cell numbers:",
        "",
        "```",
        dumps(details, reasons=REASONS, indent=1),
        "```",
    ]
    text = "\n".join(md) + "\n"
    (out / "results.md").write_text(text)
    payload = {
        "meta": meta,
        "claims": [{**c.__dict__, "holds": bool(c.holds)} for c in claims],
        "details": details,
        "sensitivity": {f"a={a:g},gamma={g:g}": v for (a, g), v in sweep.items()},
    }
    write_json(out / "results.json", payload, reasons=REASONS, indent=1)
    return text


def update_readme(text: str, out: Path, readme: Path) -> None:
    """Put ``text`` (without its per-cell numbers) and the figures between the README's
    :data:`README_START` and :data:`README_END` markers (appended if there are none)."""
    rel = out.as_posix()
    text = (
        text.split("Per-cell numbers:")[0]
        + f"Per-cell numbers: [{rel}/results.md]({rel}/results.md).\n"
    )
    figs = "\n".join(f"![{name}]({rel}/{name}.png)" for name in FIGURES.values())
    body = f"{README_START}\n{text}\n{figs}\n{README_END}"
    s = readme.read_text()
    if README_START in s:
        s = s[: s.index(README_START)] + body + s[s.index(README_END) + len(README_END) :]
    else:
        s += "\n" + body + "\n"
    readme.write_text(s)
