"""Where the package's files are: the checkout it runs from, and its shipped models.

The trained models live in ``models/`` of the repository. A wheel installs that folder as
``agents/models`` (``[tool.setuptools.package-dir]`` in ``pyproject.toml``), so the same
names work in a checkout, in an editable install and in a plain ``pip install``.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["checkout_root", "install_hint", "models_dir", "shipped_models"]

_AGENTS = Path(__file__).resolve().parent


def checkout_root() -> Path | None:
    """The root of the repository checkout this package runs from, or None when installed.

    The checkout is the folder above ``agents/`` when it holds this project's
    ``pyproject.toml``; an installed package (in site-packages) has none.
    """
    pyproject = _AGENTS.parent / "pyproject.toml"
    if pyproject.is_file() and 'name = "pursuit-env"' in pyproject.read_text():
        return _AGENTS.parent
    return None


def models_dir() -> Path | None:
    """The folder of the shipped models: ``agents/models`` once installed, else the
    checkout's ``models/``; None if neither exists."""
    installed = _AGENTS / "models"
    if installed.is_dir():
        return installed
    root = checkout_root()
    if root is not None and (root / "models").is_dir():
        return root / "models"
    return None


def shipped_models() -> dict[str, Path]:
    """The shipped models by name (``"evader"`` -> ``.../evader.zip``): every ``.zip`` with
    its JSON beside it, sorted by name; empty if the models were not installed."""
    folder = models_dir()
    if folder is None:
        return {}
    return {p.stem: p for p in sorted(folder.glob("*.zip")) if p.with_suffix(".json").is_file()}


def install_hint(extra: str) -> str:
    """How to add the optional ``extra`` (``"train"``, ``"viz"``, ...) to this install.

    The package installs from its checkout (it is not on a package index): the path is
    this checkout's when the package runs from one, else a placeholder. The extras that
    pull torch (``train``, ``ray``) say to install a CPU build of torch first.
    """
    root = checkout_root()
    where = "/path/to/pursuit-env" if root is None else str(root)
    line = f'pip install "{where}[{extra}]"'
    if extra in ("train", "ray"):
        line = f"install torch first (a CPU build: see the README's Quick start), then {line}"
    return line
