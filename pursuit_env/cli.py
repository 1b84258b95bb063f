"""Command lines from dataclasses: a script's ``Args``, its ``--help`` generated from them.

Every script in ``scripts/`` declares what it takes as one dataclass, ``Args``, whose fields
are made by :func:`arg` (the default, the help text and, where a value needs checking
before anything runs, an argparse ``type``). :class:`ArgsParser` turns the class into an
:class:`argparse.ArgumentParser` and parses a command line into an ``Args``:

- a field ``n_envs`` is the flag ``--n-envs``;
- a ``bool`` field that defaults to False is a switch (``--quick``), one that defaults to
  True a pair (``--progress-bar`` / ``--no-progress-bar``);
- ``list[int]`` takes one or more values (``nargs="+"``) and ``X | None`` takes an ``X``;
- ``int``, ``float`` and ``str`` fields convert with that type unless :func:`arg` gives
  another ``type`` (such as :func:`int_at_least`, which refuses a value with
  ``argument --seeds: must be an integer >= 1, got '0'``, exit status 2);
- the help says the default unless the help text speaks of it already.

The parser is an ``ArgumentParser``, so a script keeps ``ap.error(...)`` for the checks that
need more than one value; every refusal, argparse's own included, is one line on stderr
(``prog: error: message``, no usage block) and exit status 2; ``dataclasses.asdict(args)``
is what a run records.
:func:`run_script` runs a script's command line in the calling process (for tests and
notebooks: what it prints and its exit status are those of the shell command).

Examples
--------
>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Args:
...     seeds: int = arg(10, help="seeds per cell", type=int_at_least(1))
...     quick: bool = arg(False, help="a short run")
>>> ArgsParser(Args, prog="demo.py").parse(["--seeds", "3"])
Args(seeds=3, quick=False)
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import runpy
import sys
import types
import typing
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Generic, TypeVar

__all__ = [
    "ArgsParser",
    "arg",
    "int_at_least",
    "one_line",
    "positive_float",
    "positive_int",
    "run_script",
]

A = TypeVar("A")

#: Keywords of :func:`arg` that go to ``ArgumentParser.add_argument`` as they are.
_PASSED = ("type", "choices", "nargs", "metavar", "action")


def arg(
    default: Any = dataclasses.MISSING,
    *,
    help: str,
    type: Callable[[str], Any] | None = None,
    choices: Sequence[Any] | None = None,
    nargs: str | int | None = None,
    metavar: str | None = None,
    action: Any = None,
    group: str | None = None,
) -> Any:
    """A dataclass field that is also a command-line option.

    Parameters
    ----------
    default
        The value without the flag. A list is copied for every instance (a default
        factory).
    help : str
        What the option does, for ``--help``.
    type, choices, nargs, metavar, action
        As for :meth:`argparse.ArgumentParser.add_argument`; by default derived from the
        field's annotation (see the module docstring).
    group : str, optional
        The heading the option is listed under in ``--help``.

    Returns
    -------
    dataclasses.Field
        To be assigned to the field in the class body.
    """
    cli = {"help": help, "group": group}
    cli.update(
        (k, v)
        for k, v in zip(_PASSED, (type, choices, nargs, metavar, action), strict=True)
        if v is not None
    )
    if isinstance(default, list):
        value = list(default)
        return dataclasses.field(default_factory=lambda: list(value), metadata={"cli": cli})
    return dataclasses.field(default=default, metadata={"cli": cli})


def int_at_least(low: int) -> Callable[[str], int]:
    """An argparse ``type``: an integer >= ``low``, else ``must be an integer >= low, got 'x'``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < low:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}")
        return value

    parse.__name__ = f"int_at_least_{low}"
    return parse


positive_int = int_at_least(1)


def positive_float(text: str) -> float:
    """An argparse ``type``: a finite number > 0, else ``must be a finite number > 0, got 'x'``."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def _without_none(tp: Any) -> Any:
    """``X`` for ``X | None`` (or ``Optional[X]``), else ``tp``."""
    if isinstance(tp, types.UnionType) or typing.get_origin(tp) is typing.Union:
        rest = [t for t in typing.get_args(tp) if t is not type(None)]
        if len(rest) == 1:
            return rest[0]
    return tp


def _options(f: dataclasses.Field, tp: Any) -> dict[str, Any]:
    """The ``add_argument`` keywords of field ``f`` annotated ``tp``."""
    cli = dict(f.metadata["cli"])
    cli.pop("group")
    default = f.default_factory() if f.default is dataclasses.MISSING else f.default
    tp = _without_none(tp)
    kw: dict[str, Any] = {"default": default, "dest": f.name}
    if tp is bool and "action" not in cli:
        kw["action"] = argparse.BooleanOptionalAction if default else "store_true"
    elif typing.get_origin(tp) is list and "nargs" not in cli:
        kw["nargs"] = "+"
        kw["type"] = typing.get_args(tp)[0]
    elif tp in (int, float, str) and "action" not in cli:
        kw["type"] = tp
    kw["help"] = cli.pop("help").replace("%", "%%")
    kw.update(cli)
    return kw


class ArgsParser(argparse.ArgumentParser, Generic[A]):
    """An :class:`argparse.ArgumentParser` whose options are the fields of ``args_class``.

    Parameters
    ----------
    args_class : type
        A dataclass whose fields are all made by :func:`arg`.
    prog : str
        The program's name in usage and error lines (e.g. ``"benchmark.py"``).
    description : str, optional
        Printed above the options as it is written (the script's module docstring).
    """

    def __init__(self, args_class: type[A], *, prog: str, description: str | None = None):
        super().__init__(
            prog=prog,
            description=description,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        self.args_class = args_class
        hints = typing.get_type_hints(args_class)
        groups: dict[str, argparse._ArgumentGroup] = {}
        for f in dataclasses.fields(args_class):
            if "cli" not in f.metadata:
                raise TypeError(f"{args_class.__name__}.{f.name} is not made by arg()")
            name = f.metadata["cli"]["group"]
            where: Any = self
            if name is not None:
                if name not in groups:
                    groups[name] = self.add_argument_group(name)
                where = groups[name]
            action = where.add_argument(
                "--" + f.name.replace("_", "-"), **_options(f, hints[f.name])
            )
            # The default is said once: not for a switch, nor where the help says it
            # already (some Python versions add it to a --x/--no-x pair themselves).
            if action.nargs != 0 or isinstance(action, argparse.BooleanOptionalAction):
                if "default" not in action.help:
                    action.help += " (default: %(default)s)"

    def error(self, message: str) -> typing.NoReturn:
        """One line on stderr, ``prog: error: message``, and exit status 2.

        argparse would print the usage block first; the error line is what a reader
        needs (``--help`` has the usage), and a script's caller can match one line.
        """
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())}\n")

    def parse(self, argv: Sequence[str] | None = None) -> A:
        """The ``args_class`` of ``argv`` (default ``sys.argv[1:]``); exit status 2 if refused."""
        return self.args_class(**vars(self.parse_args(argv)))


def one_line(exc: BaseException, *, with_type: bool = False, limit: int | None = None) -> str:
    """An exception's message on one line (whitespace runs become one space), for a
    one-line error or note; its type's name when the message is empty.

    ``with_type`` prefixes ``"TypeName: "``; ``limit`` keeps the first ``limit``
    characters of the message.
    """
    text = " ".join(str(exc).split())
    if limit is not None:
        text = text[:limit]
    if with_type:
        return f"{type(exc).__name__}: {text}"
    return text or type(exc).__name__


def run_script(path: str | Path, argv: Sequence[str]) -> int:
    """Run ``python <path> *argv`` in this process; return its exit status.

    The script runs as ``__main__`` with ``sys.argv`` set (both restored afterwards), so
    what it prints, its ``--help`` and its exit status are those of the shell command;
    only the interpreter's start-up is saved. A ``SystemExit`` with a message counts as
    status 1, as in a shell.
    """
    saved = sys.argv
    sys.argv = [str(path), *argv]
    try:
        runpy.run_path(str(path), run_name="__main__")
    except SystemExit as e:
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    finally:
        sys.argv = saved
    return 0
