"""Adversarial co-training: learned evaders and pursuers as alternating best responses,
starting from the paper's planners; the cross-play table and the exploitability curve.

The loop (``pursuit-env cotrain`` runs it; this module is its plan and its report):

* generation 0 is scripted: the pursuer ``P0`` is :class:`~agents.WavePursuer`, the evader
  ``E0`` :class:`~agents.HarmonicEvader`;
* generation ``k >= 1`` trains the evader ``Ek`` against ``P(k-1)``, then the pursuer ``Pk``
  against ``Ek`` (alternating best responses), or, with ``opponents="all"``, each against a
  mixture of every earlier generation of the other team (fictitious play: one group of
  the grouped env per opponent);
* each response is one run of ``pursuit-env train`` (:func:`response_argv`): the
  grouped env across the training layouts, PPO under ``VecNormalize``, warm-started by
  behaviour cloning of the scripted planner in generation 1 and from the previous
  generation's weights after that (``--init-from``), for a wall-clock budget;
* the cross-play table: every pursuer (the scripted set and each generation) against every
  evader, on held-out layouts and seeds (:func:`cross_play`), a capture rate with its
  Wilson 95% interval per cell;
* the exploitability curve (:func:`gains`): what each new best response gains on the
  generation it answers, in capture rate, with Newcombe's 95% interval.

Every finished response and the evaluation's episodes stay on disk, so a stopped loop
resumes where it stopped (:meth:`League.finished`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from pursuit_env.analysis import newcombe_interval, wilson_interval
from pursuit_env.jsonio import write_json

__all__ = [
    "Plan",
    "League",
    "SCRIPTED_EVADERS",
    "SCRIPTED_PURSUERS",
    "cross_play",
    "cross_play_markdown",
    "gains",
    "plot_gains",
    "response_argv",
]

#: Generation 0 and the scripted columns and rows of the cross-play table, first the one
#: generation 1 answers.
SCRIPTED_PURSUERS = ("WavePursuer", "HarmonicPursuer")
SCRIPTED_EVADERS = ("HarmonicEvader", "RandomEvader")
TEAMS = ("evader", "pursuer")


@dataclass(frozen=True)
class Plan:
    """What a co-training run does (written to ``league.json``; a resumed run must match).

    Parameters
    ----------
    generations : int
        Learned generations (each: one evader, then one pursuer).
    budget_s : float
        Wall-clock seconds of training per best response.
    opponents : {"last", "all"}
        A response plays the other team's latest generation, or all its generations.
    n_envs, groups, rotate_every : int
        The grouped env (``--vec-env grouped``).
    map_seeds : list of int
        The training layouts (cluttered).
    max_cycles : int
        Steps of 0.1 s per episode.
    seed : int
        The first response's seed (response ``i`` uses ``seed + i``).
    bc_steps : int
        Steps of the scripted planner that generation 1 clones.
    hyper : dict
        ``train_evader.py`` flags -> values (PPO's hyperparameters, the network).
    """

    generations: int = 3
    budget_s: float = 600.0
    opponents: str = "last"
    n_envs: int = 64
    groups: int = 8
    rotate_every: int = 512
    map_seeds: list[int] = field(default_factory=lambda: list(range(100, 164)))
    max_cycles: int = 300
    seed: int = 10
    bc_steps: int = 30_000
    hyper: dict[str, Any] = field(
        default_factory=lambda: {
            "net-arch": [128, 128], "learning-rate": 5e-5, "gamma": 0.995, "n-steps": 256,
            "batch-size": 1024, "n-epochs": 5, "clip-range": 0.1, "log-std-init": -1.0,
        }
    )  # fmt: skip

    def __post_init__(self) -> None:
        if not isinstance(self.generations, int) or self.generations < 1:
            raise ValueError(f"generations must be an integer >= 1, got {self.generations!r}")
        if not (math.isfinite(self.budget_s) and self.budget_s > 0):
            raise ValueError(f"budget_s must be a finite number > 0, got {self.budget_s!r}")
        if self.opponents not in ("last", "all"):
            raise ValueError(f"opponents must be 'last' or 'all', got {self.opponents!r}")
        if not isinstance(self.bc_steps, int) or self.bc_steps < 2:
            raise ValueError(f"bc_steps must be an integer >= 2, got {self.bc_steps!r}")
        if not isinstance(self.max_cycles, int) or self.max_cycles < 1:
            raise ValueError(f"max_cycles must be an integer >= 1, got {self.max_cycles!r}")


def member(team: str, k: int) -> str:
    """The name of generation ``k`` of ``team``: ``"E2"``, ``"P0"``."""
    return f"{team[0].upper()}{k}"


def response_argv(
    plan: Plan,
    team: str,
    k: int,
    opponents: Sequence[str],
    warm: tuple[str, str],
    out_dir: Path,
    index: int,
) -> list[str]:
    """The ``pursuit-env train`` arguments of generation ``k``'s ``team`` response.

    ``opponents`` are policy specs (the first is the evaluation's); ``warm`` is
    ``("bc", scripted name)`` or ``("init", model path)``; ``index`` counts the responses
    (its seed is ``plan.seed + index``).
    """
    env = {"map": "cluttered", "map_seeds": list(plan.map_seeds)}
    env |= {"max_cycles": plan.max_cycles, "observe_field": True}
    argv = [
        "--env-id", "PursuitEnv/Evade-v0" if team == "evader" else "PursuitEnv/Pursue-v0",
        "--vec-env", "grouped", "--n-envs", str(plan.n_envs), "--groups", str(plan.groups),
        "--rotate-every", str(plan.rotate_every), "--env-kwargs", json.dumps(env),
        "--opponents", json.dumps(list(opponents)), "--normalize",
        "--seed", str(plan.seed + index), "--time-budget-s", str(plan.budget_s),
        "--total-timesteps", "1000000000", "--eval-freq", "250000", "--n-eval-episodes", "20",
        "--checkpoint-freq", "1000000", "--torch-threads", "1", "--no-progress-bar",
        "--out-dir", str(out_dir), "--run-name", member(team, k),
    ]  # fmt: skip
    for key, value in plan.hyper.items():
        argv += [f"--{key}", *map(str, value if isinstance(value, list) else [value])]
    how, what = warm
    if how == "bc":
        argv += ["--bc-from", what, "--bc-steps", str(plan.bc_steps), "--bc-epochs", "15"]
    else:
        argv += ["--init-from", what]
    return argv


def learned_spec(path: Path, batch: bool) -> str:
    """The policy spec of a saved model (``batch``: one forward pass for all copies)."""
    return f"LearnedPolicy:path={path}" + (",batch=true" if batch else "")


class League:
    """A co-training run's folder: ``league.json`` (the plan, the finished responses) and
    one ``train_evader.py`` run per response (``E1/``, ``P1/``, ...).

    Parameters
    ----------
    root : Path
        The run's folder (created).
    plan : Plan
        What it does; a folder holding another plan is refused, except for the number of
        generations (a finished run can be extended).
    """

    def __init__(self, root: Path, plan: Plan) -> None:
        self.root, self.plan = Path(root), plan
        self.state_path = self.root / "league.json"
        if self.state_path.exists():
            state = json.loads(self.state_path.read_text())
            here = json.loads(json.dumps(asdict(plan)))
            there = dict(state.get("plan") or {})
            there["generations"] = here["generations"]  # more (or fewer) generations: same run
            if there != here:
                differ = sorted(k for k in here if here[k] != there.get(k))
                raise ValueError(
                    f"{self.root} holds a co-training run with another plan ({', '.join(differ)} "
                    "differ); resume it with the same settings (--generations may change) or "
                    "give another --out-dir"
                )
            self.responses: dict[str, dict[str, Any]] = state.get("responses", {})
        else:
            self.responses = {}
        self.root.mkdir(parents=True, exist_ok=True)
        self._save()

    def _save(self) -> None:
        write_json(self.state_path, {"plan": asdict(self.plan), "responses": self.responses})

    def model(self, team: str, k: int) -> Path:
        return self.root / member(team, k) / "model.zip"

    def spec(self, team: str, k: int, *, batch: bool = False) -> str:
        """Generation ``k`` of ``team`` as a policy spec (0: the scripted planner)."""
        if k == 0:
            return SCRIPTED_EVADERS[0] if team == "evader" else SCRIPTED_PURSUERS[0]
        return learned_spec(self.model(team, k), batch)

    def finished(self, team: str, k: int) -> bool:
        """Whether the response trained to its end (its budget or steps, not an interrupt)."""
        cfg_path = self.model(team, k).with_suffix(".json")
        if member(team, k) not in self.responses or not cfg_path.is_file():
            return False
        stopped = json.loads(cfg_path.read_text()).get("training", {}).get("stopped_by")
        return stopped in ("time_budget", "total_timesteps")

    def steps(self) -> list[tuple[str, int]]:
        """Every response in order: ``E1, P1, E2, P2, ...``."""
        return [(t, k) for k in range(1, self.plan.generations + 1) for t in TEAMS]

    def argv(self, team: str, k: int) -> list[str]:
        """The training arguments of a response (opponents, warm start, seed)."""
        other = "pursuer" if team == "evader" else "evader"
        latest = k - 1 if team == "evader" else k  # E_k answers P_(k-1), P_k answers E_k
        gens = [latest] if self.plan.opponents == "last" else list(range(latest, -1, -1))
        opponents = [self.spec(other, g, batch=True) for g in gens]
        scripted = SCRIPTED_EVADERS[0] if team == "evader" else SCRIPTED_PURSUERS[0]
        warm = ("bc", scripted) if k == 1 else ("init", str(self.model(team, k - 1)))
        index = self.steps().index((team, k))
        return response_argv(self.plan, team, k, opponents, warm, self.root, index)

    def record(self, team: str, k: int, wall_clock_s: float) -> None:
        """Note a finished response (with its training summary from its ``model.json``)."""
        cfg = json.loads(self.model(team, k).with_suffix(".json").read_text())
        tr = cfg.get("training", {})
        self.responses[member(team, k)] = {
            "model": str(self.model(team, k)),
            "opponents": cfg.get("opponent_mixture") or cfg.get("opponents"),
            "timesteps": tr.get("timesteps"),
            "episodes": tr.get("episodes"),
            "wall_clock_s": round(wall_clock_s, 1),
        }
        self._save()

    def start(self, team: str, k: int) -> None:
        self.responses[member(team, k)] = {"started": True}
        self._save()

    def members(self, team: str) -> list[tuple[str, str]]:
        """``(label, spec)`` of every policy of ``team`` in the cross-play table: the
        scripted set, then each finished generation."""
        scripted = SCRIPTED_EVADERS if team == "evader" else SCRIPTED_PURSUERS
        out = [(name, name) for name in scripted]
        for k in range(1, self.plan.generations + 1):
            if self.finished(team, k):
                out.append((member(team, k), self.spec(team, k)))
        return out


# --- the report ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Cell:
    """One cross-play cell: captures ``k`` of ``n`` episodes, the Wilson 95% interval."""

    k: int
    n: int
    lo: float
    hi: float

    @property
    def rate(self) -> float:
        return self.k / self.n if self.n else math.nan


def cross_play(rows: Sequence[Any], labels: dict[str, str]) -> dict[tuple[str, str], Cell]:
    """The cells of the table from the benchmark's episodes (:class:`agents.benchmark.Result`):
    ``(pursuer label, evader label) -> Cell``; ``labels`` maps specs to labels."""
    counts: dict[tuple[str, str], list[int]] = {}
    for r in rows:
        key = (labels.get(r.pursuer, r.pursuer), labels.get(r.evader, r.evader))
        c = counts.setdefault(key, [0, 0])
        c[0] += bool(r.captured)
        c[1] += 1
    return {key: Cell(k, n, *wilson_interval(k, n)) for key, (k, n) in counts.items()}


def cross_play_markdown(
    table: dict[tuple[str, str], Cell], pursuers: Sequence[str], evaders: Sequence[str]
) -> str:
    """Rows: pursuers; columns: evaders; cells: ``k/n (lo-hi)``."""
    out = ["| pursuer \\ evader | " + " | ".join(evaders) + " |"]
    out.append("|---|" + "---|" * len(evaders))
    for p in pursuers:
        cells = []
        for e in evaders:
            c = table.get((p, e))
            cells.append("-" if c is None else f"{c.k}/{c.n} ({c.lo:.2f}-{c.hi:.2f})")
        out.append(f"| {p} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def gains(table: dict[tuple[str, str], Cell], generations: int) -> list[dict[str, Any]]:
    """What each best response gains on the generation it answers, in capture rate.

    For generation ``k``: the evader's gain is ``c(P(k-1), E(k-1)) - c(P(k-1), Ek)`` (how
    much less often the pursuer it trained against catches it than the evader before),
    the pursuer's ``c(Pk, Ek) - c(P(k-1), Ek)`` (how much more often it catches the evader
    it trained against than the pursuer before). Generation 0 is ``WavePursuer`` and
    ``HarmonicEvader``. Each with Newcombe's 95% interval; a gain that falls towards 0
    over the generations means the responses find less to exploit.
    """
    out = []
    for k in range(1, generations + 1):
        p_prev = member("pursuer", k - 1) if k > 1 else SCRIPTED_PURSUERS[0]
        e_prev = member("evader", k - 1) if k > 1 else SCRIPTED_EVADERS[0]
        e_k, p_k = member("evader", k), member("pursuer", k)
        row: dict[str, Any] = {"generation": k}
        pairs = {
            "evader": ((p_prev, e_prev), (p_prev, e_k)),
            "pursuer": ((p_k, e_k), (p_prev, e_k)),
        }
        for team, (a, b) in pairs.items():
            ca, cb = table.get(a), table.get(b)
            if ca is None or cb is None:
                continue
            lo, hi = newcombe_interval(ca.k, ca.n, cb.k, cb.n)
            row[team] = {"gain": ca.rate - cb.rate, "lo": lo, "hi": hi, "cells": [a, b]}
        out.append(row)
    return out


def plot_gains(rows: Sequence[dict[str, Any]], path: Path) -> list[Path]:
    """The exploitability curve: each generation's gain per team with its interval, as
    ``path`` (.png) and the same name in .pdf; returns the files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6))
    for team, marker, shift in (("evader", "o", -0.06), ("pursuer", "s", 0.06)):
        pts = [(r["generation"], r[team]) for r in rows if team in r]
        if not pts:
            continue
        x = [g + shift for g, _ in pts]
        y = [d["gain"] for _, d in pts]
        err = [[d["gain"] - d["lo"] for _, d in pts], [d["hi"] - d["gain"] for _, d in pts]]
        ax.errorbar(x, y, yerr=err, marker=marker, capsize=3, label=f"new {team}'s gain")
    ax.axhline(0, color="0.5", lw=0.8)
    ax.set_xlabel("generation k (best response to generation k - 1's opponent)")
    ax.set_ylabel("gain in capture rate")
    ax.set_title("What each best response gains on the generation it answers", fontsize=10)
    ax.set_xticks([r["generation"] for r in rows])
    ax.legend(frameon=False, fontsize=8)
    fig.tight_layout()
    written = []
    for suffix in (".png", ".pdf"):
        out = Path(path).with_suffix(suffix)
        fig.savefig(out, dpi=150)
        written.append(out)
    plt.close(fig)
    return written
