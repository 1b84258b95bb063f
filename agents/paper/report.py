"""The reproduction's report: ``results.md`` and ``results.json``, and the README's block.

``results.md`` has the primary verdicts (one per claim) and the crossed variants in two
tables; a smoke run (fewer seeds than the protocol's) says it gives no verdicts.
``results.json`` is standard JSON (:func:`pursuit_env.jsonio.write_json`): a measured
number that is not finite is written as ``null`` with the reason from :data:`REASONS` in
a sibling key ``"<key>_reason"``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from pursuit_env.jsonio import dumps, write_json

from .figures import FIGURES
from .scenarios import Claim

__all__ = ["PAGE_END", "PAGE_START", "REASONS", "update_page", "write_results"]

#: Why a measured number can be undefined or infinite, by its key: results.json writes it
#: as null with this text in ``"<key>_reason"`` (standard JSON has no NaN or Infinity).
REASONS = {
    "mean_capture_times_s": "null for a pursuer that captured the target in no episode "
    "(no capture time to average)",
    "relative_spread": "a pursuer captured the target in no episode, so the mean capture "
    "times cannot be compared",
    "p (wave tighter)": "the Wilcoxon signed-rank test needs at least 2 paired seeds with "
    "finite values",
    "p (wave locks more)": "the Wilcoxon signed-rank test needs at least 2 paired seeds",
    "p (wave p95 smaller)": "the Wilcoxon signed-rank test needs at least 2 paired seeds",
    "p (wave r larger)": "the Wilcoxon signed-rank test needs at least 2 paired seeds with "
    "a correlation (20 samples with the evader moving)",
    "p (wave sooner than diffusion)": "the Wilcoxon signed-rank test needs at least 2 paired seeds",
    "p": "the Wilcoxon signed-rank test needs at least 2 paired seeds with finite values",
    "mean_difference": "no seed had a finite value for both pursuers",
    "low": "no seed had a finite value for both pursuers",
    "high": "no seed had a finite value for both pursuers",
    "combined p (Fisher)": "no episode had enough samples with the evader moving (20) for a "
    "correlation",
    "B 1.05 late mean distance": "no distance was recorded in the second half of the episodes",
}

#: The markers of the generated part of the docs page (``docs/reproduction.md``).
PAGE_START = "<!-- reproduce_paper:start -->"
PAGE_END = "<!-- reproduce_paper:end -->"


def _measured(c: Claim) -> str:
    measured = "; ".join(
        f"{k}: {_fmt(v)}" for k, v in c.measured.items() if not isinstance(v, dict)
    )
    if not measured:
        measured = "; ".join(
            f"{t}: rates {v['capture_rates']}, mean times {v['mean_capture_times_s']} s"
            for t, v in c.measured.items()
        )
    return measured


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "-" if v != v else f"{v:.3g}"
    return str(v)


def _verdict(c: Claim, verdicts: bool) -> str:
    word = "holds" if c.holds else "does not hold"
    return f"**{word}**" if verdicts else f"({word}; smoke run, no verdict)"


def _table(claims: list[Claim], verdicts: bool, with_variant: bool) -> str:
    head = "| claim | figure | " + ("variant | " if with_variant else "")
    head += "the paper says | rule | measured | control | verdict |"
    lines = [head, "|---" * (head.count("|") - 1) + "|"]
    for c in claims:
        variant = ", ".join(f"{k}={v}" for k, v in c.variant.items()) or "-"
        control = "; ".join(f"{k}: {_fmt(v)}" for k, v in c.control.items()) if c.control else "-"
        lines.append(
            f"| {c.scenario} | {c.figure} | "
            + (f"{variant} | " if with_variant else "")
            + f"{c.claim} | {c.rule} | {_measured(c)} | {control} | {_verdict(c, verdicts)} |"
        )
    return "\n".join(lines)


def write_results(
    claims: list[Claim], details: dict, sweep: dict, meta: dict[str, Any], out: Path
) -> str:
    """Write ``results.md`` and ``results.json`` into ``out``; return the Markdown.

    Parameters
    ----------
    claims : list of Claim
        Every claim with its measured numbers and verdict: the primary entries (one per
        claim) and the crossed variants (``primary=False``).
    details : dict
        The per-cell numbers, by scenario.
    sweep : dict
        The sensitivity sweep, ``(wave speed, damping) -> {metric: value}``.
    meta : dict
        The run: ``seeds`` and ``tuning_seeds`` (lists of ints), ``max_cycles``, ``dt``,
        ``wave`` (the wave pursuer's parameters), ``elapsed_s``, ``command``, and
        ``verdicts`` (False for a smoke run: the table says it decides nothing).
    out : Path
        An existing folder.
    """
    verdicts = bool(meta.get("verdicts", True))
    primary = [c for c in claims if c.primary]
    crossed = [c for c in claims if not c.primary]
    columns = next(iter(sweep.values()))
    sweep_lines = [
        "| wave speed (m/s) | damping (1/s) | " + " | ".join(columns) + " |",
        "|---|---|" + "---|" * len(columns),
    ]
    for (a, g), v in sorted(sweep.items()):
        sweep_lines.append(
            f"| {a:g} | {g:g} | " + " | ".join(f"{x:.2f}" for x in v.values()) + " |"
        )
    seeds = meta["seeds"]
    seed_text = (
        f"{seeds[0]}..{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1)) else seeds
    )
    md = []
    if not verdicts:
        md += [
            f"**Smoke run ({len(seeds)} seeds, {meta['max_cycles']} steps): no verdicts.** The "
            "protocol needs at least 20 seeds per cell and 900 steps; this run only checks that "
            "every step of the script works.",
            "",
        ]
    md += [
        f"Protocol: `docs/paper/protocol.md` (fixed before the run). "
        f"Verdict seeds {seed_text} ({len(seeds)} per cell; tuning seeds "
        f"{meta['tuning_seeds'][0]}..{meta['tuning_seeds'][-1]} on another map, disjoint), "
        f"{meta['max_cycles']} steps of {meta['dt']} s; wave pursuer {meta['wave']}. "
        f"Made by `{meta['command']}` in {meta['elapsed_s']:.0f} s.",
        "",
        "Primary verdicts (reflecting walls, the tuned wave regime; one per claim):",
        "",
        _table(primary, verdicts, with_variant=False),
        "",
        "Crossed variants (the evader's walls, the wave regime, the target; not verdicts):",
        "",
        _table(crossed, verdicts, with_variant=True),
        "",
        "Sensitivity of the wave pursuer (descriptive; claim A: oscillating target captured; "
        "claim B: evader at 1.05, rate of locked episodes and late mean distance):",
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

    def entry(c: Claim) -> dict:
        d = {**c.__dict__, "holds": bool(c.holds)}
        for key in ("control", "contrast"):
            if d[key] is None:
                del d[key]
        return d

    payload = {
        "meta": meta,
        "claims": [entry(c) for c in claims],
        "contrasts": [
            {"scenario": c.scenario, "figure": c.figure, "holds": bool(c.holds), **c.contrast}
            for c in primary
            if c.contrast is not None
        ],
        "details": details,
        "sensitivity": {f"a={a:g},gamma={g:g}": v for (a, g), v in sweep.items()},
    }
    write_json(out / "results.json", payload, reasons=REASONS, indent=1)
    return text


def update_page(text: str, out: Path, page: Path) -> None:
    """Put ``text`` (without its per-cell numbers) and the figures between the page's
    :data:`PAGE_START` and :data:`PAGE_END` markers (appended if there are none).

    Links to the results in ``out`` are relative to the page's folder, so they work on
    GitHub and in the docs site alike (``docs/reproduction.md`` and ``docs/paper``:
    ``paper/...``).
    """
    rel = Path(os.path.relpath(out.resolve(), page.resolve().parent)).as_posix()
    text = (
        text.split("Per-cell numbers:")[0]
        + f"Per-cell numbers: [{rel}/results.md]({rel}/results.md).\n"
    )
    figs = "\n".join(
        f"![{name}]({rel}/{name}.png) ([PDF]({rel}/{name}.pdf))" for name in FIGURES.values()
    )
    body = f"{PAGE_START}\n{text}\n{figs}\n{PAGE_END}"
    s = page.read_text()
    if PAGE_START in s:
        s = s[: s.index(PAGE_START)] + body + s[s.index(PAGE_END) + len(PAGE_END) :]
    else:
        s += "\n" + body + "\n"
    page.write_text(s)
