"""pursuit_env.cli: a script's Args dataclass as its command line and its --help."""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass

import pytest

from pursuit_env.cli import (
    ArgsParser,
    arg,
    int_at_least,
    positive_float,
    positive_int,
    run_script,
)


@dataclass(frozen=True)
class Args:
    n_envs: int = arg(2, help="parallel envs", type=positive_int)
    seed_offset: int = arg(0, help="the first seed", type=int_at_least(0))
    ratio: float = arg(1.0, help="speed ratio (100% is 1)", type=positive_float)
    budget_s: float | None = arg(None, help="seconds; default none")
    name: str = arg("run", help="run name", group="output")
    algo: str = arg("ppo", help="ppo or sac", choices=["ppo", "sac"])
    net_arch: list[int] = arg([64, 64], help="hidden layers")
    quick: bool = arg(False, help="a short run")
    progress_bar: bool = arg(True, help="show a progress bar")


def parser() -> ArgsParser[Args]:
    return ArgsParser(Args, prog="x.py", description="What x does.")


def test_defaults_and_values():
    assert parser().parse([]) == Args()
    a = parser().parse(["--n-envs", "3", "--net-arch", "8", "4", "--quick", "--no-progress-bar"])
    assert (a.n_envs, a.net_arch, a.quick, a.progress_bar) == (3, [8, 4], True, False)
    assert parser().parse(["--budget-s", "2.5", "--algo", "sac"]).budget_s == 2.5
    assert Args().net_arch is not Args().net_arch  # a list default is copied
    assert dataclasses.asdict(parser().parse([]))["name"] == "run"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--n-envs", "0"], "argument --n-envs: must be an integer >= 1, got '0'"),
        (["--n-envs", "two"], "argument --n-envs: must be an integer >= 1, got 'two'"),
        (["--seed-offset", "-1"], "argument --seed-offset: must be an integer >= 0, got '-1'"),
        (["--ratio", "inf"], "argument --ratio: must be a finite number > 0, got 'inf'"),
        (["--ratio", "0"], "argument --ratio: must be a finite number > 0, got '0'"),
        (["--budget-s", "x"], "argument --budget-s: invalid float value: 'x'"),
        (["--algo", "dqn"], "argument --algo: invalid choice: 'dqn' (choose from 'ppo', 'sac')"),
        (["--bogus"], "unrecognized arguments: --bogus"),
    ],
)
def test_a_refused_value_is_one_line_and_status_2(capsys, argv, message):
    with pytest.raises(SystemExit) as e:
        parser().parse(argv)
    assert e.value.code == 2
    assert capsys.readouterr().err.strip().splitlines()[-1] == f"x.py: error: {message}"


def test_help_comes_from_the_fields(capsys):
    with pytest.raises(SystemExit) as e:
        parser().parse(["--help"])
    assert e.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert text.startswith("usage: x.py") and "What x does." in text
    assert "--n-envs N_ENVS parallel envs (default: 2)" in text
    assert "--ratio RATIO speed ratio (100% is 1) (default: 1.0)" in text
    assert "--budget-s BUDGET_S seconds; default none --name" not in text  # in its group
    assert "seconds; default none" in text and "seconds; default none (default" not in text
    assert "--net-arch NET_ARCH [NET_ARCH ...] hidden layers (default: [64, 64])" in text
    assert "--quick a short run" in text and "a short run (default" not in text
    assert text.count("show a progress bar (default: True)") == 1
    assert "--progress-bar, --no-progress-bar" in text
    assert "output: --name NAME run name (default: run)" in text


def test_every_field_must_be_an_option():
    @dataclass
    class Bad:
        a: int = 1

    with pytest.raises(TypeError, match=r"Bad\.a is not made by arg\(\)"):
        ArgsParser(Bad, prog="bad.py")


def test_run_script_is_the_shell_command_in_this_process(tmp_path, capsys):
    script = tmp_path / "x.py"
    script.write_text(
        "import sys\n"
        "print('args', sys.argv[1:], __name__)\n"
        "if sys.argv[1:] == ['bad']:\n"
        "    sys.exit(2)\n"
        "if sys.argv[1:] == ['msg']:\n"
        "    sys.exit('failed')\n"
    )
    before = list(sys.argv)
    assert run_script(script, ["ok"]) == 0
    assert capsys.readouterr().out == "args ['ok'] __main__\n"
    assert run_script(script, ["bad"]) == 2 and run_script(script, ["msg"]) == 1
    assert sys.argv == before
