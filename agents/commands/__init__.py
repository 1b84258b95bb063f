"""The ``pursuit-env`` command: one subcommand per job, each a module of this package.

``pursuit-env <command> [options]`` runs ``agents.commands.<module>.main(options)``. Each
module's docstring is its ``--help`` text, and each ``main`` takes ``argv`` (default
``sys.argv[2:]``) and ``prog`` (the name in its usage and error lines) and returns the exit
status: 0 done, 1 failed, 2 a bad argument (one line on stderr, no traceback), 130
interrupted. The files in ``scripts/`` of a checkout are thin wrappers over the same
functions (``python scripts/benchmark.py`` is ``pursuit-env benchmark``).

A module is imported only when its command runs, so ``pursuit-env --help`` is quick and a
command that needs an extra (``train``: stable-baselines3) does not slow the others.
"""

from __future__ import annotations

import importlib
import os
import shlex
import sys
from collections.abc import Sequence
from typing import Any

from agents._paths import checkout_root, install_hint

__all__ = ["COMMANDS", "checked_policy", "checkout_root", "command_line", "main"]

#: Command -> (module in this package, one line for ``pursuit-env --help``).
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": (
        "demo",
        "one episode, wave pursuer vs harmonic evader: prints the result, writes demo.png",
    ),
    "benchmark": (
        "benchmark",
        "a matrix of pursuers x evaders x maps x seeds: capture rates with CIs",
    ),
    "train": (
        "train_evader",
        "train an evader or a pursuer with stable-baselines3 (the train extra)",
    ),
    "reproduce": ("reproduce_paper", "the paper's experiments, each with a verdict"),
    "bench": ("bench_speed", "speed and memory against the naive way and peer envs, as ratios"),
    "compare": ("compare_policies", "two policies from a benchmark's episodes: a paired test"),
    "cotrain": ("cotrain", "alternating best responses (evader, pursuer) and cross-play"),
    "field-demo": ("field_demo", "the three potentials (wave, harmonic, diffusion) on one map"),
    "soak": ("soak", "many random episodes: invariants checked at every step"),
    "sweep-wave": ("sweep_wave", "capture rate over the wave pursuer's parameters"),
    "profile": ("profile_step", "where the time of one env step goes"),
    "train-rllib": ("train_rllib", "multi-agent training on RLlib (the ray extra)"),
}


#: Top-level modules of the optional extras, for a one-line error when one is missing.
EXTRAS = {
    "torch": "train",
    "stable_baselines3": "train",
    "sb3_contrib": "train",
    "supersuit": "train",
    "tqdm": "train",
    "rich": "train",
    "matplotlib": "viz",
    "PIL": "viz",
    "ray": "ray",
    "mpe2": "bench",
}


def command_line(prog: str, argv: Sequence[str]) -> str:
    """The shell command that ran ``prog`` with ``argv``, for a run's record.

    ``prog`` is a command's name as its ``main`` got it: ``"pursuit-env train"``, or a
    script's file name (``"train_evader.py"``, run as ``python scripts/train_evader.py``).
    """
    head = f"python scripts/{prog}" if prog.endswith(".py") else prog
    return " ".join([head, *(shlex.quote(a) for a in argv)])


def checked_policy(ap: Any, option: str, spec: str, env: Any, agent_id: str, seed: int = 0) -> Any:
    """The policy of ``spec`` for ``agent_id``, checked on ``env`` before the command runs
    (:func:`agents.benchmark.check_policy`: built, of the agent's team, reset on ``env``;
    relative paths and modules of one's own are taken from the current folder).

    Anything wrong is refused by ``ap.error``: one line naming ``option`` and the spec,
    exit status 2.
    """
    from agents.benchmark import check_policy

    try:
        return check_policy(spec, agent_id, {"": env}, root=os.getcwd(), seed=seed)
    except ValueError as e:
        ap.error(f"argument {option}: {e}")


def _usage() -> str:
    width = max(map(len, COMMANDS))
    lines = [
        "usage: pursuit-env <command> [options]   (pursuit-env <command> --help for its options)",
        "",
        "commands:",
        *(f"  {name:<{width}}  {text}" for name, (_, text) in COMMANDS.items()),
        "",
        "  --version  the package's version",
    ]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``pursuit-env`` with ``argv`` (default ``sys.argv[1:]``); return the exit status."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(_usage(), file=sys.stdout if args else sys.stderr)
        return 0 if args else 2
    if args[0] == "--version":
        from pursuit_env import __version__

        print(f"pursuit-env {__version__}")
        return 0
    name, rest = args[0], args[1:]
    if name not in COMMANDS:
        print(
            f"pursuit-env: error: unknown command {name!r}; allowed: {', '.join(COMMANDS)}",
            file=sys.stderr,
        )
        return 2
    prog = f"pursuit-env {name}"
    try:
        module = importlib.import_module(f"{__name__}.{COMMANDS[name][0]}")
        return module.main(rest, prog=prog)
    except ModuleNotFoundError as e:
        top = (e.name or "").partition(".")[0]
        if top not in EXTRAS:
            raise
        print(
            f"{prog}: error: needs the {EXTRAS[top]!r} extra (no module {top!r}): "
            f"{install_hint(EXTRAS[top])}",
            file=sys.stderr,
        )
        return 2
