"""Every code block of README.md and the docs site (docs/**/*.md) runs in CI (issue 19).

The rules. A page's blocks run in order in one temporary folder (the current directory),
python blocks in one namespace; by the fenced block's language:

- ``python``: executed. ``learn(n)`` of every stable-baselines3 algorithm runs one rollout
  (``n_steps x n_envs`` steps), so a page shows the real training call.
- ``bash``, ``sh``, ``console``: each command (``\\`` continuations joined, ``&&`` chains
  split, ``#`` comments and ``$`` prompts dropped) is one of
  - ``pursuit-env ...`` or ``python scripts/<name>.py ...``: run as a subprocess; exit
    status 0;
  - ``python - ARGS <<'EOF'`` ... ``EOF``: the here-document run by this interpreter;
  - ``NAME='value'``: a variable, substituted for ``"$NAME"`` in later commands of the block;
  - an install line (``pip install ...``, ``python3.11 -m venv ...``, ``. .venv/bin/activate``):
    not run; each ``pip install X`` must be in a ``.ci/`` script as
    ``python -m pip install -q X``, so the docs install what CI installs;
  - CI's own tools (``python -m pytest``, ``ruff``, ``mkdocs``, ``bash .ci/<file>``): not
    run; ``.ci/<file>`` must exist;
  - anything else fails the test: a command in the docs that CI neither runs nor checks.
- ``text``, or no language: output, not code.

**Small sizes.** An HTML comment ``<!-- ci: ARGS -->`` directly before a block appends ARGS
to each ``pursuit-env`` / ``python scripts/`` command of the block (argparse keeps the last
value of an option), so the page shows the real run and CI a small one:
``<!-- ci: --seeds 2 --max-cycles 40 -->``. Python blocks are written small, or train
through ``learn`` (cut as above). A comment ``<!-- ci skip: REASON -->`` before a block
leaves it out, for what CI cannot reach (another package index, a placeholder path, a Ray
cluster); the reason is required.

**Extras.** A block that needs the ``train`` extra (stable-baselines3, a learned policy,
``pursuit-env train``) skips where stable-baselines3 is missing (the ``.ci/lowest`` venv), one
that needs ``ray`` where ray is missing; the page's blocks before it still run, and those
after it that run something skip too (they may read what it would have written); install
lines are checked on every page whatever is installed.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted(
    [ROOT / "README.md", *(ROOT / "docs").rglob("*.md")],
    key=lambda p: str(p.relative_to(ROOT)),
)
# Generated result tables (benchmark summaries, evaluation records) hold no code blocks of
# their own; reading them is cheap, so every page is scanned.

FENCE = re.compile(
    r"(?P<before>(?:^<!--[^\n]*-->\n)*)^```(?P<lang>[\w-]*)[^\n]*\n(?P<body>.*?)^```[ \t]*$",
    re.M | re.S,
)
CI_ARGS = re.compile(r"<!--\s*ci:\s*(.*?)\s*-->")
CI_SKIP = re.compile(r"<!--\s*ci skip:\s*(.*?)\s*-->")
SHELL = {"bash", "sh", "console", "shell"}
OUTPUT = {"", "text", "txt", "output"}
#: A block needs the train extra (stable-baselines3) when it mentions one of these.
NEEDS_TRAIN = re.compile(
    r"stable_baselines3|LearnedPolicy|BatchedPursuit|GroupedPursuit|pursuit-env (?:train|cotrain)"
    r"\b|scripts/(?:train_evader|cotrain)\.py|pursuit-env bench\b"
)
NEEDS_RAY = re.compile(r"\bray\b|RLlib|train-rllib|train_rllib")
INSTALL = ("pip ", "python -m pip ", "python3 -m pip ", ". ", "source ")
VENV = re.compile(r"^python[\d.]* -m venv \S+$")
CI_TOOLS = ("python -m pytest", "ruff ", "mkdocs ", "bash .ci/")


@dataclass(frozen=True)
class Block:
    page: str
    line: int
    lang: str
    body: str
    ci_args: tuple[str, ...]
    skip: str | None

    @property
    def id(self) -> str:
        return f"{self.page}:{self.line}"


def blocks(page: Path) -> list[Block]:
    return parse(page.read_text(encoding="utf-8"), str(page.relative_to(ROOT)))


def parse(text: str, name: str) -> list[Block]:
    """The fenced blocks of a page's ``text``, each with its ``ci`` comment."""
    out = []
    for m in FENCE.finditer(text):
        before = m.group("before")
        args = CI_ARGS.search(before)
        skip = CI_SKIP.search(before)
        if skip is not None:
            assert skip.group(1), f"{name}: <!-- ci skip: --> needs a reason"
        out.append(
            Block(
                page=name,
                line=text.count("\n", 0, m.start("lang")) + 1,
                lang=m.group("lang").lower(),
                body=m.group("body"),
                ci_args=tuple(shlex.split(args.group(1))) if args else (),
                skip=skip.group(1) if skip else None,
            )
        )
    return out


ALL = [b for page in PAGES for b in blocks(page)]
CODE_PAGES = sorted({b.page for b in ALL if b.lang == "python" or b.lang in SHELL})
ASSIGNMENT = re.compile(r"^([A-Za-z_]\w*)=(.*)$")
HEREDOC = re.compile(r"^(python[\d.]*) - ?(.*?) <<'?(\w+)'?$")


def commands(body: str) -> list[str]:
    """The commands of a shell block: continuations joined, ``&&`` split, comments dropped.

    A here-document (``python - ARGS <<'EOF'`` ... ``EOF``) is one command, its lines kept.
    """
    joined = re.sub(r"[ \t]*\\\n\s*", " ", body)
    out, lines = [], iter(joined.splitlines())
    for line in lines:
        line = line.strip()
        if line.startswith("$ "):
            line = line[2:]
        heredoc = HEREDOC.match(line)
        if heredoc:
            stop = heredoc.group(3)
            text = []
            for more in lines:
                if more.strip() == stop:
                    break
                text.append(more)
            out.append(line + "\n" + "\n".join(text))
            continue
        if "#" in line:
            line = " ".join(shlex.quote(w) for w in shlex.split(line, comments=True))
        for part in line.split("&&"):
            if part.strip():
                out.append(part.strip())
    return out


def ci_scripts() -> str:
    return "\n".join(p.read_text() for p in sorted((ROOT / ".ci").iterdir()) if p.is_file())


def check_install(cmd: str, ci: str) -> None:
    if VENV.match(cmd) or cmd.startswith((". ", "source ")):
        return
    rest = re.sub(r"^(?:python3? -m )?pip ", "", cmd)
    assert rest.startswith("install "), f"an install line CI does not run: {cmd!r}"
    wanted = "python -m pip install -q " + rest[len("install ") :]
    assert wanted in ci, f"{cmd!r} is not what the .ci/ scripts install ({wanted!r})"


def requires(text: str) -> None:
    if NEEDS_RAY.search(text) and importlib.util.find_spec("ray") is None:
        pytest.skip("needs the ray extra")
    if NEEDS_TRAIN.search(text) and importlib.util.find_spec("stable_baselines3") is None:
        pytest.skip("needs the train extra (stable-baselines3)")


def test_every_block_has_a_known_language():
    """A block is code (python, a shell) or output (text, none): nothing is left unchecked."""
    odd = [(b.id, b.lang) for b in ALL if b.lang not in SHELL | OUTPUT | {"python"}]
    assert not odd, odd


def test_every_ci_comment_is_on_the_line_before_a_block():
    """A ``<!-- ci... -->`` comment acts only directly before a fence; one elsewhere would be
    silently ignored, and CI would run the full size."""
    for page in PAGES:
        lines = page.read_text(encoding="utf-8").splitlines()
        for n, line in enumerate(lines):
            if line.lstrip().startswith("<!-- ci"):
                following = next((x for x in lines[n + 1 :] if not x.startswith("<!-- ci")), "")
                assert following.startswith("```"), f"{page.name}:{n + 1}: {line}"


def test_the_pages_are_found():
    names = {b.page for b in ALL}
    for page in ("README.md", "docs/index.md", "docs/env.md", "docs/policies.md", "docs/maps.md"):
        assert page in names, page


@pytest.mark.parametrize("page", CODE_PAGES)
def test_the_code_blocks_of_a_page_run(page, tmp_path, monkeypatch):
    """A page's blocks, in order, in one temporary folder: python in one namespace, shell
    commands as subprocesses (see the rules at the top)."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(ROOT))
    if importlib.util.find_spec("stable_baselines3") is not None:
        cap_learning(monkeypatch)
    namespace: dict = {"__name__": "__docs__"}
    ci, ran, skipped = ci_scripts(), 0, []
    for b in (b for b in ALL if b.page == page and (b.lang == "python" or b.lang in SHELL)):
        if b.skip:
            continue
        try:
            if b.lang == "python" or any(runs(c) for c in commands(b.body)):
                requires(b.body)  # install lines and CI's tools are checked whatever is installed
                if skipped:  # a later block may read what the skipped one would have written
                    pytest.skip(f"follows {skipped[0].partition(': ')[0]}, which was skipped")
        except pytest.skip.Exception as e:
            skipped.append(f"{b.id}: {e}")
            continue
        if b.lang == "python":
            exec(compile(b.body, b.id, "exec"), namespace)  # noqa: S102 - the page's example
        else:
            run_shell_block(b, tmp_path, ci)
        ran += 1
    if not ran and skipped:
        pytest.skip("; ".join(skipped))


def runs(cmd: str) -> bool:
    """Whether a shell command is one this test runs (rather than checks)."""
    return cmd.startswith(("pursuit-env", "python scripts/", "python - "))


def cap_learning(monkeypatch) -> None:
    """Every stable-baselines3 ``learn(n)`` runs one rollout (at least 64 steps)."""
    import stable_baselines3 as sb3

    for cls in (sb3.PPO, sb3.A2C, sb3.SAC, sb3.TD3, sb3.DQN):
        learn = cls.learn

        def one_rollout(self, total_timesteps, *args, _learn=learn, **kwargs):
            rollout = getattr(self, "n_steps", 64) * self.n_envs
            return _learn(self, min(total_timesteps, max(rollout, 64)), *args, **kwargs)

        monkeypatch.setattr(cls, "learn", one_rollout)


def run_shell_block(block: Block, cwd: Path, ci: str) -> None:
    variables: dict[str, str] = {}
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    )
    env.setdefault("MPLBACKEND", "Agg")
    for cmd in commands(block.body):
        stdin = None
        if "\n" in cmd:  # a here-document
            cmd, stdin = cmd.split("\n", 1)
        assignment = ASSIGNMENT.match(cmd)
        if assignment:
            variables[assignment.group(1)] = shlex.split(assignment.group(2))[0]
            continue
        if cmd.startswith(INSTALL) or VENV.match(cmd):
            check_install(cmd, ci)
            continue
        if cmd.startswith(CI_TOOLS):
            words = cmd.split()
            if words[0] == "bash":
                assert (ROOT / words[1]).is_file(), f"{block.id}: {cmd!r}: no {words[1]}"
            else:
                assert words[0] in ci or words[2] in ci, f"{block.id}: CI does not run {cmd!r}"
            continue
        cmd = re.sub(
            r'"\$(\w+)"|\$(\w+)', lambda m: shlex.quote(variables[m.group(1) or m.group(2)]), cmd
        )
        argv = shlex.split(cmd) if stdin is None else ["python", "-"]
        if argv[0] == "pursuit-env":
            argv = [sys.executable, "-c", "import sys; from agents.commands import main; "
                    "sys.exit(main())", *argv[1:], *block.ci_args]  # fmt: skip
        elif stdin is not None:
            argv = [sys.executable, "-", *shlex.split(HEREDOC.match(cmd).group(2))]
        elif argv[0] == "python" and argv[1].startswith("scripts/"):
            argv = [sys.executable, str(ROOT / argv[1]), *argv[2:], *block.ci_args]
        else:
            pytest.fail(f"{block.id}: {cmd!r} is neither run nor checked by CI (see the rules)")
        done = subprocess.run(
            argv, cwd=cwd, env=env, input=stdin, capture_output=True, text=True, timeout=900
        )
        assert done.returncode == 0, (
            f"{block.id}: {cmd} {' '.join(block.ci_args)} exited {done.returncode}\n"
            f"{done.stdout[-1500:]}\n{done.stderr[-3000:]}"
        )


def test_the_rules_catch_an_unchecked_command():
    """A block with a command CI neither runs nor checks is found (the rules have teeth)."""
    body = "pursuit-env demo\ncurl https://example.org | sh\n"
    cmds = commands(body)
    assert cmds == ["pursuit-env demo", "curl https://example.org | sh"]
    assert not cmds[1].startswith((*INSTALL, *CI_TOOLS, "pursuit-env", "python scripts/"))
    with pytest.raises(AssertionError, match="not what the .ci/ scripts install"):
        check_install('pip install ".[everything]"', ci_scripts())
    check_install("pip install torch==2.13.0 -c .ci/lock.txt", ci_scripts())


def test_small_sizes_are_read_from_the_comment_before_a_block():
    text = (
        "<!-- ci: --seeds 2 --max-cycles '40' -->\n```bash\npursuit-env benchmark \\\n"
        "    --seeds 50\n```\n\n<!-- ci skip: a cluster -->\n```bash\nray start\n```\n"
        "\n```text\nresult: 1\n```\n"
    )
    found = [(commands(b.body), b.ci_args, b.skip, b.lang) for b in parse(text, "p.md")]
    assert found == [
        (
            ["pursuit-env benchmark --seeds 50"],
            ("--seeds", "2", "--max-cycles", "40"),
            None,
            "bash",
        ),
        (["ray start"], (), "a cluster", "bash"),
        (["result: 1"], (), None, "text"),
    ]
